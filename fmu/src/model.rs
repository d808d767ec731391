//! The trait every model implements, and the variable declaration that the modelDescription.xml,
//! the value-reference tables and the GUID are all derived from.
//!
//! A model is physics only: it never sees FMI. The ABI layer (`crate::abi`) is generic over it.
//! All variables of our models are Real. The wrapper keeps one `Vec` of values indexed by value
//! reference (value references are dense: 0..variables.len(), in declaration order).

use model_description::{Causality, Initial, Variability};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// One Real variable, declared once.
#[derive(Debug, Clone, Copy)]
pub struct Var {
    pub name: &'static str,
    /// Value reference; equals the position of this variable in `ModelInfo::variables`.
    pub vr: u32,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    /// SI unit, e.g. "m", "m/s2", "N.m/rad"; "1" for dimensionless.
    pub unit: &'static str,
    pub start: Option<f64>,
    /// For a state derivative: the value reference of the state it is the derivative of.
    pub derivative_of: Option<u32>,
    pub nominal: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Var {
    /// The `initial` in force: the declared one, or the default of the standard's table
    /// (FMI 2.0 section 2.2.7, as `model-description` reads it).
    pub fn effective_initial(&self) -> Option<Initial> {
        model_description::effective_initial(self.initial, self.causality, self.variability)
    }
}

/// Default experiment of a model: something worth seeing (a step response, a swing).
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: f64,
    pub step_size: f64,
}

/// Everything the XML, the GUID and the get/set tables are built from.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// modelIdentifier and modelName, e.g. "MassSpringDamper".
    pub model_identifier: &'static str,
    pub description: &'static str,
    /// Where the equations stand in the lecture notes (section and equation numbers), for the
    /// FMU's documentation.
    pub equations: &'static str,
    pub variables: &'static [Var],
    pub number_of_event_indicators: usize,
    pub default_experiment: Experiment,
}

/// A parameter (or start value) the model refuses, named with its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{variable} = {value} is not allowed: {reason}")]
pub struct ParameterError {
    pub variable: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

/// Whether the current values lie in the region where the model is valid (MODELS.md).
#[derive(Debug, Clone, PartialEq)]
pub enum Validity {
    Valid,
    /// An approximation is stretched (small-angle assumption exceeded): reported as a warning.
    Warning(String),
    /// The model's validity region is left: the simulation must end here.
    Invalid(String),
}

/// Numbers the equations are written in: `f64` for simulation, a dual number for exact
/// directional derivatives. Constants enter through `Scalar::c`.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn c(value: f64) -> Self;
    /// The real part (for comparisons, saturation, validity checks).
    fn re(self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn powi(self, n: i32) -> Self;
}

impl Scalar for f64 {
    fn c(value: f64) -> Self {
        value
    }
    fn re(self) -> f64 {
        self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
}

/// A model: its declaration and its equations, nothing about FMI.
pub trait Model: 'static {
    const INFO: ModelInfo;

    /// Computes every state derivative and every calculated variable (outputs such as `a`,
    /// `e_out`, `E`, `f`) from time, states, inputs and parameters, all held in `v` (indexed by
    /// value reference). Written once, generic over `Scalar`, so that the same code gives exact
    /// partial derivatives.
    fn evaluate<T: Scalar>(t: f64, v: &mut [T]);

    /// Refuses bad parameters (M <= 0, NaN, z_min >= z_max ...), naming variable and value.
    fn check_parameters(v: &[f64]) -> Result<(), ParameterError>;

    /// Event indicators (length `INFO.number_of_event_indicators`); a sign change is an event.
    /// Each one bounds the validity region (zero on the bound, positive inside): at its root
    /// the simulation ends (fmi2DoStep stops there; in ModelExchange fmi2NewDiscreteStates sets
    /// terminateSimulation).
    fn event_indicators(_v: &[f64], _z: &mut [f64]) {}

    /// Validity region check on the current values.
    fn validity(_v: &[f64]) -> Validity {
        Validity::Valid
    }
}
