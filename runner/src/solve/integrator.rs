//! The event-iterating integration loop: steps (the `dopri5` kernel, or a fixed-step method),
//! the output grid on the dense output, state events located on it, time and step events, the
//! system's event iteration and termination.

use super::fixed::FixedStep;
use super::{
    MAX_EVENTS_AT_ONE_TIME, MAX_ROOT_ITERATIONS, MAX_THETA, Method, OdeSystem, Options, Outcome,
    SolveError, time_eps,
};
use dopri5::{DenseStep, DormandPrince, RhsError, StepError};

/// The integrator with its buffers (allocated once).
pub struct Integrator {
    options: Options,
    n: usize,
    nz: usize,
    /// The adaptive method (its buffers are unused by the fixed-step methods).
    dp: DormandPrince,
    fixed: FixedStep,
    /// The states at the end of the current step (or at its event).
    x_new: Vec<f64>,
    /// The states at an output point or a trial point of the event location.
    x_trial: Vec<f64>,
    z_left: Vec<f64>,
    z_right: Vec<f64>,
    z_trial: Vec<f64>,
    stats: Outcome,
}

/// The kernel's error as the runner's.
fn solve_error<E>(e: StepError<E>) -> SolveError<E> {
    match e {
        StepError::Rhs(e) => SolveError::System(e),
        StepError::NonFinite { t, index } => SolveError::NotFinite { t, index },
        StepError::StepSizeTooSmall { t, h } => SolveError::StepTooSmall { t, h },
        StepError::TooManySteps { t_start, .. } => SolveError::StepTooSmall { t: t_start, h: 0.0 },
    }
}

/// The dense output at `t`, at most `max_theta` steps from its start.
fn interpolate(dense: &DenseStep, t: f64, max_theta: f64, out: &mut [f64]) {
    let t = t.clamp(dense.t0, dense.t0 + max_theta * (dense.t1 - dense.t0));
    dense.interpolate(t, out);
}

