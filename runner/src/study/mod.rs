//! Studies: one scenario run for many samples of its parameters (a sweep), on several threads,
//! each keeping its FMU instances loaded and reusing them, and a run kept in memory.
//!
//! A sweep resolves the scenario once (the FMUs are unzipped and loaded once), checks every
//! sample's names and values against the model descriptions before any run, then hands the
//! samples out to `workers` threads. Each worker owns a [`WarmInstances`]: its first sample
//! instantiates, the next ones reuse the instances after fmi2Reset. A sample's result depends
//! only on its values, never on the worker or on the samples run before it on that worker
//! (reset instances get exactly the calls of fresh ones), so the table is the same for any
//! number of workers and equal to running each sample alone.
//!
//! - [`samples`]: where the samples come from (columns, rows, CSV, grid, random) and shards.
//! - [`table`]: the result, one row per sample; with the feature `parquet` also as an Arrow
//!   record batch and a Parquet file.

#[cfg(feature = "parquet")]
mod parquet;
pub mod samples;
pub mod table;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

pub use samples::{GridAxis, RandomRange, Samples, Shard};
pub use table::{OutputType, SampleStatus, SweepRow, SweepTable};

use crate::importer::Interface;
use crate::record::{Collector, LastSample, Observer, RecordError, Signal};
use crate::system::graph::setting_for;
use crate::system::{
    self, Cancel, Override, Resolved, RunError, RunOptions, RunOutcome, RunSettings, Scenario,
    ScenarioError, Value, WarmInstances,
};

/// A study that cannot start, or was stopped.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The samples as given are unusable (shape, names, values): nothing was run.
    #[error("samples: {0}")]
    Samples(String),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A single run (not a sweep, whose samples fail one by one) failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The sweep was cancelled; the rows of the samples finished before are kept.
    #[error("the sweep was cancelled after {} of its samples", .0.rows.len())]
    Cancelled(Box<SweepTable>),
    #[error("cannot write {path}: {message}", path = path.display())]
    Output { path: PathBuf, message: String },
}

/// How a sweep runs.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Worker threads (default: the machine's cores); never more than the samples.
    pub workers: Option<usize>,
    /// Write each sample's Rerun recording as `sample_<k>.rrd` into this folder.
    pub rrd_dir: Option<PathBuf>,
    /// Stops the sweep: running samples end at their next output point, no new one starts.
    pub cancel: Option<Cancel>,
    /// Run only this slice of the samples (the rows keep their global sample index).
    pub shard: Option<Shard>,
    /// Counts the finished samples (for a progress bar polled from another thread).
    pub done: Option<Arc<AtomicUsize>>,
    /// Every instance in a host process of its own (besides the scenario's `isolate`): a
    /// sample whose FMU crashes is an error row, the sweep goes on (see [`crate::host`]).
    pub isolate: bool,
    /// Hosted instances: a call that does not return within this time fails its sample [s];
    /// None: the scenario's `call_timeout`.
    pub call_timeout: Option<f64>,
}

/// A scenario resolved once for many runs: the FMUs opened, the names resolved, the
/// experiment settled.
pub struct Prepared {
    pub resolved: Resolved,
    pub settings: RunSettings,
    /// The application id of recordings (the scenario file's stem).
    pub application_id: String,
}

impl Prepared {
    pub fn new(scenario: &Scenario) -> Result<Prepared, ScenarioError> {
        let resolved = system::resolve(scenario, None)?;
        let settings = RunSettings::from_scenario(scenario, &resolved)?;
        let application_id = scenario
            .source
            .as_deref()
            .and_then(Path::file_stem)
            .and_then(|s| s.to_str())
            .unwrap_or("runner")
            .to_string();
        Ok(Prepared {
            resolved,
            settings,
            application_id,
        })
    }

