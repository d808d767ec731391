//! The lenient reader: [`ModelDescription::from_xml`] and [`ModelDescription::from_file`].
//!
//! The text is first read into a small element tree (names, attributes, children, byte
//! position); text content, comments and processing instructions are dropped, and elements or
//! attributes this crate does not know (VendorAnnotations, Annotations, Tool, attributes of
//! later versions) are ignored. Absent optional attributes take the standard's defaults.

use std::path::Path;
use std::str::FromStr;

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

use crate::{
    BaseUnit, BooleanVariable, Category, Causality, CoSimulation, DefaultExperiment,
    DependencyKind, DisplayUnit, EnumerationItem, EnumerationType, EnumerationVariable, Error,
    IntegerType, IntegerVariable, ModelDescription, ModelExchange, ModelStructure, RealType,
    RealVariable, ScalarVariable, SimpleType, SimpleTypeKind, StringVariable, Unit, Unknown,
    Variability, VariableKind, XmlPosition,
};

/// One element of the document.
struct Node {
    name: String,
    attributes: Vec<(String, String)>,
    children: Vec<Node>,
    /// Byte offset of the element's `<`.
    byte: u64,
}

impl Node {
    fn children<'n>(&'n self, name: &'n str) -> impl Iterator<Item = &'n Node> + 'n {
        self.children.iter().filter(move |c| c.name == name)
    }

    fn child(&self, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.name == name)
    }
}

/// The source text, with the byte offset of each line's start for turning element positions
/// into line numbers quickly (a description may hold tens of thousands of variables).
struct Doc<'t> {
    text: &'t str,
    line_starts: Vec<usize>,
}

impl<'t> Doc<'t> {
    fn new(text: &'t str) -> Self {
        let line_starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Doc { text, line_starts }
    }

    /// 1-based line of a byte offset.
    fn line(&self, byte: u64) -> usize {
        let byte = usize::try_from(byte).unwrap_or(usize::MAX);
        self.line_starts
            .partition_point(|&start| start <= byte)
            .max(1)
    }
}

fn parse_tree(text: &str) -> Result<Node, Error> {
    let xml_error = |byte: u64, message: String| Error::Xml {
        position: XmlPosition::in_text(text, byte),
        message,
    };
    let mut reader = Reader::from_str(text);
    let mut stack: Vec<Node> = Vec::new();
    let mut root: Option<Node> = None;

    loop {
        let before = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| xml_error(reader.error_position(), e.to_string()))?;
        // Whitespace before a tag is not part of it: point at the `<`.
        let start = usize::try_from(before)
            .unwrap_or(usize::MAX)
            .min(text.len());
        let byte = text
            .get(start..)
            .and_then(|rest| rest.find('<'))
            .map_or(before, |i| before + i as u64);
        let complete = match event {
            Event::Start(e) => {
                stack.push(node(&e, byte).map_err(|m| xml_error(byte, m))?);
                None
            }
            Event::Empty(e) => Some(node(&e, byte).map_err(|m| xml_error(byte, m))?),
            // quick-xml checks that the end tag matches the open element.
            Event::End(_) => stack.pop(),
            Event::Eof => break,
            _ => None,
        };
        if let Some(complete) = complete {
            if let Some(parent) = stack.last_mut() {
                parent.children.push(complete);
            } else if root.is_none() {
                root = Some(complete);
            } else {
                return Err(xml_error(
                    complete.byte,
                    format!(
                        "a second root element <{}> after the end of the first",
                        complete.name
                    ),
                ));
            }
        }
    }
    if let Some(open) = stack.last() {
        let opened = XmlPosition::in_text(text, open.byte);
        return Err(xml_error(
            text.len() as u64,
            format!(
                "the text ends inside element <{}> opened at line {}, column {}: the file is \
                 truncated or a closing tag is missing",
                open.name, opened.line, opened.column
            ),
        ));
    }
    root.ok_or_else(|| {
        xml_error(
            text.len() as u64,
            "the text holds no XML element".to_owned(),
        )
    })
}

