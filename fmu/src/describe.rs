//! From a model's declaration ([`ModelInfo`]) to its `modelDescription.xml` data model, its GUID
//! and its documentation page.
//!
//! Everything here is derived, nothing is typed twice: the ModelStructure dependencies come from
//! the exact (dual-number) Jacobian of `Model::evaluate` at a few deterministic sample points, so
//! the declared structure always matches the equations. The GUID is a hash of the generated XML
//! written with an empty guid: it changes when the interface changes and never otherwise.

use crate::abi::logger::CATEGORIES;
use crate::cosim::states_and_derivatives;
use crate::dual::Dual;
use crate::model::{Model, ModelInfo, Var};
use crate::{MODELS, ModelEntry};
use model_description::{
    BaseUnit, Category, Causality, CoSimulation, DefaultExperiment, Initial, ModelDescription,
    ModelExchange, ModelStructure, RealType, RealVariable, ScalarVariable, Unit, Unknown,
    Variability, VariableKind,
};
use std::collections::BTreeSet;
use std::sync::OnceLock;

/// Why a declaration cannot be turned into a model description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DescribeError {
    #[error(
        "{model}: variable {variable} has unit \"{unit}\", which has no SI definition here ({reason})"
    )]
    UnknownUnit {
        model: &'static str,
        variable: &'static str,
        unit: &'static str,
        reason: String,
    },
    #[error(
        "{model}: variable {variable} has value reference {vr} but is declared at position {position} (value references must be dense, in declaration order)"
    )]
    ValueReference {
        model: &'static str,
        variable: &'static str,
        vr: u32,
        position: usize,
    },
    #[error(
        "{model}: variable {variable} is declared as the derivative of value reference {state}, which does not exist"
    )]
    Derivative {
        model: &'static str,
        variable: &'static str,
        state: u32,
    },
    #[error("{model}: the generated modelDescription.xml breaks the standard: {message}")]
    Xml {
        model: &'static str,
        message: String,
    },
}

/// A registered model's description, with its GUID.
pub struct Described {
    pub entry: &'static ModelEntry,
    pub description: Result<ModelDescription, DescribeError>,
    pub guid: String,
}

fn describe(index: usize) -> Described {
    let entry = &MODELS[index];
    let description = (entry.describe)();
    let guid = description
        .as_ref()
        .map(|d| d.guid.clone())
        .unwrap_or_default();
    Described {
        entry,
        description,
        guid,
    }
}

/// The descriptions of all registered models (same order as [`crate::MODELS`]), computed anew
/// (for the packaging tool; fmi2Instantiate only needs the GUIDs, see [`find_by_guid`]).
pub fn all() -> impl Iterator<Item = Described> {
    (0..MODELS.len()).map(describe)
}

/// The most models the GUID cache holds (checked by a test against [`crate::MODELS`]).
const MAX_MODELS: usize = 16;

/// A GUID kept in place: "{8-4-4-4-12}" is 38 bytes.
struct GuidText {
    bytes: [u8; 40],
    len: usize,
}

impl GuidText {
    fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

/// The GUID of registered model `index`, computed the first time it is asked for. Each model
/// has its own cell: fmi2Instantiate describes the models one by one until one has the GUID it
/// was given, so a process that instantiates MassSpringDamper (the first) describes one model,
/// not all six (describing one builds its XML, its dependencies from dual numbers, and the
/// hash; the cost is in BENCHMARKS.md, "Figures behind design choices").
///
/// The cache is a static array and each GUID lives inside it, not on the heap: a host that loads
/// and unloads the library (dlopen / dlclose) leaves nothing behind, since the library's own
/// memory goes with it (the description itself is dropped once its GUID is copied). A model
/// that cannot be described, or whose GUID does not fit, caches the empty GUID.
fn guid_of(index: usize) -> &'static str {
    static CELLS: [OnceLock<GuidText>; MAX_MODELS] = [const { OnceLock::new() }; MAX_MODELS];
    CELLS[index]
        .get_or_init(|| {
            let guid = describe(index).guid;
            let mut text = GuidText {
                bytes: [0; 40],
                len: 0,
            };
            if guid.len() <= text.bytes.len() {
                text.bytes[..guid.len()].copy_from_slice(guid.as_bytes());
                text.len = guid.len();
            }
            text
        })
        .as_str()
}

