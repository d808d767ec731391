//! The ModelExchange master: every instance's states in one vector, integrated by
//! [`crate::solve`] as one system (see the module above for when values are set and read).

use super::run_state::{RunState, fmi};
use super::{RunOutcome, RunSettings};
use crate::importer::{RealRef, Status};
use crate::solve::{self, EventUpdate, Integrator, OdeSystem, SolveError, StepEvent};
use crate::system::RunError;
use crate::system::graph::{Port, Resolved};
use model_description::{ScalarVariable, Variability, VariableKind};

impl OdeSystem for RunState<'_> {
    type Error = RunError;

    fn n_states(&self) -> usize {
        self.n_x
    }

    fn n_event_indicators(&self) -> usize {
        self.n_z
    }

    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RunError> {
        self.set_point(t, x)?;
        for unit in &mut self.units {
            if unit.n_x > 0 {
                fmi(
                    t,
                    unit.instance
                        .get_derivatives(&mut dx[unit.x_off..unit.x_off + unit.n_x]),
                )?;
            }
        }
        Ok(())
    }

    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) -> Result<(), RunError> {
        self.set_point(t, x)?;
        for unit in &mut self.units {
            if unit.n_z > 0 {
                fmi(
                    t,
                    unit.instance
                        .get_event_indicators(&mut z[unit.z_off..unit.z_off + unit.n_z]),
                )?;
            }
        }
        Ok(())
    }

    fn step_completed(&mut self, t: f64, _x: &[f64]) -> Result<StepEvent, RunError> {
        let mut event = StepEvent::default();
        // By index: called at every accepted step, where a copy of the list would allocate.
        for k in 0..self.me_units.len() {
            let u = self.me_units[k];
            let step = fmi(t, self.units[u].instance.completed_integrator_step(true))?;
            event.enter_event_mode |= step.enter_event_mode;
            if step.terminate_simulation {
                self.terminate_by(t, u);
                event.terminate = true;
            }
        }
        Ok(event)
    }

    fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, RunError> {
        // The integrator left every instance at (t, x): the sample before the event (unless
        // an output point fell on it), as fmpy's record_events.
        // (A mixed system samples at its communication points only.)
        let event_samples = self.event_samples && !self.mixed;
        if event_samples && self.last_sample_t != t {
            self.sample(t)?;
        }
        // Input jumps at t take effect now.
        self.jumps_applied_at = t;
        for &u in &self.me_units {
            fmi(t, self.units[u].instance.enter_event_mode())?;
        }
        let update = self.event_iteration(t, x)?;
        self.next_time_event = update.next_event_time;
        if event_samples && !update.terminate {
            // After the event iteration: the new values, in continuous-time mode.
            self.sample(t)?;
        }
        Ok(update)
    }

    fn is_retryable(error: &RunError) -> bool {
        // fmi2Discard from a ModelExchange call at a trial point: "not there, take a smaller
        // step" (FMI 2.0 section 2.1.3).
        matches!(error, RunError::Fmi { error, .. } if error.status == Status::Discard)
    }

    fn output(&mut self, t: f64, x: &[f64]) -> Result<(), RunError> {
        if self.mixed {
            // The mixed master samples once the CoSimulation instances have stepped too.
            return Ok(());
        }
        // After a model asked to terminate the instances stay where they ended (in event mode
        // for ModelExchange, where states cannot be set): the last sample reads them as they are.
        if self.event_samples && self.last_sample_t == t {
            // Sampled at this event already (the integrator's last output after terminating).
            return Ok(());
        }
        if self.termination.is_none() {
            if self.sampled_states_of.is_some() {
                self.set_sampled_states(t, x)?;
            } else {
                self.set_point(t, x)?;
            }
        }
        self.sample(t)
    }
}

impl RunState<'_> {
    /// Time and states into the units of `sampled_states_of` only: enough to read states back
    /// (fmi2GetReal of a state returns what fmi2SetContinuousStates set) and parameters. The
    /// other instances, the inputs and the connections keep what the integrator set last; it
    /// sets every instance at the step end again before it goes on (`event_indicators`).
    fn set_sampled_states(&mut self, t: f64, x: &[f64]) -> Result<(), RunError> {
        let RunState {
            units,
            sampled_states_of: Some(sampled),
            ..
        } = self
        else {
            return Ok(());
        };
        for &u in sampled.iter() {
            let unit = &mut units[u];
            fmi(t, unit.instance.set_time(t))?;
            if unit.n_x > 0 {
                let x = &x[unit.x_off..unit.x_off + unit.n_x];
                fmi(t, unit.instance.set_continuous_states(x))?;
            }
        }
        Ok(())
    }
}

