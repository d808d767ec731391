//! Python values into the runner's types: a scenario dict (the TOML schema) into a [`Scenario`],
//! `{"instance.variable": value}` into scenario values, numbers into [`Value`].
//!
//! A dict goes through `toml::Value`, so that the one serde definition of the scenario schema
//! (runner::system::scenario) decides what is accepted, with the same messages as a TOML file.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::Deserialize;

use runner::system::{Scenario, Value};

use crate::errors::{ScenarioError, type_error};

/// Where a scenario comes from: a TOML file (paths inside relative to it) or a dict (paths
/// relative to the current directory).
pub fn scenario_from_py(obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    if let Some(path) = path_of(obj)? {
        return Scenario::from_file(&path).map_err(|e| ScenarioError::new_err(e.to_string()));
    }
    let Ok(dict) = obj.cast::<PyDict>() else {
        return Err(type_error(format!(
            "scenario: expected a path to a TOML file or a dict of the same schema, got {}",
            type_name(obj)
        )));
    };
    let value = toml_value(dict.as_any(), "scenario")?;
    // Through TOML text when the data do not fit the schema: its parser's message quotes the
    // offending key and value (`stop_time = "late"`), which serde's alone does not.
    let mut scenario = match Scenario::deserialize(value.clone()) {
        Ok(s) => s,
        Err(e) => {
            let text = toml::to_string(&value).unwrap_or_default();
            let message = match Scenario::from_toml(&text) {
                Err(m) => one_line(&m),
                Ok(_) => e.message().to_string(),
            };
            return Err(ScenarioError::new_err(format!("scenario dict: {message}")));
        }
    };
    scenario.source = None;
    Ok(scenario)
}

/// The TOML parser's message about text the caller never saw, on one line: the offending line
/// of the text (`stop_time = "late"`) and what is wrong with it, without line numbers.
fn one_line(message: &str) -> String {
    let quoted = message.lines().find_map(|l| {
        let (number, text) = l.split_once(" | ")?;
        number.trim().parse::<usize>().ok().map(|_| text.trim())
    });
    let last = message.lines().last().unwrap_or(message).trim();
    match quoted {
        Some(text) => format!("`{text}`: {last}"),
        None => last.to_string(),
    }
}

/// A `str` or `os.PathLike` as a path; `None` for anything else.
pub fn path_of(obj: &Bound<'_, PyAny>) -> PyResult<Option<PathBuf>> {
    if obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")? {
        return Ok(Some(obj.extract::<PathBuf>()?));
    }
    Ok(None)
}

/// An optional path argument (`rrd=`, `csv=`): None, a str or an os.PathLike.
pub fn optional_path(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<PathBuf>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => path_of(o)?.map(Some).ok_or_else(|| {
            type_error(format!(
                "{what}: expected a path (str or os.PathLike), got {}",
                type_name(o)
            ))
        }),
    }
}

/// A Python object as TOML data. `None` inside a dict leaves the key out (TOML has no null; every
/// optional key of the schema means "absent" then).
fn toml_value(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj
            .extract()
            .map_err(|_| type_error(format!("{at}: integer {obj} does not fit in 64 bits")))?;
        return Ok(toml::Value::Integer(i));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if let Ok(dict) = obj.cast::<PyDict>() {
        let mut table = toml::map::Map::new();
        for (key, value) in dict.iter() {
            let Ok(key) = key.extract::<String>() else {
                return Err(type_error(format!(
                    "{at}: keys must be strings, got {}",
                    type_name(&key)
                )));
            };
            if value.is_none() {
                continue;
            }
            let inner = toml_value(&value, &format!("{at}[{key:?}]"))?;
            table.insert(key, inner);
        }
        return Ok(toml::Value::Table(table));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            items.push(toml_value(&item?, &format!("{at}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    if obj.hasattr("__fspath__")? {
        let path: PathBuf = obj.extract()?;
        return Ok(toml::Value::String(path.to_string_lossy().into_owned()));
    }
    // numpy scalars and other number-likes: integers by __index__, reals by __float__.
    if obj.hasattr("__index__")? {
        return Ok(toml::Value::Integer(obj.extract()?));
    }
    if obj.hasattr("__float__")? {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    Err(type_error(format!(
        "{at}: cannot use a {} in a scenario (expected dict, list, str, number or bool)",
        type_name(obj)
    )))
}

/// A parameter or start value: bool, int, float (numpy scalars too) or str (an enumeration item).
pub fn value_from_py(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Value> {
    match toml_value(obj, name)? {
        toml::Value::Boolean(b) => Ok(Value::Bool(b)),
        toml::Value::Integer(i) => Ok(Value::Integer(i)),
        toml::Value::Float(x) => Ok(Value::Real(x)),
        toml::Value::String(s) => Ok(Value::String(s)),
        _ => Err(type_error(format!(
            "{name}: expected a number, a bool or a string, got {}",
            type_name(obj)
        ))),
    }
}

/// `{"name": value}` into ordered pairs (names as given).
pub fn value_map(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<(String, Value)>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        type_error(format!(
            "{what}: expected a dict {{name: value}}, got {}",
            type_name(obj)
        ))
    })?;
    let mut values = Vec::new();
    for (key, value) in dict.iter() {
        let name: String = key.extract().map_err(|_| {
            type_error(format!(
                "{what}: names must be strings, got {}",
                type_name(&key)
            ))
        })?;
        let value = value_from_py(&value, &format!("{what}[{name:?}]"))?;
        values.push((name, value));
    }
    Ok(values)
}

/// The Python type name of `obj`, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into())
}
