//! Observers: who records a run. Recording is a listener of the master algorithm, never a branch
//! inside the stepping loop.
//!
//! - [`CsvRecorder`]: fmpy's result layout (`"time","inst.var",...`), always available.
//! - [`RerunRecorder`] (feature `rerun`): a Rerun `.rrd` recording with an embedded layout.
//! - [`Collector`], [`LastSample`]: the run (or its last sample) in memory.
//! - [`Fanout`]: several observers fed as one.
//! - [`Animation`]: 2D geometry drawn from recorded signals (resolved in `start`).
//! - [`RecordingIdentity`]: the application id and recording name of a recording.
//! - [`live`]: real-time pacing, and streaming to a live viewer beside the file.

mod animation;
mod collect;
#[cfg(feature = "rerun")]
mod compare;
mod csv;
mod identity;
pub mod live;
#[cfg(feature = "rerun")]
mod rrd;
#[cfg(feature = "rerun")]
mod rrd_blueprint;
#[cfg(feature = "rerun")]
mod rrd_sink;

pub use animation::{CartPendulumGeometry, Point2};
pub use collect::{Collector, LastSample};
#[cfg(feature = "rerun")]
pub use compare::{Compared, compare};
pub use csv::{CSV_FLUSH_ROWS, ColumnNames, CsvRecorder, format_f64_like_python};
pub use identity::{RecordingIdentity, describe_changes};
pub use live::{Paced, Pacer, PacingReport};
#[cfg(feature = "rerun")]
pub use live::{RerunOptions, Viewer};
#[cfg(feature = "rerun")]
pub use rrd::{ANIMATION_FPS, BLOCK_ROWS, RerunRecorder, TIMELINE};
#[cfg(feature = "rerun")]
pub use rrd_sink::Compression;

/// One recorded signal: `/<instance>/<variable>` in a recording, `<instance>.<variable>` in CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub instance: String,
    pub variable: String,
    /// The unit from modelDescription.xml (the variable's own, or its declared type's).
    pub unit: Option<String>,
    pub description: Option<String>,
}

impl Signal {
    /// `<instance>.<variable>`, the column name in CSV and in messages.
    pub fn qualified_name(&self) -> String {
        format!("{}.{}", self.instance, self.variable)
    }

