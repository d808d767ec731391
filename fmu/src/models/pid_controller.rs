//! PID controller with a filtered derivative, output saturation and anti-windup.
//!
//! Not from the lecture notes: the textbook parallel form with back-calculation anti-windup
//! (Astrom and Hagglund), stated here so a reader can check it. With the control error e = r - y,
//!
//! ```text
//!   x_f' = (e - x_f) / Tf                          first-order filter of the error
//!   u_d  = Kd (e - x_f) / Tf                       = Kd s / (Tf s + 1) e, the filtered derivative
//!   u_v  = Kp e + x_i + u_d                        unsaturated control
//!   u    = min(max(u_v, u_min), u_max)             saturation
//!   x_i' = Ki e + (u - u_v) / Tf                   integral term with back-calculation
//! ```
//!
//! x_i is the integral term (Ki times the integral of e while u is not saturated), x_f the filter
//! state; both start at 0. While u is saturated the back-calculation term pulls x_i back so that u_v
//! stays within Ki Tf e of the limit instead of winding up; the tracking time constant is taken
//! equal to Tf, so the interface keeps the six parameters of MODELS.md and adds no time scale
//! faster than the derivative filter's. The right-hand side is continuous (the saturation only
//! has kinks), so no event indicators are needed: conditional integration ("clamping") was
//! tried first and made CVode chatter on the saturation boundary (thousands of state events while
//! u_v sat on u_max to rounding).
//!
//! The signals r, y, u carry the unit "1": the controller is generic, the gains' units are those
//! for dimensionless signals.

use super::{
    calculated_output, derivative, input, parameter, require, require_finite, state_local,
};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Var};

/// The PID controller as an FMU.
pub struct PIDController;

const R: usize = 0;
const Y: usize = 1;
const U: usize = 2;
const X_I: usize = 3;
const X_F: usize = 4;
const DER_X_I: usize = 5;
const DER_X_F: usize = 6;
const KP: usize = 7;
const KI: usize = 8;
const KD: usize = 9;
const TF: usize = 10;
const U_MIN: usize = 11;
const U_MAX: usize = 12;

const VARIABLES: &[Var] = &[
    input(R, "r", "1", 1.0, "Set point"),
    input(Y, "y", "1", 0.0, "Measurement"),
    calculated_output(U, "u", "1", "Control output, saturated to [u_min, u_max]"),
    state_local(
        X_I,
        "x_i",
        "s",
        0.0,
        "Integral of the control error e = r - y",
    ),
    state_local(
        X_F,
        "x_f",
        "1",
        0.0,
        "Derivative filter state (first-order lag of e)",
    ),
    derivative(
        DER_X_I,
        "der(x_i)",
        "1",
        X_I,
        "Derivative of x_i (0 while anti-windup holds)",
    ),
    derivative(DER_X_F, "der(x_f)", "1/s", X_F, "Derivative of x_f"),
    parameter(KP, "Kp", "1", 1.0, "Proportional gain"),
    parameter(KI, "Ki", "1/s", 0.5, "Integral gain"),
    parameter(KD, "Kd", "s", 0.1, "Derivative gain"),
    parameter(
        TF,
        "Tf",
        "s",
        0.1,
        "Time constant of the derivative filter (> 0)",
    ),
    parameter(
        U_MIN,
        "u_min",
        "1",
        -5.0,
        "Lower limit of the control output",
    ),
    parameter(
        U_MAX,
        "u_max",
        "1",
        5.0,
        "Upper limit of the control output",
    ),
];

/// The unsaturated control u_v and the error e.
fn unsaturated<T: Scalar>(v: &[T]) -> (T, T) {
    let e = v[R] - v[Y];
    let u_d = v[KD] * (e - v[X_F]) / v[TF];
    (v[KP] * e + v[X_I] + u_d, e)
}

