//! The six models: four plants of the lecture notes (chapter 2) and two controllers.
//!
//! Each file holds one model's declaration table and equations, nothing about FMI. The equations
//! cite the notes' own equation numbers as restated (with transcription errors corrected) in
//! `/work/shared/MODELS.md`.
//!
//! The helpers below build `Var` entries with the causality/variability/initial combinations that
//! FMI 2.0 allows (section 2.2.7, table of combinations): parameters are `fixed` with
//! `initial="exact"` (case A), inputs carry a start value but no `initial` (case D), outputs and
//! locals that are states are `continuous` with `initial="exact"` and a start value, derived
//! outputs and state derivatives are `continuous` with `initial="calculated"` and no start value
//! (case C).

pub mod cart_pendulum;
pub mod cart_pendulum_linear;
pub mod mass_spring_damper;
pub mod pid_controller;
pub mod rate_gyroscope;
pub mod state_feedback;

pub use cart_pendulum::CartPendulum;
pub use cart_pendulum_linear::CartPendulumLinear;
pub use mass_spring_damper::MassSpringDamper;
pub use pid_controller::PIDController;
pub use rate_gyroscope::RateGyroscope;
pub use state_feedback::StateFeedback;

use crate::model::{ParameterError, Var};
use model_description::{Causality, Initial, Variability};

const fn var(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
    (causality, variability, initial): (Causality, Variability, Option<Initial>),
    start: Option<f64>,
) -> Var {
    Var {
        name,
        vr: vr as u32,
        description,
        causality,
        variability,
        initial,
        unit,
        start,
        derivative_of: None,
        nominal: None,
        min: None,
        max: None,
    }
}

