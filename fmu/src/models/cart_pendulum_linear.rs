//! Cart with pendulum, linearised about the hanging position beta = 0 (notes Eqs. 2.40-2.44,
//! with the (m l)^2 g factor of a23 corrected; MODELS.md section 3).
//!
//! x = (z, z', beta, beta') (2.37) and x' = A x + B f (2.43). The linearisation assumes small
//! motion (cos beta ~ 1, sin beta ~ beta, beta'^2 terms dropped); the FMU warns once |beta| exceeds
//! `BETA_SMALL` = 0.2 rad, where sin beta differs from beta by 0.7 % and cos beta from 1 by 2 %.

use super::cart_pendulum::{check_cart_pendulum_parameters, defaults};
use super::{derivative, input, parameter, state_output};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Validity, Var};

/// The model of Eq. 2.43 as an FMU.
pub struct CartPendulumLinear;

/// Largest |beta| [rad] for which the small-motion assumption is taken to hold.
pub const BETA_SMALL: f64 = 0.2;

const F: usize = 0;
const Z: usize = 1;
const Z_DOT: usize = 2;
const BETA: usize = 3;
const BETA_DOT: usize = 4;
const DER_Z: usize = 5;
const DER_Z_DOT: usize = 6;
const DER_BETA: usize = 7;
const DER_BETA_DOT: usize = 8;
const M_CART: usize = 9;
const M_PEND: usize = 10;
const J_CM: usize = 11;
const L: usize = 12;
const D: usize = 13;
const G: usize = 14;

const VARIABLES: &[Var] = &[
    input(F, "f", "N", 0.0, "Horizontal force applied to the cart"),
    state_output(Z, "z", "m", 0.0, "Cart position (state x1)"),
    state_output(Z_DOT, "z_dot", "m/s", 0.0, "Cart velocity (state x2)"),
    state_output(
        BETA,
        "beta",
        "rad",
        0.1,
        "Pendulum angle from the downward vertical (state x3)",
    ),
    state_output(
        BETA_DOT,
        "beta_dot",
        "rad/s",
        0.0,
        "Pendulum angular rate (state x4)",
    ),
    derivative(DER_Z, "der(z)", "m/s", Z, "Derivative of z"),
    derivative(
        DER_Z_DOT,
        "der(z_dot)",
        "m/s2",
        Z_DOT,
        "Derivative of z_dot",
    ),
    derivative(DER_BETA, "der(beta)", "rad/s", BETA, "Derivative of beta"),
    derivative(
        DER_BETA_DOT,
        "der(beta_dot)",
        "rad/s2",
        BETA_DOT,
        "Derivative of beta_dot",
    ),
    parameter(M_CART, "M", "kg", defaults::M, "Cart mass"),
    parameter(M_PEND, "m", "kg", defaults::M_PEND, "Pendulum mass"),
    parameter(
        J_CM,
        "J_CM",
        "kg.m2",
        defaults::J_CM,
        "Pendulum inertia about its centre of mass",
    ),
    parameter(
        L,
        "l",
        "m",
        defaults::L,
        "Distance from the pivot to the pendulum's centre of mass",
    ),
    parameter(
        D,
        "D",
        "N.s/m",
        defaults::D,
        "Viscous friction coefficient of the rail",
    ),
    parameter(G, "g", "m/s2", defaults::G, "Gravitational acceleration"),
];

/// The non-trivial entries of A and B (Eqs. 2.41/2.42).
#[derive(Debug, Clone, Copy)]
pub struct Coefficients<T> {
    pub a22: T,
    pub a23: T,
    pub a42: T,
    pub a43: T,
    pub b2: T,
    pub b4: T,
}

