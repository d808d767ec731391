//! Mass, spring and damper (notes section 2.2, Eqs. 2.1-2.9; MODELS.md section 1).
//!
//! A cart of mass M on a level plane, a Hooke spring and a damper with a cubic force-velocity law,
//! driven by a horizontal force f. The model is valid for z_min <= z <= z_max (the notes' "restricted
//! variable"); leaving that range ends the simulation (an event indicator on each bound locates the
//! crossing). The linear model (2.9) is the same FMU with beta = 0.

use super::{
    calculated_output, derivative, input, parameter, require, require_finite, state_output,
};
use crate::model::{Experiment, Model, ModelInfo, ParameterError, Scalar, Validity, Var};

/// The model of Eqs. 2.4/2.6 as an FMU.
pub struct MassSpringDamper;

const F: usize = 0;
const Z: usize = 1;
const V: usize = 2;
const A: usize = 3;
const DER_Z: usize = 4;
const DER_V: usize = 5;
const M: usize = 6;
const K: usize = 7;
const ALPHA: usize = 8;
const BETA: usize = 9;
const Z_MIN: usize = 10;
const Z_MAX: usize = 11;

const VARIABLES: &[Var] = &[
    input(F, "f", "N", 1.0, "Horizontal force applied to the cart"),
    state_output(Z, "z", "m", 0.0, "Cart position (state x1)"),
    state_output(V, "v", "m/s", 0.0, "Cart velocity z' (state x2)"),
    calculated_output(A, "a", "m/s2", "Cart acceleration z''"),
    derivative(DER_Z, "der(z)", "m/s", Z, "Derivative of z"),
    derivative(DER_V, "der(v)", "m/s2", V, "Derivative of v"),
    parameter(M, "M", "kg", 1.0, "Cart mass"),
    parameter(
        K,
        "k",
        "N/m",
        10.0,
        "Spring constant (Hooke's law, Eq. 2.2)",
    ),
    parameter(
        ALPHA,
        "alpha",
        "N.s/m",
        0.5,
        "Linear damping coefficient (Eq. 2.3)",
    ),
    parameter(
        BETA,
        "beta",
        "N.s3/m3",
        0.1,
        "Cubic damping coefficient (Eq. 2.3)",
    ),
    parameter(
        Z_MIN,
        "z_min",
        "m",
        -1.0,
        "Lower bound of the validity range of z",
    ),
    parameter(
        Z_MAX,
        "z_max",
        "m",
        1.0,
        "Upper bound of the validity range of z",
    ),
];

