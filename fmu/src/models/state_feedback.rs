//! State feedback for the cart-pendulum: f = -K (x - x_ref), saturated at +-f_max (MODELS.md).
//!
//! x = (z, z_dot, beta, beta_dot), x_ref = (z_ref, 0, beta_ref, 0). The angle error beta - beta_ref
//! is wrapped into [-pi, pi] (the shift by a multiple of 2 pi is piecewise constant, so the
//! derivatives are unchanged), so that beta = -pi and beta = pi are the same upright position.
//!
//! The default gains are an LQR design on the cart-pendulum linearised about the upright position
//! (MODELS.md section 3, a42 = -m l D / N0, a43 = +m l g (M + m) / N0, b4 = +m l / N0) with the
//! suggested default parameters, computed by the runner (tests/test_linear.py checks they are):
//!
//! ```text
//!   runner lqr CartPendulum.fmu --at beta=3.141592653589793 --q 10,1,100,1 --r 1 \
//!       --gains controller.K_z,controller.K_z_dot,controller.K_beta,controller.K_beta_dot
//!   Q = diag(10, 1, 100, 1)   for (z [m], z_dot [m/s], beta - pi [rad], beta_dot [rad/s])
//!   R = 1                     for f [N]
//!   K = [-3.162277660168387, -4.7308439879567, 42.4872306765817, 10.612758177215987]
//!   closed-loop poles of A - B K: -4.400 +- 1.542 j, -1.106 +- 0.930 j  (rad/s)
//! ```

use super::{calculated_output, input, parameter, require, require_finite};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Var};
use std::f64::consts::PI;

/// The state feedback controller as an FMU.
pub struct StateFeedback;

const Z: usize = 0;
const Z_DOT: usize = 1;
const BETA: usize = 2;
const BETA_DOT: usize = 3;
const Z_REF: usize = 4;
const F: usize = 5;
const K_Z: usize = 6;
const K_Z_DOT: usize = 7;
const K_BETA: usize = 8;
const K_BETA_DOT: usize = 9;
const BETA_REF: usize = 10;
const F_MAX: usize = 11;

/// LQR gains of `runner lqr` on the upright cart-pendulum (Q = diag(10, 1, 100, 1), R = 1).
pub const LQR_GAINS: [f64; 4] = [
    -3.162277660168387,
    -4.7308439879567,
    42.4872306765817,
    10.612758177215987,
];

const VARIABLES: &[Var] = &[
    input(Z, "z", "m", 0.0, "Measured cart position"),
    input(Z_DOT, "z_dot", "m/s", 0.0, "Measured cart velocity"),
    input(
        BETA,
        "beta",
        "rad",
        PI,
        "Measured pendulum angle from the downward vertical",
    ),
    input(
        BETA_DOT,
        "beta_dot",
        "rad/s",
        0.0,
        "Measured pendulum angular rate",
    ),
    input(Z_REF, "z_ref", "m", 0.5, "Cart position set point"),
    calculated_output(F, "f", "N", "Force on the cart, saturated at +-f_max"),
    parameter(
        K_Z,
        "K_z",
        "N/m",
        LQR_GAINS[0],
        "Gain on the cart position error",
    ),
    parameter(
        K_Z_DOT,
        "K_z_dot",
        "N.s/m",
        LQR_GAINS[1],
        "Gain on the cart velocity",
    ),
    parameter(
        K_BETA,
        "K_beta",
        "N/rad",
        LQR_GAINS[2],
        "Gain on the pendulum angle error",
    ),
    parameter(
        K_BETA_DOT,
        "K_beta_dot",
        "N.s/rad",
        LQR_GAINS[3],
        "Gain on the pendulum rate",
    ),
    parameter(
        BETA_REF,
        "beta_ref",
        "rad",
        PI,
        "Pendulum angle set point (pi: upright)",
    ),
    parameter(F_MAX, "f_max", "N", 20.0, "Force limit (> 0)"),
];

