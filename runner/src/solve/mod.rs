//! ModelExchange integrators and event location, over a small trait ([`OdeSystem`]) rather
//! than over FMI: the system master in [`crate::system`] implements the trait for a set of
//! connected ModelExchange instances, the unit tests implement it for closed-form problems.
//!
//! Methods: fixed-step explicit Euler and classical RK4, and the adaptive Dormand-Prince 5(4)
//! pair with its 4th-order continuous extension and a PI step-size controller (the formulas are
//! those of Hairer, Norsett and Wanner, "Solving Ordinary Differential Equations I", II.4-II.6).
//! Every method provides a dense output over its last step (the fixed-step methods a cubic
//! Hermite interpolant), which serves the output grid and the location of state events.
//!
//! Events (FMI 2.0 section 3.1 / 3.2.3): state events where an event indicator changes its domain
//! (z > 0 to z <= 0 or back) are located by the Illinois method on the dense output; time events
//! (nextEventTime) are hit exactly by shortening the step; step events come from
//! [`OdeSystem::step_completed`]. The event iteration itself (fmi2NewDiscreteStates) is the
//! system's business, in [`OdeSystem::handle_event`]. A request to terminate stops the
//! integration cleanly at the time reached.
//!
//! The hot loop allocates nothing: all buffers are made once in [`Integrator::new`].

use std::fmt;
use std::str::FromStr;

// The Dormand-Prince 5(4) coefficients (C*, A*, E*, D*), shared with the FMUs' solver.
use dopri5::*;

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

// PI step-size control (Hairer, Norsett, Wanner II.4, with the DOPRI5 defaults).
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const PI_BETA: f64 = 0.04;
const PI_ALPHA: f64 = 0.2 - PI_BETA * 0.75;

/// Most events accepted at one time instant before the model is declared chattering.
const MAX_EVENTS_AT_ONE_TIME: u32 = 100;
/// The dense output may be evaluated this far past its step (to step over an exact root).
const MAX_THETA: f64 = 1.0 + 1e-6;
/// Most trial points of one event location.
const MAX_ROOT_ITERATIONS: u32 = 200;

/// True when an event indicator changed its domain between `a` and `b`: FMI 2.0 section 3.1,
/// "z > 0" and "z <= 0" are the two domains.
#[inline]
fn crossed(a: f64, b: f64) -> bool {
    (a > 0.0) != (b > 0.0)
}

/// A time tolerance at the scale of t.
#[inline]
fn time_eps(t: f64) -> f64 {
    1e-12 * t.abs().max(1.0)
}

/// The integrator with its buffers (allocated once).
pub struct Integrator {
    options: Options,
    n: usize,
    nz: usize,
    k: [Vec<f64>; 7],
    x_stage: Vec<f64>,
    x_new: Vec<f64>,
    x_trial: Vec<f64>,
    err: Vec<f64>,
    atol: Vec<f64>,
    // Dense output of the last step: x(t + theta h) = r1 + theta (r2 + (1 - theta) (r3 +
    // theta (r4 + (1 - theta) r5))).
    r: [Vec<f64>; 5],
    dense_t: f64,
    dense_h: f64,
    z_left: Vec<f64>,
    z_right: Vec<f64>,
    z_trial: Vec<f64>,
    stats: Outcome,
}

