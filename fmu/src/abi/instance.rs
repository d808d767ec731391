//! One FMU instance: generic over the model, behind the object-safe [`Component`] trait so that
//! the `extern "C"` layer never knows which model it drives. No `unsafe` here: the C layer has
//! already turned pointers into slices.

use super::Status;
use super::logger::{Category, Logger};
use super::snapshot::Snapshot;
use super::state::{Interface, State};
use crate::dual::Dual;
use crate::model::{Model, Validity, Var};
use crate::solver::{self, DenseStep, DormandPrince};
use model_description::{Causality, Initial, Variability};
use std::marker::PhantomData;

/// What every instance has, whatever its model.
pub struct Common {
    pub interface: Interface,
    pub state: State,
    pub logger: Logger,
}

impl Common {
    /// Whether a message of this status can reach the environment at all: messages with status
    /// fmi2OK are sent only with debug logging on (see [`Logger`]). Per-step paths check it before
    /// formatting a message.
    pub fn may_log(&self, status: Status) -> bool {
        !matches!(status, Status::Ok | Status::Pending) || self.logger.logging_on
    }

    pub fn log(&self, status: Status, function: &str, message: &str) {
        if !self.may_log(status) {
            return;
        }
        self.logger.log(
            status,
            Category::for_status(status),
            &format!("{function}: {message}"),
        )
    }

    /// Logs `message` as an error of `function` and returns fmi2Error.
    pub fn error(&self, function: &str, message: &str) -> Status {
        self.log(Status::Error, function, message);
        Status::Error
    }
}

/// Result of fmi2NewDiscreteStates.
#[derive(Debug, Clone, Copy, Default)]
pub struct DiscreteUpdate {
    pub terminate_simulation: bool,
}

/// Result of fmi2CompletedIntegratorStep.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepCompletion {
    pub enter_event_mode: bool,
    pub terminate_simulation: bool,
}

/// The operations of an instance, called by the C layer after it checked the state machine and
/// the pointers. Every method logs why it fails.
pub trait Component {
    fn common(&self) -> &Common;
    fn common_mut(&mut self) -> &mut Common;
    fn model_identifier(&self) -> &'static str;
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status;
    fn enter_initialization_mode(&mut self) -> Status;
    fn exit_initialization_mode(&mut self) -> Status;
    fn terminate(&mut self) -> Status;
    fn reset(&mut self) -> Status;
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Status;
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Status;
    /// Integer, Boolean, String: our models have no such variables.
    fn no_variables_of_type(&mut self, function: &str, type_name: &str, vr: &[u32]) -> Status;
    fn directional_derivative(
        &mut self,
        unknown: &[u32],
        known: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status;
    fn snapshot(&self) -> Snapshot;
    fn restore(&mut self, snapshot: &Snapshot) -> Status;
    fn serialize(&self, snapshot: &Snapshot) -> Vec<u8>;
    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String>;
    // ModelExchange
    fn number_of_states(&self) -> usize;
    fn number_of_event_indicators(&self) -> usize;
    fn enter_event_mode(&mut self) -> Status;
    fn new_discrete_states(&mut self) -> (Status, DiscreteUpdate);
    fn enter_continuous_time_mode(&mut self) -> Status;
    fn completed_integrator_step(&mut self) -> (Status, StepCompletion);
    fn set_time(&mut self, time: f64) -> Status;
    fn set_continuous_states(&mut self, x: &[f64]) -> Status;
    fn get_derivatives(&mut self, dx: &mut [f64]) -> Status;
    fn get_event_indicators(&mut self, z: &mut [f64]) -> Status;
    fn get_continuous_states(&mut self, x: &mut [f64]) -> Status;
    fn get_nominals(&mut self, x: &mut [f64]) -> Status;
    // CoSimulation
    fn do_step(&mut self, current_communication_point: f64, step_size: f64) -> Status;
    fn last_successful_time(&self) -> f64;
    fn terminated(&self) -> bool;
}

/// The `initial` attribute in effect: the declared one, or the default of the table in section
/// 2.2.7 for the causality and variability.
pub fn effective_initial(var: &Var) -> Option<Initial> {
    if var.initial.is_some() {
        return var.initial;
    }
    match (var.causality, var.variability) {
        (Causality::Input | Causality::Independent, _) => None,
        (Causality::Parameter, _) => Some(Initial::Exact),
        (Causality::CalculatedParameter, _) => Some(Initial::Calculated),
        (_, Variability::Constant) => Some(Initial::Exact),
        (Causality::Output | Causality::Local, _) => Some(Initial::Calculated),
    }
}

/// The variables that are continuous states (those a derivative points at), in the order of
/// their derivatives in the declaration (= order of ModelStructure/Derivatives, section 3.2.1).
pub fn states_and_derivatives(variables: &[Var]) -> (Vec<u32>, Vec<u32>) {
    variables
        .iter()
        .filter_map(|v| v.derivative_of.map(|s| (s, v.vr)))
        .unzip()
}

/// The number of continuous states (variables a derivative points at), at compile time.
pub const fn number_of_states(variables: &[Var]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < variables.len() {
        if variables[i].derivative_of.is_some() {
            n += 1;
        }
        i += 1;
    }
    n
}

/// The value references of the first state and of the first derivative when the states (in the
/// order of their derivatives) and the derivatives have consecutive value references, as in all
/// our models: the right-hand side then moves them as two slices of known length instead of
/// component by component. `None` for either when not consecutive.
pub const fn consecutive_states(variables: &[Var]) -> (Option<usize>, Option<usize>) {
    let (mut first_state, mut first_derivative) = (0, 0);
    let (mut states_ok, mut derivatives_ok) = (true, true);
    let mut k = 0;
    let mut i = 0;
    while i < variables.len() {
        if let Some(s) = variables[i].derivative_of {
            let (s, d) = (s as usize, variables[i].vr as usize);
            if k == 0 {
                (first_state, first_derivative) = (s, d);
            }
            states_ok &= s == first_state + k;
            derivatives_ok &= d == first_derivative + k;
            k += 1;
        }
        i += 1;
    }
    (
        if states_ok { Some(first_state) } else { None },
        if derivatives_ok {
            Some(first_derivative)
        } else {
            None
        },
    )
}

/// How `fmi2DoStep` moves a model's continuous states and their derivatives between its value
/// vector (indexed by value reference) and the integrator; also used by the benchmark's
/// in-process limit, which must do the same work. The number of states and whether they are
/// consecutive are known at compile time: the loops unroll, and consecutive value references
/// move as slices. The value-reference slices given are those of [`states_and_derivatives`],
/// of length [`StateLayout::N`].
pub struct StateLayout<M>(PhantomData<M>);

impl<M: Model> StateLayout<M> {
    /// The number of continuous states.
    pub const N: usize = number_of_states(M::INFO.variables);
    /// Where the states and the derivatives start, if consecutive.
    pub const CONSECUTIVE: (Option<usize>, Option<usize>) = consecutive_states(M::INFO.variables);

