//! The strict writer: [`ModelDescription::to_xml`].
//!
//! Elements are written in the order of the FMI 2.0 schema (fmi2ModelDescription.xsd);
//! attributes that are `None` or equal to the standard's default are left out. Output is
//! deterministic: the same description always gives the same bytes.

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};

use crate::{
    BaseUnit, Causality, CoSimulation, DefaultExperiment, DependencyKind, Error, ModelDescription,
    ModelExchange, RealType, ScalarVariable, SimpleType, SimpleTypeKind, Unit, Unknown,
    Variability, VariableKind, XmlPosition,
};

/// Formats an f64 so that parsing it back gives the same bits (for every finite value, and the
/// xs:double spellings INF, -INF and NaN otherwise).
pub fn format_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".to_owned()
    } else if x == f64::INFINITY {
        "INF".to_owned()
    } else if x == f64::NEG_INFINITY {
        "-INF".to_owned()
    } else {
        // `Debug` is the shortest representation that round-trips, with an exponent for very
        // large or small magnitudes (1e-12 rather than 0.000000000001).
        format!("{x:?}")
    }
}

/// Escapes an attribute value written between double quotes: `&`, `<` and `"` as entities
/// (`'` and `>` may stay, which keeps descriptions readable), and tab, line feed and carriage
/// return as character references, because a reader must replace them by spaces otherwise
/// (XML 1.0 section 3.3.3, attribute-value normalization).
pub fn escape_attribute(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for c in value.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '"' => out.push_str("&quot;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c => out.push(c),
        }
    }
    out
}

/// An element being assembled: its name and its attributes, already escaped.
struct Element {
    name: &'static str,
    attributes: Vec<(&'static str, String)>,
}

impl Element {
    fn new(name: &'static str) -> Self {
        Element {
            name,
            attributes: Vec::new(),
        }
    }

    fn attr(mut self, key: &'static str, value: &str) -> Self {
        self.attributes.push((key, escape_attribute(value)));
        self
    }

    fn opt_str(self, key: &'static str, value: &Option<String>) -> Self {
        match value {
            Some(v) => self.attr(key, v),
            None => self,
        }
    }

    fn opt_f64(self, key: &'static str, value: Option<f64>) -> Self {
        match value {
            Some(v) => self.attr(key, &format_f64(v)),
            None => self,
        }
    }

    fn opt_i32(self, key: &'static str, value: Option<i32>) -> Self {
        match value {
            Some(v) => self.attr(key, &v.to_string()),
            None => self,
        }
    }

    /// A boolean attribute whose default is false: written only when true.
    fn flag(self, key: &'static str, value: bool) -> Self {
        if value { self.attr(key, "true") } else { self }
    }

    /// An f64 attribute written only when it differs from the standard's default.
    fn f64_unless(self, key: &'static str, value: f64, default: f64) -> Self {
        if value.to_bits() == default.to_bits() {
            self
        } else {
            self.attr(key, &format_f64(value))
        }
    }

    fn i32_unless_zero(self, key: &'static str, value: i32) -> Self {
        if value == 0 {
            self
        } else {
            self.attr(key, &value.to_string())
        }
    }

    fn start(&self) -> BytesStart<'static> {
        let mut start = BytesStart::new(self.name);
        for (key, value) in &self.attributes {
            // The value is escaped above; the (&[u8], &[u8]) form takes it verbatim.
            start.push_attribute((key.as_bytes(), value.as_bytes()));
        }
        start
    }
}

struct Out {
    writer: Writer<Vec<u8>>,
}

fn write_error(e: impl std::fmt::Display) -> Error {
    Error::Xml {
        position: XmlPosition::default(),
        message: format!("cannot write XML: {e}"),
    }
}

impl Out {
    fn empty(&mut self, element: Element) -> Result<(), Error> {
        self.writer
            .write_event(Event::Empty(element.start()))
            .map_err(write_error)
    }

    fn open(&mut self, element: Element) -> Result<(), Error> {
        self.writer
            .write_event(Event::Start(element.start()))
            .map_err(write_error)
    }

    fn close(&mut self, name: &'static str) -> Result<(), Error> {
        self.writer
            .write_event(Event::End(BytesEnd::new(name)))
            .map_err(write_error)
    }
}

fn join<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
    items.iter().map(f).collect::<Vec<_>>().join(" ")
}

impl ModelDescription {
    /// Writes this description as FMI 2.0 `modelDescription.xml` (UTF-8, two-space indent).
    ///
    /// Strict: [`ModelDescription::validate`] runs first and any broken rule is an
    /// [`Error::Rules`]; nothing is written for an invalid description.
    pub fn to_xml(&self) -> Result<String, Error> {
        self.validate()?;
        self.to_xml_unchecked()
    }

