//! External input signals: constant, step, sine, and a CSV table: interpolated linearly for a
//! Real input, held (piecewise constant, as fmpy does) for an Integer or Boolean one.

use std::path::Path;

use super::ScenarioError;
use super::scenario::SignalSpec;

/// An input signal, ready to evaluate (tables loaded).
#[derive(Debug, Clone, PartialEq)]
pub enum InputSignal {
    Constant(f64),
    Step {
        time: f64,
        before: f64,
        after: f64,
    },
    Sine {
        amplitude: f64,
        frequency: f64,
        phase: f64,
        offset: f64,
        start: f64,
    },
    Table(Table),
}

/// A time table: strictly increasing times except a repeated time, which is a jump.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub times: Vec<f64>,
    pub values: Vec<f64>,
    /// Piecewise constant (discrete inputs): the value of the last row at or before t, every
    /// change a jump at its row's time.
    pub hold: bool,
}

/// Times this close to a table time are at it: a master's t0 + n h lands within rounding of
/// the row time it means (0.1 * 3 = 0.30000000000000004), and a change must land exactly there.
fn near(t: f64, at: f64) -> bool {
    (t - at).abs() <= 1e-12 * at.abs().max(1.0)
}

impl InputSignal {
    pub fn from_spec(
        spec: &SignalSpec,
        default_column: &str,
    ) -> Result<InputSignal, ScenarioError> {
        Ok(match spec {
            SignalSpec::Constant { value } => InputSignal::Constant(*value),
            SignalSpec::Step {
                time,
                before,
                after,
            } => InputSignal::Step {
                time: *time,
                before: *before,
                after: *after,
            },
            SignalSpec::Sine {
                amplitude,
                frequency,
                phase,
                offset,
                start,
            } => InputSignal::Sine {
                amplitude: *amplitude,
                frequency: *frequency,
                phase: *phase,
                offset: *offset,
                start: *start,
            },
            SignalSpec::Series { times, values } => {
                InputSignal::Table(Table::new(times.clone(), values.clone()).map_err(|m| {
                    ScenarioError::Invalid {
                        origin: format!("the input series of '{default_column}'"),
                        message: m,
                    }
                })?)
            }
            SignalSpec::Table { file, column } => {
                let column = column.as_deref().unwrap_or(default_column);
                let csv = CsvTable::read(file)?;
                InputSignal::Table(csv.column(column).ok_or_else(|| ScenarioError::Input {
                    path: file.clone(),
                    message: format!("no column '{column}' (columns: {})", csv.names.join(", ")),
                })?)
            }
        })
    }

    /// The value at `t`. `jumps_applied_at` is the time of the last event handled (ModelExchange) or the
    /// communication point (CoSimulation): a jump at time `ts` takes effect once the master has
    /// reached `ts` as an event, so a step that ends exactly at `ts` still sees the value before.
    pub fn value(&self, t: f64, jumps_applied_at: f64) -> f64 {
        match self {
            InputSignal::Constant(v) => *v,
            InputSignal::Step {
                time,
                before,
                after,
            } => {
                if jumps_applied_at >= *time || t > *time {
                    *after
                } else {
                    *before
                }
            }
            InputSignal::Sine {
                amplitude,
                frequency,
                phase,
                offset,
                start,
            } => {
                if t < *start {
                    *offset
                } else {
                    offset
                        + amplitude
                            * (2.0 * std::f64::consts::PI * frequency * (t - start) + phase).sin()
                }
            }
            InputSignal::Table(table) => table.value(t, jumps_applied_at),
        }
    }

    /// The same signal for a discrete (Integer or Boolean) input: a table is held.
    pub fn held(self) -> InputSignal {
        match self {
            InputSignal::Table(table) => InputSignal::Table(Table {
                hold: true,
                ..table
            }),
            other => other,
        }
    }

