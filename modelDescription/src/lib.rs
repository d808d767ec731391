//! The FMI 2.0 `modelDescription.xml` data model.
//!
//! Writing is strict: [`ModelDescription::to_xml`] checks the rules of the FMI 2.0 standard
//! (causality / variability / initial combinations, derivative and ModelStructure indices) and a
//! violation is an error. Reading is lenient: [`ModelDescription::from_xml`] accepts attributes and
//! elements it does not know (VendorAnnotations, Annotations, tool-specific attributes), because the
//! runner reads FMUs exported by any tool.
//!
//! Indices in `derivative`, `ModelStructure` and `dependencies` are 1-based indices into
//! `model_variables`, as in the standard (section 2.2.8).
//!
//! # The API in one place
//!
//! - Read: [`ModelDescription::from_xml`], [`ModelDescription::from_slice`] (bytes, e.g. out of
//!   an FMU archive), [`ModelDescription::from_file`].
//! - Write: [`ModelDescription::to_xml`] (validates first), [`ModelDescription::to_xml_unchecked`].
//! - Check: [`ModelDescription::validate`] / [`ModelDescription::rule_violations`], each
//!   [`RuleViolation`] naming the variable (1-based index and name) and the rule in words.
//! - Look up: [`ModelDescription::variable_by_name`], [`ModelDescription::variable_at`],
//!   [`ModelDescription::unit_of`], [`ModelDescription::display_unit_of`],
//!   [`ModelDescription::continuous_states`], [`ModelDescription::state_derivatives`],
//!   [`ModelDescription::variables_with_causality`], and on a variable
//!   [`ScalarVariable::effective_initial`], [`ScalarVariable::real_start`],
//!   [`ScalarVariable::derivative_of`], [`ScalarVariable::declared_type`].
//! - The table of section 2.2.7 as data: [`InitialRule::for_combination`].
//! - Errors: [`Error`]; from a file, errors are wrapped in [`Error::InFile`] and
//!   [`Error::innermost`] gives the cause.
//!
//! ```
//! use model_description::{Causality, ModelDescription};
//!
//! let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
//! <fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{1}">
//!   <CoSimulation modelIdentifier="Gain"/>
//!   <ModelVariables>
//!     <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
//!     <ScalarVariable name="y" valueReference="1" causality="output"><Real unit="V"/></ScalarVariable>
//!   </ModelVariables>
//!   <ModelStructure>
//!     <Outputs><Unknown index="2" dependencies="1"/></Outputs>
//!     <InitialUnknowns><Unknown index="2" dependencies="1"/></InitialUnknowns>
//!   </ModelStructure>
//! </fmiModelDescription>"#;
//! let md = ModelDescription::from_xml(xml)?;
//! let (index, y) = md.variable_by_name("y").unwrap();
//! assert_eq!((index, y.causality), (2, Causality::Output));
//! assert_eq!(md.unit_of(y), Some("V"));
//! // The unit "V" is not in UnitDefinitions, which the writer refuses:
//! let broken = md.validate().unwrap_err().to_string();
//! assert!(broken.contains("variable 2 \"y\": unit \"V\" is not defined"), "{broken}");
//! # Ok::<(), model_description::Error>(())
//! ```

mod enums;
mod error;
mod query;
mod read;
mod validate;
mod write;

pub use enums::ParseEnumError;
pub use error::{Error, RuleViolation, XmlPosition};
pub use query::{InitialRule, effective_initial};
pub use validate::is_c_identifier;
pub use write::{escape_attribute, format_f64};

