//! The Dormand-Prince 5(4) integrator: stages, error norm, starting step, step-size control,
//! first same as last, and the dense output of the last accepted step.
//!
//! The method is the embedded 7-stage (FSAL) Runge-Kutta pair of Dormand and Prince (1980): the
//! 5th-order solution is propagated, the 4th-order one gives the local error estimate, and the
//! 4th-order continuous extension (Hairer, Norsett, Wanner, "Solving ODEs I", section II.6) gives
//! values anywhere inside an accepted step.

// Index loops mirror the formulas of the method component by component.
#![allow(clippy::needless_range_loop)]

use crate::tableau::*;

/// Why the right-hand side could not be evaluated at a point.
#[derive(Debug, Clone, PartialEq)]
pub enum RhsError<E> {
    /// Not at this point: a shorter step may succeed (FMI 2.0 section 2.1.3, fmi2Discard from
    /// fmi2GetDerivatives). The trial step is rejected and retried at a quarter of its size.
    Retry(E),
    /// The evaluation failed; the integration ends with this error.
    Fail(E),
}

/// Why the integrator gave up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError<E> {
    #[error("step size {h:e} s at t = {t} s is too small to meet the tolerance")]
    StepSizeTooSmall { t: f64, h: f64 },
    #[error("the right-hand side is not finite at t = {t} s (component {index})")]
    NonFinite { t: f64, index: usize },
    #[error("more than {max_steps} steps between t = {t_start} s and t = {t_end} s")]
    TooManySteps {
        t_start: f64,
        t_end: f64,
        max_steps: usize,
    },
    /// The right-hand side failed (or kept refusing down to the smallest step).
    #[error("{0}")]
    Rhs(E),
}

/// Counters, for tests and diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub accepted: usize,
    pub rejected: usize,
    pub evaluations: usize,
}

/// One accepted step `[t0, t1]` with its continuous extension. The integrator keeps one and
/// refills it at every accepted step ([`DormandPrince::step`] lends it out), so stepping
/// allocates nothing. It holds the step's stages, from which [`DenseStep::interpolate`] forms
/// the continuous extension only when asked (most steps are never interpolated). A fixed-step
/// method fills one with [`DenseStep::set_hermite`] (the cubic Hermite interpolant).
#[derive(Debug, Clone)]
pub struct DenseStep {
    pub t0: f64,
    pub t1: f64,
    pub y1: Vec<f64>,
    /// The solution at `t0`.
    y0: Vec<f64>,
    /// The step size the stages were taken with (`t1 - t0` up to rounding).
    h: f64,
    /// The stages k1..k7 of the step, one after the other in one buffer of 7 n (the
    /// integrator's work vectors; see [`stages`] and [`stages_mut`]). For a Hermite step only
    /// k1 = f(t0, y0) and k7 = f(t1, y1) are used.
    k: Vec<f64>,
    /// The cubic Hermite interpolant instead of the Dormand-Prince extension.
    hermite: bool,
    /// The time the last stage `f(t_last_stage, y1)` was evaluated at: `t0 + h`, which is `t1`
    /// unless the step was cut to land on `t_end` and `t0 + (t_end - t0)` rounds away from
    /// `t_end`. When it equals `t1`, the right-hand side's last evaluation was at `(t1, y1)`.
    /// NaN when nothing was evaluated (no components).
    pub t_last_stage: f64,
}

impl DenseStep {
    /// An empty step for `n` components.
    pub fn new(n: usize) -> DenseStep {
        DenseStep {
            t0: 0.0,
            t1: 0.0,
            y1: vec![0.0; n],
            y0: vec![0.0; n],
            h: 0.0,
            k: vec![0.0; 7 * n],
            hermite: false,
            t_last_stage: f64::NAN,
        }
    }

    /// The first stage `f(t0, y0)` and the last `f(t1, y1)` (FSAL) of the step.
    pub fn first_and_last_stage(&self) -> (&[f64], &[f64]) {
        let n = self.y1.len();
        (&self.k[..n], &self.k[6 * n..7 * n])
    }