    /// The first jump strictly after `t` (a time event for ModelExchange).
    pub fn next_jump_after(&self, t: f64) -> Option<f64> {
        match self {
            InputSignal::Step { time, .. } if *time > t => Some(*time),
            InputSignal::Table(table) if table.hold => table
                .times
                .windows(2)
                .zip(table.values.windows(2))
                .find(|(w, v)| v[0] != v[1] && w[1] > t && !near(t, w[1]))
                .map(|(w, _)| w[1]),
            InputSignal::Table(table) => table
                .times
                .windows(2)
                .find(|w| w[0] == w[1] && w[0] > t)
                .map(|w| w[0]),
            _ => None,
        }
    }
}

impl Table {
    /// A table from its columns: equally long, not empty, finite non-decreasing times.
    pub fn new(times: Vec<f64>, values: Vec<f64>) -> Result<Table, String> {
        if times.len() != values.len() {
            return Err(format!("{} times but {} values", times.len(), values.len()));
        }
        if times.is_empty() {
            return Err("no values".into());
        }
        if let Some(k) =
            (0..times.len()).find(|&k| !times[k].is_finite() || (k > 0 && times[k] < times[k - 1]))
        {
            return Err(format!(
                "time {} at index {k} is not finite or before the previous time",
                times[k]
            ));
        }
        Ok(Table {
            times,
            values,
            hold: false,
        })
    }

    fn value(&self, t: f64, jumps_applied_at: f64) -> f64 {
        let n = self.times.len();
        if n == 0 {
            return 0.0;
        }
        if self.hold {
            return self.held_value(t, jumps_applied_at);
        }
        if t <= self.times[0] {
            // At a jump placed at the first time, the later value once reached.
            return if t == self.times[0] && jumps_applied_at >= t {
                self.values[self.last_at(0)]
            } else {
                self.values[0]
            };
        }
        if t >= self.times[n - 1] {
            return self.values[n - 1];
        }
        // Last index with times[i] <= t.
        let i = self.times.partition_point(|x| *x <= t) - 1;
        if self.times[i] == t {
            // Exactly at a sample: at a jump, the left value until the master reached it.
            let first = self.times.partition_point(|x| *x < t);
            return if jumps_applied_at >= t {
                self.values[i]
            } else {
                self.values[first]
            };
        }
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let (v0, v1) = (self.values[i], self.values[i + 1]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// The value of the last row at or before `t` (the first row's before the table); at a
    /// row's time (within rounding) the value before it until the master has reached it.
    fn held_value(&self, t: f64, jumps_applied_at: f64) -> f64 {
        let reached = |at: f64| {
            t > at && !near(t, at) || jumps_applied_at >= at || near(jumps_applied_at, at)
        };
        match self.times.iter().rposition(|&at| reached(at)) {
            Some(i) => self.values[i],
            None => self.values[0],
        }
    }

    fn last_at(&self, i: usize) -> usize {
        let mut j = i;
        while j + 1 < self.times.len() && self.times[j + 1] == self.times[i] {
            j += 1;
        }
        j
    }
}

/// A CSV file in fmpy's input layout: a header of (optionally quoted) names, the first column the
/// time, then one column per input.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
}

impl CsvTable {
    pub fn read(path: &Path) -> Result<CsvTable, ScenarioError> {
        let error = |message: String| ScenarioError::Input {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| error(e.to_string()))?;
        Self::parse(&text).map_err(error)
    }