impl Model for StateFeedback {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "StateFeedback",
        description: "State feedback f = -K (x - x_ref) for the cart-pendulum, x_ref = (z_ref, 0, \
                      beta_ref, 0), saturated at +-f_max; default gains: LQR about the upright position",
        equations: "State feedback f = -K (x - x_ref), saturated at f_max (a controller for the cart-pendulum of section 2.4, not an equation of the notes).",
        variables: VARIABLES,
        number_of_event_indicators: 0,
        // Open loop, constant inputs: the pendulum upright and the cart 0.5 m short of z_ref.
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 1.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let beta_err = v[BETA] - v[BETA_REF];
        let turns = (beta_err.re() / (2.0 * PI)).round(); // wrap beta - beta_ref into [-pi, pi]
        let beta_err = beta_err - T::c(2.0 * PI * turns);
        // f = -K (x - x_ref), x_ref = (z_ref, 0, beta_ref, 0)
        let f = -(v[K_Z] * (v[Z] - v[Z_REF])
            + v[K_Z_DOT] * v[Z_DOT]
            + v[K_BETA] * beta_err
            + v[K_BETA_DOT] * v[BETA_DOT]);
        let f_max = v[F_MAX].re();
        v[F] = if f.re() > f_max {
            v[F_MAX] // saturated at +f_max
        } else if f.re() < -f_max {
            -v[F_MAX] // saturated at -f_max
        } else {
            f
        };
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        require_finite(VARIABLES, v)?;
        require(
            VARIABLES,
            v,
            F_MAX,
            v[F_MAX] > 0.0,
            "the force limit f_max must be > 0",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cosim::start_values;
    use crate::models::cart_pendulum::defaults as cp;
    use crate::models::cart_pendulum_linear::state_space;
    use crate::models::testing::{Lcg, check_dual_against_finite_differences};

    fn defaults() -> Vec<f64> {
        start_values(VARIABLES)
    }

    #[test]
    fn feedback_law_with_wrapped_angle_and_saturation() {
        let mut v = defaults();
        v[Z] = 0.2;
        v[Z_DOT] = -0.1;
        v[BETA] = PI + 0.05 - 2.0 * PI; // the same upright position, one turn back
        v[BETA_DOT] = 0.3;
        StateFeedback::evaluate(0.0, &mut v);
        let k = LQR_GAINS;
        let expected = -(k[0] * (0.2 - 0.5) + k[1] * -0.1 + k[2] * 0.05 + k[3] * 0.3);
        assert!((v[F] - expected).abs() < 1e-12, "{} vs {expected}", v[F]);
        v[BETA] = PI + 1.0;
        StateFeedback::evaluate(0.0, &mut v);
        assert_eq!(v[F], -v[F_MAX]);
        v[BETA] = PI - 1.0;
        StateFeedback::evaluate(0.0, &mut v);
        assert_eq!(v[F], v[F_MAX]);
    }

    #[test]
    fn default_gains_stabilise_the_upright_linearisation() {
        // Eigenvalues of A - B K by nalgebra: all in the open left half plane.
        let (a, b) = state_space([cp::M, cp::M_PEND, cp::J_CM, cp::L, cp::D, cp::G], true);
        let a = nalgebra::Matrix4::from_fn(|i, j| a[i][j]);
        let b = nalgebra::Vector4::from_column_slice(&b);
        let k = nalgebra::RowVector4::from_column_slice(&LQR_GAINS);
        let open = a.complex_eigenvalues();
        assert!(
            open.iter().any(|p| p.re > 1.0),
            "the upright plant is unstable"
        );
        let poles = (a - b * k).complex_eigenvalues();
        for p in poles.iter() {
            assert!(p.re < -1.0, "closed-loop pole {p}");
        }
        // The poles stated in the module comment.
        let mut re: Vec<f64> = poles.iter().map(|p| p.re).collect();
        re.sort_by(f64::total_cmp);
        assert!(
            (re[0] + 4.40007).abs() < 1e-4 && (re[3] + 1.10642).abs() < 1e-4,
            "{re:?}"
        );
    }

    #[test]
    fn exact_derivatives() {
        let mut rng = Lcg(23);
        let mut at = defaults();
        at[Z] = 0.4;
        at[BETA] = PI + 0.02;
        for _ in 0..5 {
            let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| 0.01 * rng.next()).collect();
            check_dual_against_finite_differences::<StateFeedback>(&at, &dir);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut v = defaults();
        v[F_MAX] = 0.0;
        assert_eq!(
            StateFeedback::check_parameters(&v).unwrap_err().variable,
            "f_max"
        );
        let mut v = defaults();
        v[K_BETA] = f64::NAN;
        assert_eq!(
            StateFeedback::check_parameters(&v).unwrap_err().variable,
            "K_beta"
        );
    }
}
