//! The fixed-step methods: explicit Euler and classical RK4, each step with the cubic Hermite
//! interpolant of its end values and slopes as its dense output (`dopri5::DenseStep`).

// Index loops mirror the formulas of the methods component by component.
#![allow(clippy::needless_range_loop)]

use super::{Method, OdeSystem, SolveError};
use dopri5::DenseStep;

/// The work vectors of a fixed-step method and the dense output of its last step.
pub(super) struct FixedStep {
    /// f(t, x) at the start of the next step (FSAL: the last slope of the step before).
    pub f0: Vec<f64>,
    k: [Vec<f64>; 3],
    x_stage: Vec<f64>,
    x1: Vec<f64>,
    f1: Vec<f64>,
    pub dense: DenseStep,
    /// Right-hand side evaluations so far.
    pub evaluations: u64,
}

impl FixedStep {
    pub fn new(n: usize) -> FixedStep {
        let v = || vec![0.0; n];
        FixedStep {
            f0: v(),
            k: [v(), v(), v()],
            x_stage: v(),
            x1: v(),
            f1: v(),
            dense: DenseStep::new(n),
            evaluations: 0,
        }
    }

    fn eval<S: OdeSystem>(
        sys: &mut S,
        evaluations: &mut u64,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
    ) -> Result<(), SolveError<S::Error>> {
        *evaluations += 1;
        sys.derivatives(t, x, dx).map_err(SolveError::System)
    }

    /// f(t, x) into `f0` (at the start, and after an event).
    pub fn restart<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        Self::eval(sys, &mut self.evaluations, t, x, &mut self.f0)
    }

    /// One step from (t, x) to t1 with `f0` = f(t, x); leaves the step in `dense` and its last
    /// slope in `f0`.
    pub fn step<S: OdeSystem>(
        &mut self,
        method: Method,
        sys: &mut S,
        t: f64,
        t1: f64,
        x: &[f64],
    ) -> Result<(), SolveError<S::Error>> {
        let n = x.len();
        let h = t1 - t;
        let FixedStep {
            f0,
            k: [k2, k3, k4],
            x_stage,
            x1,
            f1,
            evaluations,
            ..
        } = self;
        match method {
            Method::Euler => {
                for i in 0..n {
                    x1[i] = x[i] + h * f0[i];
                }
            }
            Method::Rk4 | Method::Dopri5 => {
                for i in 0..n {
                    x_stage[i] = x[i] + 0.5 * h * f0[i];
                }
                Self::eval(sys, evaluations, t + 0.5 * h, x_stage, k2)?;
                for i in 0..n {
                    x_stage[i] = x[i] + 0.5 * h * k2[i];
                }
                Self::eval(sys, evaluations, t + 0.5 * h, x_stage, k3)?;
                for i in 0..n {
                    x_stage[i] = x[i] + h * k3[i];
                }
                Self::eval(sys, evaluations, t + h, x_stage, k4)?;
                for i in 0..n {
                    x1[i] = x[i] + h / 6.0 * (f0[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        Self::eval(sys, evaluations, t1, x1, f1)?;
        self.dense.set_hermite(t, t1, x, f0, x1, f1);
        self.f0.copy_from_slice(&self.f1);
        Ok(())
    }
}