    pub fn parse(text: &str) -> Result<CsvTable, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next().ok_or("the file is empty")?;
        let names: Vec<String> = header
            .split(',')
            .map(|s| s.trim().trim_matches('"').trim().to_string())
            .collect();
        if names.len() < 2 {
            return Err("expected a header with a time column and at least one input".into());
        }
        let mut times = Vec::new();
        let mut columns = vec![Vec::new(); names.len() - 1];
        for (number, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                return Err(format!(
                    "line {}: {} fields, the header has {}",
                    number + 1,
                    fields.len(),
                    names.len()
                ));
            }
            let parse = |i: usize| {
                let f = fields[i].trim().trim_matches('"');
                f.parse::<f64>().map_err(|_| {
                    format!(
                        "line {}: '{f}' in column '{}' is not a number",
                        number + 1,
                        names[i]
                    )
                })
            };
            let t = parse(0)?;
            if let Some(last) = times.last()
                && t < *last
            {
                return Err(format!(
                    "line {}: time {t} is before the previous time {last}",
                    number + 1
                ));
            }
            times.push(t);
            for (c, column) in columns.iter_mut().enumerate() {
                column.push(parse(c + 1)?);
            }
        }
        if times.is_empty() {
            return Err("no data rows".into());
        }
        Ok(CsvTable {
            names,
            times,
            columns,
        })
    }

    /// The table of one input column.
    pub fn column(&self, name: &str) -> Option<Table> {
        let i = self.names.iter().skip(1).position(|n| n == name)?;
        Some(Table {
            times: self.times.clone(),
            values: self.columns[i].clone(),
            hold: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_jumps() {
        let csv = CsvTable::parse("\"time\",\"u\"\n0,0\n1,2\n1,5\n2,5\n").unwrap();
        let s = InputSignal::Table(csv.column("u").unwrap());
        assert_eq!(s.value(0.5, 0.0), 1.0);
        assert_eq!(s.value(1.0, 0.0), 2.0); // before the master reached the jump
        assert_eq!(s.value(1.0, 1.0), 5.0); // after
        assert_eq!(s.value(1.5, 1.0), 5.0);
        assert_eq!(s.value(9.0, 1.0), 5.0); // held after the end
        assert_eq!(s.value(-1.0, -1.0), 0.0);
        assert_eq!(s.next_jump_after(0.0), Some(1.0));
        assert_eq!(s.next_jump_after(1.0), None);
    }

    #[test]
    fn discrete_tables_hold_and_change_exactly_at_their_row() {
        let csv = CsvTable::parse("time,n\n0,1\n0.3,4\n0.7,2\n1.0,2\n").unwrap();
        let s = InputSignal::Table(csv.column("n").unwrap()).held();
        assert_eq!(s.value(0.29, 0.2), 1.0);
        assert_eq!(s.value(0.299999999, 0.2), 1.0); // held, not interpolated
        // At the row's time: the old value until the master reached it, then the new one,
        // also when t0 + n h is a rounding away from 0.3 on either side.
        assert_eq!(s.value(0.3, 0.2), 1.0);
        assert_eq!(s.value(0.3, 0.3), 4.0);
        assert_eq!(s.value(0.1 * 3.0, 0.1 * 3.0), 4.0);
        assert_eq!(s.value(0.3 - 5e-17, 0.3 - 5e-17), 4.0);
        assert_eq!(s.value(0.5, 0.3), 4.0);
        assert_eq!(s.value(0.7, 0.7), 2.0);
        assert_eq!(s.value(5.0, 0.7), 2.0);
        assert_eq!(s.value(-1.0, -1.0), 1.0);
        // Every change is a time event; a row with the same value is none.
        assert_eq!(s.next_jump_after(0.0), Some(0.3));
        assert_eq!(s.next_jump_after(0.1 * 3.0), Some(0.7));
        assert_eq!(s.next_jump_after(0.7), None);
    }

    #[test]
    fn step_and_sine() {
        let s = InputSignal::Step {
            time: 1.0,
            before: 0.0,
            after: 2.0,
        };
        assert_eq!(s.value(1.0, 0.5), 0.0);
        assert_eq!(s.value(1.0, 1.0), 2.0);
        assert_eq!(s.next_jump_after(0.0), Some(1.0));
        let w = InputSignal::Sine {
            amplitude: 2.0,
            frequency: 0.25,
            phase: 0.0,
            offset: 1.0,
            start: 0.0,
        };
        assert!((w.value(1.0, 0.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_name_the_line() {
        let e = CsvTable::parse("time,u\n0,1\n1,x\n").unwrap_err();
        assert!(e.contains("line 3") && e.contains("'x'"), "{e}");
        let e = CsvTable::parse("time,u\n1,1\n0,1\n").unwrap_err();
        assert!(e.contains("before"), "{e}");
    }
}
