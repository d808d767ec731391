//! The system: scenario files, the connection graph and its ordering, the master algorithms.
//!
//! - [`scenario`]: the TOML scenario as written.
//! - [`graph`]: resolving a scenario against the FMUs' modelDescription.xml (names to value
//!   references, types, causalities) and ordering the connections by direct feedthrough
//!   (ModelStructure/Outputs dependencies); the errors name the file, instance and variable.
//! - [`inputs`]: external input signals.
//! - [`simulate`]: one FMU as a scenario (`runner simulate`, Python's `simulate`).
//! - [`master`]: running the system: initialisation, the ModelExchange master (all instances as
//!   one ODE system for [`crate::solve`]) and the CoSimulation masters (Gauss-Seidel, Jacobi).
//! - [`ssp`]: SSP 1.0 archives read into the same scenario, and scenarios written as SSP.

pub mod graph;
pub mod inputs;
pub mod master;
pub mod scenario;
pub mod simulate;
pub mod ssp;

use std::path::PathBuf;

pub use graph::{Resolved, resolve};
pub use master::{
    Cancel, Override, RunOptions, RunOutcome, RunSettings, Termination, WarmInstances, run,
    run_with,
};
pub use scenario::{CsMaster, Scenario, Value};
pub use simulate::{InputData, InputTable, SimulateOptions, simulate_scenario};

use crate::importer::{FmiError, LoadError};
use crate::record::RecordError;

/// A scenario that cannot be run as written.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read the scenario: {message}", path = path.display())]
    Io { path: PathBuf, message: String },
    #[error("{path}: {message}", path = path.display())]
    Parse { path: PathBuf, message: String },
    #[error("{origin}: {message}")]
    Invalid { origin: String, message: String },
    /// Said once when the FMU's error starts with the same path as the origin (`runner
    /// simulate X.fmu`: the origin is the FMU itself).
    #[error("{origin}: instance '{instance}': {}", without_prefix(&error.to_string(), origin))]
    Load {
        origin: String,
        instance: String,
        error: Box<LoadError>,
    },
    #[error("input file {path}: {message}", path = path.display())]
    Input { path: PathBuf, message: String },
}

/// `text` without a leading `origin: ` (the path already said before it).
fn without_prefix(text: &str, origin: &str) -> String {
    text.strip_prefix(origin)
        .and_then(|rest| rest.strip_prefix(": "))
        .unwrap_or(text)
        .to_string()
}

/// A run that failed. Every sample up to the failure has reached the observers (they were
/// finished before this error was returned).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The FMU's error (instance, function, status, its last messages) and the time.
    #[error("{}", error.at_time(*t))]
    Fmi { t: f64, error: FmiError },
    #[error(
        "at t = {t} s: instance '{instance}': fmi2DoStep returned fmi2Discard (the step of {h} s \
         could not be completed) without terminating{messages}"
    )]
    Discarded {
        t: f64,
        h: f64,
        instance: String,
        messages: String,
    },
    #[error("at t = {t} s: {message}")]
    Solver { t: f64, message: String },
    /// The run was stopped by its [`Cancel`] flag after the sample at `t` (which the observers
    /// kept).
    #[error("at t = {t} s: cancelled")]
    Cancelled { t: f64 },
    /// The recorder's error names the file (`recording PATH: ...`, `cannot write PATH: ...`).
    #[error(transparent)]
    Record(#[from] RecordError),
}