impl Integrator {
    pub fn new(n_states: usize, n_indicators: usize, options: Options) -> Result<Self, String> {
        if !(options.output_interval.is_finite() && options.output_interval > 0.0) {
            return Err(format!(
                "the output interval must be positive, got {}",
                options.output_interval
            ));
        }
        match options.method {
            Method::Euler | Method::Rk4 => {
                if !(options.fixed_step.is_finite() && options.fixed_step > 0.0) {
                    return Err(format!(
                        "the step must be positive, got {}",
                        options.fixed_step
                    ));
                }
            }
            Method::Dopri5 => {
                if !(options.rtol.is_finite() && options.rtol > 0.0) {
                    return Err(format!(
                        "the tolerance must be positive, got {}",
                        options.rtol
                    ));
                }
                if !(options.max_step > 0.0) {
                    return Err(format!(
                        "the maximum step must be positive, got {}",
                        options.max_step
                    ));
                }
            }
        }
        let atol = if options.atol.is_empty() {
            vec![options.rtol; n_states]
        } else if options.atol.len() == n_states {
            options.atol.clone()
        } else {
            return Err(format!(
                "{} absolute tolerances for {} states",
                options.atol.len(),
                n_states
            ));
        };
        let v = || vec![0.0; n_states];
        Ok(Integrator {
            n: n_states,
            nz: n_indicators,
            k: [v(), v(), v(), v(), v(), v(), v()],
            x_stage: v(),
            x_new: v(),
            x_trial: v(),
            err: v(),
            atol,
            r: [v(), v(), v(), v(), v()],
            dense_t: 0.0,
            dense_h: 0.0,
            z_left: vec![0.0; n_indicators],
            z_right: vec![0.0; n_indicators],
            z_trial: vec![0.0; n_indicators],
            stats: Outcome::start(0.0),
            options,
        })
    }

    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Integrates `sys` from (t0, x) to `t_stop`, calling `sys.output` on the output grid
    /// t0 + k * output_interval (k >= 1) and at `t_stop` (the caller records t0 itself).
    /// `first_time_event` is the nextEventTime of the initialisation. On return `x` holds the
    /// states at `Outcome::t_end`.
    pub fn integrate<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        x: &mut [f64],
        t_stop: f64,
        first_time_event: Option<f64>,
    ) -> Result<Outcome, SolveError<S::Error>> {
        if sys.n_states() != self.n || x.len() != self.n {
            return Err(SolveError::Settings(format!(
                "the integrator was made for {} states, the system has {}",
                self.n,
                sys.n_states()
            )));
        }
        if sys.n_event_indicators() != self.nz {
            return Err(SolveError::Settings(format!(
                "the integrator was made for {} event indicators, the system has {}",
                self.nz,
                sys.n_event_indicators()
            )));
        }
        if !(t_stop >= t0) {
            return Err(SolveError::Settings(format!(
                "the stop time {t_stop} is before the start time {t0}"
            )));
        }
        self.stats = Outcome::start(t0);

        let dt_out = self.options.output_interval;
        let mut next_output_k: u64 = 1;
        let mut outputs_done = false;
        let mut last_output_t = t0;
        let output_time = |k: u64| (t0 + k as f64 * dt_out).min(t_stop);

        let mut t = t0;
        let mut next_time_event = first_time_event.filter(|te| *te >= t0);
        let mut events_here: u32 = 0;
        let mut events_time = f64::NAN;

        // Start (and restart after every event): derivatives and indicator signs at (t, x).
        self.restart(sys, t, x)?;
        let mut h = self.initial_step(sys, t, x, t_stop)?;
        let mut fac_old: f64 = 1e-4;
        let mut last_rejected = false;
        let mut fixed_k: u64 = 1; // fixed-step methods land on t0 + k * step
        let mut fixed_t0 = t0;

        loop {
            if t_stop - t <= time_eps(t_stop) {
                break;
            }
            // The end of this step: bounded by the stop time and the next time event.
            let mut t_limit = t_stop;
            let mut at_time_event = false;
            if let Some(te) = next_time_event
                && te < t_limit + time_eps(t_limit)
            {
                t_limit = te.min(t_stop);
                at_time_event = te <= t_stop + time_eps(t_stop);
            }
            let t1 = match self.options.method {
                Method::Euler | Method::Rk4 => {
                    let mut t_grid = fixed_t0 + fixed_k as f64 * self.options.fixed_step;
                    while t_grid <= t + time_eps(t) {
                        fixed_k += 1;
                        t_grid = fixed_t0 + fixed_k as f64 * self.options.fixed_step;
                    }
                    if t_grid >= t_limit - time_eps(t_limit) {
                        t_limit
                    } else {
                        at_time_event = false;
                        t_grid
                    }
                }
                Method::Dopri5 => {
                    let h_try = h.min(self.options.max_step);
                    if t + h_try >= t_limit - time_eps(t_limit) {
                        t_limit
                    } else if t + 2.0 * h_try > t_limit {
                        // Split the remainder in two rather than leave a sliver.
                        at_time_event = false;
                        t + 0.5 * (t_limit - t)
                    } else {
                        at_time_event = false;
                        t + h_try
                    }
                }
            };
            let h_step = t1 - t;
            if !(h_step > 0.0) || h_step < time_eps(t) * 0.01 {
                return Err(SolveError::StepTooSmall { t, h: h_step });
            }

            // One step from (t, x) with k[0] = f(t, x).
            match self.options.method {
                Method::Euler => {
                    for i in 0..self.n {
                        self.x_new[i] = x[i] + h_step * self.k[0][i];
                    }
                    self.eval(sys, t1, Which::New, 6)?;
                    self.hermite_dense(t, h_step, x);
                }
                Method::Rk4 => {
                    self.rk4_step(sys, t, h_step, x)?;
                    self.hermite_dense(t, h_step, x);
                }
                Method::Dopri5 => {
                    match self.dopri_stages(sys, t, h_step, x) {
                        Ok(()) => {}
                        Err(SolveError::System(e)) if S::is_retryable(&e) => {
                            // The model refused a trial point: a quarter of the step.
                            self.stats.rejected_steps += 1;
                            h = 0.25 * h_step;
                            last_rejected = true;
                            if h < time_eps(t) {
                                return Err(SolveError::System(e));
                            }
                            continue;
                        }
                        Err(e) => return Err(e),
                    }
                    let err = self.error_norm(x);
                    if !err.is_finite() {
                        // Treat a non-finite trial (e.g. overflow) as a large error.
                        self.stats.rejected_steps += 1;
                        h = h_step * FAC_MIN;
                        last_rejected = true;
                        if h < time_eps(t) {
                            return Err(SolveError::StepTooSmall { t, h });
                        }
                        continue;
                    }
                    let fac11 = err.powf(PI_ALPHA);
                    if err <= 1.0 {
                        // Accepted: the PI controller proposes the next step.
                        let mut fac = fac11 / fac_old.powf(PI_BETA);
                        fac = (fac / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                        let mut h_new = h_step / fac;
                        if last_rejected {
                            h_new = h_new.min(h_step);
                        }
                        fac_old = err.max(1e-4);
                        last_rejected = false;
                        h = h_new;
                        self.dopri_dense(t, h_step, x);
                    } else {
                        self.stats.rejected_steps += 1;
                        h = h_step / (fac11 / SAFETY).min(1.0 / FAC_MIN);
                        last_rejected = true;
                        if h < time_eps(t) {
                            return Err(SolveError::StepTooSmall { t, h });
                        }
                        continue;
                    }
                }
            }
            self.stats.accepted_steps += 1;
            for (i, v) in self.x_new.iter().enumerate() {
                if !v.is_finite() {
                    return Err(SolveError::NotFinite { t: t1, index: i });
                }
            }

            // State events: indicators at the step end, located on the dense output.
            self.event_indicators(sys, t1, Which::New)?;
            let mut t_end = t1;
            let mut state_event = false;
            if (0..self.nz).any(|j| crossed(self.z_left[j], self.z_right[j])) {
                t_end = self.locate_event(sys, t, t1)?;
                state_event = true;
                at_time_event = at_time_event && t_end >= t1;
                self.interpolate_into_new(t_end);
            }

            // Outputs on the grid up to the step end (before the event is handled).
            let mut moved = state_event;
            while !outputs_done {
                let t_out = output_time(next_output_k);
                if t_out > t_end + time_eps(t_end) {
                    break;
                }
                if (t_out - t_end).abs() <= time_eps(t_end) {
                    sys.output(t_end, &self.x_new).map_err(SolveError::System)?;
                } else {
                    self.interpolate_into_trial(t_out);
                    sys.output(t_out, &self.x_trial)
                        .map_err(SolveError::System)?;
                }
                moved = true;
                last_output_t = t_out;
                next_output_k += 1;
                outputs_done = t_out >= t_stop - time_eps(t_stop);
            }
            if moved {
                // Set the system back at the step end (and take the indicators there).
                self.event_indicators(sys, t_end, Which::New)?;
            }
            x.copy_from_slice(&self.x_new);
            t = t_end;
            self.stats.t_end = t;

            let step = sys.step_completed(t, x).map_err(SolveError::System)?;
            if step.terminate {
                self.stats.terminated = true;
                self.final_output(sys, t, x, last_output_t)?;
                return Ok(self.stats);
            }
            if state_event {
                self.stats.state_events += 1;
            }
            if at_time_event {
                self.stats.time_events += 1;
            }
            if step.enter_event_mode {
                self.stats.step_events += 1;
            }
            if state_event || at_time_event || step.enter_event_mode {
                if events_time == t {
                    events_here += 1;
                    if events_here > MAX_EVENTS_AT_ONE_TIME {
                        return Err(SolveError::TooManyEvents {
                            t,
                            count: MAX_EVENTS_AT_ONE_TIME,
                        });
                    }
                } else {
                    events_time = t;
                    events_here = 1;
                }
                let update = sys.handle_event(t, x).map_err(SolveError::System)?;
                if at_time_event {
                    next_time_event = None;
                }
                if let Some(te) = update.next_event_time {
                    next_time_event = Some(te);
                }
                if update.terminate {
                    self.stats.terminated = true;
                    self.final_output(sys, t, x, last_output_t)?;
                    return Ok(self.stats);
                }
                self.restart(sys, t, x)?;
                fac_old = 1e-4;
                last_rejected = false;
                if self.options.method == Method::Dopri5 {
                    h = self.initial_step(sys, t, x, t_stop)?;
                } else {
                    fixed_t0 = t;
                    fixed_k = 1;
                }
            } else {
                // FSAL: f(t1, x1) is the first stage of the next step.
                let (first, rest) = self.k.split_at_mut(1);
                first[0].copy_from_slice(&rest[5]);
                std::mem::swap(&mut self.z_left, &mut self.z_right);
            }
        }
        self.stats.t_end = t_stop.max(t);
        Ok(self.stats)
    }

    /// The last sample when the system terminates between grid points.
    fn final_output<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
        last_output_t: f64,
    ) -> Result<(), SolveError<S::Error>> {
        if t > last_output_t + time_eps(t) {
            sys.output(t, x).map_err(SolveError::System)?;
        }
        Ok(())
    }

    /// Derivatives into k[0] and indicators into z_left at (t, x).
    fn restart<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        sys.derivatives(t, x, &mut self.k[0])
            .map_err(SolveError::System)?;
        self.stats.derivative_evaluations += 1;
        sys.event_indicators(t, x, &mut self.z_left)
            .map_err(SolveError::System)?;
        Ok(())
    }

    /// The first step of the adaptive method (Hairer, Norsett, Wanner II.4, "starting step
    /// size"), bounded by the maximum step and the interval. Needs k[0] = f(t, x).
    fn initial_step<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
        t_stop: f64,
    ) -> Result<f64, SolveError<S::Error>> {
        let span = (t_stop - t).max(time_eps(t));
        let h_max = self.options.max_step.min(span);
        if self.options.method != Method::Dopri5 {
            return Ok(self.options.fixed_step);
        }
        if self.n == 0 {
            return Ok(h_max);
        }
        let mut d0 = 0.0;
        let mut d1 = 0.0;
        for i in 0..self.n {
            let sc = self.atol[i] + self.options.rtol * x[i].abs();
            d0 += (x[i] / sc).powi(2);
            d1 += (self.k[0][i] / sc).powi(2);
        }
        d0 = (d0 / self.n as f64).sqrt();
        d1 = (d1 / self.n as f64).sqrt();
        let h0 = if d0 < 1e-10 || d1 < 1e-10 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(h_max);
        for i in 0..self.n {
            self.x_stage[i] = x[i] + h0 * self.k[0][i];
        }
        sys.derivatives(t + h0, &self.x_stage, &mut self.k[1])
            .map_err(SolveError::System)?;
        self.stats.derivative_evaluations += 1;
        let mut d2 = 0.0;
        for i in 0..self.n {
            let sc = self.atol[i] + self.options.rtol * x[i].abs();
            d2 += ((self.k[1][i] - self.k[0][i]) / sc).powi(2);
        }
        d2 = (d2 / self.n as f64).sqrt() / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(1.0 / 5.0)
        };
        Ok((100.0 * h0).min(h1).min(h_max))
    }

    /// Evaluates f at `t` and the chosen point into k[stage].
    fn eval<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        which: Which,
        stage: usize,
    ) -> Result<(), SolveError<S::Error>> {
        let point = match which {
            Which::Stage => &self.x_stage,
            Which::New => &self.x_new,
        };
        sys.derivatives(t, point, &mut self.k[stage])
            .map_err(SolveError::System)?;
        self.stats.derivative_evaluations += 1;
        Ok(())
    }

    fn event_indicators<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        which: Which,
    ) -> Result<(), SolveError<S::Error>> {
        let point = match which {
            Which::Stage => &self.x_stage,
            Which::New => &self.x_new,
        };
        sys.event_indicators(t, point, &mut self.z_right)
            .map_err(SolveError::System)
    }

    /// Classical RK4 from (t, x) with k[0] = f(t, x); leaves x_new and k[6] = f(t + h, x_new).
    fn rk4_step<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        for i in 0..self.n {
            self.x_stage[i] = x[i] + 0.5 * h * self.k[0][i];
        }
        self.eval(sys, t + 0.5 * h, Which::Stage, 1)?;
        for i in 0..self.n {
            self.x_stage[i] = x[i] + 0.5 * h * self.k[1][i];
        }
        self.eval(sys, t + 0.5 * h, Which::Stage, 2)?;
        for i in 0..self.n {
            self.x_stage[i] = x[i] + h * self.k[2][i];
        }
        self.eval(sys, t + h, Which::Stage, 3)?;
        for i in 0..self.n {
            self.x_new[i] = x[i]
                + h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        self.eval(sys, t + h, Which::New, 6)
    }

    /// The seven Dormand-Prince stages from (t, x) with k[0] = f(t, x); leaves x_new, the
    /// error estimate in `err` and k[6] = f(t + h, x_new).
    fn dopri_stages<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        for i in 0..self.n {
            self.x_stage[i] = x[i] + h * A21 * self.k[0][i];
        }
        self.eval(sys, t + C2 * h, Which::Stage, 1)?;
        for i in 0..self.n {
            self.x_stage[i] = x[i] + h * (A31 * self.k[0][i] + A32 * self.k[1][i]);
        }
        self.eval(sys, t + C3 * h, Which::Stage, 2)?;
        for i in 0..self.n {
            self.x_stage[i] =
                x[i] + h * (A41 * self.k[0][i] + A42 * self.k[1][i] + A43 * self.k[2][i]);
        }
        self.eval(sys, t + C4 * h, Which::Stage, 3)?;
        for i in 0..self.n {
            self.x_stage[i] = x[i]
                + h * (A51 * self.k[0][i]
                    + A52 * self.k[1][i]
                    + A53 * self.k[2][i]
                    + A54 * self.k[3][i]);
        }
        self.eval(sys, t + C5 * h, Which::Stage, 4)?;
        for i in 0..self.n {
            self.x_stage[i] = x[i]
                + h * (A61 * self.k[0][i]
                    + A62 * self.k[1][i]
                    + A63 * self.k[2][i]
                    + A64 * self.k[3][i]
                    + A65 * self.k[4][i]);
        }
        self.eval(sys, t + h, Which::Stage, 5)?;
        for i in 0..self.n {
            self.x_new[i] = x[i]
                + h * (A71 * self.k[0][i]
                    + A73 * self.k[2][i]
                    + A74 * self.k[3][i]
                    + A75 * self.k[4][i]
                    + A76 * self.k[5][i]);
        }
        self.eval(sys, t + h, Which::New, 6)?;
        for i in 0..self.n {
            self.err[i] = h
                * (E1 * self.k[0][i]
                    + E3 * self.k[2][i]
                    + E4 * self.k[3][i]
                    + E5 * self.k[4][i]
                    + E6 * self.k[5][i]
                    + E7 * self.k[6][i]);
        }
        Ok(())
    }

    /// The RMS norm of the error estimate, scaled by atol + rtol * max(|x|, |x_new|).
    fn error_norm(&self, x: &[f64]) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let mut sum = 0.0;
        for i in 0..self.n {
            let sc = self.atol[i] + self.options.rtol * x[i].abs().max(self.x_new[i].abs());
            sum += (self.err[i] / sc).powi(2);
        }
        (sum / self.n as f64).sqrt()
    }

    /// Dense output of an accepted Dormand-Prince step.
    fn dopri_dense(&mut self, t: f64, h: f64, x: &[f64]) {
        for i in 0..self.n {
            let dx = self.x_new[i] - x[i];
            let bspl = h * self.k[0][i] - dx;
            self.r[0][i] = x[i];
            self.r[1][i] = dx;
            self.r[2][i] = bspl;
            self.r[3][i] = dx - h * self.k[6][i] - bspl;
            self.r[4][i] = h
                * (D1 * self.k[0][i]
                    + D3 * self.k[2][i]
                    + D4 * self.k[3][i]
                    + D5 * self.k[4][i]
                    + D6 * self.k[5][i]
                    + D7 * self.k[6][i]);
        }
        self.dense_t = t;
        self.dense_h = h;
    }

    /// Cubic Hermite dense output from x, x_new and the slopes k[0], k[6] (the same form as the
    /// Dormand-Prince one with its last term zero).
    fn hermite_dense(&mut self, t: f64, h: f64, x: &[f64]) {
        for i in 0..self.n {
            let dx = self.x_new[i] - x[i];
            let bspl = h * self.k[0][i] - dx;
            self.r[0][i] = x[i];
            self.r[1][i] = dx;
            self.r[2][i] = bspl;
            self.r[3][i] = dx - h * self.k[6][i] - bspl;
            self.r[4][i] = 0.0;
        }
        self.dense_t = t;
        self.dense_h = h;
    }

    #[inline]
    fn dense_at(r: &[Vec<f64>; 5], i: usize, theta: f64) -> f64 {
        let th1 = 1.0 - theta;
        r[0][i] + theta * (r[1][i] + th1 * (r[2][i] + theta * (r[3][i] + th1 * r[4][i])))
    }

    fn interpolate_into_trial(&mut self, t: f64) {
        let theta = ((t - self.dense_t) / self.dense_h).clamp(0.0, 1.0);
        for i in 0..self.n {
            self.x_trial[i] = Self::dense_at(&self.r, i, theta);
        }
    }

    fn interpolate_into_new(&mut self, t: f64) {
        let theta = ((t - self.dense_t) / self.dense_h).clamp(0.0, MAX_THETA);
        for i in 0..self.n {
            self.x_new[i] = Self::dense_at(&self.r, i, theta);
        }
    }

    /// The earliest domain change of any indicator in (ta, tb], z_left at ta and z_right at tb
    /// known. Illinois (modified regula falsi) on the indicator whose secant root comes first,
    /// bracketing on all of them. Returns the right end of the final bracket: a time at which
    /// the domain has changed. Leaves z_right at that time.
    fn locate_event<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        ta0: f64,
        tb0: f64,
    ) -> Result<f64, SolveError<S::Error>> {
        let mut ta = ta0;
        let mut tb = tb0;
        // za: indicators at ta (z_left is free until the restart after the event), zb at tb,
        // zm at the trial point.
        let mut za = std::mem::take(&mut self.z_left);
        let mut zb = std::mem::take(&mut self.z_right);
        let mut zmid = std::mem::take(&mut self.z_trial);
        // Weights of the Illinois modification, per side.
        let mut wa = 1.0;
        let mut wb = 1.0;
        let mut last_side = 0i8;
        let tol = |t: f64| 1e-13 * t.abs().max(1.0) + 1e-14;
        let mut iterations = 0;
        while tb - ta > tol(tb) && iterations < MAX_ROOT_ITERATIONS {
            iterations += 1;
            // The earliest secant root among the indicators that change in [ta, tb].
            let mut t_try = f64::INFINITY;
            for j in 0..self.nz {
                if crossed(za[j], zb[j]) {
                    let a = wa * za[j];
                    let b = wb * zb[j];
                    let tj = if a != b {
                        ta + (tb - ta) * a / (a - b)
                    } else {
                        0.5 * (ta + tb)
                    };
                    if tj < t_try {
                        t_try = tj;
                    }
                }
            }
            // Keep the trial strictly inside the bracket; fall back to bisection.
            let margin = 0.01 * (tb - ta);
            if !t_try.is_finite() || t_try <= ta + margin * 0.01 || t_try >= tb - margin * 0.01 {
                t_try = 0.5 * (ta + tb);
            }
            let theta = ((t_try - self.dense_t) / self.dense_h).clamp(0.0, 1.0);
            for i in 0..self.n {
                self.x_stage[i] = Self::dense_at(&self.r, i, theta);
            }
            sys.event_indicators(t_try, &self.x_stage, &mut zmid)
                .map_err(SolveError::System)?;
            if (0..self.nz).any(|j| crossed(za[j], zmid[j])) {
                tb = t_try;
                std::mem::swap(&mut zb, &mut zmid);
                if last_side == 1 {
                    wa *= 0.5;
                } else {
                    wa = 1.0;
                }
                wb = 1.0;
                last_side = 1;
            } else {
                ta = t_try;
                std::mem::swap(&mut za, &mut zmid);
                if last_side == -1 {
                    wb *= 0.5;
                } else {
                    wb = 1.0;
                }
                wa = 1.0;
                last_side = -1;
            }
        }
        // An indicator exactly zero at tb is in the new domain for FMI (z <= 0), but a model
        // testing the condition strictly (z < 0) would see no change there and the event would
        // come one step late: move just past the root while that is so.
        // (At the step end this extrapolates the dense output by a few rounding units of t.)
        let mut nudges = 0;
        while nudges < 8 && (0..self.nz).any(|j| za[j] > 0.0 && zb[j] == 0.0) {
            nudges += 1;
            let t_try = tb + 4.0 * tol(tb) * nudges as f64;
            let theta = ((t_try - self.dense_t) / self.dense_h).clamp(0.0, MAX_THETA);
            for i in 0..self.n {
                self.x_stage[i] = Self::dense_at(&self.r, i, theta);
            }
            sys.event_indicators(t_try, &self.x_stage, &mut zmid)
                .map_err(SolveError::System)?;
            tb = t_try;
            std::mem::swap(&mut zb, &mut zmid);
        }
        // Give the buffers back.
        self.z_right = zb;
        self.z_left = za;
        self.z_trial = zmid;
        Ok(tb)
    }
}