fn node(e: &BytesStart<'_>, byte: u64) -> Result<Node, String> {
    let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
    let mut attributes = Vec::new();
    for attribute in e.attributes() {
        let attribute = attribute.map_err(|err| format!("in element <{name}>: {err}"))?;
        let key = String::from_utf8_lossy(attribute.key.as_ref()).into_owned();
        let value = attribute
            .unescape_value()
            .map_err(|err| format!("in attribute {key} of element <{name}>: {err}"))?
            .into_owned();
        attributes.push((key, value));
    }
    Ok(Node {
        name,
        attributes,
        children: Vec::new(),
        byte,
    })
}

/// An element being read, with a description of it for error messages,
/// e.g. `ScalarVariable 3 "h" (line 14)`.
struct At<'n> {
    node: &'n Node,
    label: String,
}

impl<'n> At<'n> {
    fn new(doc: &Doc<'_>, node: &'n Node, what: impl Into<String>) -> Self {
        let line = doc.line(node.byte);
        At {
            node,
            label: format!("{} (line {line})", what.into()),
        }
    }

    fn get(&self, key: &str) -> Option<&'n str> {
        self.node
            .attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn string(&self, key: &str) -> Option<String> {
        self.get(key).map(str::to_owned)
    }

    fn required(&self, key: &str) -> Result<&'n str, Error> {
        self.get(key).ok_or_else(|| Error::MissingAttribute {
            element: self.label.clone(),
            attribute: key.to_owned(),
        })
    }

    fn invalid(&self, key: &str, value: &str, expected: impl Into<String>) -> Error {
        Error::InvalidValue {
            element: self.label.clone(),
            attribute: key.to_owned(),
            value: value.to_owned(),
            expected: expected.into(),
        }
    }

    fn parsed<T>(
        &self,
        key: &str,
        parse: impl Fn(&str) -> Option<T>,
        expected: &str,
    ) -> Result<Option<T>, Error> {
        match self.get(key) {
            None => Ok(None),
            Some(text) => parse(text.trim())
                .map(Some)
                .ok_or_else(|| self.invalid(key, text, expected)),
        }
    }

    fn f64(&self, key: &str) -> Result<Option<f64>, Error> {
        self.parsed(key, parse_f64, "a floating-point number")
    }

    fn i32(&self, key: &str) -> Result<Option<i32>, Error> {
        self.parsed(key, |s| s.parse().ok(), "a 32-bit integer")
    }

    fn u32(&self, key: &str) -> Result<Option<u32>, Error> {
        self.parsed(key, |s| s.parse().ok(), "a non-negative 32-bit integer")
    }

    fn bool(&self, key: &str) -> Result<Option<bool>, Error> {
        self.parsed(key, parse_bool, "true, false, 1 or 0")
    }

    fn flag(&self, key: &str) -> Result<bool, Error> {
        Ok(self.bool(key)?.unwrap_or(false))
    }

    fn enumerated<T: FromStr<Err = crate::ParseEnumError>>(
        &self,
        key: &str,
    ) -> Result<Option<T>, Error> {
        match self.get(key) {
            None => Ok(None),
            Some(text) => text
                .trim()
                .parse()
                .map(Some)
                .map_err(|e: crate::ParseEnumError| {
                    self.invalid(key, text, format!("one of {}", e.expected))
                }),
        }
    }
}

/// xs:double: a decimal or exponent number, INF, -INF or NaN.
fn parse_f64(s: &str) -> Option<f64> {
    match s {
        "INF" | "+INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        _ => s.parse().ok(),
    }
}

