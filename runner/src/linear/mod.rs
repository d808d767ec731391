//! Control design from any FMU or connected system: the linear model at an operating point,
//!
//! ```text
//!   dx' = A dx + B du,   dy = C dx + D du,
//!   A = d der(x)/dx, B = d der(x)/du, C = dy/dx, D = dy/du,
//! ```
//!
//! over the continuous states (ModelStructure/Derivatives), the inputs and the outputs; its
//! poles, stability, controllability and observability; and LQR gains from it.
//!
//! - [`plant`]: the instances initialised at the operating point (ModelExchange), evaluated at
//!   chosen (x, u) with the connections closed.
//! - [`jacobian`]: the matrices from fmi2GetDirectionalDerivative (exact) where every FMU
//!   provides it (providesDirectionalDerivative, FMI 2.0 section 2.2.1), else from central finite
//!   differences scaled by nominals; the steady-state trim (Newton).
//! - [`analysis`]: eigenvalues, ranks, stabilisability.
//! - [`care`]: the Riccati equation and the LQR gain.
//!
//! A single FMU is linearised from its start values (and `--start` overrides) with all its Real
//! inputs and outputs; a scenario is linearised as a closed system: its connections closed, its
//! external inputs (`[[input]]`, at their value at the chosen time) as inputs and its recorded
//! outputs as outputs.

pub mod analysis;
pub mod care;
mod jacobian;
mod plant;

use std::collections::BTreeMap;
use std::path::Path;

use model_description::Causality;
use nalgebra::{Complex, DMatrix};

use crate::importer::Interface;
use crate::system::graph::{Port, Resolved};
use crate::system::scenario::{InstanceSpec, split_qualified};
use crate::system::{Scenario, ScenarioError, Value, resolve};
pub use care::{DesignError, Lqr, lqr};
use plant::{Channel, Plant};

/// How the matrices were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    DirectionalDerivatives,
    FiniteDifferences,
}

impl Method {
    /// The name in the JSON output and the report.
    pub fn name(self) -> &'static str {
        match self {
            Method::DirectionalDerivatives => "directional derivatives",
            Method::FiniteDifferences => "finite differences",
        }
    }
}

/// Where and how to linearise.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Start values and parameters, `name` for an FMU, `instance.name` for a scenario.
    pub start: Vec<(String, Value)>,
    /// The time of the operating point [s]; default the start time of the experiment.
    pub time: Option<f64>,
    /// Trim the states to der(x) = 0 for the given inputs first (Newton's method).
    pub steady_state: bool,
    /// Use finite differences even where directional derivatives are provided.
    pub finite_differences: bool,
}

/// A linear model at an operating point.
#[derive(Debug, Clone)]
pub struct Linearization {
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub method: Method,
    /// The operating point: time [s], states, inputs.
    pub time: f64,
    pub x0: Vec<f64>,
    pub u0: Vec<f64>,
}

/// What a linearisation could not be made of.
#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{origin}: {message}")]
    Invalid { origin: String, message: String },
    #[error(transparent)]
    Design(#[from] DesignError),
}

/// Linearises a scenario file (`.toml`) or else an FMU (a `.fmu` or an extracted folder): the
/// entry point of `runner linearize` and of the Python package.
pub fn linearize(path: &Path, options: &Options) -> Result<Linearization, LinearError> {
    if path.extension().is_some_and(|e| e == "toml") {
        linearize_scenario(&Scenario::from_file(path)?, options)
    } else {
        linearize_fmu(path, options)
    }
}

/// Linearises one FMU (its file or extracted folder) about its start values.
pub fn linearize_fmu(path: &Path, options: &Options) -> Result<Linearization, LinearError> {
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty() && !s.contains('.'))
        .unwrap_or("model")
        .to_string();
    let scenario = Scenario {
        source: Some(path.to_owned()),
        instances: vec![InstanceSpec {
            name,
            fmu: path.to_owned(),
            interface: Some("me".into()),
            parameters: BTreeMap::new(),
            start: options.start.iter().cloned().collect(),
            isolate: None,
        }],
        ..Scenario::default()
    };
    let resolved = resolve(&scenario, Some(Interface::ModelExchange))?;
    let inputs = plant::channels_of(&resolved, 0, Causality::Input, false);
    let outputs = plant::channels_of(&resolved, 0, Causality::Output, false);
    linearize_resolved(&scenario, &resolved, inputs, outputs, false, options)
}