/// A parameter (`fixed`, `initial="exact"`) with its default value.
pub(crate) const fn parameter(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Var {
    var(
        vr,
        name,
        unit,
        description,
        (
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
        ),
        Some(start),
    )
}

/// A continuous input with its start value (inputs take no `initial` attribute).
pub(crate) const fn input(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Var {
    var(
        vr,
        name,
        unit,
        description,
        (Causality::Input, Variability::Continuous, None),
        Some(start),
    )
}

/// A continuous state that is also an output, `initial="exact"` with its start value.
pub(crate) const fn state_output(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Var {
    var(
        vr,
        name,
        unit,
        description,
        (
            Causality::Output,
            Variability::Continuous,
            Some(Initial::Exact),
        ),
        Some(start),
    )
}

/// A continuous state that is internal to the model (a controller's integrator), `initial="exact"`.
pub(crate) const fn state_local(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Var {
    var(
        vr,
        name,
        unit,
        description,
        (
            Causality::Local,
            Variability::Continuous,
            Some(Initial::Exact),
        ),
        Some(start),
    )
}

/// An output computed from states, inputs and parameters (`initial="calculated"`, no start).
pub(crate) const fn calculated_output(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Var {
    var(
        vr,
        name,
        unit,
        description,
        (
            Causality::Output,
            Variability::Continuous,
            Some(Initial::Calculated),
        ),
        None,
    )
}

/// The derivative of the state with value reference `state` (a local, `initial="calculated"`).
pub(crate) const fn derivative(
    vr: usize,
    name: &'static str,
    unit: &'static str,
    state: usize,
    description: &'static str,
) -> Var {
    let mut v = var(
        vr,
        name,
        unit,
        description,
        (
            Causality::Local,
            Variability::Continuous,
            Some(Initial::Calculated),
        ),
        None,
    );
    v.derivative_of = Some(state as u32);
    v
}

/// Refuses any NaN or infinite value among the parameters, inputs and start-valued states.
pub(crate) fn require_finite(variables: &'static [Var], v: &[f64]) -> Result<(), ParameterError> {
    for var in variables {
        let checked = matches!(var.causality, Causality::Parameter | Causality::Input)
            || var.initial == Some(Initial::Exact);
        let value = v[var.vr as usize];
        if checked && !value.is_finite() {
            return Err(ParameterError {
                variable: var.name,
                value,
                reason: "it must be a finite number",
            });
        }
    }
    Ok(())
}

/// `Err` naming variable `vr` and its value with `reason` unless `ok`.
pub(crate) fn require(
    variables: &'static [Var],
    v: &[f64],
    vr: usize,
    ok: bool,
    reason: &'static str,
) -> Result<(), ParameterError> {
    if ok {
        Ok(())
    } else {
        Err(ParameterError {
            variable: variables[vr].name,
            value: v[vr],
            reason,
        })
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! Checks every model's declaration and equations must pass.
    use crate::cosim::start_values;
    use crate::dual::Dual;
    use crate::model::Model;
    use model_description::{Causality, Initial};

    /// Value references are dense and in order, names unique, every derivative points at a
    /// state with a start value, the combinations are the allowed ones, units are present, the
    /// defaults pass `check_parameters`.
    pub fn check_declaration<M: Model>() {
        let vars = M::INFO.variables;
        for (i, var) in vars.iter().enumerate() {
            assert_eq!(var.vr as usize, i, "{}: value reference", var.name);
            assert!(!var.unit.is_empty(), "{} has no unit", var.name);
            assert!(
                !var.description.is_empty(),
                "{} has no description",
                var.name
            );
            assert_eq!(
                vars.iter().filter(|w| w.name == var.name).count(),
                1,
                "{} declared twice",
                var.name
            );
            match var.causality {
                Causality::Parameter => {
                    assert_eq!(var.initial, Some(Initial::Exact));
                    assert!(var.start.is_some());
                }
                Causality::Input => {
                    assert_eq!(var.initial, None);
                    assert!(var.start.is_some());
                }
                _ => assert_eq!(
                    var.start.is_some(),
                    var.initial == Some(Initial::Exact),
                    "{}: start value iff initial exact",
                    var.name
                ),
            }
            if let Some(state) = var.derivative_of {
                let state = &vars[state as usize];
                assert_eq!(state.initial, Some(Initial::Exact), "state {}", state.name);
                assert_eq!(var.name, format!("der({})", state.name));
            }
        }
        let start = start_values(vars);
        M::check_parameters(&start).expect("the defaults must be accepted");
        let e = M::INFO.default_experiment;
        assert!(e.start_time < e.stop_time && e.tolerance > 0.0 && e.step_size > 0.0);
    }

    /// `evaluate` with dual numbers agrees with central finite differences of `evaluate` with
    /// f64, for the seed direction `direction` (indexed by value reference, each component scaled
    /// by the magnitude of the value it perturbs) at values `at`.
    pub fn check_dual_against_finite_differences<M: Model>(at: &[f64], direction: &[f64]) {
        let direction: Vec<f64> = at
            .iter()
            .zip(direction)
            .map(|(a, d)| if *a == 0.0 { *d } else { d * a.abs() })
            .collect();
        let mut dual: Vec<Dual> = at
            .iter()
            .zip(&direction)
            .map(|(&a, &b)| Dual::new(a, b))
            .collect();
        M::evaluate(0.0, &mut dual);
        let h = 1e-6;
        let shifted = |s: f64| {
            let mut v: Vec<f64> = at.iter().zip(&direction).map(|(a, b)| a + s * b).collect();
            M::evaluate(0.0, &mut v);
            v
        };
        let (plus, minus) = (shifted(h), shifted(-h));
        for (i, var) in M::INFO.variables.iter().enumerate() {
            if var.initial == Some(Initial::Calculated) {
                let fd = (plus[i] - minus[i]) / (2.0 * h);
                let tol = 1e-6 * (1.0 + fd.abs());
                assert!(
                    (dual[i].du - fd).abs() < tol,
                    "d{}: dual {} vs finite difference {}",
                    var.name,
                    dual[i].du,
                    fd
                );
            }
        }
    }

    /// What every model must pass, whatever its equations: its declaration
    /// ([`check_declaration`]), exact derivatives against central differences at its start
    /// values along random directions, and a NaN in any parameter refused by name.
    pub fn conforms<M: Model>() {
        check_declaration::<M>();
        let at = start_values(M::INFO.variables);
        let mut rng = Lcg(0x5eed);
        for _ in 0..10 {
            let dir: Vec<f64> = (0..at.len()).map(|_| rng.next()).collect();
            check_dual_against_finite_differences::<M>(&at, &dir);
        }
        // `evaluate` writes the calculated variables only: fmi2GetReal of the others reads them
        // without evaluating (`Stepper::evaluated_for`).
        for _ in 0..10 {
            let v: Vec<f64> = at
                .iter()
                .map(|a| a + rng.next() * (1.0 + a.abs()))
                .collect();
            let mut evaluated = v.clone();
            M::evaluate(0.0, &mut evaluated);
            for (var, (before, after)) in M::INFO.variables.iter().zip(v.iter().zip(&evaluated)) {
                if var.effective_initial() != Some(Initial::Calculated) {
                    assert_eq!(
                        before.to_bits(),
                        after.to_bits(),
                        "evaluate wrote {}",
                        var.name
                    );
                }
            }
        }
        for var in M::INFO.variables {
            if var.causality == Causality::Parameter {
                let mut v = at.clone();
                v[var.vr as usize] = f64::NAN;
                let err = M::check_parameters(&v)
                    .expect_err(&format!("{} = NaN must be refused", var.name));
                assert_eq!(err.variable, var.name, "{err}");
            }
        }
    }

    /// One conformance test over the registry: a model added to `MODELS` is checked with the
    /// others, nothing to copy into its file.
    #[test]
    fn every_registered_model_conforms() {
        for entry in crate::MODELS {
            (entry.conformance)();
        }
    }

    /// A small deterministic pseudo-random sequence in [-1, 1) (no dependency needed).
    pub struct Lcg(pub u64);
    impl Lcg {
        pub fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }
}
