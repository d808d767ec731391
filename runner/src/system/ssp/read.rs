//! Reading a SystemStructure.ssd: the systems walked, their components checked against the
//! FMUs, the connections flattened into component-to-component links with their maps.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use model_description::{ModelDescription, VariableKind};

use super::units::{UnitDef, compose, fmu_units, read_transformation, read_units};
use super::xml::{Doc, Node, SSC, SSD};
use super::{ANNOTATION_NS, ANNOTATION_TYPE, Package, SspError, params};
use crate::system::scenario::{AnimationSpec, InstanceSpec, LinkMap, Scenario, Value};

/// A connector: the element path (components and systems from the root's children down) and
/// its name.
pub(super) type Key = (Vec<String>, String);

#[derive(Debug)]
pub(super) struct ConnectorInfo {
    pub kind: String,
    /// "Real", "Integer", "Boolean", "String", "Binary"; None when a system connector has no type.
    pub family: Option<&'static str>,
    pub unit: Option<UnitDef>,
}

/// One component, to become one instance.
pub(super) struct Component {
    pub path: Vec<String>,
    pub fmu: PathBuf,
    pub interface: Option<String>,
    pub md: ModelDescription,
    pub start: BTreeMap<String, Value>,
}

impl Component {
    pub fn name(&self) -> String {
        self.path.join("_")
    }
}

/// A connection in flow order (source to sink) with what it does on the way.
struct Edge<'d> {
    from: Key,
    to: Key,
    map: Option<LinkMap>,
    suppress_units: bool,
    node: &'d Node,
}

/// Where ParameterBindings were found: a component or a system (by path), in the order of
/// precedence (inner before outer, STD 5.2.3).
pub(super) struct BindingSite<'d> {
    pub path: Vec<String>,
    pub component: bool,
    pub node: &'d Node,
}

pub(super) struct Walk<'d, 'p> {
    pub doc: &'d Doc,
    pub package: &'p mut Package,
    pub units: HashMap<String, UnitDef>,
    pub components: Vec<Component>,
    pub connectors: HashMap<Key, ConnectorInfo>,
    edges: Vec<Edge<'d>>,
    pub sites: Vec<BindingSite<'d>>,
    pub notes: Vec<String>,
}

/// The Scenario of the SSD in `package` (`path` names it in messages), and notes.
pub(super) fn read_system(
    package: &mut Package,
    path: &Path,
) -> Result<(Scenario, Vec<String>), SspError> {
    let bytes = package.read_ssd()?;
    let doc = Doc::parse(
        package.ssd_name(),
        &bytes,
        SSD,
        "SystemStructureDescription",
    )?;
    let root = &doc.root;
    let version = doc.required(root, "version")?;
    // STD 5.1: "1.0"; the schema's pattern 1[.][0-9]+ admits the later 1.x (ignorable additions).
    if !(version.starts_with("1.")
        && version[2..]
            .chars()
            .take_while(|c| c.is_ascii_digit())
            .count()
            > 0)
    {
        return Err(doc.err(
            root,
            Some("version"),
            format!("SSP version '{version}' is not supported (this runner reads SSP 1.0)"),
        ));
    }
    let system = root
        .child(SSD, "System")
        .ok_or_else(|| doc.err(root, None, "ssd:System is required"))?;
    let units = read_units(&doc, root.child(SSD, "Units"))?;
    let mut walk = Walk {
        doc: &doc,
        package,
        units,
        components: Vec::new(),
        connectors: HashMap::new(),
        edges: Vec::new(),
        sites: Vec::new(),
        notes: Vec::new(),
    };
    walk.system(system, &[])?;
    if walk.components.is_empty() {
        return Err(doc.err(
            system,
            None,
            "the system has no ssd:Component: nothing to simulate",
        ));
    }
    let (connections, connection_maps) = walk.flatten()?;
    params::apply_bindings(&mut walk)?;
    let mut notes = std::mem::take(&mut walk.notes);
    notes.extend(annotation_notes(root));

    let mut scenario = Scenario {
        source: Some(path.to_path_buf()),
        connections,
        connection_maps,
        instances: walk
            .components
            .iter_mut()
            .map(|c| InstanceSpec {
                name: c.name(),
                fmu: c.fmu.clone(),
                interface: c.interface.clone(),
                parameters: BTreeMap::new(),
                start: std::mem::take(&mut c.start),
                isolate: None,
            })
            .collect(),
        ..Scenario::default()
    };
    experiment(&doc, &mut scenario)?;
    Ok((scenario, notes))
}

