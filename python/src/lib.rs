//! `fmi_runner._native`: the compiled half of the `fmi_runner` Python package (the Python half,
//! python/fmi_runner/, holds the documented signatures and fmpy's keyword conventions).
//! Everything here is a thin face on the runner library: arguments converted, the library's run
//! or sweep called with the GIL released, results handed back as numpy arrays.
//!
//! Ctrl-C: a single run looks at Python's signals from its progress callback (at its samples,
//! at most every [`SIGNAL_POLL`]); a sweep runs on its own thread while the calling thread waits
//! without the GIL and looks every [`SIGNAL_POLL`]. A KeyboardInterrupt sets the cancel flag
//! (checked by the master at every output point), the work ends there and the KeyboardInterrupt
//! is raised.

mod convert;
mod errors;
mod linear;
mod samples;
mod single;

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use runner::importer::Interface;
use runner::record::ColumnNames;
use runner::study::{self, StudyError, SweepOptions};
use runner::system::{Cancel, InputData, InputTable, SimulateOptions, simulate_scenario};

use convert::{optional_path, scenario_from_py, type_name, value_map};
use errors::{Error, study_error, type_error};
use single::{Files, Finished, row_major, run_kept};

/// How often a waiting call looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Runs `work` on its own thread with the GIL released, cancelling it on KeyboardInterrupt (or
/// any other exception a signal handler raises): `Err` then carries that exception, raised
/// once the work has stopped (at its next output point).
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &Cancel,
    work: impl FnOnce() -> T + Send,
) -> Result<T, PyErr> {
    std::thread::scope(|scope| {
        let (done_tx, done_rx) = mpsc::channel::<()>();
        // Waited on without the GIL, which wants a Sync closure: the receiver behind a lock.
        let done_rx = std::sync::Mutex::new(done_rx);
        let handle = scope.spawn(move || {
            let value = work();
            let _ = done_tx.send(());
            value
        });
        let mut interrupted = None;
        loop {
            let finished = py.detach(|| {
                match done_rx
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .recv_timeout(SIGNAL_POLL)
                {
                    Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => true,
                    Err(mpsc::RecvTimeoutError::Timeout) => false,
                }
            });
            if finished {
                break;
            }
            if interrupted.is_none()
                && let Err(e) = py.check_signals()
            {
                cancel.cancel();
                interrupted = Some(e);
            }
        }
        let value = py.detach(|| handle.join());
        match (value, interrupted) {
            (_, Some(e)) => Err(e),
            (Ok(value), None) => Ok(value),
            (Err(panic), None) => Err(Error::new_err(format!(
                "internal error (a bug in the runner): {}",
                panic
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| panic.downcast_ref::<&str>().copied())
                    .unwrap_or("panic")
            ))),
        }
    })
}

/// Runs one simulation on the calling thread with the GIL released (an FMU that calls back into
/// Python, as PythonFMU's do, then runs on a thread Python knows), looking for Ctrl-C at the
/// run's samples at most every [`SIGNAL_POLL`]: `work` gets that check as its progress callback.
fn on_this_thread<T>(
    py: Python<'_>,
    cancel: &Cancel,
    work: impl FnOnce(&mut dyn FnMut(f64)) -> T + Send,
) -> Result<T, PyErr>
where
    T: Send,
{
    let mut interrupted: Option<PyErr> = None;
    let value = py.detach(|| {
        let mut last = std::time::Instant::now();
        let mut check = |_t: f64| {
            if interrupted.is_none() && last.elapsed() >= SIGNAL_POLL {
                last = std::time::Instant::now();
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    cancel.cancel();
                    interrupted = Some(e);
                }
            }
        };
        work(&mut check)
    });
    match interrupted {
        Some(e) => Err(e),
        None => Ok(value),
    }
}

