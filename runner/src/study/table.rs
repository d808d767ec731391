//! The result of a sweep: one row per sample (its index, its values, how it ended, the final
//! value of each output), and its Arrow / Parquet form.

use crate::system::Value;
use crate::system::graph::Port;

/// How a sample's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleStatus {
    /// Ran to the stop time.
    Ok,
    /// The model ended the simulation (terminateSimulation, fmi2Discard + fmi2Terminated, e.g.
    /// it left its validity region); the outputs are the values where it ended.
    Terminated,
    /// An FMU or solver error; the outputs are NaN.
    Error,
    /// Stopped by the sweep's cancel flag.
    Cancelled,
}

impl SampleStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            SampleStatus::Ok => "ok",
            SampleStatus::Terminated => "terminated",
            SampleStatus::Error => "error",
            SampleStatus::Cancelled => "cancelled",
        }
    }
}

impl std::fmt::Display for SampleStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One sample's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The index of the sample in the whole sweep (also in a shard).
    pub sample: u64,
    /// The sample's values, aligned with [`SweepTable::parameters`].
    pub values: Vec<Value>,
    pub status: SampleStatus,
    /// Empty when ok; else why the run ended (the runner's or the FMU's message).
    pub message: String,
    /// The time reached [s] (NaN when the run failed before its first sample).
    pub t_end: f64,
    /// The final value of each output, aligned with [`SweepTable::outputs`] (an Integer or
    /// Boolean output as the f64 the recording carries, exact; NaN when the sample failed).
    pub outputs: Vec<f64>,
}

impl SweepRow {
    /// A sample that failed before its run started.
    pub(super) fn failed(
        k: usize,
        values: &[Value],
        n_outputs: usize,
        message: String,
    ) -> SweepRow {
        SweepRow {
            sample: k as u64,
            values: values.to_vec(),
            status: SampleStatus::Error,
            message,
            t_end: f64::NAN,
            outputs: vec![f64::NAN; n_outputs],
        }
    }
}

/// The FMI type of an output, which its column keeps (as fmpy's results do: Real float64,
/// Integer and Enumeration int32, fmi2Integer being a C int, Boolean bool).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputType {
    Real,
    Integer,
    Boolean,
}

impl OutputType {
    /// The type of a recorded value read through `port`.
    pub fn of(port: &Port) -> OutputType {
        match port {
            Port::Real(_) => OutputType::Real,
            Port::Integer(_) => OutputType::Integer,
            Port::Boolean(_) => OutputType::Boolean,
        }
    }
}

/// A sweep's result, rows in sample order.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    /// The swept `instance.variable` names.
    pub parameters: Vec<String>,
    /// The `instance.variable` names of the outputs, and their types.
    pub outputs: Vec<String>,
    pub output_types: Vec<OutputType>,
    pub rows: Vec<SweepRow>,
}
