//! The master algorithms.
//!
//! - ModelExchange: every instance's states in one vector, integrated by [`crate::solve`] as one
//!   system. At every evaluation the time and states of every instance are set, the external
//!   inputs applied and the connections propagated in feedthrough order, then the derivatives
//!   (or event indicators) read: a controller loop has no communication delay. So at every
//!   output point, unless only states and parameters are recorded: then only the instances
//!   holding them get the time and states. Events of any instance put all instances through
//!   the event iteration together (FMI 2.0 section 3.2.3).
//! - CoSimulation: fmi2DoStep at the communication points t0 + n h (section 4.2.2), the
//!   instances in dependency order each from the newest outputs (Gauss-Seidel) or all from the
//!   outputs of the previous point (Jacobi). Gauss-Seidel moves a connection only where its
//!   value may have changed since it was moved last ([`gauss_seidel`]). Jacobi on several
//!   threads ([`jacobi`]): each thread keeps a share of the instances for the run ([`crew`]).
//!
//! Initialisation (sections 2.1.6, 3.2.3, 4.2.4): instantiate, set parameters and start values,
//! fmi2SetupExperiment, fmi2EnterInitializationMode, external inputs at t0, propagate the
//! connections until the values agree (bounded), fmi2ExitInitializationMode; ModelExchange then
//! runs the event iteration and enters continuous-time mode.
//!
//! Observers get `start`, `sample` at t0 and every output point, and `finish` exactly once, also
//! when the run fails. A model that asks to end the simulation (terminateSimulation, or
//! fmi2Discard with fmi2Terminated from fmi2DoStep) ends the run cleanly at the time reached, with
//! the model's message in [`RunOutcome::terminated`].
//!
//! The pieces: [`run_state`] (the instances during a run, propagation, sampling, the event
//! iteration), [`me`] (the ModelExchange master), [`cs`] (the CoSimulation masters),
//! [`gauss_seidel`] (which connections a Gauss-Seidel step moves).

mod adaptive;
mod crew;
mod cs;
mod gauss_seidel;
mod jacobi;
mod me;
mod mixed;
mod run_state;
mod warm;

pub use warm::{Cancel, WarmInstances};

use super::RunError;
use super::ScenarioError;
use super::graph::{Resolved, Setting};
use super::scenario::{CsMaster, Scenario};
use crate::importer::{Interface, LogMessage};
use crate::record::{Observer, Paced, Pacer, PacingReport};
use crate::solve::{self, Method};
use run_state::{RunState, fmi};

/// The experiment: times, step, solver.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    pub start_time: f64,
    pub stop_time: f64,
    /// Communication step (CoSimulation); output interval and fixed step (ModelExchange) [s].
    pub step: f64,
    pub method: Method,
    /// Relative tolerance of dopri5 (the absolute one is this times each state's nominal).
    pub tolerance: f64,
    /// The largest step of dopri5 [s]; default the larger of `step` and (stop - start) / 50.
    pub max_step: Option<f64>,
    pub cs_master: CsMaster,
    /// CoSimulation: a refused step is retried halved down to this step [s] (none: no
    /// retry); the adaptive master's smallest step (default step / 1024).
    pub min_step: Option<f64>,
    /// loggingOn of fmi2Instantiate.
    pub logging: bool,
    /// Pace the run against the wall clock at this factor (1 = real time; see
    /// [`crate::record::live`]); None: as fast as it goes.
    pub real_time: Option<f64>,
    /// ModelExchange: a sample just before and just after each event (fmpy's `record_events`).
    pub event_samples: bool,
    /// Every instance in a host process of its own (besides the units marked `isolate`).
    pub isolate: bool,
    /// Hosted instances: a call that does not return within this time fails the run [s].
    pub call_timeout: Option<f64>,
    /// Jacobi master: how many threads step the instances (1: one after the other).
    pub jobs: usize,
}

/// `value` finite and above 0, else the error naming `what` (and the value, with `unit`).
fn positive(what: &str, value: f64, unit: &str) -> Result<(), String> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(format!("{what} must be positive, got {value}{unit}"))
    }
}

impl RunSettings {
    /// A caller's isolation over the scenario's: `isolate` hosts every instance (besides those
    /// the scenario marks), `call_timeout` replaces the scenario's when given.
    pub fn isolate_with(&mut self, isolate: bool, call_timeout: Option<f64>) {
        self.isolate |= isolate;
        if call_timeout.is_some() {
            self.call_timeout = call_timeout;
        }
    }