    /// `variable [unit]` (or just `variable` without a unit): the series name in a recording.
    pub fn label(&self) -> String {
        match self.unit.as_deref() {
            Some(unit) if !unit.is_empty() => format!("{} [{}]", self.variable, unit),
            _ => self.variable.clone(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("recording {path}: {message}")]
    Recording {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{0}")]
    Config(String),
}

/// A listener of a run. The master calls `start` once, `sample` at t0 and after every
/// communication (or output) step with values aligned with `signals`, and `finish` exactly once,
/// also when the run fails, so that everything computed so far reaches the disk.
pub trait Observer {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError>;
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError>;
    fn finish(&mut self) -> Result<(), RecordError>;
}

/// 2D geometry drawn in a recording from recorded signals, under `/<instance>/animation/...`.
#[derive(Debug, Clone, PartialEq)]
pub enum Animation {
    /// A cart on a horizontal rail with a pendulum on it: the cart is centred at `z` [m], the rod
    /// of `rod_length` [m] goes from the pivot (the cart's centre) to the bob, at the angle `beta`
    /// [rad] counterclockwise from the downward vertical (beta = pi: upright, bob above the cart).
    /// `z` and `beta` are variable names of `instance`, resolved against the signals in `start`.
    CartPendulum {
        instance: String,
        z: String,
        beta: String,
        rod_length: f64,
    },
}

impl Animation {
    /// The instance whose signals drive the animation.
    pub fn instance(&self) -> &str {
        match self {
            Animation::CartPendulum { instance, .. } => instance,
        }
    }

    /// Checks what can be checked before the signals are known.
    pub fn validate(&self) -> Result<(), RecordError> {
        match self {
            Animation::CartPendulum {
                instance,
                rod_length,
                ..
            } => {
                if !(rod_length.is_finite() && *rod_length > 0.0) {
                    return Err(RecordError::Config(format!(
                        "animation CartPendulum of instance '{instance}': rod_length must be a \
                         positive length in m, got {rod_length}"
                    )));
                }
                Ok(())
            }
        }
    }

    /// Index of the animated instance's `variable` in `signals`, or an error naming what is
    /// missing.
    pub fn find_signal(&self, signals: &[Signal], variable: &str) -> Result<usize, RecordError> {
        let instance = self.instance();
        signals
            .iter()
            .position(|s| s.instance == instance && s.variable == variable)
            .ok_or_else(|| {
                let recorded: Vec<String> = signals
                    .iter()
                    .filter(|s| s.instance == instance)
                    .map(|s| s.variable.clone())
                    .collect();
                RecordError::Config(format!(
                    "animation CartPendulum: variable '{instance}.{variable}' is not among the \
                     recorded signals (recorded of '{instance}': {})",
                    if recorded.is_empty() {
                        "none".to_string()
                    } else {
                        recorded.join(", ")
                    }
                ))
            })
    }
}

/// Several observers fed as one. Each call goes to every observer in order; `finish` reaches
/// every observer even when one of them fails (the first error is returned), so that a failing
/// CSV file never costs the recording its last block, or the other way round.
pub struct Fanout(pub Vec<Box<dyn Observer>>);

impl Fanout {
    pub fn new(observers: Vec<Box<dyn Observer>>) -> Self {
        Fanout(observers)
    }
    pub fn push(&mut self, observer: Box<dyn Observer>) {
        self.0.push(observer);
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn len(&self) -> usize {
        self.0.len()
    }
}

impl Observer for Fanout {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        for observer in &mut self.0 {
            observer.start(signals)?;
        }
        Ok(())
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        for observer in &mut self.0 {
            observer.sample(t, values)?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        let mut first_error = None;
        for observer in &mut self.0 {
            if let Err(e) = observer.finish() {
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    }
}

/// Checks shared by the recorders: a sample has one value per signal and a finite time.
pub(crate) fn check_sample(
    what: &std::path::Path,
    n_signals: usize,
    t: f64,
    values: &[f64],
) -> Result<(), RecordError> {
    if values.len() != n_signals {
        return Err(RecordError::Config(format!(
            "{}: sample at t = {t} has {} values for {n_signals} signals",
            what.display(),
            values.len()
        )));
    }
    if !t.is_finite() {
        return Err(RecordError::Config(format!(
            "{}: sample time t = {t} is not finite",
            what.display()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    fn signal(instance: &str, variable: &str, unit: Option<&str>) -> Signal {
        Signal {
            instance: instance.into(),
            variable: variable.into(),
            unit: unit.map(str::to_string),
            description: None,
        }
    }

    #[test]
    fn labels_carry_units() {
        assert_eq!(signal("plant", "z", Some("m")).label(), "z [m]");
        assert_eq!(signal("plant", "n", None).label(), "n");
        assert_eq!(signal("plant", "z", Some("m")).qualified_name(), "plant.z");
    }

    #[test]
    fn animation_names_the_missing_variable() {
        let a = Animation::CartPendulum {
            instance: "plant".into(),
            z: "z".into(),
            beta: "theta".into(),
            rod_length: 1.0,
        };
        let signals = [
            signal("plant", "z", Some("m")),
            signal("ctrl", "theta", None),
        ];
        assert_eq!(a.find_signal(&signals, "z").unwrap(), 0);
        let e = a.find_signal(&signals, "theta").unwrap_err().to_string();
        assert!(e.contains("'plant.theta'"), "{e}");
        assert!(e.contains("recorded of 'plant': z"), "{e}");
    }

    #[test]
    fn animation_rejects_bad_rod_length() {
        for l in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let a = Animation::CartPendulum {
                instance: "p".into(),
                z: "z".into(),
                beta: "b".into(),
                rod_length: l,
            };
            assert!(a.validate().unwrap_err().to_string().contains("rod_length"));
        }
    }

    /// Counts calls, optionally failing in `finish`.
    struct Probe {
        log: Rc<RefCell<Vec<String>>>,
        name: &'static str,
        fail_finish: bool,
    }
    impl Observer for Probe {
        fn start(&mut self, s: &[Signal]) -> Result<(), RecordError> {
            self.log
                .borrow_mut()
                .push(format!("{} start {}", self.name, s.len()));
            Ok(())
        }
        fn sample(&mut self, t: f64, v: &[f64]) -> Result<(), RecordError> {
            self.log
                .borrow_mut()
                .push(format!("{} sample {t} {v:?}", self.name));
            Ok(())
        }
        fn finish(&mut self) -> Result<(), RecordError> {
            self.log.borrow_mut().push(format!("{} finish", self.name));
            if self.fail_finish {
                Err(RecordError::Config(format!("{} failed", self.name)))
            } else {
                Ok(())
            }
        }
    }

    #[test]
    fn fanout_feeds_all_and_finishes_all_despite_errors() {
        let log = Rc::new(RefCell::new(Vec::new()));
        let mut fan = Fanout::new(vec![
            Box::new(Probe {
                log: log.clone(),
                name: "a",
                fail_finish: true,
            }),
            Box::new(Probe {
                log: log.clone(),
                name: "b",
                fail_finish: false,
            }),
        ]);
        fan.start(&[signal("p", "x", None)]).unwrap();
        fan.sample(0.5, &[2.0]).unwrap();
        let e = fan.finish().unwrap_err().to_string();
        assert_eq!(e, "a failed");
        assert_eq!(
            *log.borrow(),
            [
                "a start 1",
                "b start 1",
                "a sample 0.5 [2.0]",
                "b sample 0.5 [2.0]",
                "a finish",
                "b finish"
            ]
        );
    }
}
