//! The scenario file (TOML): instances, connections, external inputs, experiment, recording.
//!
//! ```toml
//! start_time = 0.0
//! stop_time = 12.0
//! step = 0.01                 # communication step (CS) and output interval [s]
//! solver = "dopri5"           # ModelExchange: euler | rk4 | dopri5
//! tolerance = 1e-6            # relative tolerance of dopri5
//! master = "gauss-seidel"     # CoSimulation: gauss-seidel | jacobi | adaptive
//! real_time = 1.0             # optional: pace against the wall clock (x1 = real time)
//! min_step = 1e-5             # CoSimulation: retry refused steps halved down to this [s]
//! connections = ["controller.f -> plant.f", "plant.z -> controller.z"]
//! isolate = false             # every instance in a host process of its own (see runner::host)
//! call_timeout = 10.0         # isolated: a call that takes longer fails the run [s]; default off
//! parallel = false            # Jacobi: step the instances on every core (or `jobs = N`)
//! record = ["plant.*", "controller.f"]   # default: every output of every instance
//!
//! [output]
//! rrd = "../out/cart_pendulum.rrd"       # paths relative to this file
//! csv = "../out/cart_pendulum.csv"
//!
//! [[instance]]
//! name = "plant"
//! fmu = "../target/fmus/CartPendulum.fmu"   # relative to this file
//! interface = "me"
//! isolate = true              # this instance alone in a host process
//! parameters = { D = 0.1 }
//! start = { beta = 2.94 }
//!
//! [[input]]
//! to = "controller.z_ref"
//! kind = "step"               # constant | step | sine | table
//! time = 1.0
//! before = 0.0
//! after = 1.0
//!
//! [[animation]]
//! kind = "cart_pendulum"
//! instance = "plant"
//! z = "z"
//! beta = "beta"
//! rod_length = 0.5
//! ```
//!
//! Every relative path in a scenario file is relative to the file's folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ScenarioError;
use crate::importer::Interface;
use crate::solve::Method;

/// A scenario as written (names not resolved yet).
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Where the scenario came from (for messages); not part of the file.
    #[serde(skip)]
    pub source: Option<PathBuf>,
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    /// Communication step (CoSimulation), output interval and fixed step (ModelExchange) [s].
    pub step: Option<f64>,
    pub solver: Option<String>,
    pub tolerance: Option<f64>,
    /// The largest step of the adaptive solver [s] (default: `step`); of the adaptive
    /// CoSimulation master (default: (stop - start) / 50).
    pub max_step: Option<f64>,
    /// CoSimulation: a step refused (fmi2Discard) is retried halved from the saved FMU states
    /// down to this step [s] (no retry without it); the adaptive master's smallest step
    /// (default: step / 1024).
    pub min_step: Option<f64>,
    pub master: Option<String>,
    /// Pace the run against the wall clock at this factor (1.0 = real time); default: as fast
    /// as it goes.
    pub real_time: Option<f64>,
    /// Every instance in a host process of its own (a crash costs only the run, with every
    /// sample before it recorded); per instance with the instance's `isolate`.
    pub isolate: Option<bool>,
    /// Isolated instances: a call that does not return within this time fails the run [s].
    pub call_timeout: Option<f64>,
    /// Jacobi master: step the instances on every core (`jobs` sets how many).
    pub parallel: Option<bool>,
    pub jobs: Option<usize>,
    #[serde(default)]
    pub connections: Vec<String>,
    /// Patterns `instance.variable`, `*` matching any run of characters; default: all outputs.
    pub record: Option<Vec<String>>,
    #[serde(default)]
    pub output: OutputFiles,
    #[serde(default, rename = "instance")]
    pub instances: Vec<InstanceSpec>,
    #[serde(default, rename = "input")]
    pub inputs: Vec<InputSpec>,
    #[serde(default, rename = "animation")]
    pub animations: Vec<AnimationSpec>,
    /// Maps on connections, by index into `connections` (from SSP: unit conversions and
    /// connection transformations; the TOML has none).
    #[serde(skip)]
    pub connection_maps: BTreeMap<usize, LinkMap>,
}