    /// `y[i] = values[state_vrs[i]]`.
    #[inline(always)]
    pub fn get_states(values: &[f64], state_vrs: &[u32], y: &mut [f64]) {
        for (yi, &vr) in y.iter_mut().zip(state_vrs) {
            *yi = values[vr as usize];
        }
    }

    /// `values[state_vrs[i]] = x[i]`.
    #[inline(always)]
    pub fn put_states(values: &mut [f64], state_vrs: &[u32], x: &[f64]) {
        match Self::CONSECUTIVE.0 {
            Some(s) => values[s..s + Self::N].copy_from_slice(x),
            None => {
                for (&vr, &xi) in state_vrs.iter().zip(x) {
                    values[vr as usize] = xi;
                }
            }
        }
    }

    /// `dx[i] = values[derivative_vrs[i]]`.
    #[inline(always)]
    pub fn get_derivatives(values: &[f64], derivative_vrs: &[u32], dx: &mut [f64]) {
        match Self::CONSECUTIVE.1 {
            Some(d) => dx.copy_from_slice(&values[d..d + Self::N]),
            None => {
                for (&vr, d) in derivative_vrs.iter().zip(dx) {
                    *d = values[vr as usize];
                }
            }
        }
    }

    /// The derivatives held in `values`: a slice of them where consecutive, else gathered into
    /// `buffer`.
    #[inline(always)]
    pub fn derivatives<'a>(
        values: &'a [f64],
        derivative_vrs: &[u32],
        buffer: &'a mut [f64],
    ) -> &'a [f64] {
        match Self::CONSECUTIVE.1 {
            Some(d) => &values[d..d + Self::N],
            None => {
                Self::get_derivatives(values, derivative_vrs, buffer);
                buffer
            }
        }
    }

    /// The integrator's right-hand side: the states `x` into `work` (which holds the inputs
    /// and parameters), the model evaluated at `tau`, its derivatives into `dx`.
    #[inline(always)]
    pub fn rhs(
        work: &mut [f64],
        state_vrs: &[u32],
        derivative_vrs: &[u32],
        tau: f64,
        x: &[f64],
        dx: &mut [f64],
    ) {
        Self::put_states(work, state_vrs, x);
        M::evaluate(tau, work);
        Self::get_derivatives(work, derivative_vrs, dx);
    }
}

/// `work` = `values` with the states replaced by `y`, evaluated at `t`.
pub fn fill<M: Model>(values: &[f64], state_vrs: &[u32], work: &mut [f64], t: f64, y: &[f64]) {
    work.copy_from_slice(values);
    StateLayout::<M>::put_states(work, state_vrs, y);
    M::evaluate(t, work);
}

/// Work buffers of `fmi2DoStep`, sized once at instantiation so that a step allocates nothing.
struct Scratch {
    /// All values at a trial point (indicators, validity, the stop point).
    work: Vec<f64>,
    /// All values inside the right-hand side.
    rhs_work: Vec<f64>,
    /// The continuous states at the start of the current internal step.
    y: Vec<f64>,
    /// The states interpolated on the dense output.
    y_probe: Vec<f64>,
    /// Event indicators at the start and end of the current internal step, and at a probe.
    z_prev: Vec<f64>,
    z_new: Vec<f64>,
    z_probe: Vec<f64>,
}

impl Scratch {
    fn new(n_values: usize, n_states: usize, n_indicators: usize) -> Scratch {
        Scratch {
            work: vec![0.0; n_values],
            rhs_work: vec![0.0; n_values],
            y: vec![0.0; n_states],
            y_probe: vec![0.0; n_states],
            z_prev: vec![0.0; n_indicators],
            z_new: vec![0.0; n_indicators],
            z_probe: vec![0.0; n_indicators],
        }
    }
}

/// Checks validity: logs a warning once per excursion; returns the message if invalid. A free
/// function over the two fields it touches, so that `fmi2DoStep` can call it while the
/// integrator's dense output is borrowed.
fn check_validity<M: Model>(
    common: &Common,
    warning_active: &mut bool,
    function: &str,
    values: &[f64],
    time: f64,
) -> Option<String> {
    match M::validity(values) {
        Validity::Valid => {
            *warning_active = false;
            None
        }
        Validity::Warning(message) => {
            if !*warning_active {
                *warning_active = true;
                common.log(
                    Status::Warning,
                    function,
                    &format!("at t = {time} s: {message}"),
                );
            }
            None
        }
        Validity::Invalid(message) => Some(message),
    }
}

