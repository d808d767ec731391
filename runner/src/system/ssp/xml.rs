//! A small namespace-resolved element tree for the SSP files (SSD, SSV, SSM), and the errors
//! that name the file, line, element and attribute at fault.
//!
//! Elements are matched by namespace URI and local name, never by prefix: SSP 1.0 fixes the
//! namespaces (STD 4-8), not the prefixes a tool writes.

use quick_xml::NsReader;
use quick_xml::events::{BytesStart, Event};
use quick_xml::name::ResolveResult;

use super::SspError;

pub(super) const SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub(super) const SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub(super) const SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub(super) const SSM: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping";

/// One element: its namespace URI, local and written name, unprefixed attributes, children.
#[derive(Debug)]
pub(super) struct Node {
    pub ns: String,
    pub local: String,
    /// As written (`ssd:Connection`), for messages.
    pub qname: String,
    pub attributes: Vec<(String, String)>,
    pub children: Vec<Node>,
    /// 1-based line of the element's start.
    pub line: usize,
}

/// A parsed file and the name it is reported under (`sys.ssp: SystemStructure.ssd`).
pub(super) struct Doc {
    pub file: String,
    pub root: Node,
}

impl Node {
    pub fn is(&self, ns: &str, local: &str) -> bool {
        self.ns == ns && self.local == local
    }

    pub fn child(&self, ns: &str, local: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.is(ns, local))
    }

    pub fn children<'n>(&'n self, ns: &'n str, local: &'n str) -> impl Iterator<Item = &'n Node> {
        self.children.iter().filter(move |c| c.is(ns, local))
    }

    /// The children of the container `ns:local` (e.g. the Connection elements of Connections).
    pub fn listed<'n>(&'n self, ns: &'n str, container: &'n str) -> impl Iterator<Item = &'n Node> {
        self.child(ns, container)
            .into_iter()
            .flat_map(|c| c.children.iter())
    }

    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }
}

impl Doc {
    /// An error at `node` (and its attribute `attribute`).
    pub fn err(
        &self,
        node: &Node,
        attribute: Option<&str>,
        message: impl Into<String>,
    ) -> SspError {
        SspError::At {
            file: self.file.clone(),
            line: node.line,
            element: node.qname.clone(),
            attribute: attribute.map(str::to_string),
            message: message.into(),
        }
    }

    pub fn required<'n>(&self, node: &'n Node, name: &str) -> Result<&'n str, SspError> {
        node.attr(name)
            .ok_or_else(|| self.err(node, Some(name), "the attribute is required"))
    }

    /// A parsed attribute that must be there.
    pub fn present<T>(&self, node: &Node, name: &str, value: Option<T>) -> Result<T, SspError> {
        value.ok_or_else(|| self.err(node, Some(name), "the attribute is required"))
    }

    /// A `type` attribute (a MIME type) must be absent or `expected`; `what` names the thing.
    pub fn mime_type(&self, node: &Node, expected: &str, what: &str) -> Result<(), SspError> {
        match node.attr("type") {
            Some(t) if t != expected => Err(self.err(
                node,
                Some("type"),
                format!("{what} of type '{t}' are not supported (only {expected})"),
            )),
            _ => Ok(()),
        }
    }

    pub fn f64_attr(&self, node: &Node, name: &str) -> Result<Option<f64>, SspError> {
        node.attr(name)
            .map(|v| {
                parse_double(v).ok_or_else(|| {
                    self.err(
                        node,
                        Some(name),
                        format!("'{v}' is not a number (xs:double)"),
                    )
                })
            })
            .transpose()
    }

    pub fn i32_attr(&self, node: &Node, name: &str) -> Result<Option<i32>, SspError> {
        node.attr(name)
            .map(|v| {
                v.trim().parse::<i32>().map_err(|_| {
                    self.err(
                        node,
                        Some(name),
                        format!("'{v}' is not a 32-bit integer (xs:int)"),
                    )
                })
            })
            .transpose()
    }

    pub fn bool_attr(&self, node: &Node, name: &str) -> Result<Option<bool>, SspError> {
        node.attr(name)
            .map(|v| match v.trim() {
                "true" | "1" => Ok(true),
                "false" | "0" => Ok(false),
                _ => Err(self.err(
                    node,
                    Some(name),
                    format!("'{v}' is not a boolean (true, false, 1 or 0)"),
                )),
            })
            .transpose()
    }

    /// Parses `bytes` (UTF-8 XML 1.0, STD 5-8) named `file` in messages; the root must be
    /// `ns:root`.
    pub fn parse(file: String, bytes: &[u8], ns: &str, root: &str) -> Result<Doc, SspError> {
        let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
        let text = std::str::from_utf8(bytes).map_err(|e| SspError::File {
            file: file.clone(),
            message: format!(
                "not UTF-8 at byte {} (SSP files are UTF-8 XML)",
                e.valid_up_to()
            ),
        })?;
        let node = parse_tree(text).map_err(|(line, message)| SspError::File {
            file: format!("{file}:{line}"),
            message: format!("malformed XML: {message}"),
        })?;
        let doc = Doc { file, root: node };
        if !doc.root.is(ns, root) {
            return Err(doc.err(
                &doc.root,
                None,
                format!("the root element must be {root} in the namespace {ns}"),
            ));
        }
        Ok(doc)
    }
}