/// What a connection does to the value it carries (SSP 1.0 section 4.5.2; unit conversions
/// are linear maps too). Unmapped values of the lookups pass unchanged (STD 4.5.2.2-3).
#[derive(Debug, Clone, PartialEq)]
pub enum LinkMap {
    /// target = factor * source + offset (Real).
    Linear { factor: f64, offset: f64 },
    /// (source, target) pairs (Boolean).
    Boolean(Vec<(bool, bool)>),
    /// (source, target) pairs (Integer and Enumeration).
    Integer(Vec<(i32, i32)>),
}

impl LinkMap {
    /// The target value of a source value, both as the f64 the propagation carries.
    pub fn apply(&self, value: f64) -> f64 {
        match self {
            LinkMap::Linear { factor, offset } => factor * value + offset,
            LinkMap::Boolean(entries) => {
                let b = value != 0.0;
                let out = entries.iter().find(|(s, _)| *s == b).map_or(b, |(_, t)| *t);
                if out { 1.0 } else { 0.0 }
            }
            LinkMap::Integer(entries) => {
                let i = value.round() as i32;
                entries.iter().find(|(s, _)| *s == i).map_or(i, |(_, t)| *t) as f64
            }
        }
    }

    /// `self` then `next` as one map (for a connection through several system connectors);
    /// None when their types differ.
    pub fn then(&self, next: &LinkMap) -> Option<LinkMap> {
        Some(match (self, next) {
            (
                LinkMap::Linear { factor, offset },
                LinkMap::Linear {
                    factor: f2,
                    offset: o2,
                },
            ) => LinkMap::Linear {
                factor: f2 * factor,
                offset: f2 * offset + o2,
            },
            (LinkMap::Boolean(_), LinkMap::Boolean(_)) => LinkMap::Boolean(
                [false, true]
                    .iter()
                    .map(|&b| {
                        let v = next.apply(self.apply(if b { 1.0 } else { 0.0 }));
                        (b, v != 0.0)
                    })
                    .collect(),
            ),
            (LinkMap::Integer(a), LinkMap::Integer(b)) => {
                let mut sources: Vec<i32> = a.iter().chain(b).map(|(s, _)| *s).collect();
                sources.sort_unstable();
                sources.dedup();
                LinkMap::Integer(
                    sources
                        .into_iter()
                        .map(|s| (s, next.apply(self.apply(s as f64)) as i32))
                        .collect(),
                )
            }
            _ => return None,
        })
    }

    /// "Real", "Boolean" or "Integer": the type family it maps.
    pub fn family(&self) -> &'static str {
        match self {
            LinkMap::Linear { .. } => "Real",
            LinkMap::Boolean(_) => "Boolean",
            LinkMap::Integer(_) => "Integer",
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputFiles {
    pub rrd: Option<PathBuf>,
    pub csv: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    pub name: String,
    pub fmu: PathBuf,
    /// "me" or "cs"; default: ModelExchange when the FMU has it, else CoSimulation.
    pub interface: Option<String>,
    #[serde(default)]
    pub parameters: BTreeMap<String, Value>,
    #[serde(default)]
    pub start: BTreeMap<String, Value>,
    /// In a host process of its own (default: the scenario's `isolate`).
    pub isolate: Option<bool>,
}

/// A value in a scenario: a number, a boolean or a string (an Enumeration item by name too).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Value {
    Bool(bool),
    Integer(i64),
    Real(f64),
    String(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Real(x) => write!(f, "{x}"),
            Value::String(s) => write!(f, "\"{s}\""),
        }
    }
}

impl Value {
    /// Parses a command-line value: true/false, an integer, a real, else a string.
    pub fn parse_cli(text: &str) -> Value {
        let t = text.trim();
        match t {
            "true" => Value::Bool(true),
            "false" => Value::Bool(false),
            _ => {
                if let Ok(i) = t.parse::<i64>() {
                    Value::Integer(i)
                } else if let Ok(x) = t.parse::<f64>() {
                    Value::Real(x)
                } else {
                    Value::String(t.to_string())
                }
            }
        }
    }
}