/// xs:boolean: true, false, 1 or 0.
fn parse_bool(s: &str) -> Option<bool> {
    match s {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

impl ModelDescription {
    /// Reads an FMI 2.0 `modelDescription.xml`.
    ///
    /// Lenient: unknown elements and attributes are ignored, absent optional attributes take
    /// the standard's defaults (causality "local", variability "continuous", flags false,
    /// BaseUnit/DisplayUnit factor 1 and offset 0). One departure: a non-Real variable without
    /// a variability attribute is read as "discrete", since "continuous" (the schema's
    /// default) is not allowed for it (section 2.2.7). The rules are not checked; call
    /// [`ModelDescription::validate`] for that.
    ///
    /// Errors: [`Error::UnsupportedVersion`] when fmiVersion is not "2.0", [`Error::Xml`] with
    /// line and column for malformed XML, [`Error::MissingAttribute`] and
    /// [`Error::InvalidValue`] naming the element (and its line) and attribute.
    pub fn from_xml(text: &str) -> Result<Self, Error> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let root = parse_tree(text)?;
        let doc = Doc::new(text);
        read_root(&doc, &root)
    }

    /// [`ModelDescription::from_xml`] on bytes, e.g. read from an FMU archive. Text that is
    /// not UTF-8 gives [`Error::Xml`] at the first bad byte.
    pub fn from_slice(bytes: &[u8]) -> Result<Self, Error> {
        let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
        match std::str::from_utf8(bytes) {
            Ok(text) => Self::from_xml(text),
            Err(e) => {
                let valid = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or("");
                Err(Error::Xml {
                    position: XmlPosition::in_text(valid, e.valid_up_to() as u64),
                    message: "the text is not valid UTF-8 (FMI 2.0 requires UTF-8)".to_owned(),
                })
            }
        }
    }

    /// Reads `modelDescription.xml` from a file. A failure to read gives [`Error::Io`] naming
    /// the file; any other error is wrapped in [`Error::InFile`] naming the file (use
    /// [`Error::innermost`] to match on the cause).
    pub fn from_file(path: &Path) -> Result<Self, Error> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_slice(&bytes).map_err(|source| Error::InFile {
            path: path.to_owned(),
            source: Box::new(source),
        })
    }
}

fn read_root(doc: &Doc<'_>, root: &Node) -> Result<ModelDescription, Error> {
    if root.name != "fmiModelDescription" {
        return Err(Error::Xml {
            position: XmlPosition::in_text(doc.text, root.byte),
            message: format!(
                "the root element is <{}>, expected <fmiModelDescription>",
                root.name
            ),
        });
    }
    let at = At::new(doc, root, "fmiModelDescription");
    // The version decides everything else, so it is checked first (section 2.2.1).
    let fmi_version = at.required("fmiVersion")?.trim();
    if fmi_version != "2.0" {
        return Err(Error::UnsupportedVersion(fmi_version.to_owned()));
    }

    let model_exchange = root
        .child("ModelExchange")
        .map(|n| read_model_exchange(&At::new(doc, n, "ModelExchange")))
        .transpose()?;
    let co_simulation = root
        .child("CoSimulation")
        .map(|n| read_co_simulation(&At::new(doc, n, "CoSimulation")))
        .transpose()?;

    let mut unit_definitions = Vec::new();
    for (i, n) in root
        .children("UnitDefinitions")
        .flat_map(|d| d.children("Unit"))
        .enumerate()
    {
        unit_definitions.push(read_unit(doc, &At::new(doc, n, format!("Unit {}", i + 1)))?);
    }

    let mut type_definitions = Vec::new();
    for (i, n) in root
        .children("TypeDefinitions")
        .flat_map(|d| d.children("SimpleType"))
        .enumerate()
    {
        type_definitions.push(read_simple_type(
            doc,
            &At::new(doc, n, format!("SimpleType {}", i + 1)),
        )?);
    }

    let mut log_categories = Vec::new();
    for (i, n) in root
        .children("LogCategories")
        .flat_map(|d| d.children("Category"))
        .enumerate()
    {
        let at = At::new(doc, n, format!("Category {}", i + 1));
        log_categories.push(Category {
            name: at.required("name")?.to_owned(),
            description: at.string("description"),
        });
    }

    let default_experiment = root
        .child("DefaultExperiment")
        .map(|n| {
            let at = At::new(doc, n, "DefaultExperiment");
            Ok::<_, Error>(DefaultExperiment {
                start_time: at.f64("startTime")?,
                stop_time: at.f64("stopTime")?,
                tolerance: at.f64("tolerance")?,
                step_size: at.f64("stepSize")?,
            })
        })
        .transpose()?;

    let mut model_variables = Vec::new();
    for (i, n) in root
        .children("ModelVariables")
        .flat_map(|d| d.children("ScalarVariable"))
        .enumerate()
    {
        model_variables.push(read_variable(doc, n, i + 1)?);
    }

    let model_structure = match root.child("ModelStructure") {
        Some(n) => read_model_structure(doc, n)?,
        None => ModelStructure::default(),
    };

    Ok(ModelDescription {
        fmi_version: fmi_version.to_owned(),
        model_name: at.required("modelName")?.to_owned(),
        guid: at.required("guid")?.to_owned(),
        description: at.string("description"),
        author: at.string("author"),
        version: at.string("version"),
        copyright: at.string("copyright"),
        license: at.string("license"),
        generation_tool: at.string("generationTool"),
        generation_date_and_time: at.string("generationDateAndTime"),
        variable_naming_convention: at.string("variableNamingConvention"),
        number_of_event_indicators: at.u32("numberOfEventIndicators")?.unwrap_or(0),
        model_exchange,
        co_simulation,
        unit_definitions,
        type_definitions,
        log_categories,
        default_experiment,
        model_variables,
        model_structure,
    })
}