    /// Writes the XML without checking the rules (for tests and tools that must write a
    /// deliberately broken file). Prefer [`ModelDescription::to_xml`].
    pub fn to_xml_unchecked(&self) -> Result<String, Error> {
        let mut out = Out {
            writer: Writer::new_with_indent(Vec::new(), b' ', 2),
        };
        out.writer
            .write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
            .map_err(write_error)?;

        // Attribute order of fmiModelDescription in the schema.
        let mut root = Element::new("fmiModelDescription")
            .attr("fmiVersion", &self.fmi_version)
            .attr("modelName", &self.model_name)
            .attr("guid", &self.guid)
            .opt_str("description", &self.description)
            .opt_str("author", &self.author)
            .opt_str("version", &self.version)
            .opt_str("copyright", &self.copyright)
            .opt_str("license", &self.license)
            .opt_str("generationTool", &self.generation_tool)
            .opt_str("generationDateAndTime", &self.generation_date_and_time)
            .opt_str("variableNamingConvention", &self.variable_naming_convention);
        // Written whenever the FMU has a Model Exchange interface (where it matters), or is
        // non-zero; absent reads back as 0.
        if self.model_exchange.is_some() || self.number_of_event_indicators != 0 {
            root = root.attr(
                "numberOfEventIndicators",
                &self.number_of_event_indicators.to_string(),
            );
        }
        out.open(root)?;

        if let Some(me) = &self.model_exchange {
            write_model_exchange(&mut out, me)?;
        }
        if let Some(cs) = &self.co_simulation {
            write_co_simulation(&mut out, cs)?;
        }
        if !self.unit_definitions.is_empty() {
            out.open(Element::new("UnitDefinitions"))?;
            for unit in &self.unit_definitions {
                write_unit(&mut out, unit)?;
            }
            out.close("UnitDefinitions")?;
        }
        if !self.type_definitions.is_empty() {
            out.open(Element::new("TypeDefinitions"))?;
            for simple_type in &self.type_definitions {
                write_simple_type(&mut out, simple_type)?;
            }
            out.close("TypeDefinitions")?;
        }
        if !self.log_categories.is_empty() {
            out.open(Element::new("LogCategories"))?;
            for category in &self.log_categories {
                out.empty(
                    Element::new("Category")
                        .attr("name", &category.name)
                        .opt_str("description", &category.description),
                )?;
            }
            out.close("LogCategories")?;
        }
        if let Some(experiment) = &self.default_experiment {
            write_default_experiment(&mut out, experiment)?;
        }

        if self.model_variables.is_empty() {
            out.empty(Element::new("ModelVariables"))?;
        } else {
            out.open(Element::new("ModelVariables"))?;
            for variable in &self.model_variables {
                write_variable(&mut out, variable)?;
            }
            out.close("ModelVariables")?;
        }

        let structure = &self.model_structure;
        let lists = [
            ("Outputs", &structure.outputs),
            ("Derivatives", &structure.derivatives),
            ("InitialUnknowns", &structure.initial_unknowns),
        ];
        if lists.iter().all(|(_, list)| list.is_empty()) {
            out.empty(Element::new("ModelStructure"))?;
        } else {
            out.open(Element::new("ModelStructure"))?;
            for (name, list) in lists {
                // Each list, when present, must hold at least one Unknown (schema minOccurs=1).
                if list.is_empty() {
                    continue;
                }
                out.open(Element::new(name))?;
                for unknown in list.iter() {
                    write_unknown(&mut out, unknown)?;
                }
                out.close(name)?;
            }
            out.close("ModelStructure")?;
        }

        out.close("fmiModelDescription")?;
        let mut bytes = out.writer.into_inner();
        bytes.push(b'\n');
        String::from_utf8(bytes).map_err(write_error)
    }
}

fn write_source_files(out: &mut Out, files: &[String]) -> Result<(), Error> {
    if files.is_empty() {
        return Ok(());
    }
    out.open(Element::new("SourceFiles"))?;
    for file in files {
        out.empty(Element::new("File").attr("name", file))?;
    }
    out.close("SourceFiles")
}

