//! One FMU as a scenario: what `runner simulate` and the Python `simulate` run, built in one
//! place so that both give the same numbers (fmpy's `simulate_fmu` defaults: the
//! DefaultExperiment, else start 0 s, stop start + 1 s, (stop - start) / 500 as output interval).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::ScenarioError;
use super::inputs::{CsvTable, Table};
use super::scenario::{InputSpec, InstanceSpec, OutputFiles, Scenario, SignalSpec, Value};
use crate::importer::Interface;

/// An input table in memory, fmpy's layout: `names[0]` the time, then one input variable per
/// column; `rows[k][j]` the value of `names[j]` in row k (times non-decreasing, a repeated time
/// is a jump).
#[derive(Debug, Clone, PartialEq)]
pub struct InputTable {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// Where the inputs of `simulate` come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InputData {
    /// A CSV file in fmpy's input layout (read when the scenario is resolved).
    File(PathBuf),
    Table(InputTable),
}

/// The options of `runner simulate` (and of the Python `simulate`); `None` takes the default.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimulateOptions {
    pub interface: Option<Interface>,
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    /// Output interval and communication / fixed step [s].
    pub step: Option<f64>,
    /// ModelExchange solver: euler, rk4 or dopri5 (the default).
    pub solver: Option<String>,
    pub tolerance: Option<f64>,
    pub max_step: Option<f64>,
    /// CoSimulation: the smallest step when a refused step is retried halved [s].
    pub min_step: Option<f64>,
    /// Parameters and start values by variable name (no instance prefix).
    pub start_values: BTreeMap<String, Value>,
    pub input: Option<InputData>,
    /// Variables to record (patterns with `*`, no instance prefix); empty: every output.
    pub record: Vec<String>,
    /// The instance name (default: the FMU's file stem, else "model").
    pub instance: Option<String>,
}

/// The instance name `simulate` gives an FMU: its file stem when that is a valid name.
pub fn instance_name_for(fmu: &Path) -> String {
    fmu.file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty() && !s.contains('.'))
        .unwrap_or("model")
        .to_string()
}

/// The scenario of one FMU simulated with `opts` (not resolved yet: [`super::resolve`] opens the
/// FMU and checks the names).
pub fn simulate_scenario(fmu: &Path, opts: &SimulateOptions) -> Result<Scenario, ScenarioError> {
    let instance = opts
        .instance
        .clone()
        .unwrap_or_else(|| instance_name_for(fmu));
    let inputs = match &opts.input {
        None => Vec::new(),
        Some(InputData::File(file)) => {
            let table = CsvTable::read(file)?;
            table
                .names
                .iter()
                .skip(1)
                .map(|name| InputSpec {
                    to: format!("{instance}.{name}"),
                    signal: SignalSpec::Table {
                        file: file.clone(),
                        column: Some(name.clone()),
                    },
                })
                .collect()
        }
        Some(InputData::Table(table)) => table
            .series()
            .map_err(|message| ScenarioError::Invalid {
                origin: format!("the input table of {}", fmu.display()),
                message,
            })?
            .into_iter()
            .map(|(name, table)| InputSpec {
                to: format!("{instance}.{name}"),
                signal: SignalSpec::Series {
                    times: table.times,
                    values: table.values,
                },
            })
            .collect(),
    };
    Ok(Scenario {
        source: Some(fmu.to_path_buf()),
        start_time: opts.start_time,
        stop_time: opts.stop_time,
        step: opts.step,
        solver: Some(opts.solver.clone().unwrap_or_else(|| "dopri5".into())),
        tolerance: opts.tolerance,
        max_step: opts.max_step,
        min_step: opts.min_step,
        master: None,
        connections: Vec::new(),
        record: if opts.record.is_empty() {
            None
        } else {
            Some(
                opts.record
                    .iter()
                    .map(|p| format!("{instance}.{p}"))
                    .collect(),
            )
        },
        output: OutputFiles::default(),
        instances: vec![InstanceSpec {
            name: instance.clone(),
            fmu: fmu.to_path_buf(),
            interface: opts.interface.map(|i| match i {
                Interface::ModelExchange => "me".to_string(),
                Interface::CoSimulation => "cs".to_string(),
            }),
            parameters: Default::default(),
            start: opts.start_values.clone(),
            isolate: None,
        }],
        inputs,
        animations: Vec::new(),
        ..Default::default()
    })
}

impl InputTable {
    /// Each input column as (name, table), after checking the table's shape: a time
    /// column and at least one input, every row as long as the header, finite non-decreasing
    /// times.
    pub fn series(&self) -> Result<Vec<(String, Table)>, String> {
        if self.names.len() < 2 {
            return Err("expected a time column and at least one input column".into());
        }
        if self.rows.is_empty() {
            return Err("no rows".into());
        }
        let mut times = Vec::with_capacity(self.rows.len());
        for (k, row) in self.rows.iter().enumerate() {
            if row.len() != self.names.len() {
                return Err(format!(
                    "row {k}: {} values, the table has {} columns ({})",
                    row.len(),
                    self.names.len(),
                    self.names.join(", ")
                ));
            }
            let t = row[0];
            if !t.is_finite() {
                return Err(format!("row {k}: time {t} is not finite"));
            }
            if let Some(last) = times.last()
                && t < *last
            {
                return Err(format!(
                    "row {k}: time {t} is before the previous time {last}"
                ));
            }
            times.push(t);
        }
        Ok(self
            .names
            .iter()
            .enumerate()
            .skip(1)
            .map(|(j, name)| {
                let values = self.rows.iter().map(|r| r[j]).collect();
                (
                    name.clone(),
                    Table {
                        times: times.clone(),
                        values,
                        hold: false,
                    },
                )
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_table_becomes_one_series_per_column() {
        let table = InputTable {
            names: vec!["time".into(), "u".into(), "w".into()],
            rows: vec![vec![0.0, 1.0, 2.0], vec![1.0, 3.0, 4.0]],
        };
        let opts = SimulateOptions {
            input: Some(InputData::Table(table)),
            ..Default::default()
        };
        let s = simulate_scenario(Path::new("dir/Plant.fmu"), &opts).unwrap();
        assert_eq!(s.instances[0].name, "Plant");
        assert_eq!(s.inputs[1].to, "Plant.w");
        assert_eq!(
            s.inputs[1].signal,
            SignalSpec::Series {
                times: vec![0.0, 1.0],
                values: vec![2.0, 4.0]
            }
        );
    }

    #[test]
    fn a_bad_input_table_is_refused_naming_the_row() {
        let bad = |rows: Vec<Vec<f64>>| {
            let opts = SimulateOptions {
                input: Some(InputData::Table(InputTable {
                    names: vec!["time".into(), "u".into()],
                    rows,
                })),
                ..Default::default()
            };
            simulate_scenario(Path::new("P.fmu"), &opts)
                .unwrap_err()
                .to_string()
        };
        let e = bad(vec![vec![0.0, 1.0], vec![1.0]]);
        assert!(e.contains("row 1") && e.contains("1 values"), "{e}");
        let e = bad(vec![vec![1.0, 1.0], vec![0.5, 1.0]]);
        assert!(e.contains("row 1") && e.contains("before"), "{e}");
        assert!(bad(vec![]).contains("no rows"));
    }
}