fn source_files(node: &Node) -> Vec<String> {
    node.children("SourceFiles")
        .flat_map(|s| s.children("File"))
        .filter_map(|f| {
            f.attributes
                .iter()
                .find(|(k, _)| k == "name")
                .map(|(_, v)| v.clone())
        })
        .collect()
}

fn read_model_exchange(at: &At<'_>) -> Result<ModelExchange, Error> {
    Ok(ModelExchange {
        model_identifier: at.required("modelIdentifier")?.to_owned(),
        needs_execution_tool: at.flag("needsExecutionTool")?,
        completed_integrator_step_not_needed: at.flag("completedIntegratorStepNotNeeded")?,
        can_be_instantiated_only_once_per_process: at
            .flag("canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: at.flag("canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: at.flag("canGetAndSetFMUstate")?,
        can_serialize_fmu_state: at.flag("canSerializeFMUstate")?,
        provides_directional_derivative: at.flag("providesDirectionalDerivative")?,
        source_files: source_files(at.node),
    })
}

fn read_co_simulation(at: &At<'_>) -> Result<CoSimulation, Error> {
    Ok(CoSimulation {
        model_identifier: at.required("modelIdentifier")?.to_owned(),
        needs_execution_tool: at.flag("needsExecutionTool")?,
        can_handle_variable_communication_step_size: at
            .flag("canHandleVariableCommunicationStepSize")?,
        can_interpolate_inputs: at.flag("canInterpolateInputs")?,
        max_output_derivative_order: at.u32("maxOutputDerivativeOrder")?.unwrap_or(0),
        // The schema spells it "Asynchronuously".
        can_run_asynchronuously: at.flag("canRunAsynchronuously")?,
        can_be_instantiated_only_once_per_process: at
            .flag("canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: at.flag("canNotUseMemoryManagementFunctions")?,
        can_get_and_set_fmu_state: at.flag("canGetAndSetFMUstate")?,
        can_serialize_fmu_state: at.flag("canSerializeFMUstate")?,
        provides_directional_derivative: at.flag("providesDirectionalDerivative")?,
        source_files: source_files(at.node),
    })
}

fn read_unit(doc: &Doc<'_>, at: &At<'_>) -> Result<Unit, Error> {
    let name = at.required("name")?.to_owned();
    let base_unit = match at.node.child("BaseUnit") {
        None => None,
        Some(n) => {
            let b = At::new(doc, n, format!("BaseUnit of unit \"{name}\""));
            Some(BaseUnit {
                kg: b.i32("kg")?.unwrap_or(0),
                m: b.i32("m")?.unwrap_or(0),
                s: b.i32("s")?.unwrap_or(0),
                a: b.i32("A")?.unwrap_or(0),
                k: b.i32("K")?.unwrap_or(0),
                mol: b.i32("mol")?.unwrap_or(0),
                cd: b.i32("cd")?.unwrap_or(0),
                rad: b.i32("rad")?.unwrap_or(0),
                factor: b.f64("factor")?.unwrap_or(1.0),
                offset: b.f64("offset")?.unwrap_or(0.0),
            })
        }
    };
    let mut display_units = Vec::new();
    for n in at.node.children("DisplayUnit") {
        let d = At::new(doc, n, format!("DisplayUnit of unit \"{name}\""));
        display_units.push(DisplayUnit {
            name: d.required("name")?.to_owned(),
            factor: d.f64("factor")?.unwrap_or(1.0),
            offset: d.f64("offset")?.unwrap_or(0.0),
        });
    }
    Ok(Unit {
        name,
        base_unit,
        display_units,
    })
}

fn read_real_attributes(at: &At<'_>) -> Result<RealType, Error> {
    Ok(RealType {
        quantity: at.string("quantity"),
        unit: at.string("unit"),
        display_unit: at.string("displayUnit"),
        relative_quantity: at.flag("relativeQuantity")?,
        min: at.f64("min")?,
        max: at.f64("max")?,
        nominal: at.f64("nominal")?,
        unbounded: at.flag("unbounded")?,
    })
}

const TYPE_ELEMENTS: [&str; 5] = ["Real", "Integer", "Boolean", "String", "Enumeration"];

fn type_element(node: &Node) -> Option<&Node> {
    node.children
        .iter()
        .find(|c| TYPE_ELEMENTS.contains(&c.name.as_str()))
}

fn missing_type_element(doc: &Doc<'_>, at: &At<'_>) -> Error {
    Error::Xml {
        position: XmlPosition::in_text(doc.text, at.node.byte),
        message: format!(
            "{} has no type element: expected one of <Real>, <Integer>, <Boolean>, <String>, \
             <Enumeration>",
            at.label
        ),
    }
}

fn read_simple_type(doc: &Doc<'_>, at: &At<'_>) -> Result<SimpleType, Error> {
    let name = at.required("name")?.to_owned();
    let at = At {
        node: at.node,
        label: format!("{} \"{name}\"", at.label),
    };
    let Some(t) = type_element(at.node) else {
        return Err(missing_type_element(doc, &at));
    };
    let ta = At::new(doc, t, format!("{} of SimpleType \"{name}\"", t.name));
    let kind = match t.name.as_str() {
        "Real" => SimpleTypeKind::Real(read_real_attributes(&ta)?),
        "Integer" => SimpleTypeKind::Integer(IntegerType {
            quantity: ta.string("quantity"),
            min: ta.i32("min")?,
            max: ta.i32("max")?,
        }),
        "Boolean" => SimpleTypeKind::Boolean,
        "String" => SimpleTypeKind::String,
        _ => {
            let mut items = Vec::new();
            for (i, n) in t.children("Item").enumerate() {
                let item = At::new(doc, n, format!("Item {} of SimpleType \"{name}\"", i + 1));
                items.push(EnumerationItem {
                    name: item.required("name")?.to_owned(),
                    value: item.i32("value")?.ok_or_else(|| Error::MissingAttribute {
                        element: item.label.clone(),
                        attribute: "value".to_owned(),
                    })?,
                    description: item.string("description"),
                });
            }
            SimpleTypeKind::Enumeration(EnumerationType {
                quantity: ta.string("quantity"),
                items,
            })
        }
    };
    Ok(SimpleType {
        name,
        description: at.string("description"),
        kind,
    })
}

fn read_variable(doc: &Doc<'_>, node: &Node, index: usize) -> Result<ScalarVariable, Error> {
    let at = At::new(doc, node, format!("ScalarVariable {index}"));
    let name = at.required("name")?.to_owned();
    let at = At::new(doc, node, format!("ScalarVariable {index} \"{name}\""));
    let value_reference = at
        .u32("valueReference")?
        .ok_or_else(|| Error::MissingAttribute {
            element: at.label.clone(),
            attribute: "valueReference".to_owned(),
        })?;
    let Some(t) = type_element(node) else {
        return Err(missing_type_element(doc, &at));
    };
    let ta = At::new(
        doc,
        t,
        format!("{} of ScalarVariable {index} \"{name}\"", t.name),
    );
    let kind = match t.name.as_str() {
        "Real" => VariableKind::Real(RealVariable {
            declared_type: ta.string("declaredType"),
            attributes: read_real_attributes(&ta)?,
            start: ta.f64("start")?,
            derivative: ta.u32("derivative")?,
            reinit: ta.flag("reinit")?,
        }),
        "Integer" => VariableKind::Integer(IntegerVariable {
            declared_type: ta.string("declaredType"),
            quantity: ta.string("quantity"),
            min: ta.i32("min")?,
            max: ta.i32("max")?,
            start: ta.i32("start")?,
        }),
        "Boolean" => VariableKind::Boolean(BooleanVariable {
            declared_type: ta.string("declaredType"),
            start: ta.bool("start")?,
        }),
        "String" => VariableKind::String(StringVariable {
            declared_type: ta.string("declaredType"),
            start: ta.string("start"),
        }),
        _ => VariableKind::Enumeration(EnumerationVariable {
            declared_type: ta.required("declaredType")?.to_owned(),
            quantity: ta.string("quantity"),
            min: ta.i32("min")?,
            max: ta.i32("max")?,
            start: ta.i32("start")?,
        }),
    };
    let variability = match at.enumerated::<Variability>("variability")? {
        Some(v) => v,
        None if matches!(kind, VariableKind::Real(_)) => Variability::Continuous,
        // "continuous" is only allowed for Real (section 2.2.7).
        None => Variability::Discrete,
    };
    Ok(ScalarVariable {
        name,
        value_reference,
        description: at.string("description"),
        causality: at.enumerated::<Causality>("causality")?.unwrap_or_default(),
        variability,
        initial: at.enumerated("initial")?,
        can_handle_multiple_set_per_time_instant: at.bool("canHandleMultipleSetPerTimeInstant")?,
        kind,
    })
}

fn read_model_structure(doc: &Doc<'_>, node: &Node) -> Result<ModelStructure, Error> {
    let list = |name: &str| -> Result<Vec<Unknown>, Error> {
        let mut unknowns = Vec::new();
        for (i, n) in node
            .children(name)
            .flat_map(|l| l.children("Unknown"))
            .enumerate()
        {
            let at = At::new(
                doc,
                n,
                format!("Unknown {} of ModelStructure/{name}", i + 1),
            );
            let index = at.u32("index")?.ok_or_else(|| Error::MissingAttribute {
                element: at.label.clone(),
                attribute: "index".to_owned(),
            })?;
            let dependencies = match at.get("dependencies") {
                None => None,
                Some(text) => Some(
                    text.split_whitespace()
                        .map(|d| d.parse::<u32>())
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(|_| {
                            at.invalid(
                                "dependencies",
                                text,
                                "a whitespace-separated list of variable indices",
                            )
                        })?,
                ),
            };
            let dependencies_kind = match at.get("dependenciesKind") {
                None => None,
                Some(text) => Some(
                    text.split_whitespace()
                        .map(DependencyKind::from_str)
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(|e| {
                            at.invalid(
                                "dependenciesKind",
                                text,
                                format!("a whitespace-separated list of {}", e.expected),
                            )
                        })?,
                ),
            };
            unknowns.push(Unknown {
                index,
                dependencies,
                dependencies_kind,
            });
        }
        Ok(unknowns)
    };
    Ok(ModelStructure {
        outputs: list("Outputs")?,
        derivatives: list("Derivatives")?,
        initial_unknowns: list("InitialUnknowns")?,
    })
}
