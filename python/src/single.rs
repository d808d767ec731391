//! One run kept in memory (Python's `simulate` and `run`) through `runner::study::run_kept`,
//! with the output files the caller asked for written beside. The numbers are those of
//! `runner simulate` / `runner run`: the same scenario, resolved and run by the same library
//! functions.

use std::path::PathBuf;

use runner::record::{
    Collector, ColumnNames, CsvRecorder, Fanout, Observer, RecordError, RecordingIdentity,
    RerunOptions, RerunRecorder, Viewer,
};
use runner::study::{self, OutputType, StudyError};
use runner::system::{Cancel, Resolved, RunOutcome, RunSettings, Scenario, Value};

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
fn dtype_of(kind: &OutputType) -> &'static str {
    match kind {
        OutputType::Real => "<f8",
        OutputType::Integer => "<i4",
        OutputType::Boolean => "?",
    }
}

/// Runs `scenario` with `parameters` set on top of it, keeping every sample in memory and
/// writing the output files of `files` beside. `application_id` names a Rerun recording (the
/// scenario's or the FMU's file stem); `progress` is called with the time of every sample.
pub fn run_kept(
    scenario: &Scenario,
    parameters: &[(String, Value)],
    files: &Files,
    application_id: &str,
    cancel: &Cancel,
    progress: &mut dyn FnMut(f64),
) -> Finished {
    let adjust = |settings: &mut RunSettings| {
        if files.real_time.is_some() {
            settings.real_time = files.real_time;
        }
        settings.isolate_with(files.isolate, files.call_timeout);
    };
    let outputs = |resolved: &Resolved| output_files(files, application_id, resolved);
    let kept = study::run_kept(
        scenario,
        parameters,
        adjust,
        outputs,
        Some(cancel),
        progress,
    );
    Finished {
        data: kept.data,
        dtypes: kept.types.iter().map(dtype_of).collect(),
        result: kept.result,
    }
}

/// The CSV file and the Rerun recording (file, viewer) of `files`, or None if neither.
fn output_files(
    files: &Files,
    application_id: &str,
    resolved: &Resolved,
) -> Result<Option<Box<dyn Observer>>, RecordError> {
    let mut outputs = Fanout::new(Vec::new());
    if let Some(path) = &files.csv {
        create_parent(path)?;
        let names = files.csv_names.unwrap_or(ColumnNames::Qualified);
        outputs.push(Box::new(CsvRecorder::create_with(path, names)?));
    }
    if files.rrd.is_some() || files.viewer.is_some() {
        if let Some(path) = &files.rrd {
            create_parent(path)?;
        }
        // A viewer that is absent or goes away is a warning of the recorder's, never an error:
        // the file (if any) is complete whatever happens to it.
        let recorder = RerunRecorder::open(RerunOptions {
            identity: RecordingIdentity::new(application_id),
            file: files.rrd.clone(),
            viewer: files.viewer.clone(),
            animations: resolved.animations.clone(),
            compression: runner::record::Compression::Lz4,
        })?;
        outputs.push(Box::new(recorder));
    }
    Ok(Some(Box::new(outputs)))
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