    /// The step `[t0, t1]` of a fixed-step method: from `y0` with slope `f0` to `y1` with slope
    /// `f1`, interpolated by the cubic Hermite polynomial (the Dormand-Prince form with its
    /// last term zero).
    pub fn set_hermite(
        &mut self,
        t0: f64,
        t1: f64,
        y0: &[f64],
        f0: &[f64],
        y1: &[f64],
        f1: &[f64],
    ) {
        let n = self.y1.len();
        self.t0 = t0;
        self.t1 = t1;
        self.h = t1 - t0;
        self.y0.copy_from_slice(y0);
        self.y1.copy_from_slice(y1);
        self.k[..n].copy_from_slice(f0);
        self.k[6 * n..7 * n].copy_from_slice(f1);
        self.hermite = true;
        self.t_last_stage = t1;
    }

    /// The interpolated solution at `t` (4th order, continuous; in `[t0, t1]`, or a little
    /// past it as an extrapolation).
    pub fn interpolate(&self, t: f64, out: &mut [f64]) {
        if t == self.t1 {
            out.copy_from_slice(&self.y1);
            return;
        }
        let h = self.t1 - self.t0;
        let theta = if h == 0.0 { 1.0 } else { (t - self.t0) / h };
        let theta1 = 1.0 - theta;
        let n = self.y1.len();
        assert_eq!(out.len(), n, "interpolation buffer length");
        let h = self.h;
        let (y0, y1) = (&self.y0[..n], &self.y1[..n]);
        let [k1, _, k3, k4, k5, k6, k7] = stages(&self.k, n);
        for i in 0..n {
            // The coefficients of the continuous extension (Hairer, Norsett, Wanner, II.6).
            let dy = y1[i] - y0[i];
            let bspl = h * k1[i] - dy;
            let r3 = dy - h * k7[i] - bspl;
            let r4 = if self.hermite {
                0.0
            } else {
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i])
            };
            out[i] = y0[i] + theta * (dy + theta1 * (bspl + theta * (r3 + theta1 * r4)));
        }
    }
}

/// The seven stages, each of length `n`, of a buffer of at least 7 `n` (one bounds check).
#[inline(always)]
fn stages(k: &[f64], n: usize) -> [&[f64]; 7] {
    let k = &k[..7 * n];
    let (k1, r) = k.split_at(n);
    let (k2, r) = r.split_at(n);
    let (k3, r) = r.split_at(n);
    let (k4, r) = r.split_at(n);
    let (k5, r) = r.split_at(n);
    let (k6, k7) = r.split_at(n);
    [k1, k2, k3, k4, k5, k6, k7]
}

/// [`stages`], mutable.
#[inline(always)]
fn stages_mut(k: &mut [f64], n: usize) -> [&mut [f64]; 7] {
    let k = &mut k[..7 * n];
    let (k1, r) = k.split_at_mut(n);
    let (k2, r) = r.split_at_mut(n);
    let (k3, r) = r.split_at_mut(n);
    let (k4, r) = r.split_at_mut(n);
    let (k5, r) = r.split_at_mut(n);
    let (k6, k7) = r.split_at_mut(n);
    [k1, k2, k3, k4, k5, k6, k7]
}

/// The right-hand side `f(t, y, dy)` of an integration.
pub trait Rhs<E>: FnMut(f64, &[f64], &mut [f64]) -> Result<(), RhsError<E>> {}
impl<E, F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), RhsError<E>>> Rhs<E> for F {}

/// The error of a first-stage evaluation, which a shorter step cannot avoid.
fn fatal<E>(e: RhsError<E>) -> StepError<E> {
    match e {
        RhsError::Retry(e) | RhsError::Fail(e) => StepError::Rhs(e),
    }
}

/// The Dormand-Prince 5(4) integrator. Its only memory between calls is the proposed next step
/// size `h_next` (part of the FMU state); the stage vectors and the dense output of the last
/// accepted step are work buffers sized once in [`DormandPrince::new`].
#[derive(Debug, Clone)]
pub struct DormandPrince {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: Vec<f64>,
    /// Step size proposed for the next step (None: choose one automatically).
    pub h_next: Option<f64>,
    /// Largest step (None: unbounded).
    pub h_max: Option<f64>,
    /// Step limit per `integrate` call.
    pub max_steps: usize,
    pub stats: Stats,
    y_stage: Vec<f64>,
    /// The last accepted step (its `y1` also holds the trial solution while a step is tried).
    dense: DenseStep,
    /// `Some(t)`: the last stage (k7) of `dense.k` holds `f(t, dense.y1)` from the last
    /// accepted step, with the right-hand side unchanged since (first same as last, see
    /// [`DormandPrince::step`]).
    fsal_t: Option<f64>,
}

