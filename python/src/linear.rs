//! Python's `linearize` and `lqr` over runner::linear: the linear model of an FMU or of a closed
//! scenario at an operating point, and the LQR gain on it, with numpy matrices.

use nalgebra::DMatrix;
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use runner::linear::{self, LinearError, Linearization, Options};

use crate::convert::{path_of, scenario_from_py, value_map};
use crate::errors::{Error, ScenarioError, scenario_error};

/// Where to linearise, from the Python keywords.
pub fn options(
    start_values: Option<&Bound<'_, PyAny>>,
    time: Option<f64>,
    steady_state: bool,
    finite_differences: bool,
) -> PyResult<Options> {
    Ok(Options {
        start: value_map(start_values, "start_values")?,
        time,
        steady_state,
        finite_differences,
    })
}

/// The linear model of `model`: an `.fmu` (or extracted folder), a scenario `.toml` or a dict.
pub fn linearise(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    options: &Options,
) -> PyResult<Linearization> {
    let fmu = path_of(model)?.filter(|p| p.extension().is_none_or(|e| e != "toml"));
    let result = match fmu {
        Some(path) => py.detach(|| linear::linearize_fmu(&path, options)),
        None => {
            let scenario = scenario_from_py(model)?;
            py.detach(|| linear::linearize_scenario(&scenario, options))
        }
    };
    result.map_err(|e| linear_error(&e))
}

pub fn linear_error(e: &LinearError) -> PyErr {
    let message = e.to_string();
    match e {
        LinearError::Scenario(inner) => scenario_error(inner, message),
        LinearError::Invalid { .. } => ScenarioError::new_err(message),
        LinearError::Design(_) => Error::new_err(message),
    }
}

/// An `nrows x ncols` matrix as a C-contiguous float64 numpy array.
pub fn matrix<'py>(
    py: Python<'py>,
    m: &DMatrix<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let (rows, cols) = (m.nrows(), m.ncols());
    let mut data = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        for j in 0..cols {
            data.push(m[(i, j)]);
        }
    }
    Ok(data.into_pyarray(py).reshape([rows, cols])?.into_any())
}

/// The linear model as a dict: `A`, `B`, `C`, `D`, `states`, `inputs`, `outputs`, `time`, `x0`,
/// `u0`, `method`.
pub fn model_to_py<'py>(py: Python<'py>, lin: &Linearization) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (key, m) in [("A", &lin.a), ("B", &lin.b), ("C", &lin.c), ("D", &lin.d)] {
        out.set_item(key, matrix(py, m)?)?;
    }
    out.set_item("states", lin.states.clone())?;
    out.set_item("inputs", lin.inputs.clone())?;
    out.set_item("outputs", lin.outputs.clone())?;
    out.set_item("time", lin.time)?;
    out.set_item("x0", lin.x0.clone().into_pyarray(py))?;
    out.set_item("u0", lin.u0.clone().into_pyarray(py))?;
    out.set_item("method", lin.method.name())?;
    Ok(out)
}

/// See `fmi_runner.linearize` and `fmi_runner.lqr`: the linear model, and with weights `q` and
/// `r` also the LQR design on it (`K`, `P`, `poles` as (re, im) pairs).
#[pyfunction]
#[pyo3(signature = (model, start_values=None, time=None, steady_state=false,
    finite_differences=false, q=None, r=None))]
#[allow(clippy::too_many_arguments)]
pub fn linear_model<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    start_values: Option<&Bound<'py, PyAny>>,
    time: Option<f64>,
    steady_state: bool,
    finite_differences: bool,
    q: Option<Vec<f64>>,
    r: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = options(start_values, time, steady_state, finite_differences)?;
    let lin = linearise(py, model, &options)?;
    let out = model_to_py(py, &lin)?;
    if let (Some(q), Some(r)) = (q, r) {
        let design = lin
            .lqr(&q, &r)
            .map_err(|e| linear_error(&LinearError::Design(e)))?;
        out.set_item("K", matrix(py, &design.k)?)?;
        out.set_item("P", matrix(py, &design.p)?)?;
        let poles: Vec<(f64, f64)> = design.poles.iter().map(|p| (p.re, p.im)).collect();
        out.set_item("poles", poles)?;
    }
    Ok(out)
}