/// [`fill`], then the event indicators of `work` into `z`.
fn indicators<M: Model>(
    values: &[f64],
    state_vrs: &[u32],
    work: &mut [f64],
    t: f64,
    y: &[f64],
    z: &mut [f64],
) {
    fill::<M>(values, state_vrs, work, t, y);
    M::event_indicators(work, z);
}

pub struct Instance<M: Model> {
    common: Common,
    guid: &'static str,
    /// All Real values, indexed by value reference.
    values: Vec<f64>,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: f64,
    /// Derivatives and calculated variables are stale (a set happened since the last evaluate).
    dirty: bool,
    /// Nothing was set since the last `fmi2DoStep` ended normally (see
    /// [`Instance::values_changed`]): `values` are the ones it left at `time`, `scratch.rhs_work`
    /// holds the same inputs and parameters, and the integrator's last stage is the right-hand
    /// side at the current states, so the next step may start from them (first same as last).
    unchanged_since_step: bool,
    solver: DormandPrince,
    state_vrs: Vec<u32>,
    derivative_vrs: Vec<u32>,
    nominals: Vec<f64>,
    terminated: bool,
    last_successful_time: f64,
    /// A `Validity::Warning` was logged and the values have not come back to `Valid` since.
    warning_active: bool,
    scratch: Scratch,
    _model: PhantomData<M>,
}

fn start_values(variables: &[Var]) -> Vec<f64> {
    variables.iter().map(|v| v.start.unwrap_or(0.0)).collect()
}

impl<M: Model> Instance<M> {
    /// The number of continuous states.
    const N: usize = StateLayout::<M>::N;

    pub fn new(common: Common, guid: &'static str) -> Instance<M> {
        let info = M::INFO;
        let (state_vrs, derivative_vrs) = states_and_derivatives(info.variables);
        let nominals: Vec<f64> = state_vrs
            .iter()
            .map(|&vr| info.variables[vr as usize].nominal.unwrap_or(1.0))
            .collect();
        let tolerance = Self::default_tolerance();
        let scratch = Scratch::new(
            info.variables.len(),
            state_vrs.len(),
            info.number_of_event_indicators,
        );
        Instance {
            common,
            guid,
            values: start_values(info.variables),
            time: info.default_experiment.start_time,
            start_time: info.default_experiment.start_time,
            stop_time: None,
            tolerance,
            dirty: true,
            unchanged_since_step: false,
            solver: DormandPrince::new(tolerance, &nominals),
            state_vrs,
            derivative_vrs,
            nominals,
            terminated: false,
            last_successful_time: info.default_experiment.start_time,
            warning_active: false,
            scratch,
            _model: PhantomData,
        }
    }

    fn default_tolerance() -> f64 {
        let t = M::INFO.default_experiment.tolerance;
        if t > 0.0 && t.is_finite() { t } else { 1e-6 }
    }