/// An external input driving `to` = "instance.variable".
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct InputSpec {
    pub to: String,
    #[serde(flatten)]
    pub signal: SignalSpec,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SignalSpec {
    Constant {
        value: f64,
    },
    /// `before` until `time`, `after` from `time` on (the step is a time event).
    Step {
        time: f64,
        #[serde(default)]
        before: f64,
        after: f64,
    },
    /// offset + amplitude sin(2 pi frequency (t - start) + phase) from `start` on, `offset` before.
    Sine {
        amplitude: f64,
        /// [Hz]
        frequency: f64,
        #[serde(default)]
        phase: f64,
        #[serde(default)]
        offset: f64,
        #[serde(default)]
        start: f64,
    },
    /// A CSV table: first column time, then columns by name (fmpy's input layout); linear
    /// interpolation, the end values held outside the table, a repeated time is a jump.
    Table {
        file: PathBuf,
        /// The column; default: the input variable's name.
        column: Option<String>,
    },
    /// A table written out (or given in memory): `values[k]` at `times[k]`, interpolated like
    /// a CSV table.
    Series {
        times: Vec<f64>,
        values: Vec<f64>,
    },
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum AnimationSpec {
    CartPendulum {
        instance: String,
        #[serde(default = "default_z")]
        z: String,
        #[serde(default = "default_beta")]
        beta: String,
        rod_length: f64,
    },
}

fn default_z() -> String {
    "z".into()
}
fn default_beta() -> String {
    "beta".into()
}

/// How CoSimulation instances are stepped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsMaster {
    /// In dependency order, each instance from the newest outputs of those before it.
    GaussSeidel,
    /// All at once from the outputs of the previous communication point.
    Jacobi,
    /// Gauss-Seidel with the step chosen from the coupling error (`tolerance`), rejected
    /// steps rolled back (see master/adaptive.rs).
    Adaptive,
}

impl std::str::FromStr for CsMaster {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().replace('_', "-").as_str() {
            "gauss-seidel" | "gaussseidel" | "gs" => Ok(CsMaster::GaussSeidel),
            "jacobi" => Ok(CsMaster::Jacobi),
            "adaptive" => Ok(CsMaster::Adaptive),
            other => Err(format!(
                "unknown master '{other}' (expected gauss-seidel, jacobi or adaptive)"
            )),
        }
    }
}

impl Scenario {
    /// Reads and parses a scenario file; relative paths inside become relative to its folder.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let mut scenario = Scenario::from_toml(&text).map_err(|message| ScenarioError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        let base = path.parent().unwrap_or(Path::new("")).to_path_buf();
        scenario.rebase(&base);
        scenario.source = Some(path.to_path_buf());
        Ok(scenario)
    }

    /// Parses scenario text (paths left as written).
    pub fn from_toml(text: &str) -> Result<Scenario, String> {
        toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())
    }

    /// Makes every relative path relative to `base` instead.
    pub fn rebase(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        for instance in &mut self.instances {
            fix(&mut instance.fmu);
        }
        for input in &mut self.inputs {
            if let SignalSpec::Table { file, .. } = &mut input.signal {
                fix(file);
            }
        }
        if let Some(p) = &mut self.output.rrd {
            fix(p);
        }
        if let Some(p) = &mut self.output.csv {
            fix(p);
        }
    }

    /// Sets a parameter or start value, `instance.variable`, over what the scenario says (a
    /// `--set` on the command line, one sample of a sweep). It goes with the start values,
    /// which take parameters too; the FMU checks it when the scenario is resolved.
    pub fn set_value(&mut self, qualified: &str, value: Value) -> Result<(), ScenarioError> {
        let Some((instance, variable)) = split_qualified(qualified) else {
            return Err(self.invalid(format!("'{qualified}': expected instance.variable")));
        };
        let names: Vec<String> = self.instances.iter().map(|i| i.name.clone()).collect();
        let Some(spec) = self.instances.iter_mut().find(|i| i.name == instance) else {
            return Err(self.invalid(format!(
                "'{qualified}': no instance '{instance}' (instances: {})",
                names.join(", ")
            )));
        };
        spec.parameters.remove(variable);
        spec.start.insert(variable.to_string(), value);
        Ok(())
    }

    /// "the scenario file X" or "the scenario" for messages.
    pub fn origin(&self) -> String {
        match &self.source {
            Some(p) => p.display().to_string(),
            None => "the scenario".into(),
        }
    }

    pub fn method(&self) -> Result<Method, ScenarioError> {
        match &self.solver {
            None => Ok(Method::Dopri5),
            Some(s) => s.parse().map_err(|m| self.invalid(m)),
        }
    }

    pub fn cs_master(&self) -> Result<CsMaster, ScenarioError> {
        match &self.master {
            None => Ok(CsMaster::GaussSeidel),
            Some(s) => s.parse().map_err(|m| self.invalid(m)),
        }
    }

    pub(crate) fn invalid(&self, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin(),
            message: message.into(),
        }
    }

    pub(crate) fn interface_of(spec: &InstanceSpec) -> Result<Option<Interface>, String> {
        spec.interface
            .as_deref()
            .map(|s| {
                s.parse::<Interface>()
                    .map_err(|e| format!("instance '{}': {e}", spec.name))
            })
            .transpose()
    }
}