/// `fmiModelDescription`, the root element (FMI 2.0 section 2.2.1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub description: Option<String>,
    pub author: Option<String>,
    pub version: Option<String>,
    pub copyright: Option<String>,
    pub license: Option<String>,
    pub generation_tool: Option<String>,
    pub generation_date_and_time: Option<String>,
    /// "flat" or "structured"; `None` means the default, "flat".
    pub variable_naming_convention: Option<String>,
    pub number_of_event_indicators: u32,
    pub model_exchange: Option<ModelExchange>,
    pub co_simulation: Option<CoSimulation>,
    pub unit_definitions: Vec<Unit>,
    pub type_definitions: Vec<SimpleType>,
    pub log_categories: Vec<Category>,
    pub default_experiment: Option<DefaultExperiment>,
    pub model_variables: Vec<ScalarVariable>,
    pub model_structure: ModelStructure,
}

/// `<ModelExchange>` (section 3.3.1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelExchange {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub completed_integrator_step_not_needed: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
    pub source_files: Vec<String>,
}

/// `<CoSimulation>` (section 4.3.1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
    pub source_files: Vec<String>,
}

/// `<Unit>` of `<UnitDefinitions>` (section 2.2.2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Unit {
    pub name: String,
    pub base_unit: Option<BaseUnit>,
    pub display_units: Vec<DisplayUnit>,
}

/// `<BaseUnit>`: exponents of the SI base units, a factor and an offset.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

/// `<DisplayUnit>`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

/// `<SimpleType>` of `<TypeDefinitions>` (section 2.2.3).
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    pub name: String,
    pub description: Option<String>,
    pub kind: SimpleTypeKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SimpleTypeKind {
    Real(RealType),
    Integer(IntegerType),
    Boolean,
    String,
    Enumeration(EnumerationType),
}

/// Attributes shared by `<Real>` in TypeDefinitions and in ScalarVariable.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RealType {
    pub quantity: Option<String>,
    pub unit: Option<String>,
    pub display_unit: Option<String>,
    pub relative_quantity: bool,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub nominal: Option<f64>,
    pub unbounded: bool,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntegerType {
    pub quantity: Option<String>,
    pub min: Option<i32>,
    pub max: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnumerationType {
    pub quantity: Option<String>,
    pub items: Vec<EnumerationItem>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnumerationItem {
    pub name: String,
    pub value: i32,
    pub description: Option<String>,
}

/// `<Category>` of `<LogCategories>` (section 2.2.4).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Category {
    pub name: String,
    pub description: Option<String>,
}

/// `<DefaultExperiment>` (section 2.2.5).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// `<ScalarVariable>` (section 2.2.7).
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: Option<String>,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    pub kind: VariableKind,
}

/// The type element inside a ScalarVariable, with its type-specific attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableKind {
    Real(RealVariable),
    Integer(IntegerVariable),
    Boolean(BooleanVariable),
    String(StringVariable),
    Enumeration(EnumerationVariable),
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct RealVariable {
    pub declared_type: Option<String>,
    pub attributes: RealType,
    pub start: Option<f64>,
    /// 1-based index of the state this variable is the derivative of.
    pub derivative: Option<u32>,
    pub reinit: bool,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntegerVariable {
    pub declared_type: Option<String>,
    pub quantity: Option<String>,
    pub min: Option<i32>,
    pub max: Option<i32>,
    pub start: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct BooleanVariable {
    pub declared_type: Option<String>,
    pub start: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct StringVariable {
    pub declared_type: Option<String>,
    pub start: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnumerationVariable {
    pub declared_type: String,
    pub quantity: Option<String>,
    pub min: Option<i32>,
    pub max: Option<i32>,
    pub start: Option<i32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    #[default]
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    #[default]
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// `<ModelStructure>` (section 2.2.8).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    pub outputs: Vec<Unknown>,
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
}

/// An `<Unknown>`: `index` is the 1-based index of the variable in ModelVariables.
/// `dependencies: None` means "depends on all knowns" (attribute absent); `Some(vec![])` means none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Unknown {
    pub index: u32,
    pub dependencies: Option<Vec<u32>>,
    pub dependencies_kind: Option<Vec<DependencyKind>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DependencyKind {
    Dependent,
    Constant,
    Fixed,
    Tunable,
    Discrete,
}
