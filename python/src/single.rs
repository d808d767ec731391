//! One run kept in memory (Python's `simulate` and `run`): the scenario prepared once, the
//! overrides checked, the samples collected, and the output files the caller asked for written
//! beside. The numbers are those of `runner simulate` / `runner run`: the same scenario, resolved
//! and run by the same library functions.

use std::path::PathBuf;

use runner::record::{
    Collector, ColumnNames, CsvRecorder, Fanout, Observer, RecordError, RecordingIdentity,
    RerunOptions, RerunRecorder, Signal, Viewer,
};
use runner::study::{Prepared, StudyError};
use runner::system::graph::Port;
use runner::system::{
    self, Cancel, RunError, RunOptions, RunOutcome, Scenario, ScenarioError, Value,
};

/// The output files of one run, and what it changes in the scenario's run settings.
#[derive(Debug, Clone, Default)]
pub struct Files {
    pub rrd: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    /// CSV column names: `instance.variable` (run) or `variable` (simulate, fmpy's).
    pub csv_names: Option<ColumnNames>,
    /// Stream the recording to a running Rerun viewer too (`connect=`).
    pub viewer: Option<Viewer>,
    /// Pace the run at this factor of the wall clock (`real_time=`); None: the scenario's.
    pub real_time: Option<f64>,
    /// Every instance in a host process of its own (`isolate=`, the CLI's --isolate).
    pub isolate: bool,
    /// Hosted instances: a call that does not return within this time fails the run [s]
    /// (`call_timeout=`, the CLI's --call-timeout); None: the scenario's.
    pub call_timeout: Option<f64>,
}

/// What one run gives back: the samples (also those before a failure) and how it ended.
pub struct Finished {
    pub data: Collector,
    /// Per recorded signal, in the order of `data`'s columns: the dtype of its field (empty
    /// when the scenario could not be resolved).
    pub dtypes: Vec<&'static str>,
    pub result: Result<RunOutcome, StudyError>,
}

/// The numpy dtype of a recorded value, as fmpy.simulate_fmu gives it (FMI 2.0: Real float64,
/// Integer and Enumeration int32 (fmi2Integer is a C int), Boolean bool).
fn dtype_of(port: &Port) -> &'static str {
    match port {
        Port::Real(_) => "<f8",
        Port::Integer(_) => "<i4",
        Port::Boolean(_) => "?",
    }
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
    let mut dtypes = Vec::new();
    let result = run_into(
        &mut data,
        &mut dtypes,
        scenario,
        parameters,
        files,
        application_id,
        cancel,
        progress,
    );
    Finished {
        data,
        dtypes,
        result,
    }
}

#[allow(clippy::too_many_arguments)]
fn run_into(
    data: &mut Collector,
    dtypes: &mut Vec<&'static str>,
    scenario: &Scenario,
    parameters: &[(String, Value)],
    files: &Files,
    application_id: &str,
    cancel: &Cancel,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome, StudyError> {
    let invalid = |message: String| {
        StudyError::Scenario(ScenarioError::Invalid {
            origin: scenario.origin(),
            message,
        })
    };
    let prepared = Prepared::new(scenario)?;
    *dtypes = prepared
        .resolved
        .recorded
        .iter()
        .map(|(_, port)| dtype_of(port))
        .collect();
    let overrides = parameters
        .iter()
        .map(|(name, value)| prepared.override_for(name, value))
        .collect::<Result<Vec<_>, _>>()
        .map_err(invalid)?;
    let mut settings = prepared.settings.clone();
    if files.real_time.is_some() {
        settings.real_time = files.real_time;
    }
    settings.isolate_with(files.isolate, files.call_timeout);
    settings.check().map_err(invalid)?;
    let record = |e: RecordError| StudyError::Run(RunError::Record(e));
    let mut outputs = Fanout::new(Vec::new());
    if let Some(path) = &files.csv {
        create_parent(path).map_err(record)?;
        let names = files.csv_names.unwrap_or(ColumnNames::Qualified);
        outputs.push(Box::new(
            CsvRecorder::create_with(path, names).map_err(record)?,
        ));
    }
    if files.rrd.is_some() || files.viewer.is_some() {
        if let Some(path) = &files.rrd {
            create_parent(path).map_err(record)?;
        }
        // A viewer that is absent or goes away is a warning of the recorder's, never an error:
        // the file (if any) is complete whatever happens to it.
        let recorder = RerunRecorder::open(RerunOptions {
            identity: RecordingIdentity::new(application_id),
            file: files.rrd.clone(),
            viewer: files.viewer.clone(),
            animations: prepared.resolved.animations.clone(),
            compression: runner::record::Compression::Lz4,
        })
        .map_err(record)?;
        outputs.push(Box::new(recorder));
    }
    let mut observer = Kept { data, outputs };
    let outcome = system::run_with(
        &prepared.resolved,
        &settings,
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
        Some(parent) if !parent.as_os_str().is_empty() => {
            std::fs::create_dir_all(parent).map_err(|source| RecordError::Io {
                path: parent.to_path_buf(),
                source,
            })
        }
        _ => Ok(()),
    }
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