fn write_model_exchange(out: &mut Out, me: &ModelExchange) -> Result<(), Error> {
    let element = Element::new("ModelExchange")
        .attr("modelIdentifier", &me.model_identifier)
        .flag("needsExecutionTool", me.needs_execution_tool)
        .flag(
            "completedIntegratorStepNotNeeded",
            me.completed_integrator_step_not_needed,
        )
        .flag(
            "canBeInstantiatedOnlyOncePerProcess",
            me.can_be_instantiated_only_once_per_process,
        )
        .flag(
            "canNotUseMemoryManagementFunctions",
            me.can_not_use_memory_management_functions,
        )
        .flag("canGetAndSetFMUstate", me.can_get_and_set_fmu_state)
        .flag("canSerializeFMUstate", me.can_serialize_fmu_state)
        .flag(
            "providesDirectionalDerivative",
            me.provides_directional_derivative,
        );
    if me.source_files.is_empty() {
        out.empty(element)
    } else {
        out.open(element)?;
        write_source_files(out, &me.source_files)?;
        out.close("ModelExchange")
    }
}

fn write_co_simulation(out: &mut Out, cs: &CoSimulation) -> Result<(), Error> {
    let mut element = Element::new("CoSimulation")
        .attr("modelIdentifier", &cs.model_identifier)
        .flag("needsExecutionTool", cs.needs_execution_tool)
        .flag(
            "canHandleVariableCommunicationStepSize",
            cs.can_handle_variable_communication_step_size,
        )
        .flag("canInterpolateInputs", cs.can_interpolate_inputs);
    if cs.max_output_derivative_order != 0 {
        element = element.attr(
            "maxOutputDerivativeOrder",
            &cs.max_output_derivative_order.to_string(),
        );
    }
    let element = element
        // Spelled as in the FMI 2.0 schema.
        .flag("canRunAsynchronuously", cs.can_run_asynchronuously)
        .flag(
            "canBeInstantiatedOnlyOncePerProcess",
            cs.can_be_instantiated_only_once_per_process,
        )
        .flag(
            "canNotUseMemoryManagementFunctions",
            cs.can_not_use_memory_management_functions,
        )
        .flag("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state)
        .flag("canSerializeFMUstate", cs.can_serialize_fmu_state)
        .flag(
            "providesDirectionalDerivative",
            cs.provides_directional_derivative,
        );
    if cs.source_files.is_empty() {
        out.empty(element)
    } else {
        out.open(element)?;
        write_source_files(out, &cs.source_files)?;
        out.close("CoSimulation")
    }
}

fn base_unit_element(base: &BaseUnit) -> Element {
    Element::new("BaseUnit")
        .i32_unless_zero("kg", base.kg)
        .i32_unless_zero("m", base.m)
        .i32_unless_zero("s", base.s)
        .i32_unless_zero("A", base.a)
        .i32_unless_zero("K", base.k)
        .i32_unless_zero("mol", base.mol)
        .i32_unless_zero("cd", base.cd)
        .i32_unless_zero("rad", base.rad)
        .f64_unless("factor", base.factor, 1.0)
        .f64_unless("offset", base.offset, 0.0)
}

fn write_unit(out: &mut Out, unit: &Unit) -> Result<(), Error> {
    let element = Element::new("Unit").attr("name", &unit.name);
    if unit.base_unit.is_none() && unit.display_units.is_empty() {
        return out.empty(element);
    }
    out.open(element)?;
    if let Some(base) = &unit.base_unit {
        out.empty(base_unit_element(base))?;
    }
    for display in &unit.display_units {
        out.empty(
            Element::new("DisplayUnit")
                .attr("name", &display.name)
                .f64_unless("factor", display.factor, 1.0)
                .f64_unless("offset", display.offset, 0.0),
        )?;
    }
    out.close("Unit")
}

/// The attributes of fmi2RealAttributes (shared by TypeDefinitions and ScalarVariable/Real),
/// in schema order.
fn real_attributes(element: Element, a: &RealType) -> Element {
    element
        .opt_str("quantity", &a.quantity)
        .opt_str("unit", &a.unit)
        .opt_str("displayUnit", &a.display_unit)
        .flag("relativeQuantity", a.relative_quantity)
        .opt_f64("min", a.min)
        .opt_f64("max", a.max)
        .opt_f64("nominal", a.nominal)
        .flag("unbounded", a.unbounded)
}

fn write_simple_type(out: &mut Out, simple_type: &SimpleType) -> Result<(), Error> {
    out.open(
        Element::new("SimpleType")
            .attr("name", &simple_type.name)
            .opt_str("description", &simple_type.description),
    )?;
    match &simple_type.kind {
        SimpleTypeKind::Real(real) => out.empty(real_attributes(Element::new("Real"), real))?,
        SimpleTypeKind::Integer(integer) => out.empty(
            Element::new("Integer")
                .opt_str("quantity", &integer.quantity)
                .opt_i32("min", integer.min)
                .opt_i32("max", integer.max),
        )?,
        SimpleTypeKind::Boolean => out.empty(Element::new("Boolean"))?,
        SimpleTypeKind::String => out.empty(Element::new("String"))?,
        SimpleTypeKind::Enumeration(enumeration) => {
            let element = Element::new("Enumeration").opt_str("quantity", &enumeration.quantity);
            if enumeration.items.is_empty() {
                out.empty(element)?;
            } else {
                out.open(element)?;
                for item in &enumeration.items {
                    out.empty(
                        Element::new("Item")
                            .attr("name", &item.name)
                            .attr("value", &item.value.to_string())
                            .opt_str("description", &item.description),
                    )?;
                }
                out.close("Enumeration")?;
            }
        }
    }
    out.close("SimpleType")
}

fn write_default_experiment(out: &mut Out, experiment: &DefaultExperiment) -> Result<(), Error> {
    out.empty(
        Element::new("DefaultExperiment")
            .opt_f64("startTime", experiment.start_time)
            .opt_f64("stopTime", experiment.stop_time)
            .opt_f64("tolerance", experiment.tolerance)
            .opt_f64("stepSize", experiment.step_size),
    )
}

fn write_variable(out: &mut Out, v: &ScalarVariable) -> Result<(), Error> {
    let mut element = Element::new("ScalarVariable")
        .attr("name", &v.name)
        .attr("valueReference", &v.value_reference.to_string())
        .opt_str("description", &v.description);
    if v.causality != Causality::Local {
        element = element.attr("causality", v.causality.as_str());
    }
    if v.variability != Variability::Continuous {
        element = element.attr("variability", v.variability.as_str());
    }
    if let Some(initial) = v.initial {
        element = element.attr("initial", initial.as_str());
    }
    if let Some(can) = v.can_handle_multiple_set_per_time_instant {
        element = element.attr(
            "canHandleMultipleSetPerTimeInstant",
            if can { "true" } else { "false" },
        );
    }
    out.open(element)?;

    let type_element = match &v.kind {
        VariableKind::Real(real) => {
            let mut e = Element::new("Real").opt_str("declaredType", &real.declared_type);
            e = real_attributes(e, &real.attributes).opt_f64("start", real.start);
            if let Some(derivative) = real.derivative {
                e = e.attr("derivative", &derivative.to_string());
            }
            e.flag("reinit", real.reinit)
        }
        VariableKind::Integer(integer) => Element::new("Integer")
            .opt_str("declaredType", &integer.declared_type)
            .opt_str("quantity", &integer.quantity)
            .opt_i32("min", integer.min)
            .opt_i32("max", integer.max)
            .opt_i32("start", integer.start),
        VariableKind::Boolean(boolean) => {
            let e = Element::new("Boolean").opt_str("declaredType", &boolean.declared_type);
            match boolean.start {
                Some(start) => e.attr("start", if start { "true" } else { "false" }),
                None => e,
            }
        }
        VariableKind::String(string) => Element::new("String")
            .opt_str("declaredType", &string.declared_type)
            .opt_str("start", &string.start),
        VariableKind::Enumeration(enumeration) => Element::new("Enumeration")
            .attr("declaredType", &enumeration.declared_type)
            .opt_str("quantity", &enumeration.quantity)
            .opt_i32("min", enumeration.min)
            .opt_i32("max", enumeration.max)
            .opt_i32("start", enumeration.start),
    };
    out.empty(type_element)?;
    out.close("ScalarVariable")
}

fn write_unknown(out: &mut Out, unknown: &Unknown) -> Result<(), Error> {
    let mut element = Element::new("Unknown").attr("index", &unknown.index.to_string());
    if let Some(dependencies) = &unknown.dependencies {
        element = element.attr("dependencies", &join(dependencies, u32::to_string));
    }
    if let Some(kinds) = &unknown.dependencies_kind {
        element = element.attr(
            "dependenciesKind",
            &join(kinds, |k: &DependencyKind| k.as_str().to_owned()),
        );
    }
    out.empty(element)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_text_parses_back_to_the_same_bits() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            -2.5e-12,
            6.02214076e23,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            9.81,
        ] {
            let text = format_f64(x);
            assert_eq!(
                text.parse::<f64>().unwrap().to_bits(),
                x.to_bits(),
                "{text}"
            );
        }
        assert_eq!(format_f64(f64::INFINITY), "INF");
        assert_eq!(format_f64(f64::NEG_INFINITY), "-INF");
        assert_eq!(format_f64(f64::NAN), "NaN");
        assert_eq!(format_f64(1e-12), "1e-12");
    }

    #[test]
    fn attribute_escaping_covers_markup_and_whitespace() {
        assert_eq!(
            escape_attribute("a<b & \"c\"\n'd'>"),
            "a&lt;b &amp; &quot;c&quot;&#10;'d'>"
        );
    }
}