/// xs:double: also INF, -INF and NaN.
pub(super) fn parse_double(text: &str) -> Option<f64> {
    match text.trim() {
        "INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        t => t.parse::<f64>().ok(),
    }
}

fn line_of(text: &str, byte: usize) -> usize {
    1 + text.as_bytes()[..byte.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// The namespace URI of an element, owned (the reader's borrow ends before its attributes
/// are resolved).
fn namespace(ns: ResolveResult<'_>) -> Result<String, String> {
    match ns {
        ResolveResult::Bound(n) => Ok(String::from_utf8_lossy(n.as_ref()).into_owned()),
        ResolveResult::Unbound => Ok(String::new()),
        ResolveResult::Unknown(p) => Err(format!(
            "undeclared namespace prefix '{}'",
            String::from_utf8_lossy(&p)
        )),
    }
}

fn start_node(
    reader: &NsReader<&[u8]>,
    ns: Result<String, String>,
    e: &BytesStart<'_>,
    line: usize,
) -> Result<Node, String> {
    let ns = ns?;
    let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    let local = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
    let mut attributes = Vec::new();
    for attr in e.attributes() {
        let attr = attr.map_err(|e| e.to_string())?;
        let key = attr.key;
        if key.as_ref() == b"xmlns" || key.as_ref().starts_with(b"xmlns:") {
            continue;
        }
        let (resolved, local_key) = reader.resolve_attribute(key);
        // Only unqualified attributes belong to the SSP elements; xml:*, xsi:* are skipped.
        if !matches!(resolved, ResolveResult::Unbound) {
            continue;
        }
        let value = attr
            .decode_and_unescape_value(reader.decoder())
            .map_err(|e| e.to_string())?;
        attributes.push((
            String::from_utf8_lossy(local_key.as_ref()).into_owned(),
            value.into_owned(),
        ));
    }
    Ok(Node {
        ns,
        local,
        qname,
        attributes,
        children: Vec::new(),
        line,
    })
}

/// The element tree (text, comments and processing instructions dropped); errors as (line,
/// message).
fn parse_tree(text: &str) -> Result<Node, (usize, String)> {
    let mut reader = NsReader::from_str(text);
    let mut stack: Vec<Node> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        let at = reader.buffer_position() as usize;
        let (ns, event) = match reader.read_resolved_event() {
            Ok((ns, event)) => (namespace(ns), event),
            Err(e) => return Err((line_of(text, at), e.to_string())),
        };
        let line = line_of(text, at);
        match event {
            Event::Start(e) => {
                let node = start_node(&reader, ns, &e, line).map_err(|m| (line, m))?;
                stack.push(node);
            }
            Event::Empty(e) => {
                let node = start_node(&reader, ns, &e, line).map_err(|m| (line, m))?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(node),
                    None => root = Some(node),
                }
            }
            Event::End(_) => {
                let node = stack
                    .pop()
                    .ok_or((line, "unbalanced end tag".to_string()))?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(node),
                    None => root = Some(node),
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !stack.is_empty() {
        return Err((
            line_of(text, text.len()),
            "unclosed element at the end".into(),
        ));
    }
    root.ok_or((1, "no root element".into()))
}