/// What fmi2Instantiate needs of the model a GUID designates.
pub struct Found {
    pub instantiate:
        fn(crate::abi::instance::Common, &'static str) -> Box<dyn crate::abi::instance::Component>,
    pub guid: &'static str,
}

/// The registered model with this GUID, or a message naming the GUID received.
pub fn find_by_guid(guid: &str) -> Result<Found, String> {
    for (index, entry) in MODELS.iter().enumerate() {
        let known = guid_of(index);
        if known == guid {
            if known.is_empty() {
                // The empty GUID of a model that cannot be described: say why.
                if let Err(e) = describe(index).description {
                    return Err(e.to_string());
                }
            }
            return Ok(Found {
                instantiate: entry.instantiate,
                guid: known,
            });
        }
    }
    let known: Vec<String> = MODELS
        .iter()
        .enumerate()
        .map(|(index, entry)| format!("{} {}", (entry.info)().model_identifier, guid_of(index)))
        .collect();
    Err(format!(
        "unknown fmuGUID \"{guid}\": it matches no model of this library ({}); the modelDescription.xml \
         and the binary do not belong together",
        known.join(", ")
    ))
}

/// The GUID of model `M` (computed once per process).
pub fn guid<M: Model>() -> &'static str {
    MODELS
        .iter()
        .position(|entry| (entry.info)().model_identifier == M::INFO.model_identifier)
        .map_or("", guid_of)
}

/// FNV-1a, 128 bits: a stable, dependency-free hash (not for security).
fn fnv1a_128(bytes: &[u8]) -> u128 {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u128::from(b)).wrapping_mul(PRIME))
}