/// The samples of a run as a numpy structured array: fields `time` then one per signal, each
/// with its dtype (`<f8`, `<i4` or `?`: fmpy's), C-contiguous (fmpy's result layout). All
/// `<f8`: a view of one `(n, k)` float64 array; else its columns are cast into a new array.
/// `dtypes` of another length than `names` (a run that failed before it started): all `<f8`.
fn structured<'py>(
    py: Python<'py>,
    names: &[String],
    dtypes: &[&'static str],
    rows: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let k = names.len() + 1;
    let n = rows.len() / k;
    let numpy = py.import("numpy")?;
    let typed = dtypes.len() == names.len() && dtypes.iter().any(|d| *d != "<f8");
    let fields = PyList::empty(py);
    fields.append(("time", "<f8"))?;
    for (i, name) in names.iter().enumerate() {
        fields.append((name.as_str(), if typed { dtypes[i] } else { "<f8" }))?;
    }
    let dtype = numpy.call_method1("dtype", (fields,))?;
    let array = rows.into_pyarray(py).reshape([n, k])?;
    if !typed {
        return array
            .call_method1("view", (dtype,))?
            .call_method1("reshape", (n,));
    }
    let out = numpy.call_method1("empty", (n, dtype))?;
    let all = pyo3::types::PySlice::full(py);
    out.set_item("time", array.get_item((&all, 0))?)?;
    for (i, name) in names.iter().enumerate() {
        // Integer and Boolean values are exact in float64 (a C int, 0 or 1): the cast
        // gives them back as they were read.
        out.set_item(name.as_str(), array.get_item((&all, i + 1))?)?;
    }
    Ok(out)
}

/// A finished run as `(result, termination message or None)`, or its exception carrying the
/// samples before the failure as `result`.
fn finished_to_py<'py>(
    py: Python<'py>,
    finished: Finished,
    names: &[String],
    context: &str,
) -> PyResult<(Bound<'py, PyAny>, Option<String>)> {
    let result = structured(py, names, &finished.dtypes, row_major(&finished.data))?;
    match finished.result {
        Ok(outcome) => {
            let note = outcome.terminated.map(|end| end.to_string());
            Ok((result, note))
        }
        Err(e) => {
            let err = study_error(&e, context)
                .unwrap_or_else(|| Error::new_err(format!("{context}: cancelled")));
            err.value(py).setattr("result", result)?;
            Err(err)
        }
    }
}

fn signal_names(finished: &Finished, qualified: bool) -> Vec<String> {
    finished
        .data
        .signals
        .iter()
        .map(|s| {
            if qualified {
                s.qualified_name()
            } else {
                s.variable.clone()
            }
        })
        .collect()
}

/// `connect=`: None or False (no viewer), True (Rerun's default address, where its own SDK
/// connects), or an address (`HOST:PORT` or a `rerun+http://HOST:PORT/proxy` URL).
fn viewer_of(connect: Option<&Bound<'_, PyAny>>) -> PyResult<Option<runner::record::Viewer>> {
    use runner::record::Viewer;
    let Some(connect) = connect else {
        return Ok(None);
    };
    if let Ok(on) = connect.extract::<bool>() {
        return Ok(on.then(|| Viewer::Connect(Viewer::DEFAULT_ADDRESS.to_string())));
    }
    match connect.extract::<String>() {
        Ok(address) => Ok(Some(Viewer::Connect(address))),
        Err(_) => Err(type_error(format!(
            "connect: expected True, False or an address such as '127.0.0.1:9876', got {}",
            type_name(connect)
        ))),
    }
}

