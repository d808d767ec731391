//! Loading FMI 2.0 FMUs: the archive, the shared library, the logger shim and the safe instance API.
//!
//! - [`archive`]: open a `.fmu` (or an extracted FMU folder) into a private temporary directory,
//!   refusing entries that would escape it, and read its `modelDescription.xml`.
//! - [`cache`]: the optional cache of extracted FMUs (keyed by content) the command line uses;
//!   [`kept`]: the FMUs of that cache kept open for the process (a study opens them once).
//! - [`library`]: load `binaries/linux64/<modelIdentifier>.so` and resolve the fmi2 functions once.
//! - [`logger`]: the FMU's variadic logger callback (a C shim, `csrc/logger.c`) and the bounded
//!   per-instance message buffer it feeds.
//! - [`instance`]: the safe API over one `fmi2Component` in this process; [`isolation`]: the
//!   [`Instance`] the master drives, in this process or hosted in another ([`crate::host`]).
//! - [`info`]: the text `runner info X.fmu` prints.
//!
//! Everything the runner assumes about an FMU comes from its modelDescription.xml; nothing here
//! knows about a particular model. This module and the host's shared memory ([`crate::host`]) are the only ones of the runner
//! with `unsafe` code.

mod archive;
mod cache;
mod error;
// The FFI edge: the only modules of the runner allowed `unsafe` code (each block with its
// SAFETY argument).
#[allow(unsafe_code)]
mod ffi;
mod info;
#[allow(unsafe_code)]
mod instance;
mod isolation;
mod kept;
#[allow(unsafe_code)]
mod library;
#[allow(unsafe_code)]
mod logger;

use std::fmt;
use std::str::FromStr;

pub use archive::Fmu;
pub use cache::{cache_dir_from_env, default_cache_dir, extraction_cache, set_extraction_cache};
pub use error::{FmiError, LoadError, Status};
pub use info::describe;
pub use instance::InProcess;
pub(crate) use instance::check_len;
pub use isolation::Instance;
pub(crate) use logger::MESSAGE_CAPACITY;
pub use logger::{printed_when_logged, set_verbose, verbose};

/// The two FMI 2.0 interfaces an FMU may provide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

impl fmt::Display for Interface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interface::ModelExchange => "ModelExchange",
            Interface::CoSimulation => "CoSimulation",
        })
    }
}

impl FromStr for Interface {
    type Err = String;

    /// Accepts "me", "model-exchange", "ModelExchange", "cs", "co-simulation", "CoSimulation"
    /// (case-insensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "me" | "model-exchange" | "modelexchange" | "model_exchange" => {
                Ok(Interface::ModelExchange)
            }
            "cs" | "co-simulation" | "cosimulation" | "co_simulation" => {
                Ok(Interface::CoSimulation)
            }
            _ => Err(format!(
                "unknown FMI interface '{s}': expected 'me' (model-exchange) or 'cs' (co-simulation)"
            )),
        }
    }
}

/// Value reference of a Real variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(transparent)]
pub struct RealRef(pub u32);
/// Value reference of an Integer (or Enumeration) variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(transparent)]
pub struct IntegerRef(pub u32);
/// Value reference of a Boolean variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(transparent)]
pub struct BooleanRef(pub u32);
/// Value reference of a String variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(transparent)]
pub struct StringRef(pub u32);

/// `fmi2EventInfo` (FMI 2.0 section 3.2.2), returned by [`Instance::new_discrete_states`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    /// `Some(t)` when the FMU defined the time of its next time event.
    pub next_event_time: Option<f64>,
}

/// The outputs of `fmi2CompletedIntegratorStep` (section 3.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepEvent {
    pub enter_event_mode: bool,
    pub terminate_simulation: bool,
}

/// The outcome of `fmi2DoStep` (section 4.2.2). `fmi2Discard` is a value here, not an error: the
/// standard gives it a meaning (the slave could not complete the step, possibly it terminated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepResult {
    Completed,
    Discarded {
        /// From `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, when the FMU provides it.
        last_successful_time: Option<f64>,
        /// From `fmi2GetBooleanStatus(fmi2Terminated)`: the slave wants to end the simulation.
        terminated: bool,
    },
}

/// One message the FMU logged through the logger callback.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    pub instance: String,
    pub status: Status,
    pub category: String,
    pub message: String,
}

impl fmt::Display for LogMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[{}] {} {}: {}",
            self.instance, self.status, self.category, self.message
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interface_names_parse_and_print() {
        for text in ["me", "model-exchange", "ModelExchange"] {
            assert_eq!(text.parse::<Interface>(), Ok(Interface::ModelExchange));
        }
        for text in ["cs", "co-simulation", "CoSimulation"] {
            assert_eq!(text.parse::<Interface>(), Ok(Interface::CoSimulation));
        }
        let err = "scs".parse::<Interface>().unwrap_err();
        assert!(
            err.contains("'scs'") && err.contains("me") && err.contains("cs"),
            "{err}"
        );
        assert_eq!(Interface::CoSimulation.to_string(), "CoSimulation");
    }

    #[test]
    fn fmi_error_names_instance_function_status_and_messages() {
        let err = FmiError {
            instance: "plant".into(),
            function: "fmi2DoStep",
            status: Status::Error,
            messages: vec!["M must be > 0".into(), "second".into()],
            crashed: false,
        };
        assert_eq!(
            err.to_string(),
            "instance 'plant': fmi2DoStep returned fmi2Error: M must be > 0; second"
        );
        let silent = FmiError {
            messages: vec![],
            ..err
        };
        assert_eq!(
            silent.to_string(),
            "instance 'plant': fmi2DoStep returned fmi2Error (the FMU logged no message)"
        );
    }
}