/// `{8-4-4-4-12}` hex form of a 128-bit hash.
pub fn format_guid(h: u128) -> String {
    let hex = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// Exponents of the SI base units of one unit symbol (kg, m, s, A, K, mol, cd, rad) and factor.
fn symbol(sym: &str) -> Option<([i32; 8], f64)> {
    //                      kg m  s  A  K mol cd rad
    Some(match sym {
        "kg" => ([1, 0, 0, 0, 0, 0, 0, 0], 1.0),
        "g" => ([1, 0, 0, 0, 0, 0, 0, 0], 1e-3),
        "m" => ([0, 1, 0, 0, 0, 0, 0, 0], 1.0),
        "s" => ([0, 0, 1, 0, 0, 0, 0, 0], 1.0),
        "A" => ([0, 0, 0, 1, 0, 0, 0, 0], 1.0),
        "K" => ([0, 0, 0, 0, 1, 0, 0, 0], 1.0),
        "mol" => ([0, 0, 0, 0, 0, 1, 0, 0], 1.0),
        "cd" => ([0, 0, 0, 0, 0, 0, 1, 0], 1.0),
        "rad" => ([0, 0, 0, 0, 0, 0, 0, 1], 1.0),
        "N" => ([1, 1, -2, 0, 0, 0, 0, 0], 1.0),
        "J" => ([1, 2, -2, 0, 0, 0, 0, 0], 1.0),
        "W" => ([1, 2, -3, 0, 0, 0, 0, 0], 1.0),
        "V" => ([1, 2, -3, -1, 0, 0, 0, 0], 1.0),
        "Pa" => ([1, -1, -2, 0, 0, 0, 0, 0], 1.0),
        "Hz" => ([0, 0, -1, 0, 0, 0, 0, 0], 1.0),
        _ => return None,
    })
}

/// Parses a unit string of the form `a.b2/c.d3` ("N.m.s/rad", "m/s2", "1", "1/s") into a
/// BaseUnit (FMI 2.0 section 2.2.2).
pub fn base_unit(unit: &str) -> Result<BaseUnit, String> {
    let mut exps = [0i32; 8];
    let mut factor = 1.0;
    let mut parts = unit.split('/');
    let numerator = parts.next().unwrap_or("");
    let denominators: Vec<&str> = parts.collect();
    if denominators.len() > 1 {
        return Err("more than one '/'".into());
    }
    for (side, sign) in [
        (numerator, 1),
        (denominators.first().copied().unwrap_or("1"), -1),
    ] {
        for factor_text in side.split('.') {
            if factor_text == "1" {
                continue;
            }
            let digits_at = factor_text
                .find(|ch: char| ch.is_ascii_digit() || ch == '-')
                .unwrap_or(factor_text.len());
            let (sym, exp) = factor_text.split_at(digits_at);
            let exp: i32 = if exp.is_empty() {
                1
            } else {
                exp.parse()
                    .map_err(|_| format!("bad exponent in \"{factor_text}\""))?
            };
            let (e, f) = symbol(sym).ok_or_else(|| format!("unknown symbol \"{sym}\""))?;
            for i in 0..8 {
                exps[i] += sign * exp * e[i];
            }
            factor *= f.powi(sign * exp);
        }
    }
    let [kg, m, s, a, k, mol, cd, rad] = exps;
    Ok(BaseUnit {
        kg,
        m,
        s,
        a,
        k,
        mol,
        cd,
        rad,
        factor,
        offset: 0.0,
    })
}

fn knowns_of_initialization(variables: &[Var]) -> Vec<u32> {
    // Section 2.2.8 (InitialUnknowns): the knowns during initialization are the inputs and the
    // variables with initial="exact" (parameters, states with start values).
    variables
        .iter()
        .filter(|v| {
            v.causality == Causality::Input
                || (v.effective_initial() == Some(Initial::Exact)
                    && v.variability != Variability::Constant)
        })
        .map(|v| v.vr)
        .collect()
}

/// Deterministic sample points for the Jacobian: the start values, then points where the states
/// and inputs are moved by irregular offsets of both signs and of growing size (0.1, 1, 10 times
/// their nominal), so that every branch of a saturation or switch is visited and the declared
/// dependencies are a superset of the true ones. Parameters stay at their defaults, which the
/// models accept.
fn sample_points(variables: &[Var]) -> Vec<Vec<f64>> {
    let (states, _) = states_and_derivatives(variables);
    let start: Vec<f64> = variables.iter().map(|v| v.start.unwrap_or(0.0)).collect();
    let mut points = vec![start.clone()];
    let mut k = 0.0;
    for magnitude in [1.0, 10.0, 100.0] {
        for sign in [1.0, -1.0] {
            k += 1.0;
            let mut p = start.clone();
            for v in variables {
                if v.causality == Causality::Input || states.contains(&v.vr) {
                    // Golden-ratio sequence: offsets in [0.05, 0.15), all different.
                    let offset =
                        0.05 + 0.1 * ((f64::from(v.vr) + k) * 0.618_033_988_749_895).fract();
                    p[v.vr as usize] += sign * magnitude * offset * v.nominal.unwrap_or(1.0).abs();
                }
            }
            points.push(p);
        }
    }
    points
}

/// For each unknown (value reference), the knowns (value references) it depends on: those whose
/// partial derivative is non-zero at any sample point. The unknown itself is never listed.
fn dependencies<M: Model>(unknowns: &[u32], knowns: &[u32]) -> Vec<Vec<u32>> {
    let variables = M::INFO.variables;
    let mut deps: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); unknowns.len()];
    for point in sample_points(variables) {
        for &known in knowns {
            let mut v: Vec<Dual> = point.iter().map(|&x| Dual::constant(x)).collect();
            v[known as usize].du = 1.0;
            M::evaluate(M::INFO.default_experiment.start_time, &mut v);
            for (i, &unknown) in unknowns.iter().enumerate() {
                let d = v[unknown as usize].du;
                // A non-finite partial (a point outside the model's domain) says nothing.
                if unknown != known && d != 0.0 && d.is_finite() {
                    deps[i].insert(known);
                }
            }
        }
    }
    deps.into_iter().map(|s| s.into_iter().collect()).collect()
}

fn unknown(vr: u32, deps: Vec<u32>) -> Unknown {
    Unknown {
        index: vr + 1,
        dependencies: Some(deps.into_iter().map(|d| d + 1).collect()),
        dependencies_kind: None,
    }
}

fn non_empty(s: &str) -> Option<String> {
    (!s.is_empty()).then(|| s.to_string())
}