    /// From the scenario, falling back on the first instance's DefaultExperiment, then on
    /// fmpy's defaults (stop = start + 1 s, step = (stop - start) / 500, tolerance 1e-6).
    pub fn from_scenario(
        scenario: &Scenario,
        resolved: &Resolved,
    ) -> Result<RunSettings, ScenarioError> {
        let de = resolved
            .units
            .first()
            .and_then(|u| u.fmu.model_description().default_experiment.clone())
            .unwrap_or_default();
        let start_time = scenario.start_time.or(de.start_time).unwrap_or(0.0);
        let stop_time = scenario
            .stop_time
            .or(de.stop_time)
            .unwrap_or(start_time + 1.0);
        let step = scenario
            .step
            .or(de.step_size)
            .unwrap_or((stop_time - start_time) / 500.0);
        let settings = RunSettings {
            start_time,
            stop_time,
            step,
            method: scenario.method()?,
            tolerance: scenario.tolerance.or(de.tolerance).unwrap_or(1e-6),
            max_step: scenario.max_step,
            cs_master: scenario.cs_master()?,
            min_step: scenario.min_step,
            logging: false,
            real_time: scenario.real_time,
            event_samples: true,
            isolate: false,
            call_timeout: scenario.call_timeout,
            jobs: match (scenario.jobs, scenario.parallel) {
                (Some(n), _) => n,
                (None, Some(true)) => std::thread::available_parallelism().map_or(1, |n| n.get()),
                (None, _) => 1,
            },
        };
        settings.check().map_err(|m| scenario.invalid(m))?;
        Ok(settings)
    }

    pub fn check(&self) -> Result<(), String> {
        if !(self.start_time.is_finite() && self.stop_time.is_finite()) {
            return Err("start and stop time must be finite".into());
        }
        // Both finite (above): no NaN to slip through the comparison.
        if self.stop_time <= self.start_time {
            return Err(format!(
                "stop time {} s must be after start time {} s",
                self.stop_time, self.start_time
            ));
        }
        positive("step", self.step, "")?;
        positive("tolerance", self.tolerance, "")?;
        if let Some(h) = self.max_step {
            positive("max_step", h, "")?;
        }
        if let Some(factor) = self.real_time {
            Pacer::new(factor)?;
        }
        if let Some(h) = self.min_step
            && !(h.is_finite() && h > 0.0 && h <= self.step)
        {
            return Err(format!(
                "min_step must be positive and at most the step {} s, got {h}",
                self.step
            ));
        }
        if let Some(s) = self.call_timeout {
            positive("call_timeout", s, " s")?;
        }
        if self.jobs == 0 {
            return Err("jobs must be at least 1".into());
        }
        Ok(())
    }
}

/// A model asked to end the simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Termination {
    pub t: f64,
    pub instance: String,
    /// The FMU's last messages other than informational ones (why it ended). Warnings were
    /// already printed when they were logged: see [`crate::importer::printed_when_logged`].
    pub messages: Vec<LogMessage>,
}

/// `instance 'x' ended the simulation at t = 1 s: <its messages>`: what a sweep's table and the
/// Python package report.
impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "instance '{}' ended the simulation at t = {} s",
            self.instance, self.t
        )?;
        let texts: Vec<&str> = self.messages.iter().map(|m| m.message.as_str()).collect();
        if !texts.is_empty() {
            write!(f, ": {}", texts.join("; "))?;
        }
        Ok(())
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    pub t_end: f64,
    pub terminated: Option<Termination>,
    pub samples: u64,
    /// ModelExchange: the integrator's statistics.
    pub solver: Option<solve::Outcome>,
    /// CoSimulation: the number of communication steps.
    pub communication_steps: u64,
    /// What pacing achieved, when the run was paced ([`RunSettings::real_time`]).
    pub real_time: Option<PacingReport>,
    /// CoSimulation: the steps rolled back and taken again (smaller).
    pub rejected_steps: u64,
}

/// A value set on top of the scenario's parameters and start values: `setting` into unit
/// `unit` (an index into [`Resolved::units`]) before initialisation, instead of the scenario's
/// setting of the same variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub unit: usize,
    pub setting: Setting,
}

/// What a run may get besides the system: instances to reuse, values to set, a stop flag.
#[derive(Debug, Default)]
pub struct RunOptions<'a> {
    /// Reuse (and afterwards keep) these instances instead of instantiating new ones.
    pub warm: Option<&'a mut WarmInstances>,
    pub overrides: &'a [Override],
    pub cancel: Option<&'a Cancel>,
}

