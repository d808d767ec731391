//! Python's `sweep`: samples from Python (columns or records) into [`Samples`], the table back as
//! plain columns (the Python half makes the `pyarrow.Table`, so no Arrow is compiled here).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use runner::study::{OutputType, Samples, SweepTable};
use runner::system::Value;

use crate::convert::{type_name, value_from_py};
use crate::errors::{SamplesError, type_error};

/// `{"instance.variable": values}` (equal-length sequences) or `[{"instance.variable": value}]`.
pub fn samples_from_py(obj: &Bound<'_, PyAny>) -> PyResult<Samples> {
    let samples = if let Ok(dict) = obj.cast::<PyDict>() {
        let mut columns = Vec::with_capacity(dict.len());
        for (key, values) in dict.iter() {
            let name = name_of(&key)?;
            if values.is_instance_of::<PyString>() || !values.hasattr("__iter__")? {
                return Err(type_error(format!(
                    "samples[{name:?}]: expected a sequence of values, got {}",
                    type_name(&values)
                )));
            }
            let mut column = Vec::new();
            for (k, value) in values.try_iter()?.enumerate() {
                column.push(value_from_py(&value?, &format!("samples[{name:?}][{k}]"))?);
            }
            columns.push((name, column));
        }
        Samples::from_columns(columns)
    } else if obj.is_instance_of::<PyList>() || obj.hasattr("__iter__")? {
        let mut records = Vec::new();
        for (k, record) in obj.try_iter()?.enumerate() {
            let record = record?;
            let dict = record.cast::<PyDict>().map_err(|_| {
                type_error(format!(
                    "samples[{k}]: expected a dict {{\"instance.variable\": value}}, got {}",
                    type_name(&record)
                ))
            })?;
            let mut values = Vec::with_capacity(dict.len());
            for (key, value) in dict.iter() {
                let name = name_of(&key)?;
                let v = value_from_py(&value, &format!("samples[{k}][{name:?}]"))?;
                values.push((name, v));
            }
            records.push(values);
        }
        Samples::from_records(records)
    } else {
        return Err(type_error(format!(
            "samples: expected a dict of equal-length sequences or a list of dicts, got {}",
            type_name(obj)
        )));
    };
    samples.map_err(|e| SamplesError::new_err(e.to_string()))
}

fn name_of(key: &Bound<'_, PyAny>) -> PyResult<String> {
    key.extract::<String>().map_err(|_| {
        type_error(format!(
            "samples: names must be strings \"instance.variable\", got {}",
            type_name(key)
        ))
    })
}

/// The table as a dict of columns: `sample` (int64), each parameter (Python values), `status`,
/// `message` (str), `t_end` (float64) and each output in its FMI type (a Real float64, NaN
/// where the sample failed; an Integer int32 and a Boolean bool, numpy masked arrays masked
/// where the sample failed: null in the `pyarrow.Table`), in this order; an output that is also
/// a swept name is `<name> (final)`.
pub fn table_to_py<'py>(py: Python<'py>, table: &SweepTable) -> PyResult<Bound<'py, PyDict>> {
    let columns = PyDict::new(py);
    let sample: Vec<i64> = table.rows.iter().map(|r| r.sample as i64).collect();
    columns.set_item("sample", sample.into_pyarray(py))?;
    for (j, name) in table.parameters.iter().enumerate() {
        let values = PyList::empty(py);
        for row in &table.rows {
            match &row.values[j] {
                Value::Bool(b) => values.append(*b)?,
                Value::Integer(i) => values.append(*i)?,
                Value::Real(x) => values.append(*x)?,
                Value::String(s) => values.append(s)?,
            }
        }
        columns.set_item(name, values)?;
    }
    let status: Vec<&str> = table.rows.iter().map(|r| r.status.as_str()).collect();
    columns.set_item("status", status)?;
    let message: Vec<&str> = table.rows.iter().map(|r| r.message.as_str()).collect();
    columns.set_item("message", message)?;
    let t_end: Vec<f64> = table.rows.iter().map(|r| r.t_end).collect();
    columns.set_item("t_end", t_end.into_pyarray(py))?;
    for (j, name) in table.outputs.iter().enumerate() {
        let values: Vec<f64> = table.rows.iter().map(|r| r.outputs[j]).collect();
        // A swept start value that is also an output (plant.beta): its final value beside it.
        let column = if table.parameters.contains(name) {
            format!("{name} (final)")
        } else {
            name.clone()
        };
        let failed: Vec<bool> = values.iter().map(|v| v.is_nan()).collect();
        let masked = |data: Bound<'py, PyAny>| -> PyResult<Bound<'py, PyAny>> {
            let kwargs = PyDict::new(py);
            kwargs.set_item("mask", failed.clone().into_pyarray(py))?;
            py.import("numpy.ma")?
                .call_method("masked_array", (data,), Some(&kwargs))
        };
        // The recorded f64 of an Integer or Boolean is exact (0 where the sample failed, masked).
        let array = match table.output_types[j] {
            OutputType::Real => values.into_pyarray(py).into_any(),
            OutputType::Integer => {
                let ints: Vec<i32> = values
                    .iter()
                    .map(|&v| if v.is_nan() { 0 } else { v as i32 })
                    .collect();
                masked(ints.into_pyarray(py).into_any())?
            }
            OutputType::Boolean => {
                let bools: Vec<bool> = values.iter().map(|&v| !v.is_nan() && v != 0.0).collect();
                masked(bools.into_pyarray(py).into_any())?
            }
        };
        columns.set_item(column, array)?;
    }
    Ok(columns)
}
