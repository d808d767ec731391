//! `fmi_runner._native`: the compiled half of the `fmi_runner` Python package (the Python half,
//! python/fmi_runner/, holds the documented signatures). Everything here is a thin face on the
//! runner library: no logic of its own beyond converting arguments and results.

mod convert;
mod errors;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    Ok(())
}
