//! The plants of the course (lecture notes chapter 2) as FMI 2.0 FMUs, ModelExchange and
//! CoSimulation, all in one shared library.
//!
//! - [`model`]: the contract a model implements (physics only, no FMI).
//! - [`models`]: the six models.
//! - [`abi`]: the exported `fmi2*` functions, the instance state machine, status and logger;
//!   the only module with `unsafe` code.
//! - [`cosim`]: the co-simulation step of one model (`fmi2DoStep` without the FFI), also driven
//!   by the benchmark's in-process limit.
//! - [`dual`]: dual numbers for exact directional derivatives.
//! - [`describe`]: declaration -> modelDescription.xml data model, GUID, documentation.
//!
//! `fmi2Instantiate` picks the model by the GUID it receives, from the registry [`MODELS`].
#![deny(unsafe_code)]

#[allow(unsafe_code)]
pub mod abi;
pub mod cosim;
pub mod describe;
pub mod dual;
pub mod model;
pub mod models;

use abi::instance::{Common, Component, Instance};
use model::{Model, ModelInfo};
use model_description::ModelDescription;

/// One registered model: functions generic over its type, behind plain function pointers.
pub struct ModelEntry {
    pub info: fn() -> ModelInfo,
    pub describe: fn() -> Result<ModelDescription, describe::DescribeError>,
    pub instantiate: fn(Common, &'static str) -> Box<dyn Component>,
    /// The checks every model must pass (declaration, exact derivatives, parameter checks),
    /// run over the whole registry by one test.
    #[cfg(test)]
    pub conformance: fn(),
}

fn info_of<M: Model>() -> ModelInfo {
    M::INFO
}

fn instantiate<M: Model>(common: Common, guid: &'static str) -> Box<dyn Component> {
    Box::new(Instance::<M>::new(common, guid))
}

/// The registry entry of model `M`.
pub const fn entry<M: Model>() -> ModelEntry {
    ModelEntry {
        info: info_of::<M>,
        describe: describe::model_description::<M>,
        instantiate: instantiate::<M>,
        #[cfg(test)]
        conformance: models::testing::conforms::<M>,
    }
}

/// Every model this library holds (one FMU each).
pub static MODELS: &[ModelEntry] = &[
    entry::<models::MassSpringDamper>(),
    entry::<models::RateGyroscope>(),
    entry::<models::CartPendulum>(),
    entry::<models::CartPendulumLinear>(),
    entry::<models::PIDController>(),
    entry::<models::StateFeedback>(),
];
