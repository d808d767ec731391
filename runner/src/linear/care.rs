//! The continuous algebraic Riccati equation (CARE) and the LQR gain:
//!
//! ```text
//!   A' P + P A - P B R^-1 B' P + Q = 0,   K = R^-1 B' P,   u = -K x minimises  ∫ x'Q x + u'R u dt
//! ```
//!
//! P is the stabilising solution (A - B K stable). It is found in two stages:
//! 1. the matrix sign function of the Hamiltonian H = [[A, -G], [-Q, -A']], G = B R^-1 B', by
//!    Newton's iteration with determinant scaling (Roberts 1971, Byers 1987): H has no eigenvalue
//!    on the imaginary axis exactly when a stabilising solution exists, and then
//!    (sign H + I) [I; P] = 0 gives P by least squares;
//! 2. a few Newton-Kleinman steps in defect-correction form: with A_k = A - G P_k, solve the
//!    Lyapunov equation A_k' X + X A_k = -Res(P_k) and set P_{k+1} = P_k + X, which takes P to
//!    the accuracy its residual allows (the correction is small, so the Lyapunov solver's own
//!    relative error hardly matters). The Lyapunov equations are solved by the sign function too.
//!
//! Both stages are dense O(n^3) per iteration with only LU and QR (nalgebra).

use nalgebra::{Complex, DMatrix};

use super::analysis::{eigenvalues, unstabilisable_poles};

/// Why there is no LQR design for the given weights.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error("{0}")]
    Weights(String),
    #[error(
        "(A, B) is not stabilisable: the pole(s) {} cannot be moved by the inputs, so the Riccati \
         equation has no stabilising solution",
        format_poles(.0)
    )]
    NotStabilisable(Vec<Complex<f64>>),
    #[error("no stabilising solution of the Riccati equation: {0}")]
    NoSolution(String),
}

fn format_poles(poles: &[Complex<f64>]) -> String {
    poles
        .iter()
        .map(|p| format!("{:.6} {:+.6}j", p.re, p.im))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The LQR design on one linear model.
#[derive(Debug, Clone)]
pub struct Lqr {
    /// The gain, inputs x states: u = -K x.
    pub k: DMatrix<f64>,
    /// The stabilising solution of the CARE.
    pub p: DMatrix<f64>,
    /// The closed-loop poles, the eigenvalues of A - B K.
    pub poles: Vec<Complex<f64>>,
}

/// The LQR gain for x' = A x + B u with weights Q (n x n, symmetric positive semidefinite) and
/// R (m x m, symmetric positive definite).
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Lqr, DesignError> {
    let (n, m) = (a.nrows(), b.ncols());
    check_weights(n, m, q, r)?;
    let bad = unstabilisable_poles(a, b);
    if !bad.is_empty() {
        return Err(DesignError::NotStabilisable(bad));
    }
    let r_chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| DesignError::Weights("R is not positive definite".into()))?;
    let r_inv_bt = r_chol.solve(&b.transpose());
    let g = b * &r_inv_bt;
    let p = solve_care(a, &g, q)?;
    let k = &r_inv_bt * &p;
    let poles = eigenvalues(&(a - b * &k));
    Ok(Lqr { k, p, poles })
}