/// Runs a resolved system, feeding `observer` (which is finished exactly once, whatever
/// happens). `progress` is called with the time of every sample. With
/// [`RunSettings::real_time`] every sample waits for its wall-clock instant before it reaches
/// the observer (pacing lives beside the masters, not in them).
pub fn run(
    resolved: &Resolved,
    settings: &RunSettings,
    observer: &mut dyn Observer,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome, RunError> {
    run_with(
        resolved,
        settings,
        observer,
        progress,
        RunOptions::default(),
    )
}

/// [`run`] with warm instances, overrides and a stop flag (see [`RunOptions`]).
pub fn run_with(
    resolved: &Resolved,
    settings: &RunSettings,
    observer: &mut dyn Observer,
    progress: &mut dyn FnMut(f64),
    options: RunOptions<'_>,
) -> Result<RunOutcome, RunError> {
    let Some(factor) = settings.real_time else {
        return run_observed(resolved, settings, observer, progress, options);
    };
    let pacer = Pacer::new(factor).map_err(|message| RunError::Solver {
        t: settings.start_time,
        message,
    })?;
    let mut paced = Paced::new(pacer, observer);
    let mut outcome = run_observed(resolved, settings, &mut paced, progress, options)?;
    outcome.real_time = Some(paced.pacer.report());
    Ok(outcome)
}

fn run_observed(
    resolved: &Resolved,
    settings: &RunSettings,
    observer: &mut dyn Observer,
    progress: &mut dyn FnMut(f64),
    options: RunOptions<'_>,
) -> Result<RunOutcome, RunError> {
    if let Err(e) = observer.start(&resolved.signals) {
        let _ = observer.finish();
        return Err(e.into());
    }
    let result = run_started(resolved, settings, observer, progress, options);
    let finished = observer.finish();
    let outcome = result?;
    finished?;
    Ok(outcome)
}

fn run_started(
    resolved: &Resolved,
    settings: &RunSettings,
    observer: &mut dyn Observer,
    progress: &mut dyn FnMut(f64),
    options: RunOptions<'_>,
) -> Result<RunOutcome, RunError> {
    settings.check().map_err(|message| RunError::Solver {
        t: settings.start_time,
        message,
    })?;
    let t0 = settings.start_time;
    let RunOptions {
        mut warm,
        overrides,
        cancel,
    } = options;
    let instances = match warm.as_deref_mut() {
        Some(warm) => fmi(t0, warm.take(resolved, settings))?,
        None => resolved
            .units
            .iter()
            .map(|spec| fmi(t0, warm::instantiate(spec, settings)))
            .collect::<Result<Vec<_>, _>>()?,
    };
    let mut rt = RunState::new(resolved, settings, instances, cancel, observer, progress);
    let result = initialise_and_step(&mut rt, resolved, settings, overrides);
    if let Some(warm) = warm {
        let reusable = matches!(result, Ok(_) | Err(RunError::Cancelled { .. }));
        warm.keep(rt.into_instances(), reusable);
    }
    result
}

fn initialise_and_step(
    rt: &mut RunState<'_>,
    resolved: &Resolved,
    settings: &RunSettings,
    overrides: &[Override],
) -> Result<RunOutcome, RunError> {
    let t0 = settings.start_time;
    let t_stop = settings.stop_time;
    let is_me = |u: &super::graph::UnitSpec| u.interface == Interface::ModelExchange;
    let me = resolved.units.iter().all(is_me);
    let mixed = !me && resolved.units.iter().any(is_me);
    rt.apply_settings(resolved, overrides, t0)?;

    // Initialisation.
    for unit in &mut rt.units {
        let tolerance = match unit.instance.interface() {
            Interface::ModelExchange => Some(settings.tolerance),
            Interface::CoSimulation => None,
        };
        fmi(
            t0,
            unit.instance.setup_experiment(tolerance, t0, Some(t_stop)),
        )?;
        fmi(t0, unit.instance.enter_initialization_mode())?;
    }
    rt.apply_inputs(t0, None)?;
    rt.settle(t0)?;
    for unit in &mut rt.units {
        fmi(t0, unit.instance.exit_initialization_mode())?;
    }

    let outcome = if me {
        me::run(rt, settings, resolved)?
    } else if mixed {
        mixed::run(rt, settings, &resolved.step_order)?
    } else if settings.cs_master == CsMaster::Adaptive {
        adaptive::run(rt, settings, &resolved.step_order)?
    } else {
        cs::run(rt, settings, resolved)?
    };

    for unit in &mut rt.units {
        fmi(outcome.t_end, unit.instance.terminate())?;
    }
    Ok(outcome)
}