    /// The override setting `qualified` (`instance.variable`) to `value`, checked like a start
    /// value in the scenario (type, causality, variability).
    pub fn override_for(&self, qualified: &str, value: &Value) -> Result<Override, String> {
        let (instance, variable) = system::scenario::split_qualified(qualified)
            .ok_or_else(|| format!("'{qualified}' is not of the form instance.variable"))?;
        let units = &self.resolved.units;
        let unit = units
            .iter()
            .position(|u| u.name == instance)
            .ok_or_else(|| {
                let names: Vec<&str> = units.iter().map(|u| u.name.as_str()).collect();
                format!(
                    "'{qualified}': unknown instance '{instance}' (instances: {})",
                    names.join(", ")
                )
            })?;
        let fmu = &units[unit].fmu;
        let md = fmu.model_description();
        let (_, var) = md.variable_by_name(variable).ok_or_else(|| {
            format!(
                "'{qualified}': instance '{instance}' ({}) has no variable '{variable}'",
                fmu.path().display()
            )
        })?;
        let setting =
            setting_for(md, var, value, false).map_err(|m| format!("'{qualified}': {m}"))?;
        Ok(Override { unit, setting })
    }
}

/// Runs every sample of `samples` (or of its shard) and returns one row per sample in sample
/// order. `outputs` are `instance.variable` names (or patterns) whose final values go into the
/// table; empty: what the scenario records. A sample that fails is a row with its status and
/// message; what is wrong with the samples themselves is refused before any run.
pub fn sweep(
    scenario: &Scenario,
    samples: &Samples,
    outputs: &[String],
    options: &SweepOptions,
) -> Result<SweepTable, StudyError> {
    let mut scenario = scenario.clone();
    if !outputs.is_empty() && options.rrd_dir.is_none() {
        // Read only what the table needs at the output points.
        scenario.record = Some(outputs.to_vec());
    } else if !outputs.is_empty()
        && let Some(record) = &mut scenario.record
    {
        record.extend(outputs.iter().cloned());
    }
    let mut prepared = Prepared::new(&scenario)?;
    prepared
        .settings
        .isolate_with(options.isolate, options.call_timeout);
    prepared
        .settings
        .check()
        .map_err(|m| StudyError::Scenario(scenario.invalid(m)))?;
    let mut output_slots = Vec::new();
    let mut output_names = Vec::new();
    let mut output_types = Vec::new();
    for (slot, signal) in prepared.resolved.signals.iter().enumerate() {
        let name = signal.qualified_name();
        if outputs.is_empty()
            || outputs
                .iter()
                .any(|p| system::scenario::glob_match(p, &name))
        {
            output_slots.push(slot);
            output_names.push(name);
            output_types.push(OutputType::of(&prepared.resolved.recorded[slot].1));
        }
    }
    if let Some(missing) = outputs.iter().find(|p| {
        !output_names
            .iter()
            .any(|n| system::scenario::glob_match(p, n))
    }) {
        return Err(StudyError::Samples(format!(
            "output '{missing}' is not recorded by the scenario: add it to its `record` list"
        )));
    }
    // Every sample's overrides, checked before any run.
    let mut overrides = Vec::with_capacity(samples.len());
    for (k, row) in samples.rows.iter().enumerate() {
        let mut of_sample = Vec::with_capacity(row.len());
        for (name, value) in samples.names.iter().zip(row) {
            let o = prepared.override_for(name, value).map_err(|m| {
                StudyError::Samples(if samples.len() > 1 {
                    format!("sample {k}: {m}")
                } else {
                    m
                })
            })?;
            of_sample.push(o);
        }
        overrides.push(of_sample);
    }
    let range = match options.shard {
        Some(shard) => samples.shard_range(shard),
        None => 0..samples.len(),
    };
    if let Some(dir) = &options.rrd_dir {
        std::fs::create_dir_all(dir).map_err(|e| StudyError::Output {
            path: dir.clone(),
            message: e.to_string(),
        })?;
    }
    let only_once = prepared.resolved.units.iter().any(|u| {
        let md = u.fmu.model_description();
        match u.interface {
            Interface::ModelExchange => md
                .model_exchange
                .as_ref()
                .is_some_and(|m| m.can_be_instantiated_only_once_per_process),
            Interface::CoSimulation => md
                .co_simulation
                .as_ref()
                .is_some_and(|c| c.can_be_instantiated_only_once_per_process),
        }
    });
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = if only_once {
        1
    } else {
        options
            .workers
            .unwrap_or(cores)
            .clamp(1, range.len().max(1))
    };
    if workers > 1 {
        // The workers are the sweep's parallelism: a scenario's parallel Jacobi master would
        // start threads of its own per sample, more than there are cores (same results).
        prepared.settings.jobs = 1;
    }

    let next = AtomicUsize::new(range.start);
    let rows = Mutex::new(Vec::with_capacity(range.len()));
    let job = Job {
        prepared: &prepared,
        samples,
        overrides: &overrides,
        output_slots: &output_slots,
        rrd_dir: options.rrd_dir.as_deref(),
        cancel: options.cancel.as_ref(),
        digits: samples.len().saturating_sub(1).to_string().len(),
    };
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                let mut warm = WarmInstances::new();
                loop {
                    if job.cancel.is_some_and(Cancel::is_cancelled) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= range.end {
                        break;
                    }
                    let row = job.run_sample(k, &mut warm);
                    rows.lock().unwrap_or_else(|p| p.into_inner()).push(row);
                    if let Some(done) = &options.done {
                        done.fetch_add(1, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap_or_else(|p| p.into_inner());
    rows.sort_by_key(|r| r.sample);
    let table = SweepTable {
        parameters: samples.names.clone(),
        outputs: output_names,
        output_types,
        rows,
    };
    if options.cancel.as_ref().is_some_and(Cancel::is_cancelled) {
        return Err(StudyError::Cancelled(Box::new(table)));
    }
    Ok(table)
}

/// What every worker of a sweep shares.
struct Job<'a> {
    prepared: &'a Prepared,
    samples: &'a Samples,
    overrides: &'a [Vec<Override>],
    output_slots: &'a [usize],
    rrd_dir: Option<&'a Path>,
    cancel: Option<&'a Cancel>,
    /// Digits of the largest sample index (for file names that sort).
    digits: usize,
}

impl Job<'_> {
    fn run_sample(&self, k: usize, warm: &mut WarmInstances) -> SweepRow {
        let mut last = LastSample::default();
        let values = &self.samples.rows[k];
        let recorder = match self.rrd_dir {
            Some(dir) => {
                let path = dir.join(format!("sample_{k:0width$}.rrd", width = self.digits));
                let name = recording_name(&self.samples.names, values);
                match sample_recorder(&path, &self.prepared.application_id, &name, self.prepared) {
                    Ok(r) => Some(r),
                    Err(e) => {
                        let n = self.output_slots.len();
                        return SweepRow::failed(k, values, n, e.to_string());
                    }
                }
            }
            None => None,
        };
        let mut observer = Both(&mut last, recorder);
        let result = system::run_with(
            &self.prepared.resolved,
            &self.prepared.settings,
            &mut observer,
            &mut |_| {},
            RunOptions {
                warm: Some(warm),
                overrides: &self.overrides[k],
                cancel: self.cancel,
            },
        );
        let finals =
            |last: &LastSample| self.output_slots.iter().map(|&s| last.values[s]).collect();
        let (status, message, t_end, outputs) = match result {
            Ok(RunOutcome {
                t_end,
                terminated: None,
                ..
            }) => (SampleStatus::Ok, String::new(), t_end, finals(&last)),
            Ok(RunOutcome {
                t_end,
                terminated: Some(end),
                ..
            }) => {
                let message = end.to_string();
                (SampleStatus::Terminated, message, t_end, finals(&last))
            }
            Err(RunError::Cancelled { t }) => (
                SampleStatus::Cancelled,
                "cancelled".into(),
                t,
                vec![f64::NAN; self.output_slots.len()],
            ),
            Err(e) => (
                SampleStatus::Error,
                e.to_string(),
                last.t.unwrap_or(f64::NAN),
                vec![f64::NAN; self.output_slots.len()],
            ),
        };
        SweepRow {
            sample: k as u64,
            values: values.clone(),
            status,
            message,
            t_end,
            outputs,
        }
    }
}

/// The recording name of one sample: what differs between the recordings of a sweep,
/// `controller.k_beta = 42.5, plant.M = 1` (the same text as every other recording's name).
pub fn recording_name(names: &[String], values: &[Value]) -> String {
    crate::record::describe_changes(names.iter().zip(values))
}

#[cfg(feature = "rerun")]
fn sample_recorder(
    path: &Path,
    application_id: &str,
    recording_name: &str,
    prepared: &Prepared,
) -> Result<Box<dyn Observer>, RecordError> {
    use crate::record::{RecordingIdentity, RerunOptions, RerunRecorder};
    // One application for the whole sweep, each sample named by its values: opened together
    // in the viewer, the samples overlay on one layout.
    let mut identity = RecordingIdentity::new(application_id);
    identity.recording_name = recording_name.to_string();
    Ok(Box::new(RerunRecorder::open(RerunOptions {
        animations: prepared.resolved.animations.clone(),
        ..RerunOptions::file(path, identity)
    })?))
}

#[cfg(not(feature = "rerun"))]
fn sample_recorder(
    path: &Path,
    _application_id: &str,
    _recording_name: &str,
    _prepared: &Prepared,
) -> Result<Box<dyn Observer>, RecordError> {
    Err(RecordError::Config(format!(
        "{}: this runner was built without the `rerun` feature and cannot write recordings",
        path.display()
    )))
}

/// The final values, and a recording when asked for.
struct Both<'a>(&'a mut dyn Observer, Option<Box<dyn Observer>>);

