//! Rate gyroscope (notes section 2.3, Eqs. 2.10-2.18; MODELS.md section 2).
//!
//! A rotor of spin inertia I_R spinning at the constant rate Omega, in a gimbal of inertia I_G
//! (plus the rotor's transverse inertia I_0) restrained by a torsion spring k and a damper d. The
//! case turns at the rate omega to be measured; the gimbal angle theta is picked off as the voltage
//! e_out = K_s theta. The derivation assumes small gimbal angles (|theta| <= 0.1 rad, about 6 degrees)
//! and Omega >> omega; beyond either the FMU warns.

use super::{
    calculated_output, derivative, input, parameter, require, require_finite, state_output,
};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Validity, Var};

/// The model of Eqs. 2.15/2.16/2.18 as an FMU.
pub struct RateGyroscope;

/// Largest gimbal angle of the small-angle assumption [rad] (notes: about 6 degrees).
pub const THETA_SMALL: f64 = 0.1;
/// Omega >> omega is taken as |omega| <= OMEGA_RATIO |Omega|.
pub const OMEGA_RATIO: f64 = 0.01;

const OMEGA_IN: usize = 0;
const THETA: usize = 1;
const THETA_DOT: usize = 2;
const E_OUT: usize = 3;
const DER_THETA: usize = 4;
const DER_THETA_DOT: usize = 5;
const I_G: usize = 6;
const I_0: usize = 7;
const I_R: usize = 8;
const OMEGA_SPIN: usize = 9;
const K: usize = 10;
const D: usize = 11;
const K_S: usize = 12;

const VARIABLES: &[Var] = &[
    input(
        OMEGA_IN,
        "omega",
        "rad/s",
        0.5,
        "Turn rate of the case, to be measured",
    ),
    state_output(THETA, "theta", "rad", 0.0, "Gimbal angle (state x1)"),
    state_output(
        THETA_DOT,
        "theta_dot",
        "rad/s",
        0.0,
        "Gimbal angular rate (state x2)",
    ),
    calculated_output(E_OUT, "e_out", "V", "Pick-off voltage K_s theta (Eq. 2.16)"),
    derivative(
        DER_THETA,
        "der(theta)",
        "rad/s",
        THETA,
        "Derivative of theta",
    ),
    derivative(
        DER_THETA_DOT,
        "der(theta_dot)",
        "rad/s2",
        THETA_DOT,
        "Derivative of theta_dot",
    ),
    parameter(
        I_G,
        "I_G",
        "kg.m2",
        5e-5,
        "Gimbal inertia about the output axis",
    ),
    parameter(
        I_0,
        "I_0",
        "kg.m2",
        5e-5,
        "Rotor inertia about the output axis",
    ),
    parameter(
        I_R,
        "I_R",
        "kg.m2",
        1e-4,
        "Rotor inertia about its spin axis",
    ),
    parameter(
        OMEGA_SPIN,
        "Omega",
        "rad/s",
        2000.0,
        "Rotor spin rate (constant)",
    ),
    parameter(
        K,
        "k",
        "N.m/rad",
        2.0,
        "Torsion spring constant of the gimbal restraint",
    ),
    parameter(
        D,
        "d",
        "N.m.s/rad",
        0.02,
        "Damping constant of the gimbal restraint",
    ),
    parameter(K_S, "K_s", "V/rad", 10.0, "Pick-off gain"),
];