    fn variable(&self, vr: u32) -> Result<&'static Var, String> {
        M::INFO.variables.get(vr as usize).ok_or_else(|| {
            format!(
                "unknown value reference {vr}: {} has {} Real variables (value references 0..{})",
                M::INFO.model_identifier,
                M::INFO.variables.len(),
                M::INFO.variables.len().saturating_sub(1)
            )
        })
    }

    fn check_vrs(&self, vrs: &[u32]) -> Result<(), String> {
        vrs.iter().try_for_each(|&vr| self.variable(vr).map(|_| ()))
    }

    /// Every change of `values`, `time`, the tolerance or the integrator goes through here:
    /// the derivatives and calculated variables are stale, and what `fmi2DoStep` kept from its
    /// last step (the right-hand side at the end point) no longer holds.
    fn values_changed(&mut self) {
        self.dirty = true;
        self.unchanged_since_step = false;
        self.solver.rhs_changed();
    }

    fn ensure_evaluated(&mut self) {
        if self.dirty {
            M::evaluate(self.time, &mut self.values);
            self.dirty = false;
        }
    }

    /// Section 2.2.7: which variables fmi2SetReal may change in the current state.
    fn settable(&self, var: &Var) -> Result<(), String> {
        let initial = effective_initial(var);
        let state = self.common.state;
        let refuse = |why: &str| {
            Err(format!(
                "variable {} (causality {:?}, variability {:?}) cannot be set in state {state}: {why}",
                var.name, var.causality, var.variability
            ))
        };
        if var.variability == Variability::Constant {
            return refuse("it is a constant");
        }
        if var.causality == Causality::Independent {
            return refuse("the independent variable is set with fmi2SetTime / fmi2DoStep");
        }
        let input = var.causality == Causality::Input;
        let tunable_parameter =
            var.causality == Causality::Parameter && var.variability == Variability::Tunable;
        match state {
            State::Instantiated => match (input, initial) {
                (true, _) | (_, Some(Initial::Exact | Initial::Approx)) => Ok(()),
                _ => refuse(
                    "only variables with initial=\"exact\" or \"approx\" and inputs can be set before initialization",
                ),
            },
            State::InitializationMode => match (input, initial) {
                (true, _) | (_, Some(Initial::Exact)) => Ok(()),
                _ => refuse(
                    "only variables with initial=\"exact\" and inputs can be set in initialization mode",
                ),
            },
            State::EventMode | State::StepComplete => {
                if input || tunable_parameter {
                    Ok(())
                } else {
                    refuse("after initialization only inputs and tunable parameters can be set")
                }
            }
            State::ContinuousTimeMode => {
                if input && var.variability == Variability::Continuous {
                    Ok(())
                } else {
                    refuse("in continuous-time mode only continuous inputs can be set")
                }
            }
            _ => refuse("no variable can be set in this state"),
        }
    }

    fn initialized(&self) -> bool {
        !matches!(
            self.common.state,
            State::Instantiated | State::InitializationMode
        )
    }

    /// Ends the simulation at `t` with the values in `scratch.work` (fmi2Discard, then
    /// fmi2Terminated).
    fn stop_at(&mut self, t: f64, message: &str) -> Status {
        self.values.copy_from_slice(&self.scratch.work);
        self.dirty = false;
        self.time = t;
        self.last_successful_time = t;
        self.terminated = true;
        self.common.state = State::StepFailed;
        self.common.log(
            Status::Discard,
            "fmi2DoStep",
            &format!("the model left its validity region at t = {t} s: {message}; the simulation ends here"),
        );
        Status::Discard
    }

    /// Integrates over [t, t_end] with inputs held; stops at a crossing into invalidity.
    /// Allocates nothing unless it logs or the model reports a validity message.
    ///
    /// Per internal step it evaluates the model only inside the integrator (six stages, or seven
    /// when the first cannot be reused): the values at the step's end, for the event indicators
    /// and the validity check, are those of the last stage, which is evaluated there.
    fn integrate_step(&mut self, t_start: f64, t_end: f64) -> Status {
        const FN: &str = "fmi2DoStep";
        let nz = M::INFO.number_of_event_indicators;
        // `values` evaluated at t_start (`time`): without a set since the last step, they are
        // already what that step ended with.
        self.ensure_evaluated();
        let unchanged = std::mem::replace(&mut self.unchanged_since_step, false);
        // Disjoint borrows: the right-hand side reads `values` and writes `rhs_work` while the
        // integrator is borrowed mutably and its dense output is read.
        let Instance {
            common,
            values,
            solver,
            state_vrs,
            derivative_vrs,
            warning_active,
            scratch,
            ..
        } = self;
        let Scratch {
            work,
            rhs_work,
            y,
            y_probe,
            z_prev,
            z_new,
            z_probe,
        } = scratch;
        // Lengths known at compile time: the loops over states unroll.
        let (values, state_vrs, derivative_vrs) =
            (&*values, &state_vrs[..Self::N], &derivative_vrs[..Self::N]);
        let y = &mut y[..Self::N];
        StateLayout::<M>::get_states(values, state_vrs, y);
        let mut t = t_start;
        // Where the step ends early: the time and the model's message; the values are in `work`.
        let mut stop: Option<(f64, String)> = None;
        // Unchanged since the last step, `values` are the ones its last internal step ended
        // with: `z_prev` already holds their event indicators and their validity was checked
        // (valid, or the warning logged), so neither needs doing again.
        if !unchanged {
            M::event_indicators(values, z_prev);
            // Validity at the start (e.g. an initial state outside the region).
            stop = check_validity::<M>(common, warning_active, FN, values, t).map(|m| (t, m));
            if stop.is_some() {
                work.copy_from_slice(values);
            }
        }
        // Inputs and parameters are held over the step; `Model::evaluate` computes every
        // derivative and calculated variable from time, states, inputs and parameters alone, so
        // the right-hand side only has to overwrite the states. Unchanged since the last step,
        // `rhs_work` already holds these inputs and parameters.
        if !unchanged {
            rhs_work.copy_from_slice(values);
            // `values` are evaluated at (t, y) with these inputs (`ensure_evaluated`): their
            // derivatives are the integrator's first stage, which it need not evaluate again.
            solver.set_first_stage(
                t,
                y,
                StateLayout::<M>::derivatives(values, derivative_vrs, y_probe),
            );
        }
        // Where the values at the end of the last internal step are: None without a step (t_end
        // = t_start in floating point), Some(true) in `rhs_work`, Some(false) in `work`.
        let mut end_in_rhs: Option<bool> = None;
        while stop.is_none() && t < t_end {
            let step: &DenseStep = {
                let mut rhs = |tau: f64, x: &[f64], dx: &mut [f64]| {
                    StateLayout::<M>::rhs(rhs_work, state_vrs, derivative_vrs, tau, x, dx)
                };
                // A length known at compile time: the integrator's loops unroll for it.
                match solver.step(&mut rhs, t, y, t_end) {
                    Ok(s) => s,
                    Err(e) => {
                        common.state = State::Error;
                        return common.error(FN, &format!("the integrator failed: {e}"));
                    }
                }
            };
            // All values at (t1, y1). The last stage evaluated the model at (t_last_stage, y1)
            // in `rhs_work`, so when that is t1 they are already there (the probes below use
            // `work` and leave them); otherwise they are evaluated into `work`.
            let in_rhs = step.t_last_stage.to_bits() == step.t1.to_bits();
            end_in_rhs = Some(in_rhs);
            if !in_rhs {
                fill::<M>(values, state_vrs, work, step.t1, &step.y1);
            }
            M::event_indicators(if in_rhs { rhs_work } else { work }, z_new);
            // Earliest zero crossing of any event indicator in this step, located on the dense
            // output to 1e-12 s.
            let mut first: Option<f64> = None;
            // Whether the values at (t1, y1) are in `rhs_work` or in `work` (until a probe
            // overwrites it).
            let mut end_kept = true;
            for j in 0..nz {
                if solver::crossed(z_prev[j], z_new[j]) {
                    end_kept = in_rhs;
                    let (_, b) = solver::locate_crossing(
                        |tau| {
                            step.interpolate(tau, y_probe);
                            indicators::<M>(values, state_vrs, work, tau, y_probe, z_probe);
                            z_probe[j]
                        },
                        step.t0,
                        z_prev[j],
                        step.t1,
                        z_new[j],
                        1e-12,
                    );
                    first = Some(first.map_or(b, |f: f64| f.min(b)));
                }
            }
            if let Some(tc) = first {
                step.interpolate(tc, y_probe);
                fill::<M>(values, state_vrs, work, tc, y_probe);
                if common.may_log(Status::Ok) {
                    common.log(
                        Status::Ok,
                        FN,
                        &format!("event indicator zero crossing at t = {tc} s"),
                    );
                }
                if let Some(message) = check_validity::<M>(common, warning_active, FN, work, tc) {
                    stop = Some((tc, message));
                    break;
                }
            }
            if !end_kept {
                fill::<M>(values, state_vrs, work, step.t1, &step.y1);
            }
            let end: &[f64] = if in_rhs { rhs_work } else { work };
            if let Some(message) = check_validity::<M>(common, warning_active, FN, end, step.t1) {
                // Left the region without an indicator crossing: bisect on the validity itself.
                let (_, b) = solver::locate_change(
                    |tau| {
                        step.interpolate(tau, y_probe);
                        fill::<M>(values, state_vrs, work, tau, y_probe);
                        matches!(M::validity(work), Validity::Invalid(_))
                    },
                    step.t0,
                    step.t1,
                    1e-12,
                );
                step.interpolate(b, y_probe);
                fill::<M>(values, state_vrs, work, b, y_probe);
                let message = match M::validity(work) {
                    Validity::Invalid(m) => m,
                    _ => message,
                };
                stop = Some((b, message));
                break;
            }
            std::mem::swap(z_prev, z_new);
            y.copy_from_slice(&step.y1[..Self::N]);
            t = step.t1;
        }
        if let Some((t_stop, message)) = stop {
            return self.stop_at(t_stop, &message);
        }
        // The end values are `values` with the states at t_end, evaluated at t_end (the last
        // step lands exactly on t_end): what evaluating `values` with the new states would
        // give, without a further evaluation. A swap, not a copy: the buffer `values` came from
        // is scratch, rewritten before it is read, and has the same inputs and parameters, as
        // `rhs_work` must. Without a step `values` are already evaluated there.
        match end_in_rhs {
            Some(true) => std::mem::swap(&mut self.values, &mut self.scratch.rhs_work),
            Some(false) => std::mem::swap(&mut self.values, &mut self.scratch.work),
            None => {}
        }
        // Time is the master's t + h, never a running sum of internal steps.
        self.time = t_end;
        self.last_successful_time = t_end;
        self.dirty = false;
        // The integrator's last stage is the right-hand side at (t_end, states) with these
        // inputs, unless a set comes in between (`values_changed`).
        self.unchanged_since_step = true;
        Status::Ok
    }

    fn reset_values(&mut self) {
        let start = M::INFO.default_experiment.start_time;
        self.values = start_values(M::INFO.variables);
        self.time = start;
        self.start_time = start;
        self.stop_time = None;
        self.tolerance = Self::default_tolerance();
        self.solver = DormandPrince::new(self.tolerance, &self.nominals);
        self.values_changed();
        self.terminated = false;
        self.last_successful_time = start;
        self.warning_active = false;
    }
}