fn causality_kind(md_causality: model_description::Causality) -> &'static str {
    md_causality.as_str()
}

fn family_of(kind: &VariableKind) -> &'static str {
    match kind {
        VariableKind::Real(_) => "Real",
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => "Integer",
        VariableKind::Boolean(_) => "Boolean",
        VariableKind::String(_) => "String",
    }
}

/// modelDescription.xml of an FMU archive, read without extracting the rest.
fn model_description(path: &Path) -> Result<ModelDescription, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let mut zip =
        zip::ZipArchive::new(file).map_err(|e| format!("not a valid FMU archive: {e}"))?;
    let mut entry = zip
        .by_name("modelDescription.xml")
        .map_err(|_| "the FMU has no modelDescription.xml".to_string())?;
    let mut bytes = Vec::new();
    entry.read_to_end(&mut bytes).map_err(|e| e.to_string())?;
    ModelDescription::from_slice(&bytes).map_err(|e| format!("modelDescription.xml: {e}"))
}

impl<'d> Walk<'d, '_> {
    /// The connector type child (`ssc:Real unit=` etc.): its family, and the child when it
    /// names a unit.
    fn connector_type(connector: &'d Node) -> (Option<&'static str>, Option<&'d Node>) {
        for child in connector.children.iter().filter(|c| c.ns == SSC) {
            let family = match child.local.as_str() {
                "Real" => "Real",
                "Integer" | "Enumeration" => "Integer",
                "Boolean" => "Boolean",
                "String" => "String",
                "Binary" => "Binary",
                _ => continue,
            };
            return (Some(family), child.attr("unit").map(|_| child));
        }
        (None, None)
    }

    /// A unit named on a connector: defined in the SSD's ssd:Units (units are file-scoped,
    /// STD 4.5.1.1).
    fn declared_unit(&self, node: &Node) -> Result<UnitDef, SspError> {
        let name = node.attr("unit").unwrap_or_default();
        self.units.get(name).cloned().ok_or_else(|| {
            self.doc.err(
                node,
                Some("unit"),
                format!("unit '{name}' is not defined in the ssd:Units of this file"),
            )
        })
    }

    fn system(&mut self, node: &'d Node, path: &[String]) -> Result<(), SspError> {
        let doc = self.doc;
        doc.required(node, "name")?;
        for connector in node.listed(SSD, "Connectors") {
            let name = doc.required(connector, "name")?;
            let kind = doc.required(connector, "kind")?;
            let (family, unit) = Self::connector_type(connector);
            let unit = match unit {
                Some(at) => Some(self.declared_unit(at)?),
                None => None,
            };
            self.add_connector(
                (path.to_vec(), name.to_string()),
                ConnectorInfo {
                    kind: kind.to_string(),
                    family,
                    unit,
                },
                connector,
            )?;
        }
        let mut names: Vec<&str> = Vec::new();
        for element in node.listed(SSD, "Elements") {
            if element.ns != SSD {
                continue;
            }
            let name = doc.required(element, "name")?;
            if name.is_empty() {
                return Err(doc.err(element, Some("name"), "must not be empty"));
            }
            if names.contains(&name) {
                return Err(doc.err(
                    element,
                    Some("name"),
                    format!("a second element named '{name}' in this system"),
                ));
            }
            names.push(name);
            let mut child = path.to_vec();
            child.push(name.to_string());
            match element.local.as_str() {
                "Component" => self.component(element, child)?,
                "System" => self.system(element, &child)?,
                "SignalDictionaryReference" => {
                    return Err(doc.err(element, None, "signal dictionaries are not supported"));
                }
                _ => {}
            }
        }
        for connection in node.listed(SSD, "Connections") {
            if connection.is(SSD, "Connection") {
                self.connection(connection, path)?;
            }
        }
        if node.child(SSD, "ParameterBindings").is_some() {
            self.sites.push(BindingSite {
                path: path.to_vec(),
                component: false,
                node,
            });
        }
        Ok(())
    }

    fn add_connector(
        &mut self,
        key: Key,
        info: ConnectorInfo,
        node: &Node,
    ) -> Result<(), SspError> {
        const KINDS: [&str; 5] = [
            "input",
            "output",
            "parameter",
            "calculatedParameter",
            "inout",
        ];
        if !KINDS.contains(&info.kind.as_str()) {
            return Err(self.doc.err(
                node,
                Some("kind"),
                format!(
                    "'{}' is not a connector kind ({})",
                    info.kind,
                    KINDS.join(", ")
                ),
            ));
        }
        if self.connectors.insert(key.clone(), info).is_some() {
            return Err(self.doc.err(
                node,
                Some("name"),
                format!("connector '{}' is declared twice", key.1),
            ));
        }
        Ok(())
    }

    fn component(&mut self, node: &'d Node, path: Vec<String>) -> Result<(), SspError> {
        let doc = self.doc;
        doc.mime_type(node, "application/x-fmu-sharedlibrary", "components")?;
        let source = doc.required(node, "source")?;
        let fmu = self
            .package
            .fmu_path(source)
            .map_err(|m| doc.err(node, Some("source"), m))?;
        let md = model_description(&fmu).map_err(|m| {
            doc.err(
                node,
                Some("source"),
                format!("{}: {m}", self.package.display(source)),
            )
        })?;
        let interface = match node.attr("implementation").unwrap_or("any") {
            "any" => None,
            "ModelExchange" if md.model_exchange.is_some() => Some("me".to_string()),
            "CoSimulation" if md.co_simulation.is_some() => Some("cs".to_string()),
            i @ ("ModelExchange" | "CoSimulation") => {
                return Err(doc.err(
                    node,
                    Some("implementation"),
                    format!("{source} does not provide {i} (STD 5.4: a named implementation must be used)"),
                ));
            }
            other => {
                return Err(doc.err(
                    node,
                    Some("implementation"),
                    format!("'{other}' is not one of any, ModelExchange, CoSimulation"),
                ));
            }
        };
        let fmu_units = fmu_units(&md);
        for connector in node.listed(SSD, "Connectors") {
            let name = doc.required(connector, "name")?;
            let kind = doc.required(connector, "kind")?;
            let Some((_, var)) = md.variable_by_name(name) else {
                return Err(doc.err(
                    connector,
                    Some("name"),
                    format!("{source} has no variable '{name}' (STD 5.2.1: a connector names a variable)"),
                ));
            };
            let causality = causality_kind(var.causality);
            if kind != causality {
                return Err(doc.err(
                    connector,
                    Some("kind"),
                    format!(
                        "'{kind}' differs from the causality '{causality}' of {name} in {source} \
                         (STD 5.2.1: for FMI 2.0 they must be equal)"
                    ),
                ));
            }
            let (family, unit) = Self::connector_type(connector);
            let var_family = family_of(&var.kind);
            if let Some(f) = family
                && f != var_family
            {
                return Err(doc.err(
                    connector,
                    None,
                    format!(
                        "the type {f} differs from {name}'s type {} in {source}",
                        var.type_name()
                    ),
                ));
            }
            // The connector's unit, else the variable's (STD 4.5.1.1), when a BaseUnit defines it.
            let unit = match unit {
                Some(at) => Some(self.declared_unit(at)?),
                None => md.unit_of(var).and_then(|u| fmu_units.get(u).cloned()),
            };
            self.add_connector(
                (path.clone(), name.to_string()),
                ConnectorInfo {
                    kind: kind.to_string(),
                    family: Some(var_family),
                    unit,
                },
                connector,
            )?;
        }
        if node.child(SSD, "ParameterBindings").is_some() {
            self.sites.push(BindingSite {
                path: path.clone(),
                component: true,
                node,
            });
        }
        self.components.push(Component {
            path,
            fmu,
            interface,
            md,
            start: BTreeMap::new(),
        });
        Ok(())
    }

    fn connection(&mut self, node: &'d Node, path: &[String]) -> Result<(), SspError> {
        let doc = self.doc;
        let end = |element: &str, connector: &str| -> Result<(Key, &ConnectorInfo), SspError> {
            let mut key_path = path.to_vec();
            if let Some(e) = node.attr(element) {
                key_path.push(e.to_string());
            }
            let name = doc.required(node, connector)?;
            let key = (key_path, name.to_string());
            let info = self.connectors.get(&key).ok_or_else(|| {
                doc.err(
                    node,
                    Some(connector),
                    match node.attr(element) {
                        Some(e) => format!("element '{e}' declares no connector '{name}'"),
                        None => format!("the system declares no connector '{name}'"),
                    },
                )
            })?;
            Ok((key, info))
        };
        let (start, start_info) = end("startElement", "startConnector")?;
        let (end_key, end_info) = end("endElement", "endConnector")?;
        // STD 5.3.2: start and end do not denote directionality, the kinds do. Seen from this
        // system, an element's output and the system's input are sources.
        let is_source = |info: &ConnectorInfo, of_element: bool| match info.kind.as_str() {
            "output" | "calculatedParameter" | "inout" => of_element,
            "input" | "parameter" => !of_element,
            _ => false,
        };
        let start_element = node.attr("startElement").is_some();
        let end_element = node.attr("endElement").is_some();
        let (from, to, from_info, to_info) =
            if is_source(start_info, start_element) && !is_source(end_info, end_element) {
                (start, end_key, start_info, end_info)
            } else if is_source(end_info, end_element) && !is_source(start_info, start_element) {
                (end_key, start, end_info, start_info)
            } else {
                return Err(doc.err(
                    node,
                    None,
                    format!(
                        "no flow from {} {} to {} {} (STD 5.3.2.1)",
                        if start_element { "element" } else { "system" },
                        start_info.kind,
                        if end_element { "element" } else { "system" },
                        end_info.kind
                    ),
                ));
            };
        if from_info.kind.contains("arameter") || to_info.kind.contains("arameter") {
            return Err(doc.err(
                node,
                None,
                "parameter connections are not supported by the runner (only outputs to inputs)",
            ));
        }
        if let (Some(a), Some(b)) = (from_info.family, to_info.family)
            && a != b
        {
            return Err(doc.err(node, None, format!("connects a {a} to a {b}")));
        }
        let map = read_transformation(doc, node)?;
        if let (Some(m), Some(f)) = (&map, to_info.family.or(from_info.family))
            && m.family() != f
        {
            return Err(doc.err(
                node,
                None,
                format!("a {} transformation on a {f} connection", m.family()),
            ));
        }
        let suppress_units = doc
            .bool_attr(node, "suppressUnitConversion")?
            .unwrap_or(false);
        // STD 5.3.2.1: at most one connection flows into a connector.
        if let Some(previous) = self.edges.iter().find(|e| e.to == to) {
            return Err(doc.err(
                node,
                None,
                format!(
                    "connector '{}' is driven twice: also by the connection on line {}",
                    to.1, previous.node.line
                ),
            ));
        }
        self.edges.push(Edge {
            from,
            to,
            map,
            suppress_units,
            node,
        });
        Ok(())
    }

    fn component_index(&self, path: &[String]) -> Option<usize> {
        self.components.iter().position(|c| c.path == path)
    }

    /// Component-to-component connections ("a.y -> b.u") and their maps: each connection into
    /// a component traced back through the system connectors to a component's output, with the
    /// unit conversions and transformations of every hop composed.
    fn flatten(&mut self) -> Result<(Vec<String>, BTreeMap<usize, LinkMap>), SspError> {
        let doc = self.doc;
        let mut connections = Vec::new();
        let mut maps = BTreeMap::new();
        for last in 0..self.edges.len() {
            let Some(to_unit) = self.component_index(&self.edges[last].to.0) else {
                continue;
            };
            let mut chain = vec![last];
            loop {
                let from = &self.edges[*chain.last().unwrap()].from;
                if self.component_index(&from.0).is_some() {
                    break;
                }
                match self.edges.iter().position(|e| e.to == *from) {
                    Some(k) if !chain.contains(&k) => chain.push(k),
                    _ => {
                        self.notes.push(format!(
                            "{}:{}: {}.{} is not driven (system connector '{}' has no source)",
                            doc.file,
                            self.edges[last].node.line,
                            self.components[to_unit].name(),
                            self.edges[last].to.1,
                            from.1
                        ));
                        chain.clear();
                        break;
                    }
                }
            }
            let Some(&first) = chain.last() else {
                continue;
            };
            let source = &self.edges[first].from;
            let from_unit = self
                .component_index(&source.0)
                .expect("traced to a component");
            let mut unit = self.connectors[source].unit.clone();
            let mut map = None;
            for &k in chain.iter().rev() {
                let edge = &self.edges[k];
                let end_unit = self.connectors[&edge.to].unit.clone();
                if !edge.suppress_units
                    && let (Some(u), Some(v)) = (&unit, &end_unit)
                {
                    let conversion = u
                        .conversion_to(v)
                        .map_err(|m| doc.err(edge.node, None, format!("{m} (STD 4.4.2)")))?;
                    map = compose(map, conversion).map_err(|m| doc.err(edge.node, None, m))?;
                }
                if end_unit.is_some() {
                    unit = end_unit;
                }
                map = compose(map, edge.map.clone()).map_err(|m| doc.err(edge.node, None, m))?;
            }
            if let Some(map) = map {
                maps.insert(connections.len(), map);
            }
            connections.push(format!(
                "{}.{} -> {}.{}",
                self.components[from_unit].name(),
                source.1,
                self.components[to_unit].name(),
                self.edges[last].to.1
            ));
        }
        Ok((connections, maps))
    }
}