/// Linearises a scenario's system with its connections closed.
pub fn linearize_scenario(
    scenario: &Scenario,
    options: &Options,
) -> Result<Linearization, LinearError> {
    let mut scenario = scenario.clone();
    let origin = scenario.origin();
    for (name, value) in &options.start {
        let invalid = |message: String| LinearError::Invalid {
            origin: origin.clone(),
            message,
        };
        let (instance, variable) = split_qualified(name)
            .ok_or_else(|| invalid(format!("--start {name}: expected instance.variable=value")))?;
        let names: Vec<&str> = scenario.instances.iter().map(|i| i.name.as_str()).collect();
        let names = names.join(", ");
        let spec = scenario
            .instances
            .iter_mut()
            .find(|i| i.name == instance)
            .ok_or_else(|| {
                invalid(format!(
                    "--start {name}: unknown instance '{instance}' (instances: {names})"
                ))
            })?;
        spec.start.insert(variable.to_owned(), value.clone());
    }
    let resolved = resolve(&scenario, Some(Interface::ModelExchange))?;
    let inputs = resolved
        .inputs
        .iter()
        .filter_map(|i| match i.port {
            Port::Real(vr) => Some(channel_at(&resolved, i.unit, vr)),
            _ => None,
        })
        .collect();
    let outputs = resolved
        .recorded
        .iter()
        .filter_map(|(u, port)| match port {
            Port::Real(vr) => Some(channel_at(&resolved, *u, *vr)),
            _ => None,
        })
        .collect();
    linearize_resolved(&scenario, &resolved, inputs, outputs, true, options)
}

/// The channel of the Real variable `vr` of `unit`, named `instance.variable`.
fn channel_at(resolved: &Resolved, unit: usize, vr: crate::importer::RealRef) -> Channel {
    let md = resolved.units[unit].fmu.model_description();
    let name = md
        .model_variables
        .iter()
        .find(|v| {
            v.value_reference == vr.0 && matches!(v.kind, model_description::VariableKind::Real(_))
        })
        .map_or_else(|| format!("#{}", vr.0), |v| v.name.clone());
    plant::channel(resolved, unit, &name, true).unwrap_or(Channel {
        unit,
        vr,
        name: format!("{}.{name}", resolved.units[unit].name),
        nominal: 1.0,
    })
}

fn linearize_resolved(
    scenario: &Scenario,
    resolved: &Resolved,
    inputs: Vec<Channel>,
    outputs: Vec<Channel>,
    qualify: bool,
    options: &Options,
) -> Result<Linearization, LinearError> {
    let origin = resolved.origin.clone();
    let invalid = |message: String| LinearError::Invalid {
        origin: origin.clone(),
        message,
    };
    if resolved.units.iter().all(|u| u.n_states == 0) {
        return Err(invalid(
            "no continuous states (ModelStructure/Derivatives is empty): there is no A to compute"
                .into(),
        ));
    }
    let de = resolved
        .units
        .first()
        .and_then(|u| u.fmu.model_description().default_experiment.clone())
        .unwrap_or_default();
    let time = options
        .time
        .or(scenario.start_time)
        .or(de.start_time)
        .unwrap_or(0.0);
    if !time.is_finite() {
        return Err(invalid(format!("the time {time} s is not finite")));
    }
    let mut plant = Plant::new(resolved, inputs, outputs, time, qualify)
        .map_err(|m| invalid(format!("initialising at t = {time} s: {m}")))?;
    let method = if options.finite_differences || !plant.provides_directional_derivatives() {
        Method::FiniteDifferences
    } else {
        Method::DirectionalDerivatives
    };
    let (mut x0, u0) = plant
        .operating_point()
        .map_err(|e| invalid(e.to_string()))?;
    if options.steady_state {
        x0 = jacobian::steady_state(&mut plant, &x0, &u0, method, 1e-10).map_err(&invalid)?;
    }
    let m = jacobian::matrices(&mut plant, &x0, &u0, method)
        .map_err(|e| invalid(format!("at t = {time} s: {e}")))?;
    Ok(Linearization {
        states: plant.state_names.clone(),
        inputs: plant.inputs.iter().map(|c| c.name.clone()).collect(),
        outputs: plant.outputs.iter().map(|c| c.name.clone()).collect(),
        a: m.a,
        b: m.b,
        c: m.c,
        d: m.d,
        method,
        time,
        x0,
        u0,
    })
}

