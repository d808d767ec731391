//! Forward-mode dual numbers `re + du ε` (ε² = 0) for exact directional derivatives.
//!
//! Evaluating a model's equations on `Dual` with the knowns seeded by a direction `dv_known`
//! gives, in the `du` parts of the unknowns, the directional derivative `J · dv_known` exactly
//! (no truncation error, unlike finite differences). Used by `fmi2GetDirectionalDerivative` and
//! by `describe` to compute the dependencies of the ModelStructure.

use crate::model::Scalar;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A dual number: value `re` and first-order perturbation `du`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dual {
    pub re: f64,
    pub du: f64,
}

impl Dual {
    pub const fn new(re: f64, du: f64) -> Self {
        Dual { re, du }
    }

    /// A value whose derivative is seeded with 1 (the variable we differentiate by).
    pub const fn variable(re: f64) -> Self {
        Dual { re, du: 1.0 }
    }

    /// A constant (derivative zero).
    pub const fn constant(re: f64) -> Self {
        Dual { re, du: 0.0 }
    }
}

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual::new(self.re + o.re, self.du + o.du)
    }
}

impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual::new(self.re - o.re, self.du - o.du)
    }
}

impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual::new(self.re * o.re, self.du * o.re + self.re * o.du)
    }
}

impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        // (a/b)' = (a' b - a b') / b^2 = (a' - (a/b) b') / b
        let q = self.re / o.re;
        Dual::new(q, (self.du - q * o.du) / o.re)
    }
}

impl Neg for Dual {
    type Output = Dual;
    fn neg(self) -> Dual {
        Dual::new(-self.re, -self.du)
    }
}

impl Scalar for Dual {
    fn c(value: f64) -> Self {
        Dual::constant(value)
    }
    fn re(self) -> f64 {
        self.re
    }
    fn sin(self) -> Self {
        Dual::new(self.re.sin(), self.du * self.re.cos())
    }
    fn cos(self) -> Self {
        Dual::new(self.re.cos(), -self.du * self.re.sin())
    }
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Dual::constant(1.0);
        }
        // d(x^n) = n x^(n-1) dx
        Dual::new(
            self.re.powi(n),
            f64::from(n) * self.re.powi(n - 1) * self.du,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<T: Scalar>(x: T) -> T {
        // f(x) = x^3 sin(x) / (1 + cos(x)^2) - 2 x
        x.powi(3) * x.sin() / (T::c(1.0) + x.cos().powi(2)) - T::c(2.0) * x
    }

    fn f_prime(x: f64) -> f64 {
        let g = x.powi(3) * x.sin();
        let dg = 3.0 * x * x * x.sin() + x.powi(3) * x.cos();
        let h = 1.0 + x.cos().powi(2);
        let dh = -2.0 * x.cos() * x.sin();
        (dg * h - g * dh) / (h * h) - 2.0
    }

    #[test]
    fn derivative_matches_hand_derivation() {
        for &x in &[-2.3, -0.4, 0.0, 0.7, 1.9, 3.1] {
            let d = f(Dual::variable(x));
            assert!((d.re - f(x)).abs() <= 1e-15 * f(x).abs().max(1.0));
            assert!(
                (d.du - f_prime(x)).abs() <= 1e-12 * f_prime(x).abs().max(1.0),
                "x = {x}: {} vs {}",
                d.du,
                f_prime(x)
            );
        }
    }

    #[test]
    fn negative_powers_and_division() {
        let x = Dual::variable(1.5);
        let y = x.powi(-2);
        assert!((y.du - (-2.0 * 1.5f64.powi(-3))).abs() < 1e-15);
        let z = Dual::c(1.0) / x;
        assert!((z.du + 1.0 / (1.5 * 1.5)).abs() < 1e-15);
        assert_eq!(x.powi(0), Dual::constant(1.0));
    }
}