/// One note per annotation type the runner does not read.
fn annotation_notes(root: &Node) -> Vec<String> {
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    fn walk(node: &Node, counts: &mut BTreeMap<String, usize>) {
        if node.is(SSC, "Annotation") {
            let kind = node.attr("type").unwrap_or("(no type)");
            if kind != ANNOTATION_TYPE && kind != "com.opensimulationplatform" {
                *counts.entry(kind.to_string()).or_default() += 1;
            }
            return;
        }
        for child in &node.children {
            walk(child, counts);
        }
    }
    walk(root, &mut counts);
    counts
        .into_iter()
        .map(|(kind, n)| {
            format!("ignored {n} annotation(s) of type '{kind}' (unknown to the runner)")
        })
        .collect()
}

/// DefaultExperiment (start, stop; STD 5.1.1), the runner's annotation (step, solver, master,
/// recording, animations) and else the OSP step size (libcosim's `FixedStepAlgorithm`).
fn experiment(doc: &Doc, scenario: &mut Scenario) -> Result<(), SspError> {
    let Some(de) = doc.root.child(SSD, "DefaultExperiment") else {
        return Ok(());
    };
    scenario.start_time = doc.f64_attr(de, "startTime")?;
    scenario.stop_time = doc.f64_attr(de, "stopTime")?;
    for annotation in de.listed(SSD, "Annotations") {
        let kind = annotation.attr("type").unwrap_or_default();
        let ours = annotation
            .children
            .iter()
            .filter(|n| kind == ANNOTATION_TYPE && n.is(ANNOTATION_NS, "Settings"))
            .flat_map(|n| n.children.iter());
        for node in ours.chain(annotation.children.iter()) {
            if kind == ANNOTATION_TYPE && node.ns == ANNOTATION_NS {
                match node.local.as_str() {
                    "Experiment" => {
                        scenario.step = doc.f64_attr(node, "step")?;
                        scenario.tolerance = doc.f64_attr(node, "tolerance")?;
                        scenario.max_step = doc.f64_attr(node, "max_step")?;
                        scenario.min_step = doc.f64_attr(node, "min_step")?;
                        scenario.solver = node.attr("solver").map(str::to_string);
                        scenario.master = node.attr("master").map(str::to_string);
                    }
                    "Record" => scenario
                        .record
                        .get_or_insert_with(Vec::new)
                        .push(doc.required(node, "pattern")?.to_string()),
                    "CartPendulumAnimation" => {
                        scenario.animations.push(AnimationSpec::CartPendulum {
                            instance: doc.required(node, "instance")?.to_string(),
                            z: doc.required(node, "z")?.to_string(),
                            beta: doc.required(node, "beta")?.to_string(),
                            rod_length: doc.present(
                                node,
                                "rod_length",
                                doc.f64_attr(node, "rod_length")?,
                            )?,
                        })
                    }
                    _ => {}
                }
            } else if kind == "com.opensimulationplatform"
                && node.local == "FixedStepAlgorithm"
                && scenario.step.is_none()
            {
                scenario.step = doc.f64_attr(node, "baseStepSize")?;
            }
        }
    }
    Ok(())
}
