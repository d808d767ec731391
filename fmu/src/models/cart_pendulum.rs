//! Cart with pendulum, nonlinear (notes section 2.4, Eqs. 2.32-2.38; MODELS.md section 3).
//!
//! A cart of mass M on a rail with viscous friction D, driven by f; a pendulum (mass m, inertia J_CM
//! about its centre of mass, pivot-to-centre distance l) hanging from it. beta is measured
//! counterclockwise from the downward vertical (beta = 0 hangs down, beta = pi stands upright).
//! The energy E is an output: with f = 0 and D = 0 it is conserved, dE/dt = f z' - D z'^2.

use super::{
    calculated_output, derivative, input, parameter, require, require_finite, state_output,
};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Var};

/// The model of Eqs. 2.34-2.36 as an FMU.
pub struct CartPendulum;

const F: usize = 0;
const Z: usize = 1;
const Z_DOT: usize = 2;
const BETA: usize = 3;
const BETA_DOT: usize = 4;
const E: usize = 5;
const DER_Z: usize = 6;
const DER_Z_DOT: usize = 7;
const DER_BETA: usize = 8;
const DER_BETA_DOT: usize = 9;
const M_CART: usize = 10;
const M_PEND: usize = 11;
const J_CM: usize = 12;
const L: usize = 13;
const D: usize = 14;
const G: usize = 15;

/// Suggested defaults of MODELS.md, shared with the linear model and the state feedback design.
pub(crate) mod defaults {
    pub const M: f64 = 1.0;
    pub const M_PEND: f64 = 0.1;
    pub const L: f64 = 0.5;
    /// A uniform rod of length 2 l: J_CM = m (2 l)^2 / 12.
    pub const J_CM: f64 = M_PEND * (2.0 * L) * (2.0 * L) / 12.0;
    pub const D: f64 = 0.1;
    pub const G: f64 = 9.81;
}

