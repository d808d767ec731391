//! The co-simulation step of one model: what `fmi2DoStep` does between the master's calls, with
//! no FMI around it (no logger, no state machine, no pointers). The FMU's CoSimulation instance
//! ([`crate::abi::instance`]) holds one [`Stepper`] and maps its [`StepOutcome`] to a status and
//! log messages; the benchmark's in-process limit (`bench/src/main.rs`) drives the same
//! `Stepper` directly, so the limit is the FMU minus the FFI by construction.
//!
//! A step integrates the model over `[t, t + h]` with inputs and parameters held (Dormand-Prince
//! 5(4), the `dopri5` kernel), checks the event indicators after every internal step, locates a
//! sign change on the dense output, and ends the run where the model leaves its validity region
//! (the indicator's root, or the bisected point where the validity check fails).
//!
//! The step allocates nothing unless a validity message is formed (see [`Stepper::notes`]).
#![forbid(unsafe_code)]

use crate::model::{Model, Validity, Var};
use dopri5::{DenseStep, DormandPrince, RhsError, StepError};
use model_description::Initial;
use std::convert::Infallible;
use std::marker::PhantomData;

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

/// The start values of all variables (0 where there is none), indexed by value reference.
pub fn start_values(variables: &[Var]) -> Vec<f64> {
    variables.iter().map(|v| v.start.unwrap_or(0.0)).collect()
}

/// The nominal values of the continuous states (1 where none is declared), in state order.
pub fn state_nominals(variables: &[Var], state_vrs: &[u32]) -> Vec<f64> {
    state_vrs
        .iter()
        .map(|&vr| variables[vr as usize].nominal.unwrap_or(1.0))
        .collect()
}

/// Why the integrator gave up (the model's right-hand side cannot fail).
pub type SolverError = StepError<Infallible>;

/// How a communication step ended.
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    /// The step reached `t + h`.
    Completed,
    /// The model left its validity region at `t` (inside the step): the values are those at
    /// `t` and the simulation must end there (FMI: fmi2Discard, then fmi2Terminated).
    LeftValidity { t: f64, message: String },
    /// The integrator gave up; the values are those at the start of the step.
    Failed(SolverError),
}

/// Something a step found that the caller may want to tell (the FMU logs these).
#[derive(Debug, Clone, PartialEq)]
pub enum Note {
    /// The model entered the region where an approximation is stretched (once per excursion).
    Warning { t: f64, message: String },
    /// An event indicator crossed zero at `t` (recorded only with [`Stepper::note_crossings`]).
    Crossing { t: f64 },
}

/// Work buffers of a step, sized once so that a step allocates nothing.
struct Scratch {
    /// All values at a trial point (indicators, validity, the stop point).
    work: Vec<f64>,
    /// All values inside the right-hand side.
    rhs_work: Vec<f64>,
    /// The continuous states at the start of the current internal step.
    y: Vec<f64>,
    /// The states interpolated on the dense output.
    y_probe: Vec<f64>,
    /// Event indicators at the start and end of the current internal step, at a probe, and
    /// at the ends of the bracket while a crossing is located.
    z_prev: Vec<f64>,
    z_new: Vec<f64>,
    z_probe: Vec<f64>,
    z_a: Vec<f64>,
    z_b: Vec<f64>,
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
            z_a: vec![0.0; n_indicators],
            z_b: vec![0.0; n_indicators],
        }
    }
}