impl Linearization {
    /// The poles: eigenvalues of A.
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        analysis::eigenvalues(&self.a)
    }

    /// The rank of [B, A B, ..., A^(n-1) B] (n: fully controllable).
    pub fn controllability_rank(&self) -> usize {
        analysis::krylov_rank(&self.a, &self.b)
    }

    /// The rank of [C; C A; ...; C A^(n-1)] (n: fully observable).
    pub fn observability_rank(&self) -> usize {
        analysis::krylov_rank(&self.a.transpose(), &self.c.transpose())
    }

    /// LQR gains for diagonal weights `q` (one per state) and `r` (one per input).
    pub fn lqr(&self, q: &[f64], r: &[f64]) -> Result<Lqr, DesignError> {
        let (n, m) = (self.states.len(), self.inputs.len());
        if q.len() != n {
            return Err(DesignError::Weights(format!(
                "--q has {} weights, the model has {n} states ({})",
                q.len(),
                self.states.join(", ")
            )));
        }
        if r.len() != m {
            return Err(DesignError::Weights(format!(
                "--r has {} weights, the model has {m} inputs ({})",
                r.len(),
                if m == 0 {
                    "none".to_owned()
                } else {
                    self.inputs.join(", ")
                }
            )));
        }
        lqr(
            &self.a,
            &self.b,
            &DMatrix::from_diagonal(&q.to_vec().into()),
            &DMatrix::from_diagonal(&r.to_vec().into()),
        )
    }

    /// The JSON layout for scripts: names, matrices (rows), eigenvalues as [re, im], method.
    pub fn to_json(&self) -> serde_json::Map<String, serde_json::Value> {
        use serde_json::{Value as J, json};
        let mut out = serde_json::Map::new();
        out.insert("states".into(), json!(self.states));
        out.insert("inputs".into(), json!(self.inputs));
        out.insert("outputs".into(), json!(self.outputs));
        for (key, m) in [
            ("A", &self.a),
            ("B", &self.b),
            ("C", &self.c),
            ("D", &self.d),
        ] {
            out.insert(key.into(), rows(m));
        }
        out.insert("eigenvalues".into(), complex_list(&self.eigenvalues()));
        out.insert("method".into(), J::String(self.method.name().into()));
        out
    }

    /// A linear model saved by [`Linearization::to_json`] (`runner linearize --json`).
    pub fn from_json(text: &str) -> Result<Linearization, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let names = |key: &str| -> Result<Vec<String>, String> {
            serde_json::from_value(v.get(key).cloned().unwrap_or(serde_json::Value::Null))
                .map_err(|e| format!("\"{key}\": expected a list of names ({e})"))
        };
        let (states, inputs) = (names("states")?, names("inputs")?);
        let outputs = names("outputs").unwrap_or_default();
        let matrix = |key: &str, r: usize, c: usize| -> Result<DMatrix<f64>, String> {
            let Some(value) = v.get(key) else {
                return Ok(DMatrix::zeros(r, c));
            };
            let rows: Vec<Vec<f64>> = serde_json::from_value(value.clone())
                .map_err(|e| format!("\"{key}\": expected a list of rows of numbers ({e})"))?;
            if rows.len() != r || rows.iter().any(|row| row.len() != c) && r > 0 {
                return Err(format!("\"{key}\" must be {r}x{c}"));
            }
            Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
        };
        let (n, m, p) = (states.len(), inputs.len(), outputs.len());
        let method = match v.get("method").and_then(|m| m.as_str()) {
            Some("directional derivatives") => Method::DirectionalDerivatives,
            _ => Method::FiniteDifferences,
        };
        Ok(Linearization {
            a: matrix("A", n, n)?,
            b: matrix("B", n, m)?,
            c: matrix("C", p, n)?,
            d: matrix("D", p, m)?,
            states,
            inputs,
            outputs,
            method,
            time: 0.0,
            x0: vec![0.0; n],
            u0: vec![0.0; m],
        })
    }
}

/// A matrix as a list of rows.
pub fn rows(m: &DMatrix<f64>) -> serde_json::Value {
    serde_json::Value::Array(
        m.row_iter()
            .map(|row| serde_json::json!(row.iter().copied().collect::<Vec<f64>>()))
            .collect(),
    )
}

/// Complex numbers as a list of [re, im].
pub fn complex_list(values: &[Complex<f64>]) -> serde_json::Value {
    serde_json::json!(values.iter().map(|p| [p.re, p.im]).collect::<Vec<_>>())
}