const VARIABLES: &[Var] = &[
    input(F, "f", "N", 0.0, "Horizontal force applied to the cart"),
    state_output(Z, "z", "m", 0.0, "Cart position (state x1)"),
    state_output(Z_DOT, "z_dot", "m/s", 0.0, "Cart velocity (state x2)"),
    state_output(
        BETA,
        "beta",
        "rad",
        0.5,
        "Pendulum angle from the downward vertical (state x3)",
    ),
    state_output(
        BETA_DOT,
        "beta_dot",
        "rad/s",
        0.0,
        "Pendulum angular rate (state x4)",
    ),
    calculated_output(E, "E", "J", "Total mechanical energy (kinetic + potential)"),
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

/// The shared parameter checks of the nonlinear and the linear cart-pendulum (same names).
/// `parameters` are the value references of M, m, J_CM, l, D, g in `variables`.
pub(crate) fn check_cart_pendulum_parameters(
    variables: &'static [Var],
    v: &[f64],
    parameters: [usize; 6],
) -> Result<(), ParameterError> {
    let [m_c, m, j, l, d, g] = parameters;
    require_finite(variables, v)?;
    require(
        variables,
        v,
        m_c,
        v[m_c] > 0.0,
        "the cart mass M must be > 0",
    )?;
    require(
        variables,
        v,
        m,
        v[m] > 0.0,
        "the pendulum mass m must be > 0",
    )?;
    require(
        variables,
        v,
        j,
        v[j] >= 0.0,
        "the inertia J_CM must be >= 0",
    )?;
    require(
        variables,
        v,
        l,
        v[l] > 0.0,
        "the pendulum length l must be > 0",
    )?;
    require(
        variables,
        v,
        d,
        v[d] >= 0.0,
        "the friction coefficient D must be >= 0",
    )?;
    require(
        variables,
        v,
        g,
        v[g] >= 0.0,
        "the gravitational acceleration g must be >= 0",
    )
}

impl Model for CartPendulum {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "CartPendulum",
        description: "Cart with a pendulum, nonlinear (lecture notes Eqs. 2.34-2.36, with the \
                      (m l)^2 g factor corrected); beta = 0 hangs down",
        equations: "Section 2.4, Eqs. 2.19-2.37: equations of motion (2.32, 2.33) solved for the accelerations (2.34, 2.35) with N of (2.36); states (2.37); energy E with dE/dt = f z' - D z'^2.",
        variables: VARIABLES,
        number_of_event_indicators: 0,
        // A swing released at beta = 0.5 rad with the cart free (f = 0): the pendulum swings
        // (about 1.4 s period), the cart recoils and the rail friction slowly damps the cart.
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 10.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (f, z_dot, beta, beta_dot) = (v[F], v[Z_DOT], v[BETA], v[BETA_DOT]);
        let (m_c, m, j, l, d, g) = (v[M_CART], v[M_PEND], v[J_CM], v[L], v[D], v[G]);
        let (s, c) = (beta.sin(), beta.cos());
        let ml = m * l;
        let j_p = j + m * l * l; // J_CM + m l^2, the inertia about the pivot
        let n = (m_c + m) * j + m * l * l * (m_c + m * s * s); // Eq. 2.36
        let f_net = f - d * z_dot; // f - D z', the force on the cart less friction (Eq. 2.32)
        v[DER_Z] = z_dot; // Eq. 2.38: x1' = x2
        // Eq. 2.34, with (m l)^2 g in place of the misprinted (m l^2) g:
        v[DER_Z_DOT] = (j_p * (f_net + ml * beta_dot * beta_dot * s) + ml * ml * g * c * s) / n;
        v[DER_BETA] = beta_dot; // Eq. 2.38: x3' = x4
        // Eq. 2.35:
        v[DER_BETA_DOT] =
            -(ml / n) * ((m_c + m) * g * s + ml * beta_dot * beta_dot * c * s + c * f_net);
        // Energy of MODELS.md section 3 (kinetic energy of cart and pendulum, potential of the
        // pendulum's centre of mass, zero at the pivot height):
        v[E] = T::c(0.5) * (m_c + m) * z_dot * z_dot
            + ml * c * z_dot * beta_dot
            + T::c(0.5) * j_p * beta_dot * beta_dot
            - ml * g * c;
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        check_cart_pendulum_parameters(VARIABLES, v, [M_CART, M_PEND, J_CM, L, D, G])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cosim::start_values;
    use crate::models::testing::{Lcg, check_dual_against_finite_differences};

    fn defaults() -> Vec<f64> {
        start_values(VARIABLES)
    }

    #[test]
    fn hanging_and_upright_at_rest_are_equilibria() {
        for beta in [0.0, std::f64::consts::PI] {
            let mut v = defaults();
            v[BETA] = beta;
            v[Z] = 0.3;
            CartPendulum::evaluate(0.0, &mut v);
            for i in [DER_Z, DER_Z_DOT, DER_BETA, DER_BETA_DOT] {
                assert!(v[i].abs() < 1e-14, "{} = {}", VARIABLES[i].name, v[i]);
            }
        }
    }

    #[test]
    fn accelerations_solve_eqs_2_32_and_2_33() {
        let mut rng = Lcg(5);
        for _ in 0..100 {
            let mut v = defaults();
            v[F] = 5.0 * rng.next();
            v[Z_DOT] = 2.0 * rng.next();
            v[BETA] = 4.0 * rng.next();
            v[BETA_DOT] = 5.0 * rng.next();
            v[D] = 0.5 * (1.0 + rng.next());
            CartPendulum::evaluate(0.0, &mut v);
            let (m_c, m, j, l, g) = (v[M_CART], v[M_PEND], v[J_CM], v[L], v[G]);
            let (zdd, bdd, b, bd) = (v[DER_Z_DOT], v[DER_BETA_DOT], v[BETA], v[BETA_DOT]);
            // Eq. 2.32
            let r1 = (m_c + m) * zdd + m * l * b.cos() * bdd
                - (v[F] - v[D] * v[Z_DOT] + m * l * bd * bd * b.sin());
            // Eq. 2.33
            let r2 = m * l * b.cos() * zdd + (j + m * l * l) * bdd + m * g * l * b.sin();
            assert!(r1.abs() < 1e-12 && r2.abs() < 1e-12, "residuals {r1} {r2}");
        }
    }

    #[test]
    fn energy_rate_is_power_in_less_friction() {
        // dE/dt = f z' - D z'^2, with dE/dt = grad E . x' taken by a dual number along x'.
        use crate::dual::Dual;
        let mut rng = Lcg(9);
        for _ in 0..100 {
            let mut v = defaults();
            v[F] = 5.0 * rng.next();
            v[Z] = rng.next();
            v[Z_DOT] = 2.0 * rng.next();
            v[BETA] = 4.0 * rng.next();
            v[BETA_DOT] = 5.0 * rng.next();
            let mut x = v.clone();
            CartPendulum::evaluate(0.0, &mut x);
            let mut dual: Vec<Dual> = v.iter().map(|&a| Dual::constant(a)).collect();
            dual[Z].du = x[DER_Z];
            dual[Z_DOT].du = x[DER_Z_DOT];
            dual[BETA].du = x[DER_BETA];
            dual[BETA_DOT].du = x[DER_BETA_DOT];
            CartPendulum::evaluate(0.0, &mut dual);
            let e_rate = dual[E].du;
            let expected = v[F] * v[Z_DOT] - v[D] * v[Z_DOT] * v[Z_DOT];
            assert!(
                (e_rate - expected).abs() < 1e-10 * (1.0 + expected.abs()),
                "{e_rate} vs {expected}"
            );
        }
    }

    #[test]
    fn exact_derivatives() {
        let mut rng = Lcg(13);
        let mut at = defaults();
        at[Z_DOT] = 0.4;
        at[BETA] = 2.0;
        at[BETA_DOT] = -1.0;
        at[F] = 1.5;
        for _ in 0..10 {
            let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| rng.next()).collect();
            check_dual_against_finite_differences::<CartPendulum>(&at, &dir);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        for (vr, value, name) in [
            (M_CART, 0.0, "M"),
            (M_PEND, -1.0, "m"),
            (L, -1.0, "l"),
            (J_CM, -0.1, "J_CM"),
            (D, f64::NAN, "D"),
            (G, f64::NEG_INFINITY, "g"),
            (BETA, f64::NAN, "beta"),
        ] {
            let mut v = defaults();
            v[vr] = value;
            assert_eq!(
                CartPendulum::check_parameters(&v).unwrap_err().variable,
                name
            );
        }
    }
}