/// The validity of `values`: a warning becomes a note once per excursion; returns the message
/// if invalid. A free function over the fields it touches, so that the step can call it while
/// the integrator's dense output is borrowed.
fn check_validity<M: Model>(
    warning_active: &mut bool,
    notes: &mut Vec<Note>,
    values: &[f64],
    t: f64,
) -> Option<String> {
    match M::validity(values) {
        Validity::Valid => {
            *warning_active = false;
            None
        }
        Validity::Warning(message) => {
            if !*warning_active {
                *warning_active = true;
                notes.push(Note::Warning { t, message });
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

/// One model's values, time and integrator, and the communication step over them.
pub struct Stepper<M: Model> {
    /// All Real values, indexed by value reference; evaluated at `time` unless `dirty`.
    values: Vec<f64>,
    time: f64,
    /// Derivatives and calculated variables are stale (a set happened since the last evaluate).
    dirty: bool,
    /// Nothing was set since the last step ended normally (see [`Stepper::values_changed`]):
    /// `values` are the ones it left at `time`, `scratch.rhs_work` holds the same inputs and
    /// parameters, and the integrator's last stage is the right-hand side at the current
    /// states, so the next step may start from them (first same as last).
    unchanged_since_step: bool,
    solver: DormandPrince,
    state_vrs: Vec<u32>,
    derivative_vrs: Vec<u32>,
    /// Per value reference: whether `Model::evaluate` computes it (initial = "calculated": the
    /// derivatives and calculated variables); the others hold what was set.
    calculated: Vec<bool>,
    nominals: Vec<f64>,
    /// A `Validity::Warning` was noted and the values have not come back to `Valid` since.
    warning_active: bool,
    /// What the last calls found, for the caller to take ([`Stepper::take_notes`]).
    notes: Vec<Note>,
    /// Whether event-indicator crossings are noted (the FMU does so only with debug logging).
    pub note_crossings: bool,
    scratch: Scratch,
    _model: PhantomData<M>,
}

impl<M: Model> Stepper<M> {
    /// The number of continuous states.
    const N: usize = StateLayout::<M>::N;

    /// A stepper at the model's start values and default start time, with relative tolerance
    /// `tolerance` (absolute: `tolerance` times each state's nominal).
    pub fn new(tolerance: f64) -> Stepper<M> {
        let info = M::INFO;
        let (state_vrs, derivative_vrs) = states_and_derivatives(info.variables);
        let nominals = state_nominals(info.variables, &state_vrs);
        let scratch = Scratch::new(
            info.variables.len(),
            state_vrs.len(),
            info.number_of_event_indicators,
        );
        Stepper {
            values: start_values(info.variables),
            time: info.default_experiment.start_time,
            dirty: true,
            unchanged_since_step: false,
            solver: DormandPrince::new(tolerance, &nominals),
            state_vrs,
            derivative_vrs,
            calculated: info
                .variables
                .iter()
                .map(|v| v.effective_initial() == Some(Initial::Calculated))
                .collect(),
            nominals,
            warning_active: false,
            notes: Vec::new(),
            note_crossings: false,
            scratch,
            _model: PhantomData,
        }
    }

    /// All values, as last set or computed (call [`Stepper::evaluated`] for current ones).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// All values, evaluated at the current time and states.
    pub fn evaluated(&mut self) -> &[f64] {
        if self.dirty {
            M::evaluate(self.time, &mut self.values);
            self.dirty = false;
        }
        &self.values
    }

    /// All values, evaluated first only if one of `vrs` (value references of the model) is
    /// computed by the model and stale: reading states, inputs and parameters evaluates nothing.
    pub fn evaluated_for(&mut self, vrs: &[u32]) -> &[f64] {
        if self.dirty && vrs.iter().any(|&vr| self.calculated[vr as usize]) {
            return self.evaluated();
        }
        &self.values
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn state_vrs(&self) -> &[u32] {
        &self.state_vrs
    }

    pub fn derivative_vrs(&self) -> &[u32] {
        &self.derivative_vrs
    }

    pub fn nominals(&self) -> &[f64] {
        &self.nominals
    }

    /// The integrator (its proposed next step and its counters).
    pub fn solver(&self) -> &DormandPrince {
        &self.solver
    }

    pub fn warning_active(&self) -> bool {
        self.warning_active
    }

    /// What the calls since the last `take_notes` found, oldest first.
    pub fn take_notes(&mut self) -> std::vec::Drain<'_, Note> {
        self.notes.drain(..)
    }

    /// Every change of the values, the time or the integrator goes through here: the
    /// derivatives and calculated variables are stale, and what the last step kept (the
    /// right-hand side at its end point) no longer holds.
    pub fn values_changed(&mut self) {
        self.dirty = true;
        self.unchanged_since_step = false;
        self.solver.rhs_changed();
    }

    /// Sets one value; a value set to what it already is (bit for bit) changes nothing, so that
    /// a master that sets every input before every step keeps what the last step left.
    pub fn set(&mut self, vr: usize, value: f64) {
        let slot = &mut self.values[vr];
        if slot.to_bits() != value.to_bits() {
            *slot = value;
            self.values_changed();
        }
    }

    pub fn set_time(&mut self, time: f64) {
        self.time = time;
        self.values_changed();
    }

    /// Sets the continuous states (in the order of their derivatives).
    pub fn set_states(&mut self, x: &[f64]) {
        for (&vr, &value) in self.state_vrs.iter().zip(x) {
            self.values[vr as usize] = value;
        }
        self.values_changed();
    }

    /// Starts over from `values` at `time` with a new integrator of `tolerance` (reset, a new
    /// experiment, a restored FMU state): nothing of earlier steps is kept but `h_next`.
    pub fn restart(
        &mut self,
        values: Option<&[f64]>,
        time: f64,
        tolerance: f64,
        h_next: Option<f64>,
        warning_active: bool,
    ) {
        if let Some(values) = values {
            self.values.copy_from_slice(values);
        }
        self.time = time;
        self.solver = DormandPrince::new(tolerance, &self.nominals);
        self.solver.h_next = h_next;
        self.warning_active = warning_active;
        self.values_changed();
    }

    /// The validity of the current values (evaluated first): `Some(message)` if invalid; a
    /// warning becomes a [`Note`].
    pub fn check_validity(&mut self) -> Option<String> {
        let t = self.time;
        self.evaluated();
        check_validity::<M>(&mut self.warning_active, &mut self.notes, &self.values, t)
    }

    /// One communication step from `t` over `h` (both checked by the caller: `h > 0`, `t` the
    /// current time up to the caller's slack). The time afterwards is exactly `t + h` (never a
    /// running sum of internal steps), or where the model left its validity region.
    pub fn do_step(&mut self, t: f64, h: f64) -> StepOutcome {
        if t.to_bits() != self.time.to_bits() {
            // Not the stepper's time: what was evaluated there no longer holds for a model that
            // depends on time.
            self.set_time(t);
        }
        let t_end = t + h;
        match self.integrate(t, t_end) {
            Ok(None) => StepOutcome::Completed,
            Ok(Some((t_stop, message))) => {
                // The values at the stop point are in `scratch.work`.
                self.values.copy_from_slice(&self.scratch.work);
                self.dirty = false;
                self.time = t_stop;
                StepOutcome::LeftValidity { t: t_stop, message }
            }
            Err(e) => StepOutcome::Failed(e),
        }
    }

    /// Integrates over [t, t_end] with inputs held; stops at a crossing into invalidity
    /// (`Some((t, message))`, the values there in `scratch.work`).
    ///
    /// Per internal step it evaluates the model only inside the integrator (six stages, or seven
    /// when the first cannot be reused): the values at the step's end, for the event indicators
    /// and the validity check, are those of the last stage, which is evaluated there.
    fn integrate(
        &mut self,
        t_start: f64,
        t_end: f64,
    ) -> Result<Option<(f64, String)>, SolverError> {
        // `values` evaluated at t_start (`time`): without a set since the last step, they are
        // already what that step ended with.
        self.evaluated();
        let unchanged = std::mem::replace(&mut self.unchanged_since_step, false);
        let note_crossings = self.note_crossings;
        // Disjoint borrows: the right-hand side reads `values` and writes `rhs_work` while the
        // integrator is borrowed mutably and its dense output is read.
        let Stepper {
            values,
            solver,
            state_vrs,
            derivative_vrs,
            warning_active,
            notes,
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
            z_a,
            z_b,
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
        // (valid, or the warning noted), so neither needs doing again.
        if !unchanged {
            M::event_indicators(values, z_prev);
            // Validity at the start (e.g. an initial state outside the region).
            stop = check_validity::<M>(warning_active, notes, values, t).map(|m| (t, m));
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
            // `values` are evaluated at (t, y) with these inputs: their derivatives are the
            // integrator's first stage, which it need not evaluate again.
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
                    StateLayout::<M>::rhs(rhs_work, state_vrs, derivative_vrs, tau, x, dx);
                    Ok::<(), RhsError<Infallible>>(())
                };
                // A length known at compile time: the integrator's loops unroll for it.
                solver.step(&mut rhs, t, y, t_end)?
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
            if z_prev
                .iter()
                .zip(z_new.iter())
                .any(|(&a, &b)| dopri5::crossed(a, b))
            {
                end_kept = in_rhs;
                z_a.copy_from_slice(z_prev);
                z_b.copy_from_slice(z_new);
                let located = dopri5::locate_first_crossing(
                    |tau, z: &mut [f64]| {
                        step.interpolate(tau, y_probe);
                        indicators::<M>(values, state_vrs, work, tau, y_probe, z);
                        Ok::<(), Infallible>(())
                    },
                    step.t0,
                    z_a,
                    step.t1,
                    z_b,
                    z_probe,
                    |_| 1e-12,
                    400,
                );
                let Ok((_, b)) = located;
                first = Some(b);
            }
            if let Some(tc) = first {
                step.interpolate(tc, y_probe);
                fill::<M>(values, state_vrs, work, tc, y_probe);
                if note_crossings {
                    notes.push(Note::Crossing { t: tc });
                }
                if let Some(message) = check_validity::<M>(warning_active, notes, work, tc) {
                    stop = Some((tc, message));
                    break;
                }
            }
            if !end_kept {
                fill::<M>(values, state_vrs, work, step.t1, &step.y1);
            }
            let end: &[f64] = if in_rhs { rhs_work } else { work };
            if let Some(message) = check_validity::<M>(warning_active, notes, end, step.t1) {
                // Left the region without an indicator crossing: bisect on the validity itself.
                let (_, b) = dopri5::locate_change(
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
        if stop.is_some() {
            return Ok(stop);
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
        self.time = t_end;
        self.dirty = false;
        // The integrator's last stage is the right-hand side at (t_end, states) with these
        // inputs, unless a set comes in between (`values_changed`).
        self.unchanged_since_step = true;
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{CartPendulum, MassSpringDamper};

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
}