impl DormandPrince {
    /// An integrator for `n` components with relative tolerance `rtol` and absolute tolerance
    /// `rtol * nominal_i` (the scale a component is measured in).
    pub fn new(rtol: f64, nominals: &[f64]) -> Self {
        let atol = nominals
            .iter()
            .map(|&x| rtol * x.abs().max(1e-300))
            .collect();
        Self::with_atol(rtol, atol)
    }

    /// An integrator with relative tolerance `rtol` and the absolute tolerances `atol` (one per
    /// component).
    pub fn with_atol(rtol: f64, atol: Vec<f64>) -> Self {
        let n = atol.len();
        DormandPrince {
            rtol,
            atol,
            h_next: None,
            h_max: None,
            max_steps: 1_000_000,
            stats: Stats::default(),
            y_stage: vec![0.0; n],
            dense: DenseStep::new(n),
            fsal_t: None,
        }
    }

    pub fn dim(&self) -> usize {
        self.atol.len()
    }

    fn check_finite<E>(t: f64, dy: &[f64]) -> Result<(), StepError<E>> {
        match dy.iter().position(|x| !x.is_finite()) {
            Some(index) => Err(StepError::NonFinite { t, index }),
            None => Ok(()),
        }
    }

    /// The scaled RMS norm of `e` against `atol_i + rtol max(|y_i|, |y1_i|)` (Hairer, Norsett,
    /// Wanner II.4, Eq. 4.11).
    #[inline(always)]
    fn norm(&self, e: impl Fn(usize) -> f64, y: &[f64], y1: &[f64]) -> f64 {
        let n = y.len();
        if n == 0 {
            return 0.0;
        }
        let (y1, atol) = (&y1[..n], &self.atol[..n]);
        let mut sum = 0.0;
        for i in 0..n {
            let sc = atol[i] + self.rtol * y[i].abs().max(y1[i].abs());
            sum += (e(i) / sc).powi(2);
        }
        (sum / n as f64).sqrt()
    }

