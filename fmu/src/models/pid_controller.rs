//! PID controller with a filtered derivative, output saturation and anti-windup.
//!
//! Not from the lecture notes: the textbook parallel form, stated here so a reader can check it.
//! With the control error e = r - y,
//!
//! ```text
//!   x_f' = (e - x_f) / Tf                          first-order filter of the error
//!   u_d  = Kd (e - x_f) / Tf                       = Kd s / (Tf s + 1) e, the filtered derivative
//!   u_v  = Kp e + Ki x_i + u_d                     unsaturated control
//!   u    = min(max(u_v, u_min), u_max)             saturation
//!   x_i' = 0   if u_v > u_max and Ki e > 0,        anti-windup by conditional integration:
//!              or u_v < u_min and Ki e < 0,        the integral is frozen while integrating
//!        = e   otherwise                           would drive u deeper into saturation
//! ```
//!
//! x_i is the integral of the error, x_f the filter state; both start at 0. The two event
//! indicators u_max - u_v and u_v - u_min mark entering and leaving saturation, where x_i' and u
//! change their law, so an integrator can stop there. The signals r, y, u carry the unit "1": the
//! controller is generic, the gains' units are those for dimensionless signals.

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
    (v[KP] * e + v[KI] * v[X_I] + u_d, e)
}

impl Model for PIDController {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "PIDController",
        description: "PID controller, u = Kp e + Ki int(e) + Kd s/(Tf s + 1) e with e = r - y, \
                      saturated to [u_min, u_max] with conditional-integration anti-windup",
        variables: VARIABLES,
        number_of_event_indicators: 2,
        // A unit set-point step with the loop open (y = 0): the derivative kick decays within
        // 0.1 s, u ramps as 1 + 0.5 t and saturates at u_max = 5 at t = 8 s, where the integral
        // freezes (anti-windup).
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 12.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (u_v, e) = unsaturated(v);
        let (u_min, u_max) = (v[U_MIN].re(), v[U_MAX].re());
        let push = (v[KI] * e).re(); // the sign of Ki e: where integrating would move u
        let saturated_high = u_v.re() > u_max;
        let saturated_low = u_v.re() < u_min;
        v[DER_X_F] = (e - v[X_F]) / v[TF]; // filter: x_f' = (e - x_f) / Tf
        v[DER_X_I] = if (saturated_high && push > 0.0) || (saturated_low && push < 0.0) {
            T::c(0.0) // anti-windup: x_i' = 0
        } else {
            e // x_i' = e
        };
        v[U] = if saturated_high {
            v[U_MAX] // u = u_max
        } else if saturated_low {
            v[U_MIN] // u = u_min
        } else {
            u_v // u = u_v
        };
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

    fn event_indicators(v: &[f64], indicators: &mut [f64]) {
        let (u_v, _) = unsaturated(v);
        indicators[0] = v[U_MAX] - u_v;
        indicators[1] = u_v - v[U_MIN];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::start_values;
    use crate::models::testing::{Lcg, check_declaration, check_dual_against_finite_differences};

    fn defaults() -> Vec<f64> {
        start_values(VARIABLES)
    }

    #[test]
    fn declaration() {
        check_declaration::<PIDController>();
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
        let expected = v[KP] * e + v[KI] * 1.5 + v[KD] * (e - 0.1) / v[TF];
        assert!((v[U] - expected).abs() < 1e-12);
        assert_eq!(v[DER_X_I], e);
        assert!((v[DER_X_F] - (e - 0.1) / v[TF]).abs() < 1e-12);
        let mut ind = [0.0; 2];
        PIDController::event_indicators(&v, &mut ind);
        assert!((ind[0] - (v[U_MAX] - expected)).abs() < 1e-12 && ind[1] > 0.0);
    }

    #[test]
    fn saturation_freezes_the_integral_only_when_it_would_wind_up() {
        let mut v = defaults();
        v[X_I] = 20.0; // Ki x_i = 10 > u_max
        v[R] = 1.0;
        v[Y] = 0.0;
        v[X_F] = 1.0;
        PIDController::evaluate(0.0, &mut v);
        assert_eq!(v[U], v[U_MAX]);
        assert_eq!(v[DER_X_I], 0.0, "e > 0 would wind up");
        v[Y] = 2.0; // e < 0: integrating brings u back, allowed
        v[X_F] = -1.0;
        PIDController::evaluate(0.0, &mut v);
        assert_eq!(v[U], v[U_MAX]);
        assert_eq!(v[DER_X_I], -1.0);
        v[X_I] = -20.0;
        v[Y] = 2.0;
        PIDController::evaluate(0.0, &mut v);
        assert_eq!(v[U], v[U_MIN]);
        assert_eq!(v[DER_X_I], 0.0);
        let mut ind = [0.0; 2];
        PIDController::event_indicators(&v, &mut ind);
        assert!(ind[1] < 0.0);
    }

    #[test]
    fn exact_derivatives_in_every_region() {
        let mut rng = Lcg(19);
        for x_i in [0.0, 20.0, -20.0] {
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