/// The model description of `M`, with its GUID.
pub fn model_description<M: Model>() -> Result<ModelDescription, DescribeError> {
    let info: ModelInfo = M::INFO;
    let model = info.model_identifier;
    let variables = info.variables;
    for (position, v) in variables.iter().enumerate() {
        if v.vr as usize != position {
            return Err(DescribeError::ValueReference {
                model,
                variable: v.name,
                vr: v.vr,
                position,
            });
        }
        if let Some(state) = v.derivative_of
            && state as usize >= variables.len()
        {
            return Err(DescribeError::Derivative {
                model,
                variable: v.name,
                state,
            });
        }
    }
    // Units (section 2.2.2), in order of first use.
    let mut unit_definitions: Vec<Unit> = vec![];
    for v in variables {
        if unit_definitions.iter().any(|u| u.name == v.unit) {
            continue;
        }
        let base = base_unit(v.unit).map_err(|reason| DescribeError::UnknownUnit {
            model,
            variable: v.name,
            unit: v.unit,
            reason,
        })?;
        unit_definitions.push(Unit {
            name: v.unit.to_string(),
            base_unit: Some(base),
            display_units: vec![],
        });
    }
    let model_variables: Vec<ScalarVariable> = variables
        .iter()
        .map(|v| ScalarVariable {
            name: v.name.to_string(),
            value_reference: v.vr,
            description: non_empty(v.description),
            causality: v.causality,
            variability: v.variability,
            initial: v.initial,
            can_handle_multiple_set_per_time_instant: None,
            kind: VariableKind::Real(RealVariable {
                declared_type: None,
                attributes: RealType {
                    unit: Some(v.unit.to_string()),
                    min: v.min,
                    max: v.max,
                    nominal: v.nominal,
                    ..RealType::default()
                },
                start: v.start,
                derivative: v.derivative_of.map(|s| s + 1),
                reinit: false,
            }),
        })
        .collect();

    // ModelStructure (section 2.2.8).
    let (states, derivatives) = states_and_derivatives(variables);
    let inputs: Vec<u32> = variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.vr)
        .collect();
    let mut continuous_knowns: Vec<u32> = states.iter().chain(&inputs).copied().collect();
    continuous_knowns.sort_unstable();
    let outputs: Vec<u32> = variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.vr)
        .collect();
    let output_deps = dependencies::<M>(&outputs, &continuous_knowns);
    let derivative_deps = dependencies::<M>(&derivatives, &continuous_knowns);
    // InitialUnknowns: outputs, calculated parameters, states and derivatives whose initial is
    // approx or calculated, in increasing index order.
    let calculated = |v: &Var| {
        matches!(
            v.effective_initial(),
            Some(Initial::Approx | Initial::Calculated)
        )
    };
    let initial_unknowns: Vec<u32> = variables
        .iter()
        .filter(|v| {
            (v.causality == Causality::Output && calculated(v))
                || v.causality == Causality::CalculatedParameter
                || ((states.contains(&v.vr) || derivatives.contains(&v.vr)) && calculated(v))
        })
        .map(|v| v.vr)
        .collect();
    let initial_deps = dependencies::<M>(&initial_unknowns, &knowns_of_initialization(variables));
    let model_structure = ModelStructure {
        outputs: outputs
            .iter()
            .zip(output_deps)
            .map(|(&vr, d)| unknown(vr, d))
            .collect(),
        derivatives: derivatives
            .iter()
            .zip(derivative_deps)
            .map(|(&vr, d)| unknown(vr, d))
            .collect(),
        initial_unknowns: initial_unknowns
            .iter()
            .zip(initial_deps)
            .map(|(&vr, d)| unknown(vr, d))
            .collect(),
    };

    let e = info.default_experiment;
    let mut md = ModelDescription {
        fmi_version: "2.0".into(),
        model_name: model.into(),
        guid: String::new(),
        description: non_empty(info.description),
        author: None,
        version: Some(env!("CARGO_PKG_VERSION").into()),
        copyright: None,
        license: Some(env!("CARGO_PKG_LICENSE").into()),
        generation_tool: Some(format!(
            "{} {} (Rust)",
            env!("CARGO_PKG_NAME"),
            env!("CARGO_PKG_VERSION")
        )),
        generation_date_and_time: None,
        variable_naming_convention: Some("flat".into()),
        number_of_event_indicators: info.number_of_event_indicators as u32,
        model_exchange: Some(ModelExchange {
            model_identifier: model.into(),
            needs_execution_tool: false,
            completed_integrator_step_not_needed: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: true,
            source_files: vec![],
        }),
        co_simulation: Some(CoSimulation {
            model_identifier: model.into(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: true,
            source_files: vec![],
        }),
        unit_definitions,
        type_definitions: vec![],
        log_categories: CATEGORIES
            .iter()
            .map(|(name, description)| Category {
                name: name.to_string(),
                description: Some(description.to_string()),
            })
            .collect(),
        default_experiment: Some(DefaultExperiment {
            start_time: Some(e.start_time),
            stop_time: Some(e.stop_time),
            tolerance: Some(e.tolerance),
            step_size: Some(e.step_size),
        }),
        model_variables,
        model_structure,
    };
    let unsigned = md.to_xml_unchecked().map_err(|e| DescribeError::Xml {
        model,
        message: e.to_string(),
    })?;
    md.guid = format_guid(fnv1a_128(unsigned.as_bytes()));
    // The writer's rule check (strict) must pass for what we ship.
    md.validate().map_err(|e| DescribeError::Xml {
        model,
        message: e.to_string(),
    })?;
    Ok(md)
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(|x| format!("{x}")).unwrap_or_default()
}