/// See `fmi_runner.run`.
#[pyfunction]
#[pyo3(signature = (scenario, parameters=None, rrd=None, csv=None, real_time=None, connect=None,
    isolate=false, call_timeout=None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    parameters: Option<&Bound<'py, PyAny>>,
    rrd: Option<&Bound<'py, PyAny>>,
    csv: Option<&Bound<'py, PyAny>>,
    real_time: Option<f64>,
    connect: Option<&Bound<'py, PyAny>>,
    isolate: bool,
    call_timeout: Option<f64>,
) -> PyResult<(Bound<'py, PyAny>, Option<String>)> {
    let scenario = scenario_from_py(scenario)?;
    let parameters = value_map(parameters, "parameters")?;
    let files = Files {
        rrd: optional_path(rrd, "rrd")?,
        csv: optional_path(csv, "csv")?,
        csv_names: Some(ColumnNames::Qualified),
        viewer: viewer_of(connect)?,
        real_time,
        isolate,
        call_timeout,
    };
    let application_id = scenario
        .source
        .as_deref()
        .and_then(|p| p.file_stem())
        .and_then(|s| s.to_str())
        .unwrap_or("fmi_runner")
        .to_string();
    let cancel = Cancel::new();
    let finished = on_this_thread(py, &cancel, |progress| {
        run_kept(
            &scenario,
            &parameters,
            &files,
            &application_id,
            &cancel,
            progress,
        )
    })?;
    let names = signal_names(&finished, true);
    finished_to_py(py, finished, &names, &scenario.origin())
}

/// See `fmi_runner.simulate` (which turns fmpy's keywords into these).
#[pyfunction]
#[pyo3(signature = (fmu, interface=None, start_time=None, stop_time=None, step=None,
    tolerance=None, start_values=None, input_names=None, input_rows=None, output=None,
    solver=None, rrd=None, csv=None, real_time=None, connect=None, isolate=false,
    call_timeout=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    fmu: &Bound<'py, PyAny>,
    interface: Option<&str>,
    start_time: Option<f64>,
    stop_time: Option<f64>,
    step: Option<f64>,
    tolerance: Option<f64>,
    start_values: Option<&Bound<'py, PyAny>>,
    input_names: Option<Vec<String>>,
    input_rows: Option<PyReadonlyArray2<'py, f64>>,
    output: Option<Vec<String>>,
    solver: Option<String>,
    rrd: Option<&Bound<'py, PyAny>>,
    csv: Option<&Bound<'py, PyAny>>,
    real_time: Option<f64>,
    connect: Option<&Bound<'py, PyAny>>,
    isolate: bool,
    call_timeout: Option<f64>,
) -> PyResult<(Bound<'py, PyAny>, Option<String>)> {
    let fmu: PathBuf = convert::path_of(fmu)?.ok_or_else(|| {
        type_error(format!(
            "fmu: expected a path to an .fmu file (str or os.PathLike), got {}",
            type_name(fmu)
        ))
    })?;
    let interface = interface
        .map(|s| s.parse::<Interface>())
        .transpose()
        .map_err(errors::ScenarioError::new_err)?;
    let input = match (input_names, input_rows) {
        (Some(names), Some(rows)) => {
            let rows = rows.as_array();
            Some(InputData::Table(InputTable {
                names,
                rows: rows.outer_iter().map(|r| r.to_vec()).collect(),
            }))
        }
        _ => None,
    };
    let options = SimulateOptions {
        interface,
        start_time,
        stop_time,
        step,
        solver,
        tolerance,
        start_values: value_map(start_values, "start_values")?
            .into_iter()
            .collect(),
        input,
        record: output.unwrap_or_default(),
        ..SimulateOptions::default()
    };
    let scenario = simulate_scenario(&fmu, &options)
        .map_err(|e| errors::ScenarioError::new_err(e.to_string()))?;
    let files = Files {
        rrd: optional_path(rrd, "rrd")?,
        csv: optional_path(csv, "csv")?,
        csv_names: Some(ColumnNames::Variable),
        viewer: viewer_of(connect)?,
        real_time,
        isolate,
        call_timeout,
    };
    let application_id = scenario.instances[0].name.clone();
    let cancel = Cancel::new();
    let finished = on_this_thread(py, &cancel, |progress| {
        run_kept(&scenario, &[], &files, &application_id, &cancel, progress)
    })?;
    let names = signal_names(&finished, false);
    finished_to_py(py, finished, &names, &fmu.display().to_string())
}