#[derive(Clone, Copy)]
enum Which {
    Stage,
    New,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x' = A x for a small linear system, with the outputs kept.
    struct Linear {
        a: Vec<Vec<f64>>,
        samples: Vec<(f64, Vec<f64>)>,
    }

    impl OdeSystem for Linear {
        type Error = String;
        fn n_states(&self) -> usize {
            self.a.len()
        }
        fn n_event_indicators(&self) -> usize {
            0
        }
        fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            for (i, row) in self.a.iter().enumerate() {
                dx[i] = row.iter().zip(x).map(|(a, x)| a * x).sum();
            }
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
            Ok(())
        }
        fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
            Ok(EventUpdate::default())
        }
        fn output(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
            self.samples.push((t, x.to_vec()));
            Ok(())
        }
    }

    fn decay() -> Linear {
        Linear {
            a: vec![vec![-1.0]],
            samples: vec![],
        }
    }

    fn oscillator() -> Linear {
        Linear {
            a: vec![vec![0.0, 1.0], vec![-1.0, 0.0]],
            samples: vec![],
        }
    }

    fn run(sys: &mut Linear, options: Options, x0: &[f64], t_stop: f64) -> (Vec<f64>, Outcome) {
        let mut x = x0.to_vec();
        let mut integrator = Integrator::new(x.len(), 0, options).unwrap();
        let outcome = integrator
            .integrate(sys, 0.0, &mut x, t_stop, None)
            .unwrap();
        (x, outcome)
    }

    #[test]
    fn dopri5_decay_matches_the_exponential_on_the_whole_grid() {
        let mut sys = decay();
        let mut options = Options::new(Method::Dopri5, 0.01, 1e-10);
        options.atol = vec![1e-12];
        options.max_step = 1.0;
        let (x, outcome) = run(&mut sys, options, &[1.0], 2.0);
        assert!((x[0] - (-2.0f64).exp()).abs() < 1e-9, "x(2) = {}", x[0]);
        assert_eq!(sys.samples.len(), 200);
        // The dense output between steps is 4th-order accurate: tight here too.
        let worst = sys
            .samples
            .iter()
            .map(|(t, x)| (x[0] - (-t).exp()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-8, "worst dense-output error {worst}");
        assert!((sys.samples.last().unwrap().0 - 2.0).abs() < 1e-12);
        // Far fewer steps than output points: the interpolant, not the step, serves the grid.
        assert!(outcome.accepted_steps < 200, "{outcome:?}");
    }

    #[test]
    fn dopri5_error_follows_the_tolerance() {
        let mut errors = vec![];
        for tol in [1e-4, 1e-6, 1e-8] {
            let mut sys = oscillator();
            let mut options = Options::new(Method::Dopri5, 0.1, tol);
            options.max_step = 10.0;
            let (x, _) = run(&mut sys, options, &[1.0, 0.0], 10.0);
            errors.push((x[0] - 10f64.cos()).abs().max((x[1] + 10f64.sin()).abs()));
        }
        assert!(
            errors[0] < 1e-2 && errors[1] < 1e-4 && errors[2] < 1e-6,
            "{errors:?}"
        );
        assert!(errors[2] < errors[1] && errors[1] < errors[0], "{errors:?}");
    }

    fn fixed_error(method: Method, h: f64) -> f64 {
        let mut sys = oscillator();
        let (x, _) = run(&mut sys, Options::new(method, h, 1e-6), &[1.0, 0.0], 2.0);
        (x[0] - 2f64.cos()).abs().max((x[1] + 2f64.sin()).abs())
    }

    #[test]
    fn euler_is_first_order_and_rk4_fourth_order() {
        let e1 = fixed_error(Method::Euler, 1e-3);
        let e2 = fixed_error(Method::Euler, 5e-4);
        let ratio = e1 / e2;
        assert!((ratio - 2.0).abs() < 0.1, "Euler ratio {ratio}");
        let r1 = fixed_error(Method::Rk4, 0.02);
        let r2 = fixed_error(Method::Rk4, 0.01);
        let ratio = r1 / r2;
        assert!((ratio - 16.0).abs() < 1.5, "RK4 ratio {ratio}");
        assert!(r2 < 1e-8, "RK4 error {r2}");
    }

    #[test]
    fn fixed_step_outputs_land_on_the_grid() {
        let mut sys = decay();
        let (_, outcome) = run(&mut sys, Options::new(Method::Rk4, 0.1, 1e-6), &[1.0], 1.0);
        assert_eq!(sys.samples.len(), 10);
        for (k, (t, _)) in sys.samples.iter().enumerate() {
            assert!(
                (t - 0.1 * (k + 1) as f64).abs() < 1e-12,
                "sample {k} at {t}"
            );
        }
        assert_eq!(outcome.accepted_steps, 10);
    }

    /// A ball dropped from height h0, bouncing with restitution e: indicator z = height.
    struct Ball {
        g: f64,
        e: f64,
        impacts: Vec<f64>,
        stop_after: usize,
    }

    impl OdeSystem for Ball {
        type Error = String;
        fn n_states(&self) -> usize {
            2
        }
        fn n_event_indicators(&self) -> usize {
            1
        }
        fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = x[1];
            dx[1] = -self.g;
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
            z[0] = x[0];
            Ok(())
        }
        fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, String> {
            self.impacts.push(t);
            x[0] = 0.0f64.max(x[0]) + 1e-12;
            x[1] *= -self.e;
            Ok(EventUpdate {
                terminate: self.impacts.len() >= self.stop_after,
                next_event_time: None,
            })
        }
        fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
            Ok(())
        }
    }

    #[test]
    fn bouncing_ball_impacts_at_the_closed_form_times() {
        let (g, e, h0) = (9.81, 0.8, 1.0);
        for method in [Method::Dopri5, Method::Rk4] {
            let mut ball = Ball {
                g,
                e,
                impacts: vec![],
                stop_after: 3,
            };
            let mut options = Options::new(method, 0.01, 1e-8);
            options.max_step = 0.05;
            let mut integrator = Integrator::new(2, 1, options).unwrap();
            let mut x = vec![h0, 0.0];
            let outcome = integrator
                .integrate(&mut ball, 0.0, &mut x, 10.0, None)
                .unwrap();
            // First impact after a free fall; then flights of 2 v_k / g with v_k = e^k v_1.
            let t1 = (2.0 * h0 / g).sqrt();
            let v1 = g * t1;
            let t2 = t1 + 2.0 * e * v1 / g;
            let t3 = t2 + 2.0 * e * e * v1 / g;
            assert_eq!(ball.impacts.len(), 3, "{method}");
            for (got, want) in ball.impacts.iter().zip([t1, t2, t3]) {
                assert!(
                    (got - want).abs() < 1e-6,
                    "{method}: impact at {got}, expected {want}"
                );
            }
            assert!(outcome.terminated);
            assert!((outcome.t_end - t3).abs() < 1e-6);
            assert_eq!(outcome.state_events, 3);
        }
    }

    /// x' = u with u switching from 1 to -1 at a time event, announced by the system.
    struct Switch {
        t_switch: f64,
        u: f64,
        events: Vec<f64>,
    }

    impl OdeSystem for Switch {
        type Error = String;
        fn n_states(&self) -> usize {
            1
        }
        fn n_event_indicators(&self) -> usize {
            0
        }
        fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = self.u;
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
            Ok(())
        }
        fn handle_event(&mut self, t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
            self.events.push(t);
            self.u = -1.0;
            Ok(EventUpdate::default())
        }
        fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
            Ok(())
        }
    }

    #[test]
    fn time_events_are_hit_exactly() {
        for method in [Method::Euler, Method::Rk4, Method::Dopri5] {
            let mut sys = Switch {
                t_switch: 0.333,
                u: 1.0,
                events: vec![],
            };
            let mut integrator = Integrator::new(1, 0, Options::new(method, 0.1, 1e-6)).unwrap();
            let mut x = vec![0.0];
            let te = sys.t_switch;
            let outcome = integrator
                .integrate(&mut sys, 0.0, &mut x, 1.0, Some(te))
                .unwrap();
            assert_eq!(sys.events, vec![0.333], "{method}");
            // x(1) = 0.333 - (1 - 0.333), exact for every method (piecewise constant slope).
            assert!((x[0] - (0.333 - 0.667)).abs() < 1e-12, "{method}: {}", x[0]);
            assert_eq!(outcome.time_events, 1);
        }
    }

    /// Terminates from completedIntegratorStep once x > 0.5 (x' = 1).
    struct Leaves;

    impl OdeSystem for Leaves {
        type Error = String;
        fn n_states(&self) -> usize {
            1
        }
        fn n_event_indicators(&self) -> usize {
            0
        }
        fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = 1.0;
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
            Ok(())
        }
        fn step_completed(&mut self, _t: f64, x: &[f64]) -> Result<StepEvent, String> {
            Ok(StepEvent {
                enter_event_mode: false,
                terminate: x[0] > 0.5,
            })
        }
        fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
            Ok(EventUpdate::default())
        }
        fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
            Ok(())
        }
    }

    #[test]
    fn terminate_stops_cleanly_at_the_step_that_asked() {
        let mut integrator = Integrator::new(1, 0, Options::new(Method::Euler, 0.1, 1e-6)).unwrap();
        let mut x = vec![0.0];
        let outcome = integrator
            .integrate(&mut Leaves, 0.0, &mut x, 5.0, None)
            .unwrap();
        assert!(outcome.terminated);
        assert!((outcome.t_end - 0.6).abs() < 1e-12, "{outcome:?}");
        assert!((x[0] - 0.6).abs() < 1e-12);
    }

    /// x' = 1 with the indicator z = 0.5 - x, which is exactly zero at the root t = 0.5.
    struct Threshold {
        seen: Vec<(f64, f64)>,
    }

    impl OdeSystem for Threshold {
        type Error = String;
        fn n_states(&self) -> usize {
            1
        }
        fn n_event_indicators(&self) -> usize {
            1
        }
        fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = 1.0;
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
            z[0] = 0.5 - x[0];
            Ok(())
        }
        fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, String> {
            self.seen.push((t, x[0]));
            Ok(EventUpdate {
                terminate: true,
                next_event_time: None,
            })
        }
        fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
            Ok(())
        }
    }

    #[test]
    fn a_state_event_is_reported_just_past_an_exact_root() {
        for method in [Method::Euler, Method::Rk4, Method::Dopri5] {
            let mut sys = Threshold { seen: vec![] };
            let mut integrator = Integrator::new(1, 1, Options::new(method, 0.1, 1e-8)).unwrap();
            let mut x = vec![0.0];
            integrator
                .integrate(&mut sys, 0.0, &mut x, 1.0, None)
                .unwrap();
            assert_eq!(sys.seen.len(), 1, "{method}");
            let (t, x) = sys.seen[0];
            // A model testing x > 0.5 strictly sees the crossing at the located time.
            assert!(
                x > 0.5 && x - 0.5 < 1e-10,
                "{method}: event at t = {t}, x = {x}"
            );
        }
    }

    /// x' = 1, but the model refuses (a retryable error) any trial point beyond x = 0.3 + 0.01
    /// until the integrator has accepted a step past 0.3: a step that is too long is retried.
    struct Refuses {
        accepted_until: f64,
        refusals: u32,
    }

    impl OdeSystem for Refuses {
        type Error = String;
        fn n_states(&self) -> usize {
            1
        }
        fn n_event_indicators(&self) -> usize {
            0
        }
        fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            if x[0] > self.accepted_until + 0.01 {
                self.refusals += 1;
                return Err("discard".into());
            }
            dx[0] = 1.0;
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
            Ok(())
        }
        fn step_completed(&mut self, _t: f64, x: &[f64]) -> Result<StepEvent, String> {
            self.accepted_until = x[0];
            Ok(StepEvent::default())
        }
        fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
            Ok(EventUpdate::default())
        }
        fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
            Ok(())
        }
        fn is_retryable(error: &String) -> bool {
            error == "discard"
        }
    }

    #[test]
    fn dopri5_retries_a_step_the_model_refused() {
        let mut sys = Refuses {
            accepted_until: 0.0,
            refusals: 0,
        };
        let mut options = Options::new(Method::Dopri5, 0.5, 1e-6);
        options.max_step = 0.5;
        let mut integrator = Integrator::new(1, 0, options).unwrap();
        let mut x = vec![0.0];
        let outcome = integrator
            .integrate(&mut sys, 0.0, &mut x, 1.0, None)
            .unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12);
        assert!(sys.refusals > 0 && outcome.rejected_steps >= sys.refusals as u64 / 6);
        // A fixed-step method cannot shorten its step: the error comes through.
        let mut sys = Refuses {
            accepted_until: 0.0,
            refusals: 0,
        };
        let mut integrator = Integrator::new(1, 0, Options::new(Method::Rk4, 0.5, 1e-6)).unwrap();
        let mut x = vec![0.0];
        assert!(
            integrator
                .integrate(&mut sys, 0.0, &mut x, 1.0, None)
                .is_err()
        );
    }

    #[test]
    fn method_names_parse() {
        assert_eq!("RK4".parse::<Method>().unwrap(), Method::Rk4);
        assert!("cvode".parse::<Method>().unwrap_err().contains("cvode"));
    }
}
