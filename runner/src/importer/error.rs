//! Status codes and the typed errors of the loading layer.

use std::fmt;
use std::path::PathBuf;

/// `fmi2Status` (FMI 2.0 section 2.1.3), declared once in `fmi2-sys`.
pub use fmi2_sys::Status;

/// A failed FMI call: which instance, which function, what status, and the FMU's last messages.
#[derive(Debug, Clone, thiserror::Error)]
pub struct FmiError {
    pub instance: String,
    pub function: &'static str,
    pub status: Status,
    pub messages: Vec<String>,
    /// The call never returned: the process hosting the instance died (a fatal signal, an exit)
    /// or the call overran the call timeout (see [`crate::host`]); `messages` holds the cause
    /// and `status` is fmi2Fatal.
    pub crashed: bool,
}

impl FmiError {
    /// The error as the run reports it, with the simulation time `t` it happened at: "instance
    /// 'x' crashed in fmi2DoStep at t = 1 s: SIGSEGV ..." for a call that never returned, else
    /// "at t = 1 s: instance 'x': fmi2DoStep returned fmi2Error: ...".
    pub fn at_time(&self, t: f64) -> String {
        if self.crashed {
            format!(
                "instance '{}' crashed in {} at t = {t} s: {}",
                self.instance,
                self.function,
                self.messages.join("; ")
            )
        } else {
            format!("at t = {t} s: {self}")
        }
    }
}

impl fmt::Display for FmiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.crashed {
            return write!(
                f,
                "instance '{}' crashed in {}: {}",
                self.instance,
                self.function,
                self.messages.join("; ")
            );
        }
        write!(
            f,
            "instance '{}': {} returned {}",
            self.instance,
            self.function,
            self.status.c_name()
        )?;
        if self.messages.is_empty() {
            write!(f, " (the FMU logged no message)")
        } else {
            write!(f, ": {}", self.messages.join("; "))
        }
    }
}

/// Why an FMU could not be opened or its library loaded. Every variant names the `.fmu` path.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: file not found")]
    NotFound { path: PathBuf },
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a valid FMU archive (zip): {message}")]
    Corrupt { path: PathBuf, message: String },
    #[error("{path}: cannot extract entry '{entry}': {source}")]
    Extract {
        path: PathBuf,
        entry: String,
        source: std::io::Error,
    },
    #[error("{path}: archive entry '{entry}' is unsafe: {reason}")]
    UnsafeEntry {
        path: PathBuf,
        entry: String,
        reason: &'static str,
    },
    #[error("{path}: no modelDescription.xml at the root of the archive")]
    NoModelDescription { path: PathBuf },
    #[error("{path}: modelDescription.xml: {message}")]
    ModelDescription { path: PathBuf, message: String },
    #[error("{path}: unsupported FMI version '{version}' (this runner supports FMI 2.0 only)")]
    UnsupportedVersion { path: PathBuf, version: String },
    #[error("{path}: the FMU does not provide the {interface} interface")]
    InterfaceNotProvided {
        path: PathBuf,
        interface: super::Interface,
    },
    #[error(
        "{path}: no binary for this platform: expected {expected}; the FMU has binaries for: {available}"
    )]
    MissingBinary {
        path: PathBuf,
        expected: String,
        available: String,
    },
    #[error("{path}: cannot load library {library}: {message}")]
    Library {
        path: PathBuf,
        library: PathBuf,
        message: String,
    },
    #[error("{path}: library {library} does not export the symbol {symbol}")]
    MissingSymbol {
        path: PathBuf,
        library: PathBuf,
        symbol: &'static str,
    },
    #[error("{path}: library {library}: {function} returned \"{found}\", expected \"{expected}\"")]
    WrongPlatform {
        path: PathBuf,
        library: PathBuf,
        function: &'static str,
        found: String,
        expected: &'static str,
    },
}