    /// The starting step of Hairer & Wanner (section II.4), given f0 = f(t0, y0) in `k[0]`.
    /// `k[1]` holds f(t0 + h0, y0 + h0 f0) meanwhile (the stages overwrite it afterwards).
    fn initial_step<E, F: Rhs<E>>(
        &mut self,
        f: &mut F,
        t0: f64,
        y0: &[f64],
        span: f64,
    ) -> Result<f64, StepError<E>> {
        let n = self.dim();
        if n == 0 {
            return Ok(span);
        }
        let d0 = self.norm(|i| y0[i], y0, y0);
        let d1 = self.norm(|i| self.dense.k[i], y0, y0);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(span);
        {
            let [k1, ..] = stages(&self.dense.k, n);
            for i in 0..n {
                self.y_stage[i] = y0[i] + h0 * k1[i];
            }
        }
        {
            let [_, k2, ..] = stages_mut(&mut self.dense.k, n);
            f(t0 + h0, &self.y_stage, k2).map_err(fatal)?;
        }
        self.stats.evaluations += 1;
        let [k1, k2, ..] = stages(&self.dense.k, n);
        Self::check_finite(t0 + h0, k2)?;
        let d2 = self.norm(|i| k2[i] - k1[i], y0, y0) / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(1.0 / 5.0)
        };
        Ok((100.0 * h0).min(h1).min(span))
    }

    /// Takes one accepted step from `(t, y)` towards `t_end` (never past it) and returns it with
    /// its dense output, which the integrator keeps until the next call. Rejected trials (error
    /// too large, or a trial point the right-hand side refused with [`RhsError::Retry`]) are
    /// retried with smaller steps. Allocates nothing.
    ///
    /// Without components (`y` empty) `f` is not called: it would return nothing.
    ///
    /// First same as last: when `t` and `y` are bit for bit the end point of the last accepted
    /// step and its last stage was evaluated at that same time, that stage `f(t, y)` serves as
    /// this step's first one instead of a new evaluation. The caller must call
    /// [`DormandPrince::rhs_changed`] whenever `f` itself changes (an input or parameter set).
    ///
    /// Inlined into its caller so that, when the caller passes a `y` of a length known at
    /// compile time (`&y[..N]`), the loops over the components are unrolled for that length.
    #[inline(always)]
    pub fn step<E, F: Rhs<E>>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64],
        t_end: f64,
    ) -> Result<&DenseStep, StepError<E>> {
        let n = y.len();
        assert_eq!(n, self.dim(), "state vector length");
        let span = t_end - t;
        let reuse = self.fsal_t.is_some_and(|tf| tf.to_bits() == t.to_bits())
            && y.iter()
                .zip(&self.dense.y1)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        // The stages are overwritten from here on.
        self.fsal_t = None;
        self.dense.hermite = false;
        if reuse {
            // k7 = f(t, y) of the last accepted step becomes k1; k7 is recomputed by the stages.
            self.dense.k.copy_within(6 * n..7 * n, 0);
        } else if n > 0 {
            let k1 = &mut self.dense.k[..n];
            f(t, y, k1).map_err(fatal)?;
            self.stats.evaluations += 1;
            Self::check_finite(t, k1)?;
        }
        let mut h = match self.h_next {
            Some(h) if h > 0.0 && h.is_finite() => h,
            _ => self.initial_step(f, t, y, span)?,
        };
        if let Some(h_max) = self.h_max {
            h = h.min(h_max);
        }
        let mut rejected_last = false;
        loop {
            // Land exactly on t_end when close to it (no sliver step left over).
            let last = h >= span * (1.0 - 1e-12) || t + h >= t_end;
            if last {
                h = span;
            }
            let h_min = 16.0 * f64::EPSILON * t.abs().max(t_end.abs()).max(1e-300);
            if h <= h_min && !last {
                return Err(StepError::StepSizeTooSmall { t, h });
            }
            if n > 0 {
                let tried = Self::stages(
                    &mut self.dense.k,
                    &mut self.y_stage,
                    f,
                    t,
                    y,
                    h,
                    &mut self.dense.y1,
                );
                self.stats.evaluations += tried.0;
                match tried.1 {
                    Ok(()) => {}
                    Err(RhsError::Retry(e)) => {
                        // The model refused a trial point: a quarter of the step.
                        self.stats.rejected += 1;
                        rejected_last = true;
                        h *= 0.25;
                        if h <= h_min {
                            return Err(StepError::Rhs(e));
                        }
                        continue;
                    }
                    Err(RhsError::Fail(e)) => return Err(StepError::Rhs(e)),
                }
            }
            // Every vector resliced to exactly n: the loops below index without bounds checks.
            let [k1, _, k3, k4, k5, k6, k7] = stages(&self.dense.k, n);
            // Error estimate (RMS norm scaled by the tolerances).
            let err = self.norm(
                |i| {
                    h * (E1 * k1[i]
                        + E3 * k3[i]
                        + E4 * k4[i]
                        + E5 * k5[i]
                        + E6 * k6[i]
                        + E7 * k7[i])
                },
                y,
                &self.dense.y1,
            );
            if !err.is_finite() {
                self.stats.rejected += 1;
                h *= 0.2;
                rejected_last = true;
                continue;
            }
            // Step-size controller (see the crate documentation): h_new = h * 0.9 * err^(-1/5),
            // limited to [0.2, 5] h. Only computed where it is used (a final step shortened to
            // land on t_end keeps h_next).
            let factor = || {
                if err == 0.0 {
                    5.0
                } else {
                    (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
                }
            };
            if err <= 1.0 {
                self.stats.accepted += 1;
                // A final step shortened to hit t_end says little about the next step size.
                if !(last && h < self.h_next.unwrap_or(0.0)) {
                    let fac = factor();
                    let fac = if rejected_last { fac.min(1.0) } else { fac };
                    let mut h_new = h * fac;
                    if let Some(h_max) = self.h_max {
                        h_new = h_new.min(h_max);
                    }
                    self.h_next = Some(h_new);
                }
                let t1 = if last { t_end } else { t + h };
                // The continuous extension is formed from y0, y1, h and the stages when
                // interpolated.
                self.dense.y0[..n].copy_from_slice(y);
                self.dense.h = h;
                // The last stage was evaluated at t + h (see `stages`), which the next step
                // may reuse if it starts there. Without components nothing was evaluated.
                let t_last_stage = if n > 0 { t + h } else { f64::NAN };
                self.fsal_t = (n > 0).then_some(t_last_stage);
                self.dense.t0 = t;
                self.dense.t1 = t1;
                self.dense.t_last_stage = t_last_stage;
                return Ok(&self.dense);
            }
            self.stats.rejected += 1;
            rejected_last = true;
            h *= factor().min(1.0);
        }
    }

    /// Tells the integrator that `f(t, y) = dy` for the current right-hand side (the caller has
    /// just evaluated it): the next [`DormandPrince::step`] from exactly `(t, y)` takes `dy` as
    /// its first stage instead of evaluating `f` there. Ends the last step's dense output.
    pub fn set_first_stage(&mut self, t: f64, y: &[f64], dy: &[f64]) {
        let n = y.len();
        assert!(n == self.dim() && dy.len() == n, "state vector length");
        if n == 0 {
            return;
        }
        self.dense.y1[..n].copy_from_slice(y);
        self.dense.k[6 * n..7 * n].copy_from_slice(dy);
        self.fsal_t = Some(t);
    }

    /// The right-hand side changed (an input or a parameter was set, the model was reset or
    /// restored): the last stage of the previous step is no longer `f` at its end point, so the
    /// next [`DormandPrince::step`] evaluates its first stage afresh.
    pub fn rhs_changed(&mut self) {
        self.fsal_t = None;
    }

    /// After an event: the right-hand side changed and the solution may jump, so the next step
    /// starts with a fresh starting step size as well.
    pub fn restart(&mut self) {
        self.rhs_changed();
        self.h_next = None;
    }

    /// The seven stages (six evaluations of `f`, `k[0]` is given) of one trial step of size `h`;
    /// the 5th-order result goes to `y1` and `k[6] = f(t + h, y1)` (first-same-as-last).
    /// Returns how many evaluations were made, and the first failure. A non-finite stage makes
    /// the error estimate non-finite, which shrinks the step (a rejected trial, handled by the
    /// caller).
    #[inline(always)]
    fn stages<E, F: Rhs<E>>(
        k: &mut [f64],
        ys: &mut [f64],
        f: &mut F,
        t: f64,
        y: &[f64],
        h: f64,
        y1: &mut [f64],
    ) -> (usize, Result<(), RhsError<E>>) {
        let n = y.len();
        // Resliced to exactly n so that the loops index without bounds checks.
        let (ys, y1) = (&mut ys[..n], &mut y1[..n]);
        let [k1, k2, k3, k4, k5, k6, k7] = stages_mut(k, n);
        let mut done = 0;
        let mut run = || -> Result<(), RhsError<E>> {
            for i in 0..n {
                ys[i] = y[i] + h * A21 * k1[i];
            }
            f(t + C2 * h, ys, k2)?;
            done += 1;
            for i in 0..n {
                ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
            }
            f(t + C3 * h, ys, k3)?;
            done += 1;
            for i in 0..n {
                ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
            }
            f(t + C4 * h, ys, k4)?;
            done += 1;
            for i in 0..n {
                ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
            }
            f(t + C5 * h, ys, k5)?;
            done += 1;
            for i in 0..n {
                ys[i] = y[i]
                    + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
            }
            f(t + h, ys, k6)?;
            done += 1;
            for i in 0..n {
                y1[i] = y[i]
                    + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
            }
            f(t + h, y1, k7)?;
            done += 1;
            Ok(())
        };
        let result = run();
        (done, result)
    }

    /// Integrates from `(t0, y)` to `t_end`, overwriting `y` with the solution at `t_end`.
    pub fn integrate<E, F: Rhs<E>>(
        &mut self,
        f: &mut F,
        t0: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> Result<(), StepError<E>> {
        // `f` may differ from the right-hand side of an earlier call.
        self.rhs_changed();
        let mut t = t0;
        let mut steps = 0;
        while t < t_end {
            let s = self.step(f, t, y, t_end)?;
            y.copy_from_slice(&s.y1);
            t = s.t1;
            steps += 1;
            if steps > self.max_steps {
                return Err(StepError::TooManySteps {
                    t_start: t0,
                    t_end,
                    max_steps: self.max_steps,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A right-hand side that cannot fail.
    fn ok(
        mut f: impl FnMut(f64, &[f64], &mut [f64]),
    ) -> impl FnMut(f64, &[f64], &mut [f64]) -> Result<(), RhsError<()>> {
        move |t, y, dy| {
            f(t, y, dy);
            Ok(())
        }
    }

    #[test]
    fn exponential_decay_meets_tolerance() {
        // y' = -lambda y, y(0) = 1: y(t) = exp(-lambda t).
        let lambda = 2.5;
        for &rtol in &[1e-4, 1e-6, 1e-8, 1e-10] {
            let mut dp = DormandPrince::new(rtol, &[1.0]);
            let mut y = [1.0];
            dp.integrate(
                &mut ok(|_t, y: &[f64], dy: &mut [f64]| dy[0] = -lambda * y[0]),
                0.0,
                &mut y,
                3.0,
            )
            .unwrap();
            let exact = (-lambda * 3.0f64).exp();
            let err = (y[0] - exact).abs();
            // Global error stays within a small multiple of the tolerance (times the scale 1).
            assert!(err < 10.0 * rtol, "rtol {rtol}: error {err:e}");
            assert!(dp.stats.accepted > 0);
        }
    }

    #[test]
    fn harmonic_oscillator_is_accurate_and_tighter_tolerance_is_more_accurate() {
        // x'' = -w^2 x, x(0) = 1, x'(0) = 0: x = cos(w t), x' = -w sin(w t).
        let w = 3.0;
        let t_end = 10.0;
        let mut errors = vec![];
        let mut steps = vec![];
        for &rtol in &[1e-5, 1e-8] {
            let mut dp = DormandPrince::new(rtol, &[1.0, 1.0]);
            let mut y = [1.0, 0.0];
            let mut rhs = ok(|_t: f64, y: &[f64], dy: &mut [f64]| {
                dy[0] = y[1];
                dy[1] = -w * w * y[0];
            });
            dp.integrate(&mut rhs, 0.0, &mut y, t_end).unwrap();
            let e0 = (y[0] - (w * t_end).cos()).abs();
            let e1 = (y[1] + w * (w * t_end).sin()).abs();
            let err = e0.max(e1 / w);
            assert!(err < 100.0 * rtol, "rtol {rtol}: error {err:e}");
            errors.push(err);
            steps.push(dp.stats.accepted);
        }
        assert!(errors[1] < errors[0] / 100.0, "{errors:?}");
        assert!(steps[1] > steps[0], "{steps:?}");
    }

    #[test]
    fn lands_exactly_on_end_time() {
        let mut dp = DormandPrince::new(1e-6, &[1.0]);
        let mut t = 0.0;
        let mut y = vec![1.0];
        let t_end = 0.1 + 0.2; // not representable exactly
        while t < t_end {
            let s = dp
                .step(
                    &mut ok(|_t, y: &[f64], dy: &mut [f64]| dy[0] = -y[0]),
                    t,
                    &y,
                    t_end,
                )
                .unwrap();
            y = s.y1.clone();
            t = s.t1;
        }
        assert_eq!(t, t_end);
    }

    #[test]
    fn dense_output_is_accurate_inside_steps() {
        // y' = cos(t), y(0) = 0: y = sin(t). Take big steps and compare interpolants.
        let mut dp = DormandPrince::new(1e-9, &[1.0]);
        let mut t = 0.0;
        let mut y = vec![0.0];
        let mut worst: f64 = 0.0;
        let mut out = [0.0];
        while t < 6.0 {
            let s = dp
                .step(
                    &mut ok(|t, _y: &[f64], dy: &mut [f64]| dy[0] = t.cos()),
                    t,
                    &y,
                    6.0,
                )
                .unwrap();
            for j in 0..=10 {
                let tj = s.t0 + (s.t1 - s.t0) * j as f64 / 10.0;
                s.interpolate(tj, &mut out);
                worst = worst.max((out[0] - tj.sin()).abs());
            }
            y = s.y1.clone();
            t = s.t1;
        }
        assert!(worst < 1e-7, "dense output error {worst:e}");
    }

    /// Steps of a time-dependent oscillator in pieces of `piece` (as communication steps):
    /// `forget` the last stage before every step, or `hand_in` f(t, y) at each piece's start.
    fn pieces(forget: bool, hand_in: bool, piece: f64) -> (Vec<f64>, Stats) {
        let mut rhs = ok(|t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -4.0 * y[0] - 0.1 * y[1] + t.sin();
        });
        let mut dp = DormandPrince::new(1e-7, &[1.0, 1.0]);
        let (mut t, mut y) = (0.0, vec![1.0, 0.0]);
        let mut trace = vec![];
        for i in 0..40 {
            let t_end = (i + 1) as f64 * piece;
            if hand_in {
                dp.rhs_changed();
                let mut dy = [0.0; 2];
                rhs(t, &y, &mut dy).unwrap();
                dp.set_first_stage(t, &y, &dy);
            }
            while t < t_end {
                if forget {
                    dp.rhs_changed();
                }
                let s = dp.step(&mut rhs, t, &y, t_end).unwrap();
                let mut mid = [0.0; 2];
                s.interpolate(0.5 * (s.t0 + s.t1), &mut mid);
                trace.extend_from_slice(&mid);
                y.copy_from_slice(&s.y1);
                t = s.t1;
                trace.extend_from_slice(&y);
            }
        }
        (trace, dp.stats)
    }

    #[test]
    fn first_same_as_last_changes_no_number() {
        // Pieces shorter and longer than the steps: steps cut to land on a piece's end, and
        // several steps per piece.
        for piece in [0.01, 0.37] {
            let (reused, s_reused) = pieces(false, false, piece);
            let (fresh, s_fresh) = pieces(true, false, piece);
            let (handed, s_handed) = pieces(false, true, piece);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&reused), bits(&fresh), "piece {piece}");
            assert_eq!(bits(&handed), bits(&fresh), "piece {piece}");
            assert_eq!(s_reused.accepted, s_fresh.accepted);
            let trials = s_fresh.accepted + s_fresh.rejected;
            // Fresh: seven evaluations per trial, one more for the starting step size. Handed
            // in: the integrator evaluates six stages per trial only. Reused: the first stage
            // of a step is the last of the one before, except where a step cut to land on the
            // piece's end evaluated its last stage off the end point.
            assert_eq!(s_fresh.evaluations, 7 * trials + 1, "{s_fresh:?}");
            assert_eq!(s_handed.evaluations, 6 * trials + 1, "{s_handed:?}");
            assert!(
                s_reused.evaluations < s_fresh.evaluations
                    && s_reused.evaluations >= 6 * trials + 2,
                "{s_reused:?} vs {s_fresh:?}"
            );
        }
    }

    #[test]
    fn non_finite_rhs_is_an_error() {
        let mut dp = DormandPrince::new(1e-6, &[1.0]);
        let mut y = [1.0];
        let r = dp.integrate(
            &mut ok(|_t, _y: &[f64], dy: &mut [f64]| dy[0] = f64::NAN),
            0.0,
            &mut y,
            1.0,
        );
        assert!(
            matches!(r, Err(StepError::NonFinite { index: 0, .. })),
            "{r:?}"
        );
    }

    #[test]
    fn a_refused_trial_point_is_retried_shorter_and_a_failure_ends_the_step() {
        // x' = 1, but the model refuses any point beyond x = 0.31 (as fmi2Discard would):
        // the step towards 1 is cut until its trial points stay below.
        let mut dp = DormandPrince::new(1e-6, &[1.0]);
        dp.h_next = Some(1.0);
        let mut refusals = 0;
        let mut rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
            if y[0] > 0.31 {
                refusals += 1;
                return Err(RhsError::Retry("beyond 0.31"));
            }
            dy[0] = 1.0;
            Ok(())
        };
        let s = dp.step(&mut rhs, 0.0, &[0.0], 1.0).unwrap();
        assert!(s.t1 > 0.0 && s.y1[0] <= 0.31 && (s.y1[0] - s.t1).abs() < 1e-12);
        assert!(refusals > 0 && dp.stats.rejected > 0, "{:?}", dp.stats);
        let mut fails = |_t: f64, y: &[f64], dy: &mut [f64]| {
            if y[0] > 0.5 {
                return Err(RhsError::Fail("broken"));
            }
            dy[0] = 1.0;
            Ok(())
        };
        let mut dp = DormandPrince::new(1e-6, &[1.0]);
        dp.h_next = Some(1.0);
        assert_eq!(
            dp.step(&mut fails, 0.0, &[0.0], 1.0).unwrap_err(),
            StepError::Rhs("broken")
        );
    }

    #[test]
    fn the_hermite_step_interpolates_a_cubic_exactly() {
        // y = t^3 on [1, 2]: values and slopes at the ends determine it.
        let mut s = DenseStep::new(1);
        s.set_hermite(1.0, 2.0, &[1.0], &[3.0], &[8.0], &[12.0]);
        let mut out = [0.0];
        for t in [1.0, 1.25, 1.5, 1.9, 2.0] {
            s.interpolate(t, &mut out);
            assert!((out[0] - t * t * t).abs() < 1e-12, "t = {t}: {}", out[0]);
        }
    }
}