fn check_len(function: &str, what: &str, got: usize, expected: usize) -> Result<(), String> {
    if got == expected {
        Ok(())
    } else {
        Err(format!(
            "{function}: {what} = {got}, but the model has {expected}"
        ))
    }
}

impl<M: Model> Component for Instance<M> {
    fn common(&self) -> &Common {
        &self.common
    }
    fn common_mut(&mut self) -> &mut Common {
        &mut self.common
    }
    fn model_identifier(&self) -> &'static str {
        M::INFO.model_identifier
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status {
        const FN: &str = "fmi2SetupExperiment";
        if !start_time.is_finite() {
            return self
                .common
                .error(FN, &format!("startTime = {start_time} is not finite"));
        }
        if let Some(tol) = tolerance
            && !(tol > 0.0 && tol.is_finite())
        {
            return self.common.error(
                FN,
                &format!("tolerance = {tol} must be positive and finite"),
            );
        }
        if let Some(stop) = stop_time
            && !(stop.is_finite() && stop >= start_time)
        {
            return self.common.error(
                FN,
                &format!("stopTime = {stop} must be finite and >= startTime = {start_time}"),
            );
        }
        self.tolerance = tolerance.unwrap_or_else(Self::default_tolerance);
        self.solver = DormandPrince::new(self.tolerance, &self.nominals);
        self.start_time = start_time;
        self.time = start_time;
        self.last_successful_time = start_time;
        self.stop_time = stop_time;
        self.values_changed();
        Status::Ok
    }

    fn enter_initialization_mode(&mut self) -> Status {
        self.common.state = State::InitializationMode;
        self.values_changed();
        Status::Ok
    }

    fn exit_initialization_mode(&mut self) -> Status {
        const FN: &str = "fmi2ExitInitializationMode";
        // Parameters and start values are checked here, once all of them are set.
        if let Err(e) = M::check_parameters(&self.values) {
            return self.common.error(FN, &e.to_string());
        }
        self.ensure_evaluated();
        if let Some(message) = check_validity::<M>(
            &self.common,
            &mut self.warning_active,
            FN,
            &self.values,
            self.time,
        ) {
            self.common.log(
                Status::Warning,
                FN,
                &format!("the initial values lie outside the validity region: {message}"),
            );
        }
        self.common.state = match self.common.interface {
            Interface::ModelExchange => State::EventMode,
            Interface::CoSimulation => State::StepComplete,
        };
        Status::Ok
    }

    fn terminate(&mut self) -> Status {
        self.common.state = State::Terminated;
        Status::Ok
    }

