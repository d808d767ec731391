//! The package's exceptions and the mapping of the runner's typed errors onto them.
//!
//! ```text
//! fmi_runner.Error            every failure of the runner (Exception)
//! ├── ScenarioError           the scenario, a name or a value cannot be used as given
//! │   └── SamplesError        a sweep's samples (shape, names, values): nothing was run
//! ├── FmuError                the FMU failed: an FMI call returned fmi2Error/fmi2Fatal/fmi2Discard
//! │   └── LoadError           the FMU cannot be opened or its library loaded
//! ├── SolverError             the ModelExchange integrator gave up
//! └── RecordError             an output file (rrd, csv) cannot be written
//! ```
//! The message is the runner's own (it names the file, instance, variable or value at fault).
//! A run that fails after it started carries what it computed up to the failure in the
//! exception's `result` attribute (the structured array of the samples before the failure).

use pyo3::exceptions::{PyException, PyTypeError};
use pyo3::prelude::*;

use runner::study::StudyError;
use runner::system::{RunError, ScenarioError as RunnerScenarioError};

pyo3::create_exception!(
    fmi_runner,
    Error,
    PyException,
    "Every failure of the runner: the base class of the package's exceptions."
);
pyo3::create_exception!(
    fmi_runner,
    ScenarioError,
    Error,
    "The scenario, a variable name or a value cannot be used as given (nothing was run)."
);
pyo3::create_exception!(
    fmi_runner,
    SamplesError,
    ScenarioError,
    "A sweep's samples cannot be used: unequal lengths, unknown names, bad values, no sample."
);
pyo3::create_exception!(
    fmi_runner,
    FmuError,
    Error,
    "An FMU failed: an FMI function returned fmi2Error, fmi2Fatal or an unrecoverable fmi2Discard."
);
pyo3::create_exception!(
    fmi_runner,
    LoadError,
    FmuError,
    "An FMU cannot be opened (file, archive, modelDescription.xml) or its library loaded."
);
pyo3::create_exception!(
    fmi_runner,
    SolverError,
    Error,
    "The ModelExchange integrator could not continue (step size too small, no convergence)."
);
pyo3::create_exception!(
    fmi_runner,
    RecordError,
    Error,
    "An output file (Rerun recording, CSV) cannot be written."
);

/// Registers the exception classes in the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("SamplesError", py.get_type::<SamplesError>())?;
    m.add("FmuError", py.get_type::<FmuError>())?;
    m.add("LoadError", py.get_type::<LoadError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    m.add("RecordError", py.get_type::<RecordError>())?;
    Ok(())
}

/// A Python `TypeError` (an argument of the wrong kind, found before anything runs).
pub fn type_error(message: String) -> PyErr {
    PyTypeError::new_err(message)
}

/// The exception of a failed study or run, its message prefixed with `context` (what was run)
/// unless the message names it already. `None` for a cancelled run or sweep (the caller raises
/// the KeyboardInterrupt that cancelled it).
pub fn study_error(e: &StudyError, context: &str) -> Option<PyErr> {
    let text = e.to_string();
    let message = if context.is_empty() || text.contains(context) {
        text
    } else {
        format!("{context}: {text}")
    };
    Some(match e {
        StudyError::Samples(_) => SamplesError::new_err(message),
        StudyError::Scenario(inner) => scenario_error(inner, message),
        StudyError::Run(inner) => match inner {
            RunError::Scenario(s) => scenario_error(s, message),
            RunError::Fmi { .. } | RunError::Discarded { .. } => FmuError::new_err(message),
            RunError::Solver { .. } => SolverError::new_err(message),
            RunError::Record(_) => RecordError::new_err(message),
            RunError::Cancelled { .. } => return None,
        },
        StudyError::Cancelled(_) => return None,
        StudyError::Output { .. } => RecordError::new_err(message),
    })
}

pub fn scenario_error(e: &RunnerScenarioError, message: String) -> PyErr {
    match e {
        RunnerScenarioError::Load { .. } => LoadError::new_err(message),
        _ => ScenarioError::new_err(message),
    }
}