/// The earliest domain change of any indicator in (ta, tb], `za` at ta and `zb` at tb known,
/// located on the dense output by the kernel. Returns the right end of the final bracket: a
/// time at which the domain has changed.
#[allow(clippy::too_many_arguments)]
fn locate_event<S: OdeSystem>(
    sys: &mut S,
    dense: &DenseStep,
    ta: f64,
    za: &mut [f64],
    tb: f64,
    zb: &mut [f64],
    zm: &mut [f64],
    x_probe: &mut [f64],
) -> Result<f64, SolveError<S::Error>> {
    let tol = |t: f64| 1e-13 * t.abs().max(1.0) + 1e-14;
    let (_, mut tb) = dopri5::locate_first_crossing(
        |t, z: &mut [f64]| {
            interpolate(dense, t, 1.0, x_probe);
            sys.event_indicators(t, x_probe, z)
        },
        ta,
        za,
        tb,
        zb,
        zm,
        tol,
        MAX_ROOT_ITERATIONS,
    )
    .map_err(SolveError::System)?;
    // An indicator exactly zero at tb is in the new domain for FMI (z <= 0), but a model
    // testing the condition strictly (z < 0) would see no change there and the event would
    // come one step late: move just past the root while that is so.
    // (At the step end this extrapolates the dense output by a few rounding units of t.)
    let mut nudges = 0;
    while nudges < 8 && za.iter().zip(zb.iter()).any(|(&a, &b)| a > 0.0 && b == 0.0) {
        nudges += 1;
        let t_try = tb + 4.0 * tol(tb) * nudges as f64;
        interpolate(dense, t_try, MAX_THETA, x_probe);
        sys.event_indicators(t_try, x_probe, zm)
            .map_err(SolveError::System)?;
        tb = t_try;
        zb.copy_from_slice(zm);
    }
    Ok(tb)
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
                if options.max_step.is_nan() || options.max_step <= 0.0 {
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
        let mut dp = DormandPrince::with_atol(options.rtol, atol);
        dp.h_max = Some(options.max_step);
        Ok(Integrator {
            n: n_states,
            nz: n_indicators,
            dp,
            fixed: FixedStep::new(n_states),
            x_new: vec![0.0; n_states],
            x_trial: vec![0.0; n_states],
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

    /// The counters of the kernel and the fixed-step methods into the outcome.
    fn counted(&mut self) -> Outcome {
        self.stats.rejected_steps = self.dp.stats.rejected as u64;
        self.stats.derivative_evaluations =
            self.dp.stats.evaluations as u64 + self.fixed.evaluations;
        self.stats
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
        if t_stop.is_nan() || t_stop < t0 {
            return Err(SolveError::Settings(format!(
                "the stop time {t_stop} is before the start time {t0}"
            )));
        }
        self.stats = Outcome::start(t0);
        self.dp.stats = Default::default();
        self.fixed.evaluations = 0;
        let method = self.options.method;
        let fixed_step = self.options.fixed_step;

        let dt_out = self.options.output_interval;
        let mut next_output_k: u64 = 1;
        let mut outputs_done = false;
        let mut last_output_t = t0;
        let output_time = |k: u64| (t0 + k as f64 * dt_out).min(t_stop);

        let mut t = t0;
        let mut next_time_event = first_time_event.filter(|te| *te >= t0);
        let mut events_here: u32 = 0;
        let mut events_time = f64::NAN;

        // Start (and restart after every event): indicator signs (and the fixed-step methods'
        // first slope) at (t, x); the adaptive method chooses a new starting step.
        self.restart(sys, t, x)?;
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
            let Integrator {
                dp,
                fixed,
                x_new,
                x_trial,
                z_left,
                z_right,
                z_trial,
                ..
            } = self;
            // One accepted step from (t, x), with its dense output.
            let dense: &DenseStep = match method {
                Method::Euler | Method::Rk4 => {
                    let mut t_grid = fixed_t0 + fixed_k as f64 * fixed_step;
                    while t_grid <= t + time_eps(t) {
                        fixed_k += 1;
                        t_grid = fixed_t0 + fixed_k as f64 * fixed_step;
                    }
                    let t1 = if t_grid >= t_limit - time_eps(t_limit) {
                        t_limit
                    } else {
                        at_time_event = false;
                        t_grid
                    };
                    let h = t1 - t;
                    if h.is_nan() || h <= 0.0 || h < time_eps(t) * 0.01 {
                        return Err(SolveError::StepTooSmall { t, h });
                    }
                    fixed.step(method, sys, t, t1, x)?;
                    &fixed.dense
                }
                Method::Dopri5 => {
                    let mut rhs = |tau: f64, y: &[f64], dy: &mut [f64]| {
                        sys.derivatives(tau, y, dy).map_err(|e| {
                            if S::is_retryable(&e) {
                                RhsError::Retry(e)
                            } else {
                                RhsError::Fail(e)
                            }
                        })
                    };
                    let step = dp.step(&mut rhs, t, x, t_limit).map_err(solve_error)?;
                    at_time_event = at_time_event && step.t1 == t_limit;
                    step
                }
            };
            let t1 = dense.t1;
            self.stats.accepted_steps += 1;
            x_new.copy_from_slice(&dense.y1);
            if let Some(index) = x_new.iter().position(|v| !v.is_finite()) {
                return Err(SolveError::NotFinite { t: t1, index });
            }

            // State events: indicators at the step end, located on the dense output.
            sys.event_indicators(t1, x_new, z_right)
                .map_err(SolveError::System)?;
            let mut t_end = t1;
            let mut state_event = false;
            if z_left
                .iter()
                .zip(z_right.iter())
                .any(|(&a, &b)| dopri5::crossed(a, b))
            {
                t_end = locate_event(sys, dense, t, z_left, t1, z_right, z_trial, x_trial)?;
                state_event = true;
                at_time_event = at_time_event && t_end >= t1;
                interpolate(dense, t_end, MAX_THETA, x_new);
            }

            // Outputs on the grid up to the step end (before the event is handled).
            let mut moved = state_event;
            while !outputs_done {
                let t_out = output_time(next_output_k);
                if t_out > t_end + time_eps(t_end) {
                    break;
                }
                if (t_out - t_end).abs() <= time_eps(t_end) {
                    sys.output(t_end, x_new).map_err(SolveError::System)?;
                } else {
                    interpolate(dense, t_out, 1.0, x_trial);
                    sys.output(t_out, x_trial).map_err(SolveError::System)?;
                }
                moved = true;
                last_output_t = t_out;
                next_output_k += 1;
                outputs_done = t_out >= t_stop - time_eps(t_stop);
            }
            if moved {
                // Set the system back at the step end (and take the indicators there).
                sys.event_indicators(t_end, x_new, z_right)
                    .map_err(SolveError::System)?;
            }
            x.copy_from_slice(x_new);
            t = t_end;
            self.stats.t_end = t;

            let step = sys.step_completed(t, x).map_err(SolveError::System)?;
            if step.terminate {
                self.stats.terminated = true;
                Self::final_output(sys, t, x, last_output_t)?;
                return Ok(self.counted());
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
                    Self::final_output(sys, t, x, last_output_t)?;
                    return Ok(self.counted());
                }
                self.restart(sys, t, x)?;
                fixed_t0 = t;
                fixed_k = 1;
            } else {
                // The indicators at the step end are those at the next step's start.
                std::mem::swap(&mut self.z_left, &mut self.z_right);
            }
        }
        self.stats.t_end = t_stop.max(t);
        Ok(self.counted())
    }

    /// The last sample when the system terminates between grid points.
    fn final_output<S: OdeSystem>(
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

    /// At the start and after an event: the indicators into z_left at (t, x); the fixed-step
    /// methods' slope there; the adaptive method forgets its step size and last stage.
    fn restart<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        match self.options.method {
            Method::Euler | Method::Rk4 => self.fixed.restart(sys, t, x)?,
            Method::Dopri5 => self.dp.restart(),
        }
        sys.event_indicators(t, x, &mut self.z_left)
            .map_err(SolveError::System)
    }
}