/// A and B about the hanging position (`upright == false`, Eq. 2.41 corrected) or about the upright
/// position beta = pi + delta (`upright == true`, MODELS.md: a42, a43 and b4 change sign), from
/// M, m, J_CM, l, D, g.
pub fn coefficients<T: Scalar>(
    m_c: T,
    m: T,
    j: T,
    l: T,
    d: T,
    g: T,
    upright: bool,
) -> Coefficients<T> {
    let ml = m * l;
    let j_p = j + m * l * l; // J_CM + m l^2
    let n0 = (m_c + m) * j + m * m_c * l * l; // Eq. 2.41 denominator: (M + m) J_CM + m M l^2
    let sign = T::c(if upright { -1.0 } else { 1.0 });
    Coefficients {
        a22: -(d * j_p) / n0,                   // Eq. 2.41: a22
        a23: ml * ml * g / n0,                  // Eq. 2.41: a23, (m l)^2 g corrected
        a42: sign * ml * d / n0,                // Eq. 2.41: a42
        a43: -(sign * ml * g * (m_c + m)) / n0, // Eq. 2.41: a43
        b2: j_p / n0,                           // Eq. 2.41: b2
        b4: -(sign * ml) / n0,                  // Eq. 2.41: b4
    }
}

/// (A, B) of Eq. 2.44 as arrays, from `[M, m, J_CM, l, D, g]`.
pub fn state_space(parameters: [f64; 6], upright: bool) -> ([[f64; 4]; 4], [f64; 4]) {
    let [m_c, m, j, l, d, g] = parameters;
    let c = coefficients(m_c, m, j, l, d, g, upright);
    let a = [
        [0.0, 1.0, 0.0, 0.0],
        [0.0, c.a22, c.a23, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, c.a42, c.a43, 0.0],
    ];
    (a, [0.0, c.b2, 0.0, c.b4])
}