impl Model for RateGyroscope {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "RateGyroscope",
        description: "Single-gimbal rate gyroscope, (I_G + I_0) theta'' + d theta' + k theta = \
                      I_R Omega omega, e_out = K_s theta (lecture notes Eqs. 2.15/2.16)",
        equations: "Section 2.3, Eqs. 2.10-2.18: (I_G + I_0) theta'' + d theta' + k theta = I_R Omega omega (2.15), e_out = K_s theta (2.16), scale factor (2.17), state form (2.18).",
        variables: VARIABLES,
        number_of_event_indicators: 0,
        // A 0.5 rad/s rate step: omega_n ~ 141 rad/s, zeta ~ 0.71, e_out settles at 0.5 V
        // (theta = 0.05 rad) within about 0.05 s.
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 0.1,
            tolerance: 1e-6,
            step_size: 1e-4,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (omega, theta, theta_dot) = (v[OMEGA_IN], v[THETA], v[THETA_DOT]);
        let (k, d, i_r, spin) = (v[K], v[D], v[I_R], v[OMEGA_SPIN]);
        let i_t = v[I_G] + v[I_0]; // Eq. 2.18: I_T = I_G + I_0
        v[DER_THETA] = theta_dot; // Eq. 2.18: x1' = x2
        v[DER_THETA_DOT] = (i_r * spin * omega - k * theta - d * theta_dot) / i_t; // Eq. 2.18: x2'
        v[E_OUT] = v[K_S] * theta; // Eq. 2.16
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        require_finite(VARIABLES, v)?;
        require(
            VARIABLES,
            v,
            I_G,
            v[I_G] >= 0.0,
            "the inertia I_G must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            I_0,
            v[I_0] >= 0.0,
            "the inertia I_0 must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            I_G,
            v[I_G] + v[I_0] > 0.0,
            "I_T = I_G + I_0 must be > 0 (Eq. 2.18 divides by I_T)",
        )?;
        require(
            VARIABLES,
            v,
            I_R,
            v[I_R] >= 0.0,
            "the inertia I_R must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            K,
            v[K] > 0.0,
            "the spring constant k must be > 0 (Eq. 2.17)",
        )?;
        require(VARIABLES, v, D, v[D] >= 0.0, "the damping d must be >= 0")
    }

    fn validity(v: &[f64]) -> Validity {
        let (theta, omega, spin) = (v[THETA], v[OMEGA_IN], v[OMEGA_SPIN]);
        let mut warnings = Vec::new();
        if theta.abs() > THETA_SMALL {
            warnings.push(format!(
                "|theta| = {} rad exceeds {THETA_SMALL} rad: the small-angle assumption of the \
                 rate gyroscope model (Eq. 2.15) no longer holds",
                theta.abs()
            ));
        }
        if omega.abs() > OMEGA_RATIO * spin.abs() {
            warnings.push(format!(
                "|omega| = {} rad/s is not small against Omega = {spin} rad/s: the assumption \
                 Omega >> omega of Eq. 2.15 no longer holds",
                omega.abs()
            ));
        }
        if warnings.is_empty() {
            Validity::Valid
        } else {
            Validity::Warning(warnings.join("; "))
        }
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
    fn steady_state_is_the_scale_factor_of_eq_2_17() {
        let mut v = defaults();
        let omega_ss = 0.37;
        let theta_ss = v[I_R] * v[OMEGA_SPIN] / v[K] * omega_ss;
        v[OMEGA_IN] = omega_ss;
        v[THETA] = theta_ss;
        v[THETA_DOT] = 0.0;
        RateGyroscope::evaluate(0.0, &mut v);
        assert_eq!(v[DER_THETA], 0.0);
        assert!(v[DER_THETA_DOT].abs() < 1e-12);
        let scale = v[K_S] * v[I_R] * v[OMEGA_SPIN] / v[K];
        assert!((v[E_OUT] / omega_ss - scale).abs() < 1e-12);
        assert!((scale - 1.0).abs() < 1e-12, "defaults give 1 V per rad/s");
    }

    #[test]
    fn exact_derivatives() {
        let mut rng = Lcg(11);
        let mut at = defaults();
        at[THETA] = 0.02;
        at[THETA_DOT] = -0.3;
        for _ in 0..10 {
            let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| rng.next()).collect();
            check_dual_against_finite_differences::<RateGyroscope>(&at, &dir);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        for (vr, value, name) in [
            (K, 0.0, "k"),
            (D, -0.1, "d"),
            (I_R, f64::NAN, "I_R"),
            (OMEGA_IN, f64::INFINITY, "omega"),
        ] {
            let mut v = defaults();
            v[vr] = value;
            assert_eq!(
                RateGyroscope::check_parameters(&v).unwrap_err().variable,
                name
            );
        }
        let mut v = defaults();
        v[I_G] = 0.0;
        v[I_0] = 0.0;
        let err = RateGyroscope::check_parameters(&v).unwrap_err();
        assert!(err.to_string().contains("I_T = I_G + I_0"), "{err}");
    }

    #[test]
    fn small_angle_warning() {
        let mut v = defaults();
        v[THETA] = 0.09;
        assert_eq!(RateGyroscope::validity(&v), Validity::Valid);
        v[THETA] = -0.15;
        match RateGyroscope::validity(&v) {
            Validity::Warning(msg) => assert!(msg.contains("small-angle"), "{msg}"),
            other => panic!("expected a warning, got {other:?}"),
        }
        v[THETA] = 0.0;
        v[OMEGA_IN] = 50.0;
        assert!(
            matches!(RateGyroscope::validity(&v), Validity::Warning(m) if m.contains("Omega >> omega"))
        );
    }
}