/// See `fmi_runner.sweep`: returns the table as a dict of columns.
#[pyfunction]
#[pyo3(signature = (scenario, samples, outputs=None, workers=None, rrd_dir=None, isolate=false,
    call_timeout=None))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    samples: &Bound<'py, PyAny>,
    outputs: Option<Vec<String>>,
    workers: Option<usize>,
    rrd_dir: Option<&Bound<'py, PyAny>>,
    isolate: bool,
    call_timeout: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_from_py(scenario)?;
    let samples = samples::samples_from_py(samples)?;
    let outputs = outputs.unwrap_or_default();
    if workers == Some(0) {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "workers: expected at least 1 (or None: every core)",
        ));
    }
    let cancel = Cancel::new();
    let options = SweepOptions {
        workers,
        rrd_dir: optional_path(rrd_dir, "rrd_dir")?,
        cancel: Some(cancel.clone()),
        isolate,
        call_timeout,
        ..SweepOptions::default()
    };
    let table = interruptible(py, &cancel, || {
        study::sweep(&scenario, &samples, &outputs, &options)
    })?;
    match table {
        Ok(table) => samples::table_to_py(py, &table),
        Err(e @ StudyError::Cancelled(_)) => Err(Error::new_err(e.to_string())),
        Err(e) => {
            Err(study_error(&e, &scenario.origin())
                .unwrap_or_else(|| Error::new_err(e.to_string())))
        }
    }
}

/// Checks a sweep as `sweep` would before its first run (scenario, samples, outputs), running
/// nothing: what `fmi_runner.dask.sweep` does on the client before it sends any task.
#[pyfunction]
#[pyo3(signature = (scenario, samples, outputs=None, call_timeout=None))]
fn check_sweep<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    samples: &Bound<'py, PyAny>,
    outputs: Option<Vec<String>>,
    call_timeout: Option<f64>,
) -> PyResult<()> {
    let scenario = scenario_from_py(scenario)?;
    let samples = samples::samples_from_py(samples)?;
    let outputs = outputs.unwrap_or_default();
    // A sweep cancelled before it starts checks everything and runs no sample.
    let cancel = Cancel::new();
    cancel.cancel();
    let options = SweepOptions {
        workers: Some(1),
        cancel: Some(cancel.clone()),
        call_timeout,
        ..SweepOptions::default()
    };
    match py.detach(|| study::sweep(&scenario, &samples, &outputs, &options)) {
        Ok(_) | Err(StudyError::Cancelled(_)) => Ok(()),
        Err(e) => {
            Err(study_error(&e, &scenario.origin())
                .unwrap_or_else(|| Error::new_err(e.to_string())))
        }
    }
}

/// Where isolated instances are hosted: `program ARGS... __host ...` (`fmi_runner._host` run
/// by this interpreter, set by the package when it is imported; see runner::host).
#[pyfunction]
fn set_host_program(program: PathBuf, args: Vec<String>) {
    runner::host::set_program_with_args(program, args.into_iter().map(Into::into).collect());
}

/// The host process's main (`fmi_runner._host`): serves one isolated instance to the process
/// that started it, with the GIL released (a PythonFMU FMU takes it on this thread), and
/// returns the exit status. `argv` starts with the host mode's argument.
#[pyfunction]
fn host_serve(py: Python<'_>, argv: Vec<String>) -> i32 {
    match argv.split_first() {
        Some((mode, rest)) if mode == runner::host::HOST_MODE => {
            py.detach(|| runner::host::serve(rest))
        }
        _ => {
            eprintln!(
                "error: fmi_runner._host: expected '{} FD FOLDER ...' (this module is started \
                 by fmi_runner itself for isolated instances)",
                runner::host::HOST_MODE
            );
            2
        }
    }
}

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Extracted FMUs kept as the command line keeps them (RUNNER_FMU_CACHE, else the user's
    // cache folder): a script that runs one FMU many times unzips it once.
    runner::importer::set_extraction_cache(runner::importer::cache_dir_from_env());
    errors::register(m)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(check_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(linear::linear_model, m)?)?;
    m.add_function(wrap_pyfunction!(set_host_program, m)?)?;
    m.add_function(wrap_pyfunction!(host_serve, m)?)?;
    Ok(())
}
