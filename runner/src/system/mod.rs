//! The system: scenario files, the connection graph and its ordering, the master algorithms.
//!
//! - [`scenario`]: the TOML scenario as written.
//! - [`graph`]: resolving a scenario against the FMUs' modelDescription.xml (names to value
//!   references, types, causalities) and ordering the connections by direct feedthrough
//!   (ModelStructure/Outputs dependencies); the errors name the file, instance and variable.
//! - [`inputs`]: external input signals.
//! - [`master`]: running the system: initialisation, the ModelExchange master (all instances as
//!   one ODE system for [`crate::solve`]) and the CoSimulation masters (Gauss-Seidel, Jacobi).

pub mod graph;
pub mod inputs;
pub mod master;
pub mod scenario;

use std::path::PathBuf;

pub use graph::{Resolved, resolve};
pub use master::{RunOutcome, RunSettings, Termination, run};
pub use scenario::{CsMaster, Scenario, Value};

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
    #[error("{origin}: instance '{instance}': {error}")]
    Load {
        origin: String,
        instance: String,
        error: Box<LoadError>,
    },
    #[error("input file {path}: {message}", path = path.display())]
    Input { path: PathBuf, message: String },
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
         could not be completed) without terminating: a fixed-step master cannot retry; try a \
         smaller step{messages}"
    )]
    Discarded {
        t: f64,
        h: f64,
        instance: String,
        messages: String,
    },
    #[error("at t = {t} s: {message}")]
    Solver { t: f64, message: String },
    /// The recorder's error names the file (`recording PATH: ...`, `cannot write PATH: ...`).
    #[error(transparent)]
    Record(#[from] RecordError),
}
