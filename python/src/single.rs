//! One run kept in memory (Python's `simulate` and `run`): the scenario prepared once, the
//! overrides checked, the samples collected, and the output files the caller asked for written
//! beside. The numbers are those of `runner simulate` / `runner run`: the same scenario, resolved
//! and run by the same library functions.

use std::path::PathBuf;

use runner::record::{
    ColumnNames, Collector, CsvRecorder, Fanout, Observer, RecordError, Signal,
};
use runner::study::{Prepared, StudyError};
use runner::system::{
    self, Cancel, RunError, RunOptions, RunOutcome, Scenario, ScenarioError, Value,
};

/// The output files of one run.
#[derive(Debug, Clone, Default)]
pub struct Files {
    pub rrd: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    /// CSV column names: `instance.variable` (run) or `variable` (simulate, fmpy's).
    pub csv_names: Option<ColumnNames>,
}

/// What one run gives back: the samples (also those before a failure) and how it ended.
pub struct Finished {
    pub data: Collector,
    pub result: Result<RunOutcome, StudyError>,
}

/// Runs `scenario` with `parameters` set on top of it, keeping every sample in memory.
/// `application_id` names a Rerun recording (the scenario's or the FMU's file stem);
/// `progress` is called with the time of every sample.
pub fn run_kept(
    scenario: &Scenario,
    parameters: &[(String, Value)],
    files: &Files,
    application_id: &str,
    cancel: &Cancel,
    progress: &mut dyn FnMut(f64),
) -> Finished {
    let mut data = Collector::new();
    let result = run_into(&mut data, scenario, parameters, files, application_id, cancel, progress);
    Finished { data, result }
}

fn run_into(
    data: &mut Collector,
    scenario: &Scenario,
    parameters: &[(String, Value)],
    files: &Files,
    application_id: &str,
    cancel: &Cancel,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome, StudyError> {
    let prepared = Prepared::new(scenario)?;
    let overrides = parameters
        .iter()
        .map(|(name, value)| prepared.override_for(name, value))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|message| {
            StudyError::Scenario(ScenarioError::Invalid {
                origin: scenario.origin(),
                message,
            })
        })?;
    let record = |e: RecordError| StudyError::Run(RunError::Record(e));
    let mut outputs = Fanout::new(Vec::new());
    if let Some(path) = &files.csv {
        create_parent(path).map_err(record)?;
        let names = files.csv_names.unwrap_or(ColumnNames::Qualified);
        outputs.push(Box::new(CsvRecorder::create_with(path, names).map_err(record)?));
    }
    if let Some(path) = &files.rrd {
        create_parent(path).map_err(record)?;
        let animations = prepared.resolved.animations.clone();
        outputs.push(rerun_recorder(path, application_id, animations).map_err(record)?);
    }
    let mut observer = Kept { data, outputs };
    let outcome = system::run_with(
        &prepared.resolved,
        &prepared.settings,
        &mut observer,
        progress,
        RunOptions {
            warm: None,
            overrides: &overrides,
            cancel: Some(cancel),
        },
    )?;
    Ok(outcome)
}

/// The samples kept in memory and written to the output files.
struct Kept<'a> {
    data: &'a mut Collector,
    outputs: Fanout,
}

impl Observer for Kept<'_> {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.data.start(signals)?;
        self.outputs.start(signals)
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.data.sample(t, values)?;
        self.outputs.sample(t, values)
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        let kept = self.data.finish();
        self.outputs.finish().and(kept)
    }
}

fn create_parent(path: &std::path::Path) -> Result<(), RecordError> {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => std::fs::create_dir_all(parent)
            .map_err(|source| RecordError::Io {
                path: parent.to_path_buf(),
                source,
            }),
        _ => Ok(()),
    }
}

fn rerun_recorder(
    path: &std::path::Path,
    application_id: &str,
    animations: Vec<runner::record::Animation>,
) -> Result<Box<dyn Observer>, RecordError> {
    Ok(Box::new(runner::record::RerunRecorder::create(
        path,
        application_id,
        animations,
        runner::record::Compression::Lz4,
    )?))
}

/// The rows of a run, row-major: `time` then one value per signal (what a structured array
/// with fields `time, signal...` holds).
pub fn row_major(data: &Collector) -> Vec<f64> {
    let k = data.columns.len() + 1;
    let mut rows = Vec::with_capacity(data.time.len() * k);
    for (i, t) in data.time.iter().enumerate() {
        rows.push(*t);
        rows.extend(data.columns.iter().map(|c| c[i]));
    }
    rows
}
