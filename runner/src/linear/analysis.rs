//! What a linear model says about itself: its poles (the eigenvalues of A), stability, and the
//! ranks of controllability and observability.

use nalgebra::{Complex, DMatrix, DVector};

/// The eigenvalues of a square matrix, sorted by real part then imaginary part (a conjugate
/// pair as `re - im j`, `re + im j`).
pub fn eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    if a.nrows() == 0 {
        return Vec::new();
    }
    let mut poles: Vec<Complex<f64>> = a.clone().complex_eigenvalues().iter().copied().collect();
    // Conjugate pairs come out with equal real parts up to rounding: make them exact pairs.
    for p in &mut poles {
        if p.im.abs() <= 1e-14 * p.re.abs().max(1.0) {
            p.im = 0.0;
        }
    }
    poles.sort_by(|p, q| p.re.total_cmp(&q.re).then(p.im.total_cmp(&q.im)));
    poles
}

/// Asymptotically stable: every pole in the open left half plane.
pub fn is_stable(poles: &[Complex<f64>]) -> bool {
    poles.iter().all(|p| p.re < 0.0)
}

/// The dimension of the Krylov space span{B, A B, A^2 B, ...}: the rank of the controllability
/// matrix [B, A B, ..., A^(n-1) B], built with an orthonormal basis (each new direction
/// orthogonalised twice against the basis, kept when it is longer than a relative tolerance),
/// which stays meaningful where the powers of A would overflow or drown each other.
/// Observability is the same for (A', C').
pub fn krylov_rank(a: &DMatrix<f64>, b: &DMatrix<f64>) -> usize {
    let n = a.nrows();
    let tol = 1e-10;
    let scale_a = a.norm().max(f64::MIN_POSITIVE);
    let scale_b = b.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
    if n == 0 || scale_b == 0.0 {
        return 0;
    }
    let mut basis: Vec<DVector<f64>> = Vec::with_capacity(n);
    let mut frontier: Vec<(DVector<f64>, f64)> =
        b.column_iter().map(|c| (c.into_owned(), scale_b)).collect();
    while !frontier.is_empty() && basis.len() < n {
        let mut added = Vec::new();
        for (mut v, scale) in frontier {
            for _ in 0..2 {
                for q in &basis {
                    let r = q.dot(&v);
                    v.axpy(-r, q, 1.0);
                }
            }
            let norm = v.norm();
            if norm > tol * scale && basis.len() < n {
                v /= norm;
                basis.push(v.clone());
                added.push(v);
            }
        }
        frontier = added.into_iter().map(|v| (a * v, scale_a)).collect();
    }
    basis.len()
}

/// The poles with Re >= 0 that the inputs cannot move (PBH test: rank [A - p I, B] < n), i.e.
/// why (A, B) is not stabilisable; empty when it is.
pub fn unstabilisable_poles(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let n = a.nrows();
    let scale = a.norm().max(b.norm()).max(f64::MIN_POSITIVE);
    eigenvalues(a)
        .into_iter()
        .filter(|p| p.re >= -1e-12 * scale)
        .filter(|p| {
            let mut m = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
            for i in 0..n {
                for j in 0..n {
                    m[(i, j)] = Complex::new(a[(i, j)], 0.0);
                }
                m[(i, i)] -= p;
                for j in 0..b.ncols() {
                    m[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
                }
            }
            let sv = m.singular_values();
            sv.iter().filter(|s| **s > 1e-10 * scale).count() < n
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_double_integrator_is_controllable_from_force_and_observable_from_position_only() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        assert_eq!(krylov_rank(&a, &b), 2);
        let position = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let velocity = DMatrix::from_row_slice(1, 2, &[0.0, 1.0]);
        assert_eq!(krylov_rank(&a.transpose(), &position.transpose()), 2);
        assert_eq!(krylov_rank(&a.transpose(), &velocity.transpose()), 1);
        assert!(!is_stable(&eigenvalues(&a)));
    }

    #[test]
    fn an_unstable_mode_the_input_does_not_reach_is_named() {
        // x1' = x1 (unstable, no input), x2' = -x2 + u.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let bad = unstabilisable_poles(&a, &b);
        assert_eq!(bad.len(), 1);
        assert!((bad[0].re - 1.0).abs() < 1e-12, "{bad:?}");
        assert_eq!(krylov_rank(&a, &b), 1);
        let b2 = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
        assert!(unstabilisable_poles(&a, &b2).is_empty());
    }

    #[test]
    fn eigenvalues_come_sorted_with_exact_conjugate_pairs() {
        // Poles -1 +- 2j and -3.
        let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -2.0, -1.0, 0.0, 0.0, 0.0, -3.0]);
        let p = eigenvalues(&a);
        assert_eq!(p.len(), 3);
        assert!((p[0].re + 3.0).abs() < 1e-12 && p[0].im == 0.0);
        assert!((p[1].re + 1.0).abs() < 1e-12 && (p[1].im + 2.0).abs() < 1e-12);
        assert!((p[2].im - 2.0).abs() < 1e-12);
        assert!(is_stable(&p));
    }
}