    fn reset(&mut self) -> Status {
        self.reset_values();
        self.common.state = State::Instantiated;
        Status::Ok
    }

    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Status {
        if let Err(e) = self.check_vrs(vr) {
            return self.common.error("fmi2GetReal", &e);
        }
        self.ensure_evaluated();
        for (out, &r) in values.iter_mut().zip(vr) {
            *out = self.values[r as usize];
        }
        Status::Ok
    }

    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Status {
        const FN: &str = "fmi2SetReal";
        // Validate everything first: a refused call changes nothing.
        let mut tunable_changed = false;
        for (&r, &value) in vr.iter().zip(values) {
            let var = match self.variable(r) {
                Ok(v) => v,
                Err(e) => return self.common.error(FN, &e),
            };
            if let Err(e) = self.settable(var) {
                return self.common.error(FN, &e);
            }
            if !value.is_finite() {
                return self.common.error(
                    FN,
                    &format!(
                        "{} = {value} is not allowed: the value must be finite",
                        var.name
                    ),
                );
            }
            tunable_changed |= var.causality == Causality::Parameter;
        }
        if tunable_changed && self.initialized() {
            // A tunable parameter changed after initialization: check before accepting it.
            let mut trial = self.values.clone();
            for (&r, &value) in vr.iter().zip(values) {
                trial[r as usize] = value;
            }
            if let Err(e) = M::check_parameters(&trial) {
                return self.common.error(FN, &e.to_string());
            }
        }
        // A value set to what it already is (bit for bit) changes nothing: a master that sets
        // every input before every step keeps what the last step left when the input holds.
        let mut changed = false;
        for (&r, &value) in vr.iter().zip(values) {
            let slot = &mut self.values[r as usize];
            changed |= slot.to_bits() != value.to_bits();
            *slot = value;
        }
        if changed {
            self.values_changed();
        }
        Status::Ok
    }

    fn no_variables_of_type(&mut self, function: &str, type_name: &str, vr: &[u32]) -> Status {
        match vr.first() {
            None => Status::Ok,
            Some(r) => self.common.error(
                function,
                &format!(
                    "unknown value reference {r}: {} has no {type_name} variables",
                    M::INFO.model_identifier
                ),
            ),
        }
    }

    fn directional_derivative(
        &mut self,
        unknown: &[u32],
        known: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status {
        const FN: &str = "fmi2GetDirectionalDerivative";
        if let Err(e) = self.check_vrs(unknown).and_then(|_| self.check_vrs(known)) {
            return self.common.error(FN, &e);
        }
        let mut v: Vec<Dual> = self.values.iter().map(|&x| Dual::constant(x)).collect();
        for (&r, &dv) in known.iter().zip(dv_known) {
            v[r as usize].du += dv;
        }
        M::evaluate(self.time, &mut v);
        for (out, &r) in dv_unknown.iter_mut().zip(unknown) {
            *out = v[r as usize].du;
        }
        Status::Ok
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            model_identifier: M::INFO.model_identifier.to_string(),
            guid: self.guid.to_string(),
            interface: self.common.interface,
            state: self.common.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            tolerance: self.tolerance,
            h_next: self.solver.h_next,
            terminated: self.terminated,
            last_successful_time: self.last_successful_time,
            warning_active: self.warning_active,
            values: self.values.clone(),
        }
    }

    fn restore(&mut self, s: &Snapshot) -> Status {
        const FN: &str = "fmi2SetFMUstate";
        if s.model_identifier != M::INFO.model_identifier || s.guid != self.guid {
            return self.common.error(
                FN,
                &format!(
                    "the FMU state belongs to {} (guid {}), not to {} (guid {})",
                    s.model_identifier,
                    s.guid,
                    M::INFO.model_identifier,
                    self.guid
                ),
            );
        }
        if s.interface != self.common.interface || s.values.len() != self.values.len() {
            return self.common.error(
                FN,
                &format!(
                    "the FMU state was taken from a {} instance with {} values; this is a {} instance with {}",
                    s.interface.name(),
                    s.values.len(),
                    self.common.interface.name(),
                    self.values.len()
                ),
            );
        }
        self.values.copy_from_slice(&s.values);
        self.time = s.time;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.tolerance = s.tolerance;
        self.solver = DormandPrince::new(s.tolerance, &self.nominals);
        self.solver.h_next = s.h_next;
        self.terminated = s.terminated;
        self.last_successful_time = s.last_successful_time;
        self.warning_active = s.warning_active;
        self.common.state = s.state;
        self.values_changed();
        Status::Ok
    }

