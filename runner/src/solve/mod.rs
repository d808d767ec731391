//! ModelExchange integrators and event location, over a small trait ([`OdeSystem`]) rather
//! than over FMI: the system master in [`crate::system`] implements the trait for a set of
//! connected ModelExchange instances, the unit tests implement it for closed-form problems.
//!
//! Methods: fixed-step explicit Euler and classical RK4 ([`fixed`]), and the adaptive
//! Dormand-Prince 5(4) pair of the `dopri5` kernel, the one the FMUs' fmi2DoStep uses (its
//! stages, error norm, step control and 4th-order continuous extension). Every method provides
//! a dense output over its last step (`dopri5::DenseStep`; the fixed-step methods a cubic
//! Hermite interpolant), which serves the output grid and the location of state events.
//!
//! Events (FMI 2.0 section 3.1 / 3.2.3): state events where an event indicator changes its domain
//! (z > 0 to z <= 0 or back, `dopri5::crossed`) are located by the kernel's Illinois method on
//! the dense output ([`integrator`]); time events
//! (nextEventTime) are hit exactly by shortening the step; step events come from
//! [`OdeSystem::step_completed`]. The event iteration itself (fmi2NewDiscreteStates) is the
//! system's business, in [`OdeSystem::handle_event`]. A request to terminate stops the
//! integration cleanly at the time reached.
//!
//! The hot loop allocates nothing: all buffers are made once in [`Integrator::new`].

mod fixed;
mod integrator;
#[cfg(test)]
mod tests;

pub use integrator::Integrator;

use std::fmt;
use std::str::FromStr;

/// A system of ODEs with event indicators, as the integrator sees it. Every call that takes `t`
/// and `x` is free to set them into the underlying model: the integrator never assumes the system
/// still sits at the point of an earlier call.
pub trait OdeSystem {
    type Error;
    fn n_states(&self) -> usize;
    fn n_event_indicators(&self) -> usize;
    /// dx/dt at (t, x).
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Self::Error>;
    /// The event indicators z at (t, x).
    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) -> Result<(), Self::Error>;
    /// After every accepted step, with the system last set at (t, x) (FMI 2.0
    /// fmi2CompletedIntegratorStep). Default: nothing to report.
    fn step_completed(&mut self, _t: f64, _x: &[f64]) -> Result<StepEvent, Self::Error> {
        Ok(StepEvent::default())
    }
    /// An event at t (state, time or step event): the system runs its event iteration and may
    /// change the states `x` (the integrator restarts from them).
    fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, Self::Error>;
    /// A point of the output grid: (t, x) is the solution there (interpolated or a step end).
    fn output(&mut self, t: f64, x: &[f64]) -> Result<(), Self::Error>;
    /// Whether an error of a trial stage only says "not there": the adaptive method then
    /// rejects the step and retries a shorter one (FMI 2.0 section 2.1.3: fmi2Discard from
    /// fmi2GetDerivatives asks the integrator for a smaller step). Default: no.
    fn is_retryable(_error: &Self::Error) -> bool {
        false
    }
}

/// What a system says after an accepted step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepEvent {
    pub enter_event_mode: bool,
    pub terminate: bool,
}

/// What a system says after its event iteration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventUpdate {
    pub terminate: bool,
    /// The next time event, if any (nextEventTime).
    pub next_event_time: Option<f64>,
}

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Euler,
    Rk4,
    Dopri5,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Method::Euler => "euler",
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dopri5",
        })
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "euler" => Ok(Method::Euler),
            "rk4" => Ok(Method::Rk4),
            "dopri5" | "dopri" | "dormand-prince" => Ok(Method::Dopri5),
            other => Err(format!(
                "unknown solver '{other}' (expected euler, rk4 or dopri5)"
            )),
        }
    }
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub method: Method,
    /// The step of the fixed-step methods [s].
    pub fixed_step: f64,
    /// Relative tolerance of the adaptive method.
    pub rtol: f64,
    /// Absolute tolerance per state (length n), or empty for `rtol` on every state.
    pub atol: Vec<f64>,
    /// The largest step of the adaptive method [s] (also bounds how long an event indicator can
    /// go unobserved).
    pub max_step: f64,
    /// The output grid: t0 + k * output_interval, and the stop time [s].
    pub output_interval: f64,
}

impl Options {
    pub fn new(method: Method, step: f64, tolerance: f64) -> Options {
        Options {
            method,
            fixed_step: step,
            rtol: tolerance,
            atol: Vec::new(),
            max_step: step,
            output_interval: step,
        }
    }
}

/// How an integration ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The time reached: the stop time, or where the system asked to terminate.
    pub t_end: f64,
    /// The system asked to terminate (terminateSimulation) at `t_end`.
    pub terminated: bool,
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub derivative_evaluations: u64,
    pub state_events: u64,
    pub time_events: u64,
    pub step_events: u64,
}

impl Outcome {
    pub fn start(t0: f64) -> Outcome {
        Outcome {
            t_end: t0,
            terminated: false,
            accepted_steps: 0,
            rejected_steps: 0,
            derivative_evaluations: 0,
            state_events: 0,
            time_events: 0,
            step_events: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError<E> {
    #[error(transparent)]
    System(E),
    #[error(
        "step size underflow at t = {t} s (h = {h:e} s): the problem is too stiff or the tolerance too tight"
    )]
    StepTooSmall { t: f64, h: f64 },
    #[error("the states are not finite at t = {t} s (state {index})")]
    NotFinite { t: f64, index: usize },
    #[error("more than {count} events at t = {t} s: the model chatters")]
    TooManyEvents { t: f64, count: u32 },
    #[error("invalid integration settings: {0}")]
    Settings(String),
}

/// Most events accepted at one time instant before the model is declared chattering.
const MAX_EVENTS_AT_ONE_TIME: u32 = 100;
/// The dense output may be evaluated this far past its step (to step over an exact root).
const MAX_THETA: f64 = 1.0 + 1e-6;
/// Most trial points of one event location.
const MAX_ROOT_ITERATIONS: u32 = 200;

/// A time tolerance at the scale of t.
#[inline]
fn time_eps(t: f64) -> f64 {
    1e-12 * t.abs().max(1.0)
}