impl Model for CartPendulumLinear {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "CartPendulumLinear",
        description: "Cart with a pendulum linearised about beta = 0, x' = A x + B f (lecture \
                      notes Eqs. 2.40-2.44, a23 corrected to (m l)^2 g / N0)",
        equations: "Section 2.4, Eqs. 2.38-2.44: the model linearised about beta = 0, x' = A x + B f (2.42), with a23 = (m l)^2 g / N0.",
        variables: VARIABLES,
        number_of_event_indicators: 0,
        // A small swing released at beta = 0.1 rad, inside the linear range.
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 10.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (f, z_dot, beta, beta_dot) = (v[F], v[Z_DOT], v[BETA], v[BETA_DOT]);
        let c = coefficients(v[M_CART], v[M_PEND], v[J_CM], v[L], v[D], v[G], false);
        v[DER_Z] = z_dot; // Eq. 2.40: x1' = x2
        v[DER_Z_DOT] = c.a22 * z_dot + c.a23 * beta + c.b2 * f; // Eq. 2.40: x2'
        v[DER_BETA] = beta_dot; // Eq. 2.40: x3' = x4
        v[DER_BETA_DOT] = c.a42 * z_dot + c.a43 * beta + c.b4 * f; // Eq. 2.40: x4'
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        check_cart_pendulum_parameters(VARIABLES, v, [M_CART, M_PEND, J_CM, L, D, G])
    }

    fn validity(v: &[f64]) -> Validity {
        let beta = v[BETA];
        if beta.abs() > BETA_SMALL {
            Validity::Warning(format!(
                "|beta| = {} rad exceeds {BETA_SMALL} rad: the small-motion assumption of the \
                 linearised cart-pendulum (Eq. 2.40, sin beta ~ beta) no longer holds",
                beta.abs()
            ))
        } else {
            Validity::Valid
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cosim::start_values;
    use crate::model::Model;
    use crate::models::CartPendulum;
    use crate::models::testing::{Lcg, check_dual_against_finite_differences};

    fn defaults() -> Vec<f64> {
        start_values(VARIABLES)
    }

    #[test]
    fn entries_match_the_formulas_of_eq_2_41() {
        let (m_c, m, l, d, g) = (1.0, 0.1, 0.5, 0.1, 9.81);
        let j = m * (2.0 * l) * (2.0 * l) / 12.0;
        let n0 = (m_c + m) * j + m * m_c * l * l;
        let (a, b) = state_space([m_c, m, j, l, d, g], false);
        let close = |x: f64, y: f64| (x - y).abs() < 1e-12 * (1.0 + y.abs());
        assert!(close(a[1][1], -d * (j + m * l * l) / n0));
        assert!(close(a[1][2], (m * l) * (m * l) * g / n0));
        assert!(close(a[3][1], m * l * d / n0));
        assert!(close(a[3][2], -m * l * g * (m_c + m) / n0));
        assert!(close(b[1], (j + m * l * l) / n0));
        assert!(close(b[3], -m * l / n0));
        // numbers for the defaults, worked by hand: N0 = 0.0341667 kg^2 m^2
        assert!((a[3][2] + 15.79171).abs() < 1e-4, "a43 = {}", a[3][2]);
        assert!((b[1] - 0.97561).abs() < 1e-4, "b2 = {}", b[1]);
        let (au, bu) = state_space([m_c, m, j, l, d, g], true);
        assert!(close(au[1][2], a[1][2]) && close(au[3][2], -a[3][2]));
        assert!(close(au[3][1], -a[3][1]) && close(bu[3], -b[3]) && close(bu[1], b[1]));
    }

    #[test]
    fn evaluate_is_the_jacobian_of_the_nonlinear_model_at_rest() {
        // CartPendulum's exact Jacobian at beta = 0 (dual numbers) equals A and B used here;
        // at beta = pi it equals the upright linearisation of MODELS.md.
        use crate::dual::Dual;
        let nl_vars = CartPendulum::INFO.variables;
        let idx = |name: &str| nl_vars.iter().position(|v| v.name == name).unwrap();
        let states = ["z", "z_dot", "beta", "beta_dot", "f"];
        let ders = ["der(z)", "der(z_dot)", "der(beta)", "der(beta_dot)"];
        for (beta0, upright) in [(0.0, false), (std::f64::consts::PI, true)] {
            let v = defaults();
            let (a, b) = state_space([v[M_CART], v[M_PEND], v[J_CM], v[L], v[D], v[G]], upright);
            for (col, seed) in states.iter().enumerate() {
                let mut nl: Vec<Dual> = start_values(nl_vars)
                    .iter()
                    .map(|&x| Dual::constant(x))
                    .collect();
                nl[idx("beta")].re = beta0;
                nl[idx("f")].re = 0.0;
                nl[idx(seed)].du = 1.0;
                CartPendulum::evaluate(0.0, &mut nl);
                for (row, der) in ders.iter().enumerate() {
                    let expected = if col < 4 { a[row][col] } else { b[row] };
                    let got = nl[idx(der)].du;
                    assert!(
                        (got - expected).abs() < 1e-12,
                        "d{der}/d{seed}: {got} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn energy_of_the_linear_model_decays_with_friction_only() {
        // The quadratic form E2 = 1/2 (M+m) z'^2 + m l z' beta' + 1/2 (J_CM + m l^2) beta'^2
        // + 1/2 m g l beta^2 (the energy of MODELS.md to second order) has rate f z' - D z'^2.
        let mut rng = Lcg(21);
        for _ in 0..100 {
            let mut v = defaults();
            v[F] = 3.0 * rng.next();
            v[Z_DOT] = rng.next();
            v[BETA] = 0.2 * rng.next();
            v[BETA_DOT] = rng.next();
            CartPendulumLinear::evaluate(0.0, &mut v);
            let (m_c, m, j, l, d, g) = (v[M_CART], v[M_PEND], v[J_CM], v[L], v[D], v[G]);
            let (zd, b, bd) = (v[Z_DOT], v[BETA], v[BETA_DOT]);
            let (zdd, bdd) = (v[DER_Z_DOT], v[DER_BETA_DOT]);
            let rate = (m_c + m) * zd * zdd
                + m * l * (zdd * bd + zd * bdd)
                + (j + m * l * l) * bd * bdd
                + m * g * l * b * bd;
            let expected = v[F] * zd - d * zd * zd;
            assert!((rate - expected).abs() < 1e-10, "{rate} vs {expected}");
        }
    }

    #[test]
    fn exact_derivatives_and_validity() {
        let mut rng = Lcg(17);
        let mut at = defaults();
        at[F] = 0.5;
        at[Z_DOT] = 0.2;
        for _ in 0..5 {
            let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| rng.next()).collect();
            check_dual_against_finite_differences::<CartPendulumLinear>(&at, &dir);
        }
        let mut v = defaults();
        assert_eq!(CartPendulumLinear::validity(&v), Validity::Valid);
        v[BETA] = -0.25;
        assert!(
            matches!(CartPendulumLinear::validity(&v), Validity::Warning(m) if m.contains("small-motion"))
        );
        v[L] = -1.0;
        assert_eq!(
            CartPendulumLinear::check_parameters(&v)
                .unwrap_err()
                .variable,
            "l"
        );
    }
}