fn check_weights(
    n: usize,
    m: usize,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(), DesignError> {
    let bad = |message: String| Err(DesignError::Weights(message));
    if m == 0 {
        return bad("the model has no inputs: there is nothing to design a feedback for".into());
    }
    if q.shape() != (n, n) {
        return bad(format!(
            "Q is {}x{}, expected {n}x{n} (one weight per state)",
            q.nrows(),
            q.ncols()
        ));
    }
    if r.shape() != (m, m) {
        return bad(format!(
            "R is {}x{}, expected {m}x{m} (one weight per input)",
            r.nrows(),
            r.ncols()
        ));
    }
    for (name, w) in [("Q", q), ("R", r)] {
        if w.iter().any(|v| !v.is_finite()) {
            return bad(format!("{name} has a value that is not finite"));
        }
        if (w - w.transpose()).amax() > 1e-12 * w.amax() {
            return bad(format!("{name} is not symmetric"));
        }
    }
    let q_min = q.clone().symmetric_eigenvalues().min();
    if q_min < -1e-12 * q.amax().max(1.0) {
        return bad(format!(
            "Q is not positive semidefinite (its smallest eigenvalue is {q_min:e})"
        ));
    }
    let r_min = r.clone().symmetric_eigenvalues().min();
    if r_min <= 0.0 {
        return bad(format!(
            "R is not positive definite (its smallest eigenvalue is {r_min:e})"
        ));
    }
    Ok(())
}

/// The most sign-function iterations; quadratic convergence needs far fewer unless H has
/// eigenvalues close to the imaginary axis.
const SIGN_ITERATIONS: usize = 100;

/// sign(Z) by Newton's iteration Z <- (c Z + (c Z)^-1) / 2 with c = |det Z|^(-1/N) while far
/// from convergence. Fails when Z is singular or the iteration does not converge (eigenvalues on
/// or next to the imaginary axis).
fn sign(mut z: DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let big_n = z.nrows() as f64;
    let mut scaling = true;
    for _ in 0..SIGN_ITERATIONS {
        let lu = z.clone().lu();
        let u = lu.u();
        let log_det: f64 = u.diagonal().iter().map(|d| d.abs().ln()).sum();
        let inverse = lu
            .try_inverse()
            .filter(|_| log_det.is_finite())
            .ok_or("an eigenvalue lies on the imaginary axis (a singular iterate)")?;
        let c = if scaling {
            (-log_det / big_n).exp()
        } else {
            1.0
        };
        let next = (&z * c + inverse / c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            break;
        }
        if change < 1e-2 {
            scaling = false;
        }
        if change < 1e-13 {
            return Ok(z);
        }
    }
    Err(format!(
        "the sign-function iteration did not converge in {SIGN_ITERATIONS} steps (eigenvalues \
         on or next to the imaginary axis)"
    ))
}

/// X solving A X + X A' + C = 0 for a stable A, from the coupled sign iteration
/// A <- (A + A^-1)/2, C <- (C + A^-1 C A^-T)/2 (with the same scaling), X = lim C / 2.
fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let n = a.nrows();
    let (mut a, mut c) = (a.clone(), c.clone());
    let mut scaling = true;
    for _ in 0..SIGN_ITERATIONS {
        let lu = a.clone().lu();
        let log_det: f64 = lu.u().diagonal().iter().map(|d| d.abs().ln()).sum();
        let inverse = lu
            .try_inverse()
            .filter(|_| log_det.is_finite())
            .ok_or("the closed loop has a pole at 0")?;
        let s = if scaling {
            (-log_det / n as f64).exp()
        } else {
            1.0
        };
        let next = (&a * s + &inverse / s) * 0.5;
        c = (&c * s + &inverse * &c * inverse.transpose() / s) * 0.5;
        let change = (&next - &a).norm() / next.norm();
        a = next;
        if change < 1e-2 {
            scaling = false;
        }
        if change < 1e-13 {
            return Ok(c * 0.5);
        }
    }
    Err("the Lyapunov iteration did not converge (the closed loop is not stable)".into())
}

/// A' P + P A - P G P + Q.
fn residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> DMatrix<f64> {
    let pa = p * a;
    &pa.transpose() + &pa - p * g * p + q
}