/// The units whose recorded values are all continuous states or parameters (constant or fixed:
/// set before initialization), if every recorded value is one: at an output point only those
/// units need the time and states, nothing needs an input or a connection.
fn sampled_states_of(resolved: &Resolved) -> Option<Vec<usize>> {
    let mut units = Vec::new();
    for &(u, port) in &resolved.recorded {
        let Port::Real(RealRef(vr)) = port else {
            return None;
        };
        let md = resolved.units[u].fmu.model_description();
        let is_vr = |v: &&ScalarVariable| {
            v.value_reference == vr && matches!(v.kind, VariableKind::Real(_))
        };
        let state = md
            .continuous_states()
            .into_iter()
            .filter_map(|i| md.variable_at(i))
            .any(|v| is_vr(&v));
        let fixed = md
            .model_variables
            .iter()
            .filter(is_vr)
            .any(|v| matches!(v.variability, Variability::Constant | Variability::Fixed));
        if !(state || fixed) {
            return None;
        }
        if !units.contains(&u) {
            units.push(u);
        }
    }
    Some(units)
}

pub(super) fn run(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    resolved: &Resolved,
) -> Result<RunOutcome, RunError> {
    let t0 = settings.start_time;
    rt.sampled_states_of = sampled_states_of(resolved);
    let mut x = vec![0.0; rt.n_x];
    // After fmi2ExitInitializationMode a ModelExchange FMU is in event mode (section 3.2.3).
    let init = rt.event_iteration(t0, &mut x)?;
    let done = |rt: &mut RunState<'_>, t_end: f64, solver| RunOutcome {
        t_end,
        terminated: rt.termination.take(),
        samples: rt.samples,
        solver,
        communication_steps: 0,
        real_time: None,
        rejected_steps: 0,
    };
    if init.terminate {
        rt.sample(t0)?;
        return Ok(done(rt, t0, None));
    }
    rt.set_point(t0, &x)?;
    rt.sample(t0)?;
    let options = integrator_options(rt, settings)?;
    let mut integrator = Integrator::new(rt.n_x, rt.n_z, options)
        .map_err(|message| RunError::Solver { t: t0, message })?;
    let stats = integrator
        .integrate(rt, t0, &mut x, settings.stop_time, init.next_event_time)
        .map_err(|e| solver_error(e, t0))?;
    Ok(done(rt, stats.t_end, Some(stats)))
}

/// The integrator's options for the run's ModelExchange instances.
pub(super) fn integrator_options(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
) -> Result<solve::Options, RunError> {
    let t0 = settings.start_time;
    // Absolute tolerances: the relative one scaled by each state's nominal.
    let mut nominals = vec![1.0; rt.n_x];
    for unit in &mut rt.units {
        if unit.n_x > 0 {
            fmi(
                t0,
                unit.instance.get_nominals_of_continuous_states(
                    &mut nominals[unit.x_off..unit.x_off + unit.n_x],
                ),
            )?;
        }
    }
    let mut options = solve::Options::new(settings.method, settings.step, settings.tolerance);
    options.atol = nominals
        .iter()
        .map(|n| settings.tolerance * if n.is_finite() && *n > 0.0 { *n } else { 1.0 })
        .collect();
    // Default largest step: a fiftieth of the interval (never below the output interval), so
    // that event indicators are looked at often enough; the dense output serves the grid.
    let span = settings.stop_time - t0;
    options.max_step = settings
        .max_step
        .unwrap_or_else(|| settings.step.max(span / 50.0));
    Ok(options)
}

pub(super) fn solver_error(e: SolveError<RunError>, t0: f64) -> RunError {
    match e {
        SolveError::System(e) => e,
        SolveError::StepTooSmall { t, .. }
        | SolveError::NotFinite { t, .. }
        | SolveError::TooManyEvents { t, .. } => RunError::Solver {
            t,
            message: e.to_string(),
        },
        SolveError::Settings(message) => RunError::Solver { t: t0, message },
    }
}