/// Splits "instance.variable" at the first dot (variable names may contain dots).
pub fn split_qualified(text: &str) -> Option<(&str, &str)> {
    let (instance, variable) = text.trim().split_once('.')?;
    if instance.is_empty() || variable.is_empty() {
        return None;
    }
    Some((instance, variable))
}

/// Splits "a.x -> b.u" into its two ends.
pub fn split_connection(text: &str) -> Option<(&str, &str)> {
    let (from, to) = text.split_once("->")?;
    Some((from.trim(), to.trim()))
}

/// Glob match with `*` as any run of characters (and `?` as one character).
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    let (mut pi, mut ti) = (0usize, 0usize);
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some((pi, ti));
            pi += 1;
        } else if let Some((sp, st)) = star {
            pi = sp + 1;
            ti = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    while pi < p.len() && p[pi] == '*' {
        pi += 1;
    }
    pi == p.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_full_scenario() {
        let s = Scenario::from_toml(
            r#"
            stop_time = 10.0
            step = 0.01
            connections = ["c.f -> p.f"]
            record = ["p.*"]
            [output]
            csv = "out.csv"
            [[instance]]
            name = "p"
            fmu = "P.fmu"
            interface = "me"
            parameters = { M = 2, on = true }
            start = { z = 0.5 }
            [[input]]
            to = "p.f"
            kind = "step"
            time = 1.0
            after = 3.0
            [[input]]
            to = "p.g"
            kind = "table"
            file = "in.csv"
            [[animation]]
            kind = "cart_pendulum"
            instance = "p"
            rod_length = 0.5
            "#,
        )
        .unwrap();
        assert_eq!(s.instances[0].parameters["M"], Value::Integer(2));
        assert_eq!(s.instances[0].parameters["on"], Value::Bool(true));
        assert_eq!(
            s.inputs[0].signal,
            SignalSpec::Step {
                time: 1.0,
                before: 0.0,
                after: 3.0
            }
        );
        assert!(matches!(
            s.inputs[1].signal,
            SignalSpec::Table { column: None, .. }
        ));
        assert!(matches!(&s.animations[0], AnimationSpec::CartPendulum { z, .. } if z == "z"));
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = Scenario::from_toml("stop_tme = 1.0").unwrap_err();
        assert!(e.contains("stop_tme"), "{e}");
    }

    #[test]
    fn globs_and_names() {
        assert!(glob_match("plant.*", "plant.z"));
        assert!(!glob_match("plant.*", "controller.z"));
        assert!(glob_match("*.z", "plant.z"));
        assert!(glob_match("p?ant.b*a", "plant.beta"));
        assert_eq!(split_qualified("a.b.c"), Some(("a", "b.c")));
        assert_eq!(split_connection(" a.x->b.u "), Some(("a.x", "b.u")));
    }
}
