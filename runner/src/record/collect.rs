//! An observer that keeps the run in memory: the time and one column per signal, for callers
//! of the library (the Python package) that want the arrays without a file in between.

use super::{Observer, RecordError, Signal};

/// Every sample of a run, column by column: `time[k]` and `columns[j][k]` the value of
/// `signals[j]` at that time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Collector {
    pub signals: Vec<Signal>,
    pub time: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
}

impl Collector {
    pub fn new() -> Collector {
        Collector::default()
    }

    /// The column of `instance.variable`, if recorded.
    pub fn column(&self, qualified: &str) -> Option<&[f64]> {
        self.signals
            .iter()
            .position(|s| s.qualified_name() == qualified)
            .map(|j| self.columns[j].as_slice())
    }
}

impl Observer for Collector {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.signals = signals.to_vec();
        self.time.clear();
        self.columns = vec![Vec::new(); signals.len()];
        Ok(())
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.time.push(t);
        for (column, v) in self.columns.iter_mut().zip(values) {
            column.push(*v);
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// An observer that keeps only the last sample: the final values of a run (a sweep's result).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LastSample {
    pub t: Option<f64>,
    pub values: Vec<f64>,
}

impl Observer for LastSample {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.t = None;
        self.values = vec![f64::NAN; signals.len()];
        Ok(())
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.t = Some(t);
        self.values.copy_from_slice(values);
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(v: &str) -> Signal {
        Signal {
            instance: "p".into(),
            variable: v.into(),
            unit: None,
            description: None,
        }
    }

    #[test]
    fn collects_columns_and_keeps_the_last_sample() {
        let signals = [signal("z"), signal("v")];
        let mut all = Collector::new();
        let mut last = LastSample::default();
        for o in [&mut all as &mut dyn Observer, &mut last] {
            o.start(&signals).unwrap();
            o.sample(0.0, &[1.0, 2.0]).unwrap();
            o.sample(0.5, &[3.0, 4.0]).unwrap();
            o.finish().unwrap();
        }
        assert_eq!(all.time, [0.0, 0.5]);
        assert_eq!(all.column("p.v"), Some(&[2.0, 4.0][..]));
        assert_eq!(all.column("p.w"), None);
        assert_eq!((last.t, last.values), (Some(0.5), vec![3.0, 4.0]));
    }
}