impl Observer for Both<'_> {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.0.start(signals)?;
        match &mut self.1 {
            Some(o) => o.start(signals),
            None => Ok(()),
        }
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.0.sample(t, values)?;
        match &mut self.1 {
            Some(o) => o.sample(t, values),
            None => Ok(()),
        }
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        let first = self.0.finish();
        let second = match &mut self.1 {
            Some(o) => o.finish(),
            None => Ok(()),
        };
        first.and(second)
    }
}

/// One run kept in memory: its samples (those before a failure too), the FMI type of each
/// signal in the order of the samples' columns (empty when the scenario could not be
/// resolved), and how it ended. What the Python `simulate` and `run` return.
pub struct KeptRun {
    pub data: Collector,
    pub types: Vec<OutputType>,
    pub result: Result<RunOutcome, StudyError>,
}

/// Runs `scenario` with `parameters` set on top of it (`instance.variable` overrides, checked
/// as a sweep's), `adjust` changing the run's settings first (checked after it), every sample
/// kept in memory and handed to the observer `outputs` makes for the resolved system too (output
/// files, a viewer; None: none).
pub fn run_kept(
    scenario: &Scenario,
    parameters: &[(String, Value)],
    adjust: impl FnOnce(&mut RunSettings),
    outputs: impl FnOnce(&Resolved) -> Result<Option<Box<dyn Observer>>, RecordError>,
    cancel: Option<&Cancel>,
    progress: &mut dyn FnMut(f64),
) -> KeptRun {
    let (mut data, mut types) = (Collector::new(), Vec::new());
    let result = (|| {
        let prepared = Prepared::new(scenario)?;
        types = prepared
            .resolved
            .recorded
            .iter()
            .map(|(_, p)| OutputType::of(p))
            .collect();
        let invalid = |m: String| StudyError::Scenario(scenario.invalid(m));
        let overrides = parameters
            .iter()
            .map(|(name, value)| prepared.override_for(name, value))
            .collect::<Result<Vec<_>, _>>()
            .map_err(invalid)?;
        let mut settings = prepared.settings.clone();
        adjust(&mut settings);
        settings.check().map_err(invalid)?;
        let extra =
            outputs(&prepared.resolved).map_err(|e| StudyError::Run(RunError::Record(e)))?;
        let mut observer = Both(&mut data, extra);
        let options = RunOptions {
            warm: None,
            overrides: &overrides,
            cancel,
        };
        Ok(system::run_with(
            &prepared.resolved,
            &settings,
            &mut observer,
            progress,
            options,
        )?)
    })();
    KeptRun {
        data,
        types,
        result,
    }
}
