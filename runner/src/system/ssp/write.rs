//! Writing a scenario as a standard SSP 1.0 archive: `SystemStructure.ssd` at the root, the
//! FMUs under `resources/`, the parameter and start values as `resources/parameters.ssv` bound
//! at the system (names `instance.variable`, STD 5.2.3), DefaultExperiment.
//!
//! Each instance declares as connectors its outputs and its connected inputs, typed and with
//! units (defined in ssd:Units from the FMU's UnitDefinitions). The prefixes are exactly `ssd:`,
//! `ssc:`, `ssv:` because some importers match them literally (libcosim). What SSP has no
//! place for (the step, solver, master, recording, animations) goes into the runner's own
//! annotation on DefaultExperiment, which other tools ignore; the step is also written as an
//! OSP `FixedStepAlgorithm` for libcosim.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use model_description::{
    BaseUnit, Causality, ModelDescription, VariableKind, escape_attribute as escape, format_f64,
};

use super::xml::{SSC, SSD, SSV};
use super::{ANNOTATION_NS, ANNOTATION_TYPE, SspError};
use crate::system::master::RunSettings;
use crate::system::resolve;
use crate::system::scenario::{
    AnimationSpec, LinkMap, Scenario, SignalSpec, Value, split_connection, split_qualified,
};

const OSP_NS: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