/// documentation/index.html of an FMU, generated from the declaration and its description.
pub fn documentation(info: &ModelInfo, md: &ModelDescription) -> String {
    let mut rows = String::new();
    for v in info.variables {
        let derivative = v
            .derivative_of
            .map(|s| format!("der({})", html_escape(info.variables[s as usize].name)))
            .unwrap_or_default();
        rows.push_str(&format!(
            "<tr><td>{}</td><td><code>{}</code></td><td>{:?}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.vr,
            html_escape(v.name),
            v.causality,
            v.variability,
            v.initial.map(|i| format!("{i:?}")).unwrap_or_default(),
            html_escape(v.unit),
            fmt_opt(v.start),
            derivative,
            html_escape(v.description)
        ));
    }
    let e = info.default_experiment;
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{id}</title>\n\
         <style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #bbb;padding:0.2em 0.5em;text-align:left}}</style></head>\n<body>\n\
         <h1>{id}</h1>\n<p>{description}</p>\n<h2>Equations</h2>\n<p>Lecture notes, chapter 2 (Mathematical Models of \
         Mechanical Systems). {equations}</p>\n\
         <h2>Interfaces</h2>\n<p>FMI 2.0 ModelExchange and CoSimulation, modelIdentifier <code>{id}</code>, \
         GUID <code>{guid}</code>. CoSimulation integrates with Dormand-Prince 5(4) at the tolerance of \
         fmi2SetupExperiment; leaving the validity region ends the simulation at the crossing \
         (fmi2Discard, fmi2Terminated).</p>\n\
         <h2>Default experiment</h2>\n<p>start {t0} s, stop {t1} s, tolerance {tol}, step {dt} s; \
         {nz} event indicator(s).</p>\n\
         <h2>Variables</h2>\n<table>\n<tr><th>vr</th><th>name</th><th>causality</th><th>variability</th>\
         <th>initial</th><th>unit</th><th>start</th><th>derivative of</th><th>description</th></tr>\n{rows}</table>\n\
         <p>Generated by {tool}.</p>\n</body>\n</html>\n",
        id = html_escape(info.model_identifier),
        description = html_escape(info.description),
        equations = html_escape(info.equations),
        guid = html_escape(&md.guid),
        t0 = e.start_time,
        t1 = e.stop_time,
        tol = e.tolerance,
        dt = e.step_size,
        nz = info.number_of_event_indicators,
        tool = html_escape(md.generation_tool.as_deref().unwrap_or("")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_guid_fits_the_cache_kept_in_place() {
        assert!(
            MODELS.len() <= MAX_MODELS,
            "raise MAX_MODELS to {}",
            MODELS.len()
        );
        for (index, described) in all().enumerate() {
            assert!(!described.guid.is_empty());
            assert_eq!(guid_of(index), described.guid, "model {index}");
            assert_eq!(find_by_guid(&described.guid).unwrap().guid, described.guid);
        }
    }

    #[test]
    fn units_parse_to_si_exponents() {
        let b = base_unit("N.m.s/rad").unwrap();
        assert_eq!((b.kg, b.m, b.s, b.rad), (1, 2, -1, -1));
        let b = base_unit("m/s2").unwrap();
        assert_eq!((b.m, b.s), (1, -2));
        let b = base_unit("N.s3/m3").unwrap();
        assert_eq!((b.kg, b.m, b.s), (1, -2, 1));
        let b = base_unit("kg.m2").unwrap();
        assert_eq!((b.kg, b.m), (1, 2));
        let b = base_unit("V/rad").unwrap();
        assert_eq!((b.kg, b.m, b.s, b.a, b.rad), (1, 2, -3, -1, -1));
        let b = base_unit("1").unwrap();
        assert_eq!(
            b,
            BaseUnit {
                factor: 1.0,
                ..BaseUnit::default()
            }
        );
        let b = base_unit("1/s").unwrap();
        assert_eq!(b.s, -1);
        assert!(base_unit("furlong/s").unwrap_err().contains("furlong"));
        assert!(base_unit("m/s/s").is_err());
    }

    #[test]
    fn guid_format() {
        let g = format_guid(fnv1a_128(b"abc"));
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
        let parts: Vec<usize> = g[1..37].split('-').map(str::len).collect();
        assert_eq!(parts, [8, 4, 4, 4, 12]);
        assert_ne!(g, format_guid(fnv1a_128(b"abd")));
    }
}

#[cfg(test)]
mod structure_tests {
    use super::*;
    use crate::models::{CartPendulum, MassSpringDamper, StateFeedback};

    fn index(md: &ModelDescription, name: &str) -> u32 {
        md.model_variables
            .iter()
            .position(|v| v.name == name)
            .unwrap() as u32
            + 1
    }

    fn deps(list: &[Unknown], i: u32) -> &[u32] {
        list.iter()
            .find(|u| u.index == i)
            .unwrap()
            .dependencies
            .as_deref()
            .unwrap()
    }

    #[test]
    fn every_model_is_described_and_valid() {
        for d in all() {
            let md = d.description.as_ref().unwrap_or_else(|e| panic!("{e}"));
            md.to_xml().unwrap();
            assert_eq!(md.guid, d.guid);
        }
        let guids: BTreeSet<String> = all().map(|d| d.guid).collect();
        assert_eq!(
            guids.len(),
            all().count(),
            "GUIDs must differ between models"
        );
    }

    #[test]
    fn guid_is_stable_and_follows_the_interface() {
        let a = model_description::<MassSpringDamper>().unwrap();
        let b = model_description::<MassSpringDamper>().unwrap();
        assert_eq!(a.guid, b.guid);
        assert_eq!(guid::<MassSpringDamper>(), a.guid);
        // Any change of the declaration changes the hash of the XML.
        let mut c = a.clone();
        c.guid.clear();
        c.model_variables[0].description = Some("changed".into());
        let changed = format_guid(fnv1a_128(c.to_xml_unchecked().unwrap().as_bytes()));
        assert_ne!(changed, a.guid);
    }

    #[test]
    fn dependencies_follow_the_equations() {
        let md = model_description::<MassSpringDamper>().unwrap();
        let s = &md.model_structure;
        let (f, z, v, a) = (
            index(&md, "f"),
            index(&md, "z"),
            index(&md, "v"),
            index(&md, "a"),
        );
        // Direct feedthrough: a = (f - k z - alpha v - beta v^3) / M depends on the input f.
        assert_eq!(deps(&s.outputs, a), [f, z, v]);
        // A state output depends on nothing.
        assert!(deps(&s.outputs, z).is_empty());
        assert_eq!(deps(&s.derivatives, index(&md, "der(z)")), [v]);
        let md = model_description::<CartPendulum>().unwrap();
        let e = index(&md, "E");
        let energy = deps(&md.model_structure.outputs, e);
        assert!(!energy.contains(&index(&md, "f")) && energy.contains(&index(&md, "beta")));
        // StateFeedback is algebraic: f depends on every input.
        let md = model_description::<StateFeedback>().unwrap();
        let inputs: Vec<u32> = md
            .model_variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Input)
            .map(|(i, _)| i as u32 + 1)
            .collect();
        assert_eq!(deps(&md.model_structure.outputs, index(&md, "f")), inputs);
    }

    #[test]
    fn dependencies_cover_every_branch_of_a_saturation() {
        // PIDController: in saturation the anti-windup term (u - u_v) / Tf makes der(x_i) depend
        // on x_i and x_f; the large sample points reach that branch.
        let md = model_description::<crate::models::PIDController>().unwrap();
        let d = deps(&md.model_structure.derivatives, index(&md, "der(x_i)"));
        assert!(
            d.contains(&index(&md, "x_i")) && d.contains(&index(&md, "x_f")),
            "{d:?}"
        );
    }

    #[test]
    fn documentation_lists_every_variable() {
        let info = MassSpringDamper::INFO;
        let md = model_description::<MassSpringDamper>().unwrap();
        let html = documentation(&info, &md);
        for v in info.variables {
            assert!(
                html.contains(&format!("<code>{}</code>", html_escape(v.name))),
                "{}",
                v.name
            );
        }
        assert!(html.contains("2.4") && html.contains(&md.guid));
    }
}