/// The stabilising solution of A' P + P A - P G P + Q = 0 (G = B R^-1 B').
pub fn solve_care(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&-g);
    h.view_mut((n, 0), (n, n)).copy_from(&-q);
    h.view_mut((n, n), (n, n)).copy_from(&-a.transpose());
    let w = sign(h).map_err(|m| {
        DesignError::NoSolution(format!(
            "the Hamiltonian matrix: {m}; (Q, A) may have unobservable modes on the imaginary axis"
        ))
    })?;
    // (W + I) [I; P] = 0  =>  [W12; W22 + I] P = -[W11 + I; W21], solved by least squares.
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + DMatrix::identity(n, n)));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&-(w.view((0, 0), (n, n)) + DMatrix::identity(n, n)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&-w.view((n, 0), (n, n)));
    let qr = lhs.qr();
    let (qm, rm) = (qr.q(), qr.r());
    let diag_max = rm.diagonal().amax();
    if rm.diagonal().iter().any(|d| d.abs() <= 1e-12 * diag_max) {
        return Err(DesignError::NoSolution(
            "the stable invariant subspace of the Hamiltonian is not a graph [I; P]".into(),
        ));
    }
    let mut p = rm
        .solve_upper_triangular(&(qm.transpose() * rhs))
        .ok_or_else(|| DesignError::NoSolution("a singular triangular factor".into()))?;
    p = (&p + p.transpose()) * 0.5;

    // Newton-Kleinman in defect-correction form, kept while the residual shrinks.
    let mut res = residual(a, g, q, &p);
    for _ in 0..10 {
        let scale = p.norm().max(f64::MIN_POSITIVE);
        if res.norm() <= 1e-15 * scale * (a.norm() + g.norm() * scale) {
            break;
        }
        let closed = a - g * &p;
        let Ok(x) = lyapunov(&closed.transpose(), &res) else {
            break;
        };
        let mut candidate = &p + x;
        candidate = (&candidate + candidate.transpose()) * 0.5;
        let res_candidate = residual(a, g, q, &candidate);
        if res_candidate.norm() >= res.norm() {
            break;
        }
        p = candidate;
        res = res_candidate;
    }
    let closed_loop = eigenvalues(&(a - g * &p));
    if let Some(pole) = closed_loop.iter().find(|p| p.re >= 0.0) {
        return Err(DesignError::NoSolution(format!(
            "the solution found leaves the closed-loop pole {:.6} {:+.6}j (|P| = {:.1e}: (A, B) \
             is close to not stabilisable, too ill-conditioned for a reliable design)",
            pole.re,
            pole.im,
            p.amax()
        )));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_riccati_equation_has_its_closed_form() {
        // 2 a p - p^2 b^2 / r + q = 0  =>  p = r (a + sqrt(a^2 + b^2 q / r)) / b^2.
        let (a, b, q, r) = (0.7, 2.0, 3.0, 0.5);
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let design = lqr(&m(a), &m(b), &m(q), &m(r)).unwrap();
        let p = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(
            (design.p[(0, 0)] - p).abs() < 1e-14 * p,
            "{} vs {p}",
            design.p[(0, 0)]
        );
        assert!((design.k[(0, 0)] - b * p / r).abs() < 1e-13);
        assert!(design.poles[0].re < 0.0);
    }

    #[test]
    fn double_integrator_gain_is_the_textbook_one() {
        // x'' = u, Q = I, R = 1: K = [1, sqrt(3)].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let design = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1)).unwrap();
        assert!((design.k[(0, 0)] - 1.0).abs() < 1e-13, "{}", design.k);
        assert!(
            (design.k[(0, 1)] - 3f64.sqrt()).abs() < 1e-13,
            "{}",
            design.k
        );
        let res = residual(
            &a,
            &(&b * b.transpose()),
            &DMatrix::identity(2, 2),
            &design.p,
        );
        assert!(res.amax() < 1e-13, "{res}");
    }

    #[test]
    fn bad_weights_and_unstabilisable_pairs_are_refused() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        let err = lqr(&a, &b, &q, &r).unwrap_err();
        assert!(matches!(err, DesignError::NotStabilisable(_)), "{err}");
        assert!(err.to_string().contains("1.000000"), "{err}");
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
        let wrong = lqr(&a, &b, &DMatrix::identity(3, 3), &r).unwrap_err();
        assert!(
            wrong.to_string().contains("Q is 3x3, expected 2x2"),
            "{wrong}"
        );
        let negative = lqr(&a, &b, &q, &DMatrix::from_element(1, 1, -1.0)).unwrap_err();
        assert!(
            negative.to_string().contains("R is not positive definite"),
            "{negative}"
        );
        let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let e = lqr(&a, &b, &indefinite, &r).unwrap_err();
        assert!(
            e.to_string().contains("Q is not positive semidefinite"),
            "{e}"
        );
        // Q = 0 on an unstable plant: the unstable mode is unobservable in the cost but the
        // stabilising solution still exists (it mirrors the pole).
        let design = lqr(&a, &b, &DMatrix::zeros(2, 2), &r).unwrap();
        assert!(
            design.poles.iter().all(|p| p.re < 0.0),
            "{:?}",
            design.poles
        );
    }

    #[test]
    fn an_undamped_mode_not_seen_by_q_has_no_stabilising_solution() {
        // An oscillator the input does not reach, and no weight on it: poles +-j stay.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let err = lqr(&a, &b, &DMatrix::zeros(3, 3), &DMatrix::identity(1, 1)).unwrap_err();
        assert!(matches!(err, DesignError::NotStabilisable(_)), "{err}");
    }
}