    fn serialize(&self, snapshot: &Snapshot) -> Vec<u8> {
        snapshot.to_bytes()
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String> {
        let s = Snapshot::from_bytes(bytes)?;
        if s.model_identifier != M::INFO.model_identifier || s.guid != self.guid {
            return Err(format!(
                "the serialized FMU state belongs to {} (guid {}), not to {} (guid {})",
                s.model_identifier,
                s.guid,
                M::INFO.model_identifier,
                self.guid
            ));
        }
        if s.values.len() != self.values.len() {
            return Err(format!(
                "the serialized FMU state holds {} values; {} has {}",
                s.values.len(),
                M::INFO.model_identifier,
                self.values.len()
            ));
        }
        Ok(s)
    }

    fn number_of_states(&self) -> usize {
        self.state_vrs.len()
    }

    fn number_of_event_indicators(&self) -> usize {
        M::INFO.number_of_event_indicators
    }

    fn enter_event_mode(&mut self) -> Status {
        self.common.state = State::EventMode;
        Status::Ok
    }

    fn new_discrete_states(&mut self) -> (Status, DiscreteUpdate) {
        const FN: &str = "fmi2NewDiscreteStates";
        self.ensure_evaluated();
        let mut update = DiscreteUpdate::default();
        if let Some(message) = check_validity::<M>(
            &self.common,
            &mut self.warning_active,
            FN,
            &self.values,
            self.time,
        ) {
            // A validity region left ends the simulation at this event (the crossing).
            update.terminate_simulation = true;
            self.terminated = true;
            self.common.log(
                Status::Warning,
                FN,
                &format!(
                    "the model left its validity region at t = {} s: {message}; terminateSimulation = fmi2True",
                    self.time
                ),
            );
        }
        (Status::Ok, update)
    }

    fn enter_continuous_time_mode(&mut self) -> Status {
        self.common.state = State::ContinuousTimeMode;
        Status::Ok
    }

    fn completed_integrator_step(&mut self) -> (Status, StepCompletion) {
        const FN: &str = "fmi2CompletedIntegratorStep";
        self.ensure_evaluated();
        let mut completion = StepCompletion::default();
        if check_validity::<M>(
            &self.common,
            &mut self.warning_active,
            FN,
            &self.values,
            self.time,
        )
        .is_some()
        {
            // Let the event iteration (fmi2NewDiscreteStates) report the termination.
            completion.enter_event_mode = true;
        }
        (Status::Ok, completion)
    }

    fn set_time(&mut self, time: f64) -> Status {
        if !time.is_finite() {
            return self
                .common
                .error("fmi2SetTime", &format!("time = {time} is not finite"));
        }
        self.time = time;
        self.values_changed();
        Status::Ok
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Status {
        const FN: &str = "fmi2SetContinuousStates";
        if let Err(e) = check_len(FN, "nx", x.len(), self.state_vrs.len()) {
            return self.common.error(FN, &e);
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = M::INFO.variables[self.state_vrs[i] as usize].name;
            return self
                .common
                .error(FN, &format!("x[{i}] ({name}) = {} is not finite", x[i]));
        }
        for (&vr, &value) in self.state_vrs.iter().zip(x) {
            self.values[vr as usize] = value;
        }
        self.values_changed();
        Status::Ok
    }

    fn get_derivatives(&mut self, dx: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetDerivatives";
        if let Err(e) = check_len(FN, "nx", dx.len(), self.derivative_vrs.len()) {
            return self.common.error(FN, &e);
        }
        self.ensure_evaluated();
        for (out, &vr) in dx.iter_mut().zip(&self.derivative_vrs) {
            *out = self.values[vr as usize];
        }
        Status::Ok
    }

    fn get_event_indicators(&mut self, z: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetEventIndicators";
        if let Err(e) = check_len(FN, "ni", z.len(), M::INFO.number_of_event_indicators) {
            return self.common.error(FN, &e);
        }
        self.ensure_evaluated();
        M::event_indicators(&self.values, z);
        Status::Ok
    }

    fn get_continuous_states(&mut self, x: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetContinuousStates";
        if let Err(e) = check_len(FN, "nx", x.len(), self.state_vrs.len()) {
            return self.common.error(FN, &e);
        }
        for (out, &vr) in x.iter_mut().zip(&self.state_vrs) {
            *out = self.values[vr as usize];
        }
        Status::Ok
    }

    fn get_nominals(&mut self, x: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetNominalsOfContinuousStates";
        if let Err(e) = check_len(FN, "nx", x.len(), self.state_vrs.len()) {
            return self.common.error(FN, &e);
        }
        x.copy_from_slice(&self.nominals);
        Status::Ok
    }

    fn do_step(&mut self, t: f64, h: f64) -> Status {
        const FN: &str = "fmi2DoStep";
        if !(h > 0.0 && h.is_finite()) {
            return self.common.error(
                FN,
                &format!("communicationStepSize = {h} must be positive and finite"),
            );
        }
        if !t.is_finite() {
            return self.common.error(
                FN,
                &format!("currentCommunicationPoint = {t} is not finite"),
            );
        }
        // The master's communication point must be where the last step ended (section 4.2.2).
        let slack = 1e-9 * self.time.abs().max(h).max(1.0);
        if (t - self.time).abs() > slack {
            return self.common.error(
                FN,
                &format!(
                    "currentCommunicationPoint = {t} s does not match the time of the FMU, {} s",
                    self.time
                ),
            );
        }
        let t_end = t + h;
        if let Some(stop) = self.stop_time
            && t_end > stop + 1e-9 * stop.abs().max(1.0)
        {
            return self.common.error(
                FN,
                &format!("the step to t = {t_end} s goes past the stop time {stop} s set in fmi2SetupExperiment"),
            );
        }
        if t.to_bits() != self.time.to_bits() {
            // Within the slack but not the FMU's time: what was evaluated at the FMU's time no
            // longer holds for a model that depends on time.
            self.time = t;
            self.values_changed();
        }
        self.integrate_step(t, t_end)
    }

    fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    fn terminated(&self) -> bool {
        self.terminated
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{CartPendulum, MassSpringDamper};

    /// An initialized CoSimulation instance of `M`, without a logger.
    fn co_simulation<M: Model>() -> Instance<M> {
        let common = Common {
            interface: Interface::CoSimulation,
            state: State::Instantiated,
            logger: Logger::new(None, std::ptr::null_mut(), "test", false),
        };
        let mut inst = Instance::<M>::new(common, "test-guid");
        assert_eq!(inst.setup_experiment(Some(1e-6), 0.0, None), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        inst
    }

    fn vr_of<M: Model>(name: &str) -> u32 {
        M::INFO
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("{} has no {name}", M::INFO.model_identifier))
            .vr
    }

    /// What fmi2DoStep keeps from one step for the next (the right-hand side at the end point,
    /// the values it left) is used only while nothing was set in between: the same sequence of
    /// sets, gets and steps gives bit for bit the same values as an instance restored from its
    /// own FMU state after every step (a fresh integrator, nothing kept). The input holds for a
    /// few steps at a time, set again to the same value in between, and one communication
    /// point is off the FMU's time by less than the allowed slack.
    fn reuse_across_steps_is_exact<M: Model>(input: &str, amplitude: f64) {
        let mut kept = co_simulation::<M>();
        let mut fresh = co_simulation::<M>();
        let u_vr = [vr_of::<M>(input)];
        let all: Vec<u32> = (0..M::INFO.variables.len() as u32).collect();
        let (mut a, mut b) = (vec![0.0; all.len()], vec![0.0; all.len()]);
        let h = 1e-3;
        let mut changes = 0;
        let mut u_last = f64::NAN;
        for i in 0..400 {
            // Communication points t_i = i h, steps t_(i+1) - t_i (as the runner computes them):
            // each step ends exactly where the next one starts.
            let mut t = i as f64 * h;
            if i == 250 {
                t += 1e-13; // within the slack of fmi2DoStep
            }
            let step = (i + 1) as f64 * h - t;
            // Piecewise constant input: changes every 7 steps, set before every step.
            let u = amplitude * (1.0 + ((i / 7) as f64).sin());
            changes += usize::from(u.to_bits() != u_last.to_bits());
            u_last = u;
            for inst in [&mut kept, &mut fresh] {
                assert_eq!(inst.set_real(&u_vr, &[u]), Status::Ok);
                if i % 5 == 0 {
                    // A get between the set and the step evaluates, but the set still counts.
                    let mut out = [0.0];
                    assert_eq!(inst.get_real(&u_vr, &mut out), Status::Ok);
                }
                assert_eq!(inst.do_step(t, step), Status::Ok, "step {i}");
            }
            let snapshot = fresh.snapshot();
            assert_eq!(fresh.restore(&snapshot), Status::Ok);
            assert_eq!(kept.get_real(&all, &mut a), Status::Ok);
            assert_eq!(fresh.get_real(&all, &mut b), Status::Ok);
            for (j, (x, y)) in a.iter().zip(&b).enumerate() {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "{} step {i}: {} = {x} kept, {y} fresh",
                    M::INFO.model_identifier,
                    M::INFO.variables[j].name
                );
            }
        }
        // The integrator never evaluates the first stage itself: it is the previous step's
        // last one, or (after a change) the derivatives of the values evaluated at the start.
        // Every trial step evaluates six stages, plus one evaluation for the starting step
        // size; nothing else.
        let s = kept.solver.stats;
        assert!(changes > 50, "{changes} input changes");
        assert_eq!(
            s.evaluations,
            6 * (s.accepted + s.rejected) + 1,
            "{} {s:?}",
            M::INFO.model_identifier
        );
        let s = fresh.solver.stats; // since the last restore: one step
        assert_eq!(s.evaluations, 6 * (s.accepted + s.rejected), "{s:?}");
    }

    #[test]
    fn mass_spring_damper_reuse_across_steps_is_exact() {
        reuse_across_steps_is_exact::<MassSpringDamper>("f", 1.0);
    }

    #[test]
    fn cart_pendulum_reuse_across_steps_is_exact() {
        reuse_across_steps_is_exact::<CartPendulum>("f", 0.5);
    }

    #[test]
    fn consecutive_states_are_recognised_and_others_are_not() {
        assert_eq!(
            consecutive_states(MassSpringDamper::INFO.variables),
            (Some(1), Some(4))
        );
        assert_eq!(
            consecutive_states(CartPendulum::INFO.variables),
            (Some(1), Some(6))
        );
        // der(z) and der(v) pointing at v and z: the states (in derivative order) are 2, 1.
        let mut vars = MassSpringDamper::INFO.variables.to_vec();
        vars[4].derivative_of = Some(2);
        vars[5].derivative_of = Some(1);
        assert_eq!(consecutive_states(&vars), (None, Some(4)));
        assert_eq!(number_of_states(&vars), 2);
    }

    #[test]
    fn a_reset_instance_steps_as_a_new_one() {
        // fmi2Reset drops what the last step kept: after a reset and a new initialization the
        // steps are those of a new instance, bit for bit.
        let mut reset = co_simulation::<CartPendulum>();
        let f_vr = [vr_of::<CartPendulum>("f")];
        for i in 0..30 {
            assert_eq!(reset.set_real(&f_vr, &[0.3]), Status::Ok);
            assert_eq!(reset.do_step(i as f64 * 1e-2, 1e-2), Status::Ok);
        }
        assert_eq!(reset.reset(), Status::Ok);
        assert_eq!(reset.setup_experiment(Some(1e-6), 0.0, None), Status::Ok);
        assert_eq!(reset.enter_initialization_mode(), Status::Ok);
        assert_eq!(reset.exit_initialization_mode(), Status::Ok);
        let mut new = co_simulation::<CartPendulum>();
        let all: Vec<u32> = (0..CartPendulum::INFO.variables.len() as u32).collect();
        let (mut a, mut b) = (vec![0.0; all.len()], vec![0.0; all.len()]);
        for i in 0..30 {
            for inst in [&mut reset, &mut new] {
                assert_eq!(inst.do_step(i as f64 * 1e-2, 1e-2), Status::Ok);
            }
            assert_eq!(reset.get_real(&all, &mut a), Status::Ok);
            assert_eq!(new.get_real(&all, &mut b), Status::Ok);
            let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "step {i}: {a:?} after reset, {b:?} new");
        }
    }
}
