//! Observers: who records a run. Recording is a listener of the master algorithm, never a branch
//! inside the stepping loop.

/// One recorded signal: `/<instance>/<variable>` in a recording, `<instance>.<variable>` in CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub instance: String,
    pub variable: String,
    /// The unit from modelDescription.xml (the variable's own, or its declared type's).
    pub unit: Option<String>,
    pub description: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("recording {path}: {message}")]
    Recording {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{0}")]
    Config(String),
}

/// A listener of a run. The master calls `start` once, `sample` at t0 and after every
/// communication (or output) step with values aligned with `signals`, and `finish` exactly once,
/// also when the run fails, so that everything computed so far reaches the disk.
pub trait Observer {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError>;
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError>;
    fn finish(&mut self) -> Result<(), RecordError>;
}