/// Writes `scenario` (resolved first: it must be valid) as the SSP archive `out`.
pub fn export(scenario: &Scenario, out: &Path) -> Result<(), SspError> {
    let resolved = resolve(scenario, None)?;
    let settings = RunSettings::from_scenario(scenario, &resolved)?;
    let fail = |message: String| SspError::File {
        file: scenario.origin(),
        message,
    };
    let mds: Vec<&ModelDescription> = resolved
        .units
        .iter()
        .map(|u| u.fmu.model_description())
        .collect();
    let names: Vec<&str> = scenario.instances.iter().map(|i| i.name.as_str()).collect();
    let unit_of = |name: &str| names.iter().position(|n| *n == name).expect("resolved");

    // Values: parameters, then start values, then constant inputs (SSP has no signal sources).
    let mut values: Vec<BTreeMap<String, Value>> = vec![BTreeMap::new(); names.len()];
    for (u, spec) in scenario.instances.iter().enumerate() {
        for (name, value) in spec.parameters.iter().chain(&spec.start) {
            values[u].insert(name.clone(), value.clone());
        }
    }
    for input in &scenario.inputs {
        let (instance, variable) = split_qualified(&input.to).expect("resolved");
        match &input.signal {
            SignalSpec::Constant { value } => {
                values[unit_of(instance)].insert(variable.to_string(), Value::Real(*value));
            }
            other => {
                return Err(fail(format!(
                    "input to '{}': SSP 1.0 has no signal sources, only constant inputs can be \
                     exported (as start values), not {}",
                    input.to,
                    match other {
                        SignalSpec::Step { .. } => "a step",
                        SignalSpec::Sine { .. } => "a sine",
                        _ => "a table",
                    }
                )));
            }
        }
    }

    // Connectors: every output, and the inputs connected to.
    let mut ends = Vec::new();
    let mut connected: Vec<Vec<String>> = vec![Vec::new(); names.len()];
    for text in &scenario.connections {
        let (from, to) = split_connection(text).expect("resolved");
        let (fi, fv) = split_qualified(from).expect("resolved");
        let (ti, tv) = split_qualified(to).expect("resolved");
        connected[unit_of(ti)].push(tv.to_string());
        ends.push((fi, fv, ti, tv));
    }

    // The FMUs, one archive entry per distinct file.
    let mut fmu_entries: Vec<(std::path::PathBuf, String)> = Vec::new();
    let mut sources = Vec::new();
    for spec in &scenario.instances {
        let key = std::fs::canonicalize(&spec.fmu).unwrap_or_else(|_| spec.fmu.clone());
        let entry = match fmu_entries.iter().find(|(p, _)| *p == key) {
            Some((_, e)) => e.clone(),
            None => {
                let stem = spec
                    .fmu
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("model");
                let mut entry = format!("resources/{stem}.fmu");
                let mut n = 2;
                while fmu_entries.iter().any(|(_, e)| *e == entry) {
                    entry = format!("resources/{stem}_{n}.fmu");
                    n += 1;
                }
                fmu_entries.push((key, entry.clone()));
                entry
            }
        };
        sources.push(entry);
    }

    let system_name = out
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty())
        .unwrap_or("system");
    let mut units: BTreeMap<String, BaseUnit> = BTreeMap::new();
    let mut ssd = String::new();
    let _ = writeln!(ssd, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        ssd,
        r#"<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" version="1.0" name="{n}" generationTool="runner {v}">"#,
        n = escape(system_name),
        v = env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(ssd, r#"  <ssd:System name="{}">"#, escape(system_name));
    let has_values = values.iter().any(|v| !v.is_empty());
    if has_values {
        ssd.push_str(
            "    <ssd:ParameterBindings>\n      <ssd:ParameterBinding source=\"resources/parameters.ssv\"/>\n    </ssd:ParameterBindings>\n",
        );
    }
    ssd.push_str("    <ssd:Elements>\n");
    for (u, spec) in scenario.instances.iter().enumerate() {
        let md = mds[u];
        let implementation = match resolved.units[u].interface {
            crate::importer::Interface::ModelExchange => "ModelExchange",
            crate::importer::Interface::CoSimulation => "CoSimulation",
        };
        let _ = writeln!(
            ssd,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="{}" implementation="{implementation}">"#,
            escape(&spec.name),
            escape(&sources[u])
        );
        let declared: Vec<_> = md
            .model_variables
            .iter()
            .filter(|v| {
                v.causality == Causality::Output
                    || (v.causality == Causality::Input && connected[u].contains(&v.name))
            })
            .filter(|v| !matches!(v.kind, VariableKind::String(_)))
            .collect();
        if !declared.is_empty() {
            ssd.push_str("        <ssd:Connectors>\n");
            for var in declared {
                let ty = match &var.kind {
                    VariableKind::Real(_) => {
                        let defined = md.unit_of(var).and_then(|name| {
                            let unit = md.unit_definitions.iter().find(|d| d.name == name)?;
                            Some((name, unit.base_unit.clone()?))
                        });
                        match defined {
                            Some((name, base)) => {
                                units.entry(name.to_string()).or_insert(base);
                                format!(r#"<ssc:Real unit="{}"/>"#, escape(name))
                            }
                            None => "<ssc:Real/>".to_string(),
                        }
                    }
                    VariableKind::Integer(_) => "<ssc:Integer/>".into(),
                    VariableKind::Enumeration(e) => {
                        format!(r#"<ssc:Enumeration name="{}"/>"#, escape(&e.declared_type))
                    }
                    VariableKind::Boolean(_) => "<ssc:Boolean/>".into(),
                    VariableKind::String(_) => unreachable!("filtered out"),
                };
                let _ = writeln!(
                    ssd,
                    r#"          <ssd:Connector name="{}" kind="{}">{ty}</ssd:Connector>"#,
                    escape(&var.name),
                    var.causality.as_str()
                );
            }
            ssd.push_str("        </ssd:Connectors>\n");
        }
        ssd.push_str("      </ssd:Component>\n");
    }
    ssd.push_str("    </ssd:Elements>\n");
    if !ends.is_empty() {
        ssd.push_str("    <ssd:Connections>\n");
        for (k, (fi, fv, ti, tv)) in ends.iter().enumerate() {
            let head = format!(
                r#"startElement="{}" startConnector="{}" endElement="{}" endConnector="{}""#,
                escape(fi),
                escape(fv),
                escape(ti),
                escape(tv)
            );
            match scenario.connection_maps.get(&k) {
                None => {
                    let _ = writeln!(ssd, "      <ssd:Connection {head}/>");
                }
                Some(map) => {
                    // The map is the whole conversion: no unit conversion on top of it.
                    let _ = writeln!(
                        ssd,
                        "      <ssd:Connection {head} suppressUnitConversion=\"true\">\n        {}\n      </ssd:Connection>",
                        transformation(map)
                    );
                }
            }
        }
        ssd.push_str("    </ssd:Connections>\n");
    }
    ssd.push_str("  </ssd:System>\n");
    if !units.is_empty() {
        ssd.push_str("  <ssd:Units>\n");
        for (name, b) in &units {
            let _ = writeln!(
                ssd,
                r#"    <ssc:Unit name="{}">{}</ssc:Unit>"#,
                escape(name),
                base_unit(b)
            );
        }
        ssd.push_str("  </ssd:Units>\n");
    }
    let _ = writeln!(
        ssd,
        r#"  <ssd:DefaultExperiment startTime="{}" stopTime="{}">"#,
        format_f64(settings.start_time),
        format_f64(settings.stop_time)
    );
    ssd.push_str("    <ssd:Annotations>\n");
    let _ = writeln!(ssd, r#"      <ssc:Annotation type="{ANNOTATION_TYPE}">"#);
    let mut experiment = format!(r#"step="{}""#, format_f64(settings.step));
    for (name, value) in [
        ("solver", scenario.solver.clone()),
        ("tolerance", scenario.tolerance.map(format_f64)),
        ("max_step", scenario.max_step.map(format_f64)),
        ("min_step", scenario.min_step.map(format_f64)),
        ("master", scenario.master.clone()),
    ] {
        if let Some(v) = value {
            let _ = write!(experiment, r#" {name}="{}""#, escape(&v));
        }
    }
    let _ = writeln!(
        ssd,
        r#"        <runner:Settings xmlns:runner="{ANNOTATION_NS}">
          <runner:Experiment {experiment}/>"#
    );
    for pattern in scenario.record.iter().flatten() {
        let _ = writeln!(
            ssd,
            r#"          <runner:Record pattern="{}"/>"#,
            escape(pattern)
        );
    }
    for animation in &scenario.animations {
        let AnimationSpec::CartPendulum {
            instance,
            z,
            beta,
            rod_length,
        } = animation;
        let _ = writeln!(
            ssd,
            r#"          <runner:CartPendulumAnimation instance="{}" z="{}" beta="{}" rod_length="{}"/>"#,
            escape(instance),
            escape(z),
            escape(beta),
            format_f64(*rod_length)
        );
    }
    // ssc:Annotation holds one element (any content, lax): everything inside runner:Settings.
    ssd.push_str("        </runner:Settings>\n      </ssc:Annotation>\n");
    let _ = writeln!(
        ssd,
        "      <ssc:Annotation type=\"com.opensimulationplatform\">\n        <osp:FixedStepAlgorithm xmlns:osp=\"{OSP_NS}\" baseStepSize=\"{}\"/>\n      </ssc:Annotation>",
        format_f64(settings.step)
    );
    ssd.push_str(
        "    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n</ssd:SystemStructureDescription>\n",
    );

    let ssv = if has_values {
        Some(parameter_set(&names, &mds, &values))
    } else {
        None
    };
    write_archive(out, &ssd, ssv.as_deref(), &fmu_entries).map_err(|e| SspError::File {
        file: out.display().to_string(),
        message: format!("cannot write: {e}"),
    })
}

fn base_unit(b: &BaseUnit) -> String {
    let mut text = String::from("<ssc:BaseUnit");
    for (name, e) in [
        ("kg", b.kg),
        ("m", b.m),
        ("s", b.s),
        ("A", b.a),
        ("K", b.k),
        ("mol", b.mol),
        ("cd", b.cd),
        ("rad", b.rad),
    ] {
        if e != 0 {
            let _ = write!(text, r#" {name}="{e}""#);
        }
    }
    if b.factor != 1.0 {
        let _ = write!(text, r#" factor="{}""#, format_f64(b.factor));
    }
    if b.offset != 0.0 {
        let _ = write!(text, r#" offset="{}""#, format_f64(b.offset));
    }
    text.push_str("/>");
    text
}

fn transformation(map: &LinkMap) -> String {
    fn entries<T: std::fmt::Display>(element: &str, entries: &[(T, T)]) -> String {
        let body: String = entries
            .iter()
            .map(|(s, t)| format!(r#"<ssc:MapEntry source="{s}" target="{t}"/>"#))
            .collect();
        format!("<ssc:{element}>{body}</ssc:{element}>")
    }
    match map {
        LinkMap::Linear { factor, offset } => format!(
            r#"<ssc:LinearTransformation factor="{}" offset="{}"/>"#,
            format_f64(*factor),
            format_f64(*offset)
        ),
        LinkMap::Boolean(e) => entries("BooleanMappingTransformation", e),
        LinkMap::Integer(e) => entries("IntegerMappingTransformation", e),
    }
}

/// The .ssv: every value typed as its variable (a Real given as 2 is written 2.0).
fn parameter_set(
    names: &[&str],
    mds: &[&ModelDescription],
    values: &[BTreeMap<String, Value>],
) -> String {
    let mut ssv = String::new();
    let _ = writeln!(ssv, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        ssv,
        r#"<ssv:ParameterSet xmlns:ssv="{SSV}" version="1.0" name="parameters">"#
    );
    ssv.push_str("  <ssv:Parameters>\n");
    for (u, values) in values.iter().enumerate() {
        for (name, value) in values {
            let kind = mds[u].variable_by_name(name).map(|(_, v)| &v.kind);
            let typed = match (kind, value) {
                (Some(VariableKind::Real(_)), Value::Real(x)) => {
                    format!(r#"<ssv:Real value="{}"/>"#, format_f64(*x))
                }
                (Some(VariableKind::Real(_)), Value::Integer(i)) => {
                    format!(r#"<ssv:Real value="{}"/>"#, format_f64(*i as f64))
                }
                (Some(VariableKind::Enumeration(_)), Value::String(s)) => {
                    format!(r#"<ssv:Enumeration value="{}"/>"#, escape(s))
                }
                (_, Value::Integer(i)) => format!(r#"<ssv:Integer value="{i}"/>"#),
                (_, Value::Real(x)) => format!(r#"<ssv:Integer value="{}"/>"#, *x as i64),
                (_, Value::Bool(b)) => format!(r#"<ssv:Boolean value="{b}"/>"#),
                (_, Value::String(s)) => format!(r#"<ssv:String value="{}"/>"#, escape(s)),
            };
            let _ = writeln!(
                ssv,
                r#"    <ssv:Parameter name="{}">{typed}</ssv:Parameter>"#,
                escape(&format!("{}.{name}", names[u]))
            );
        }
    }
    ssv.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    ssv
}

fn write_archive(
    out: &Path,
    ssd: &str,
    ssv: Option<&str>,
    fmus: &[(std::path::PathBuf, String)],
) -> std::io::Result<()> {
    use zip::write::SimpleFileOptions;
    let file = std::fs::File::create(out)?;
    let mut zip = zip::ZipWriter::new(file);
    let deflated =
        SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    // The FMUs are archives already: stored, not compressed again.
    let stored = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("SystemStructure.ssd", deflated)?;
    zip.write_all(ssd.as_bytes())?;
    if let Some(ssv) = ssv {
        zip.start_file("resources/parameters.ssv", deflated)?;
        zip.write_all(ssv.as_bytes())?;
    }
    for (path, entry) in fmus {
        zip.start_file(entry.as_str(), stored)?;
        let mut file = std::fs::File::open(path)?;
        std::io::copy(&mut file, &mut zip)?;
    }
    zip.finish()?;
    Ok(())
}