impl Model for MassSpringDamper {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "MassSpringDamper",
        description: "Cart with Hooke spring and cubic damper, M z'' + alpha z' + beta z'^3 + k z = f \
                      (lecture notes Eq. 2.4); valid for z_min <= z <= z_max",
        equations: "Section 2.2, Eqs. 2.1-2.9: M z'' + alpha z' + beta z'^3 + k z = f (2.4), state form (2.6); linear model (2.9) with beta = 0.",
        variables: VARIABLES,
        number_of_event_indicators: 2,
        // A 1 N force step from rest: a lightly damped swing (zeta ~ 0.08, 0.5 Hz) settling
        // towards z = F/k = 0.1 m.
        default_experiment: Experiment {
            start_time: 0.0,
            stop_time: 20.0,
            tolerance: 1e-6,
            step_size: 1e-3,
        },
    };

    fn evaluate<T: Scalar>(_t: f64, v: &mut [T]) {
        let (f, z, z_dot) = (v[F], v[Z], v[V]);
        let (m, k, alpha, beta) = (v[M], v[K], v[ALPHA], v[BETA]);
        v[DER_Z] = z_dot; // Eq. 2.6: x1' = x2
        // Eq. 2.6 (from 2.4, with the damper force of 2.3 corrected to -(alpha z' + beta z'^3)):
        let z_ddot = (f - k * z - alpha * z_dot - beta * z_dot.powi(3)) / m; // Eq. 2.6: x2'
        v[DER_V] = z_ddot;
        v[A] = z_ddot; // Eq. 2.5: z'' is x2'
    }

    fn check_parameters(v: &[f64]) -> Result<(), ParameterError> {
        require_finite(VARIABLES, v)?;
        require(
            VARIABLES,
            v,
            M,
            v[M] > 0.0,
            "the mass M must be > 0 (Eq. 2.5 divides by M)",
        )?;
        require(
            VARIABLES,
            v,
            K,
            v[K] >= 0.0,
            "the spring constant k must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            ALPHA,
            v[ALPHA] >= 0.0,
            "the damping alpha must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            BETA,
            v[BETA] >= 0.0,
            "the damping beta must be >= 0",
        )?;
        require(
            VARIABLES,
            v,
            Z_MIN,
            v[Z_MIN] < v[Z_MAX],
            "z_min must be below z_max (validity range z_min <= z <= z_max)",
        )
    }

    fn event_indicators(v: &[f64], indicators: &mut [f64]) {
        indicators[0] = v[Z] - v[Z_MIN];
        indicators[1] = v[Z_MAX] - v[Z];
    }

    fn validity(v: &[f64]) -> Validity {
        let (z, z_min, z_max) = (v[Z], v[Z_MIN], v[Z_MAX]);
        if z < z_min {
            Validity::Invalid(format!(
                "z = {z} m is below z_min = {z_min} m: the model is valid only for \
                 z_min <= z <= z_max (notes, conditions of Eq. 2.6)"
            ))
        } else if z > z_max {
            Validity::Invalid(format!(
                "z = {z} m is above z_max = {z_max} m: the model is valid only for \
                 z_min <= z <= z_max (notes, conditions of Eq. 2.6)"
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
    use crate::models::testing::{Lcg, check_dual_against_finite_differences};

    fn defaults() -> Vec<f64> {
        start_values(VARIABLES)
    }

    #[test]
    fn rest_at_f_over_k_is_an_equilibrium() {
        let mut v = defaults();
        v[F] = 2.5;
        v[Z] = 2.5 / v[K];
        v[V] = 0.0;
        MassSpringDamper::evaluate(0.0, &mut v);
        assert_eq!(v[DER_Z], 0.0);
        assert!(v[DER_V].abs() < 1e-15);
    }

    #[test]
    fn initial_acceleration_and_energy_rate() {
        // d/dt (M v^2/2 + k z^2/2) = f v - alpha v^2 - beta v^4 on random states and parameters.
        let mut rng = Lcg(7);
        for _ in 0..100 {
            let mut v = defaults();
            v[M] = 1.5 + rng.next();
            v[K] = 10.0 * (1.0 + rng.next());
            v[ALPHA] = 1.0 + rng.next();
            v[BETA] = 0.5 * (1.0 + rng.next());
            v[F] = 3.0 * rng.next();
            v[Z] = rng.next();
            v[V] = 2.0 * rng.next();
            let (m, k, alpha, beta, f, z, z_dot) =
                (v[M], v[K], v[ALPHA], v[BETA], v[F], v[Z], v[V]);
            MassSpringDamper::evaluate(0.0, &mut v);
            let a0 = (f - k * z - alpha * z_dot - beta * z_dot.powi(3)) / m;
            assert!((v[A] - a0).abs() < 1e-12 * (1.0 + a0.abs()));
            let power = m * z_dot * v[DER_V] + k * z * v[DER_Z];
            let expected = f * z_dot - alpha * z_dot.powi(2) - beta * z_dot.powi(4);
            assert!((power - expected).abs() < 1e-10 * (1.0 + expected.abs()));
        }
    }

    #[test]
    fn exact_derivatives() {
        let mut rng = Lcg(3);
        let mut at = defaults();
        at[Z] = 0.3;
        at[V] = -0.7;
        for _ in 0..10 {
            let dir: Vec<f64> = (0..VARIABLES.len()).map(|_| rng.next()).collect();
            check_dual_against_finite_differences::<MassSpringDamper>(&at, &dir);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let cases: [(usize, f64, &str); 6] = [
            (M, 0.0, "M"),
            (M, f64::NAN, "M"),
            (K, -1.0, "k"),
            (BETA, f64::INFINITY, "beta"),
            (Z_MIN, 1.0, "z_min"),
            (Z, f64::NAN, "z"),
        ];
        for (vr, value, name) in cases {
            let mut v = defaults();
            v[vr] = value;
            let err = MassSpringDamper::check_parameters(&v).unwrap_err();
            assert_eq!(err.variable, name);
            assert!(err.to_string().starts_with(&format!("{name} = ")), "{err}");
        }
    }

    #[test]
    fn validity_range_and_event_indicators() {
        let mut v = defaults();
        let mut ind = [0.0; 2];
        v[Z] = 0.5;
        MassSpringDamper::event_indicators(&v, &mut ind);
        assert_eq!(ind, [1.5, 0.5]);
        assert_eq!(MassSpringDamper::validity(&v), Validity::Valid);
        v[Z] = 1.0 + 1e-9;
        MassSpringDamper::event_indicators(&v, &mut ind);
        assert!(ind[1] < 0.0);
        match MassSpringDamper::validity(&v) {
            Validity::Invalid(msg) => assert!(msg.contains("z_max = 1 m") && msg.contains("z = ")),
            other => panic!("expected Invalid, got {other:?}"),
        }
        v[Z] = -1.5;
        assert!(
            matches!(MassSpringDamper::validity(&v), Validity::Invalid(m) if m.contains("z_min"))
        );
    }
}