impl Model for PIDController {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "PIDController",
        description: "PID controller, u = Kp e + Ki int(e) + Kd s/(Tf s + 1) e with e = r - y, \
                      saturated to [u_min, u_max] with conditional-integration anti-windup",
        equations: "A PID controller with filtered derivative and output limits (a controller for the plants of chapter 2, not an equation of the notes).",
        variables: VARIABLES,
        number_of_event_indicators: 0,
        // A unit set-point step with the loop open (y = 0): the derivative kick decays within
        // 0.1 s, u ramps as 1 + 0.5 t and saturates at u_max = 5 at t = 8 s, where the integral
        // term stops winding up (it settles at u_max - Kp e + Ki Tf e = 4.05).
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 12.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (u_v, e) = unsaturated(v);
        let u = if u_v.re() > v[U_MAX].re() {
            v[U_MAX] // u = u_max
        } else if u_v.re() < v[U_MIN].re() {
            v[U_MIN] // u = u_min
        } else {
            u_v // u = u_v
        };
        v[DER_X_F] = (e - v[X_F]) / v[TF]; // filter: x_f' = (e - x_f) / Tf
        v[DER_X_I] = v[KI] * e + (u - u_v) / v[TF]; // x_i' = Ki e + (u - u_v) / Tf
        v[U] = u;
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        require_finite(VARIABLES, v)?;
        require(
            VARIABLES,
            v,
            TF,
            v[TF] > 0.0,
            "the filter time constant Tf must be > 0",
        )?;
        require(
            VARIABLES,
            v,
            U_MIN,
            v[U_MIN] < v[U_MAX],
            "u_min must be below u_max",
        )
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
    fn linear_region_is_the_parallel_pid() {
        let mut v = defaults();
        v[R] = 0.7;
        v[Y] = 0.2;
        v[X_I] = 1.5;
        v[X_F] = 0.1;
        PIDController::evaluate(0.0, &mut v);
        let e = 0.7 - 0.2;
        let expected = v[KP] * e + 1.5 + v[KD] * (e - 0.1) / v[TF];
        assert!(expected < v[U_MAX]);
        assert!((v[U] - expected).abs() < 1e-12);
        assert!(
            (v[DER_X_I] - v[KI] * e).abs() < 1e-15,
            "no back-calculation when unsaturated"
        );
        assert!((v[DER_X_F] - (e - 0.1) / v[TF]).abs() < 1e-12);
    }

    #[test]
    fn back_calculation_bounds_the_integral_in_saturation() {
        let mut v = defaults();
        let e = 1.0;
        v[R] = e;
        v[Y] = 0.0;
        v[X_F] = e; // derivative kick decayed
        // the equilibrium of x_i in saturation: u_v = u_max + Ki Tf e
        let x_eq = v[U_MAX] - v[KP] * e + v[KI] * v[TF] * e;
        v[X_I] = x_eq;
        PIDController::evaluate(0.0, &mut v);
        assert_eq!(v[U], v[U_MAX]);
        assert!(v[DER_X_I].abs() < 1e-12, "{}", v[DER_X_I]);
        v[X_I] = x_eq + 1.0; // wound up further: pulled back with time constant Tf
        PIDController::evaluate(0.0, &mut v);
        assert!((v[DER_X_I] + 1.0 / v[TF]).abs() < 1e-12);
        v[X_I] = x_eq; // error reversed: integrates down at once, no wound-up surplus
        v[Y] = 2.0;
        v[X_F] = -1.0;
        PIDController::evaluate(0.0, &mut v);
        assert!(v[U] < v[U_MAX], "back in the linear region");
        assert!(
            (v[DER_X_I] + v[KI]).abs() < 1e-15,
            "x_i' = Ki e with e = -1"
        );
        v[X_I] = -20.0;
        PIDController::evaluate(0.0, &mut v);
        assert_eq!(v[U], v[U_MIN]);
        assert!(v[DER_X_I] > 0.0);
    }

    #[test]
    fn exact_derivatives_in_every_region() {
        let mut rng = Lcg(19);
        for x_i in [0.0, 10.0, -10.0] {
            let mut at = defaults();
            at[X_I] = x_i;
            at[R] = 0.3;
            at[Y] = 0.1;
            for _ in 0..5 {
                let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| rng.next()).collect();
                check_dual_against_finite_differences::<PIDController>(&at, &dir);
            }
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        for (vr, value, name) in [
            (TF, 0.0, "Tf"),
            (KP, f64::NAN, "Kp"),
            (U_MIN, 5.0, "u_min"),
            (U_MAX, f64::INFINITY, "u_max"),
        ] {
            let mut v = defaults();
            v[vr] = value;
            assert_eq!(
                PIDController::check_parameters(&v).unwrap_err().variable,
                name
            );
        }
    }
}
