//! SSP 1.0 import against our packaged FMUs (target/fmus): hand-written, third-party-style
//! SystemStructure.ssd files with .ssv/.ssm parameters, units, transformations and nested
//! systems give the numbers they describe; a bad file is refused naming the file inside the
//! archive, the line, the element and the attribute.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use runner::record::{Observer, RecordError, Signal};
use runner::system::scenario::Scenario;
use runner::system::{self, RunSettings, resolve, ssp};

use common::our_fmu as fmu;

const HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="test"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">
"#;

/// An .ssp in `dir` holding `ssd` (HEAD prepended), the `files` and the FMUs `models` as
/// resources/<model>.fmu.
fn archive(dir: &Path, ssd: &str, files: &[(&str, &str)], models: &[&str]) -> PathBuf {
    let path = dir.join("system.ssp");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    // Stored: deflating megabytes of FMU in a debug build takes seconds.
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("SystemStructure.ssd", options).unwrap();
    zip.write_all(format!("{HEAD}{ssd}").as_bytes()).unwrap();
    for (name, text) in files {
        zip.start_file(*name, options).unwrap();
        zip.write_all(text.as_bytes()).unwrap();
    }
    for model in models {
        zip.start_file(format!("resources/{model}.fmu"), options)
            .unwrap();
        zip.write_all(&std::fs::read(fmu(model)).unwrap()).unwrap();
    }
    zip.finish().unwrap();
    path
}

/// Every sample of a run, by "instance.variable".
#[derive(Default)]
struct Rows {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Observer for Rows {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.names = signals.iter().map(|s| s.qualified_name()).collect();
        Ok(())
    }
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.rows
            .push(std::iter::once(t).chain(values.iter().copied()).collect());
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

impl Rows {
    fn column(&self, name: &str) -> Vec<f64> {
        let i = 1 + self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no {name} in {:?}", self.names));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

fn run(scenario: &Scenario) -> Rows {
    let resolved = resolve(scenario, None).unwrap_or_else(|e| panic!("{e}"));
    let settings = RunSettings::from_scenario(scenario, &resolved).unwrap();
    let mut rows = Rows::default();
    system::run(&resolved, &settings, &mut rows, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    rows
}

fn load_error(ssd: &str, files: &[(&str, &str)], models: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = archive(dir.path(), ssd, files, models);
    match ssp::load(&path) {
        Ok(imported) => match resolve(&imported.scenario, None) {
            Ok(_) => panic!("accepted:\n{ssd}"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

/// src (MassSpringDamper) drives a StateFeedback inside the subsystem Sub through a system
/// connector in mm, and dst (MassSpringDamper) with its acceleration mapped to a force.
fn units_system(suppress: &str) -> String {
    format!(
        r#"<ssd:System name="Root">
  <ssd:Elements>
    <ssd:Component name="src" source="resources/MassSpringDamper.fmu" implementation="ModelExchange">
      <ssd:Connectors>
        <ssd:Connector name="z" kind="output"><ssc:Real/></ssd:Connector>
        <ssd:Connector name="a" kind="output"><ssc:Real unit="m/s2"/></ssd:Connector>
      </ssd:Connectors>
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="initial"><ssv:Parameters>
          <ssv:Parameter name="z"><ssv:Real value="0.1"/></ssv:Parameter>
          <ssv:Parameter name="f"><ssv:Real value="0"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      <ssd:Annotations><ssc:Annotation type="com.example.layout"><x/></ssc:Annotation></ssd:Annotations>
    </ssd:Component>
    <ssd:System name="Sub">
      <ssd:Connectors><ssd:Connector name="zin" kind="input"><ssc:Real unit="mm"/></ssd:Connector></ssd:Connectors>
      <ssd:Elements>
        <ssd:Component name="sf" source="resources/StateFeedback.fmu" implementation="ModelExchange">
          <ssd:Connectors><ssd:Connector name="z" kind="input"/></ssd:Connectors>
        </ssd:Component>
      </ssd:Elements>
      <ssd:Connections><ssd:Connection startConnector="zin" endElement="sf" endConnector="z"/></ssd:Connections>
      <ssd:Annotations><ssc:Annotation type="com.example.layout"><x/></ssc:Annotation></ssd:Annotations>
    </ssd:System>
    <ssd:Component name="dst" source="resources/MassSpringDamper.fmu" implementation="ModelExchange">
      <ssd:Connectors><ssd:Connector name="f" kind="input"><ssc:Real unit="N"/></ssd:Connector></ssd:Connectors>
    </ssd:Component>
  </ssd:Elements>
  <ssd:Connections>
    <ssd:Connection startElement="src" startConnector="z" endElement="Sub" endConnector="zin">
      <ssc:LinearTransformation offset="500"/>
    </ssd:Connection>
    <ssd:Connection startElement="src" startConnector="a" endElement="dst" endConnector="f"{suppress}>
      <ssc:LinearTransformation factor="2" offset="0.5"/>
    </ssd:Connection>
  </ssd:Connections>
</ssd:System>
<ssd:Units>
  <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
  <ssc:Unit name="m/s2"><ssc:BaseUnit m="1" s="-2"/></ssc:Unit>
  <ssc:Unit name="N"><ssc:BaseUnit kg="1" m="1" s="-2"/></ssc:Unit>
</ssd:Units>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"#
    )
}

#[test]
fn units_and_transformations_reach_the_inputs_through_a_nested_system() {
    let dir = tempfile::tempdir().unwrap();
    let path = archive(
        dir.path(),
        &units_system(r#" suppressUnitConversion="true""#),
        &[],
        &["MassSpringDamper", "StateFeedback"],
    );
    let mut imported = ssp::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = imported
        .scenario
        .instances
        .iter()
        .map(|i| i.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["src", "Sub_sf", "dst"],
        "nested components are flattened"
    );
    // One note for the two annotations of an unknown type.
    let layout: Vec<&String> = imported
        .notes
        .iter()
        .filter(|n| n.contains("com.example.layout"))
        .collect();
    assert_eq!(layout.len(), 1, "{:?}", imported.notes);
    assert!(
        layout[0].contains("ignored 2 annotation(s)"),
        "{}",
        layout[0]
    );

    imported.scenario.record = Some(vec![
        "src.z".into(),
        "src.a".into(),
        "Sub_sf.z".into(),
        "dst.f".into(),
    ]);
    let rows = run(&imported.scenario);
    let (z, a) = (rows.column("src.z"), rows.column("src.a"));
    let (sf_z, dst_f) = (rows.column("Sub_sf.z"), rows.column("dst.f"));
    assert!(rows.rows.len() > 10);
    assert_eq!(z[0], 0.1, "the inline binding set the start value");
    assert!(a[0] < -0.5, "the spring pulls back: a = {}", a[0]);
    for k in 0..z.len() {
        // m -> mm, +500 mm (STD 4.5.2.1: in the target's unit), then mm -> m.
        assert!(
            (sf_z[k] - (z[k] + 0.5)).abs() < 1e-12,
            "{k}: {} vs {}",
            sf_z[k],
            z[k] + 0.5
        );
        // suppressUnitConversion: the transformation alone, f = 2 a + 0.5.
        assert!(
            (dst_f[k] - (2.0 * a[k] + 0.5)).abs() < 1e-12,
            "{k}: {} vs {}",
            dst_f[k],
            a[k]
        );
    }
}

#[test]
fn different_dimensions_are_refused_by_unit_name() {
    let e = load_error(
        &units_system(""),
        &[],
        &["MassSpringDamper", "StateFeedback"],
    );
    assert!(e.contains("system.ssp: SystemStructure.ssd:"), "{e}");
    assert!(e.contains("<ssd:Connection>"), "{e}");
    assert!(
        e.contains("unit 'm/s2' (m.s-2) and unit 'N' (kg.m.s-2) have different dimensions"),
        "{e}"
    );
}

const TWO_MASSES: &str = r#"<ssd:System name="Root">
  <ssd:ParameterBindings>
    <ssd:ParameterBinding source="resources/a.ssv" prefix="a."/>
    <ssd:ParameterBinding source="resources/b.ssv">
      <ssd:ParameterMapping source="resources/b.ssm"/>
    </ssd:ParameterBinding>
  </ssd:ParameterBindings>
  <ssd:Elements>
    <ssd:Component name="a" source="resources/MassSpringDamper.fmu" implementation="CoSimulation">
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="own"><ssv:Parameters>
          <ssv:Parameter name="M"><ssv:Real value="5"/></ssv:Parameter>
          <ssv:Parameter name="alpha"><ssv:Real value="0.7"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component>
    <ssd:Component name="b" source="resources/MassSpringDamper.fmu" implementation="CoSimulation"/>
  </ssd:Elements>
</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>
"#;

/// An .ssv file of Real parameters.
fn ssv(name: &str, parameters: &[(&str, &str)]) -> String {
    let body: String = parameters
        .iter()
        .map(|(n, v)| {
            format!("    <ssv:Parameter name=\"{n}\"><ssv:Real value=\"{v}\"/></ssv:Parameter>\n")
        })
        .collect();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="{name}">
  <ssv:Parameters>
{body}  </ssv:Parameters>
</ssv:ParameterSet>
"#
    )
}

/// The files of TWO_MASSES, with `f` the value of a.f.
fn two_masses_files(f: &str) -> Vec<(&'static str, String)> {
    vec![
        (
            "resources/a.ssv",
            ssv("a", &[("M", "2"), ("k", "20"), ("f", f)]),
        ),
        (
            "resources/b.ssv",
            ssv("b", &[("stiffness", "4"), ("z0", "0.2"), ("b.M", "99")]),
        ),
        ("resources/b.ssm", B_SSM.to_string()),
    ]
}

const B_SSM: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="stiffness" target="b.k"><ssc:LinearTransformation factor="3"/></ssm:MappingEntry>
  <ssm:MappingEntry source="z0" target="b.z"/>
</ssm:ParameterMapping>
"#;

#[test]
fn parameter_bindings_with_prefix_ssv_and_ssm_follow_the_precedence() {
    let dir = tempfile::tempdir().unwrap();
    let files = two_masses_files("1.5");
    let files: Vec<(&str, &str)> = files.iter().map(|(n, t)| (*n, t.as_str())).collect();
    let path = archive(dir.path(), TWO_MASSES, &files, &["MassSpringDamper"]);
    let imported = ssp::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let start = |i: usize, name: &str| imported.scenario.instances[i].start.get(name).cloned();
    use runner::system::Value::Real;
    // The system's binding wins over the component's (M), the component's stays (alpha).
    assert_eq!(start(0, "M"), Some(Real(2.0)));
    assert_eq!(start(0, "alpha"), Some(Real(0.7)));
    assert_eq!(start(0, "k"), Some(Real(20.0)));
    // Through the mapping only the mapped ones, transformed: k = 3 * 4; b.M is not mapped.
    assert_eq!(start(1, "k"), Some(Real(12.0)));
    assert_eq!(start(1, "z"), Some(Real(0.2)));
    assert_eq!(start(1, "M"), None);

    // The same system written as TOML gives the same numbers, bit for bit.
    let toml = format!(
        r#"stop_time = 2.0
        [[instance]]
        name = "a"
        fmu = "{f}"
        interface = "cs"
        parameters = {{ M = 2.0, k = 20.0, alpha = 0.7 }}
        start = {{ f = 1.5 }}
        [[instance]]
        name = "b"
        fmu = "{f}"
        interface = "cs"
        parameters = {{ k = 12.0 }}
        start = {{ z = 0.2 }}
        "#,
        f = fmu("MassSpringDamper").display()
    );
    let from_toml = run(&Scenario::from_toml(&toml).unwrap());
    let from_ssp = run(&imported.scenario);
    assert_eq!(from_toml.names, from_ssp.names);
    assert_eq!(from_toml.rows, from_ssp.rows);
    assert!(
        from_ssp.column("b.z")[0] == 0.2 && from_ssp.column("a.z").last().unwrap().abs() > 0.01
    );
}

#[test]
fn a_bad_value_in_an_ssv_names_the_file_element_and_attribute() {
    let files = two_masses_files("1,5");
    let files: Vec<(&str, &str)> = files.iter().map(|(n, t)| (*n, t.as_str())).collect();
    let e = load_error(TWO_MASSES, &files, &["MassSpringDamper"]);
    assert!(
        e.contains(
            "system.ssp: resources/a.ssv:6: <ssv:Real> attribute 'value': '1,5' is not a number"
        ),
        "{e}"
    );
}

/// A root system around one MassSpringDamper component with `connectors` and `connections`.
fn msd_system(component: &str, rest: &str) -> String {
    format!(
        r#"<ssd:System name="Root"><ssd:Elements>
  {component}
</ssd:Elements>{rest}</ssd:System>
</ssd:SystemStructureDescription>"#
    )
}

#[test]
fn errors_name_the_file_the_element_and_the_attribute() {
    let models = ["MassSpringDamper", "StateFeedback"];
    let cases = [
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="f" kind="output"/></ssd:Connectors></ssd:Component>"#,
                "",
            ),
            "<ssd:Connector> attribute 'kind': 'output' differs from the causality 'input' of f",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="force" kind="input"/></ssd:Connectors></ssd:Component>"#,
                "",
            ),
            "<ssd:Connector> attribute 'name': resources/MassSpringDamper.fmu has no variable 'force'",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/Missing.fmu"/>"#,
                "",
            ),
            "<ssd:Component> attribute 'source': the archive has no entry 'resources/Missing.fmu'",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu" implementation="Both"/>"#,
                "",
            ),
            "<ssd:Component> attribute 'implementation': 'Both' is not one of",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="z" kind="output"><ssc:Real unit="furlong"/></ssd:Connector></ssd:Connectors></ssd:Component>"#,
                "",
            ),
            "<ssc:Real> attribute 'unit': unit 'furlong' is not defined in the ssd:Units of this file",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="z" kind="output"/><ssd:Connector name="f" kind="input"/></ssd:Connectors></ssd:Component>"#,
                r#"<ssd:Connections><ssd:Connection startElement="m" startConnector="z" endElement="m" endConnector="x"/></ssd:Connections>"#,
            ),
            "<ssd:Connection> attribute 'endConnector': element 'm' declares no connector 'x'",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="z" kind="output"/><ssd:Connector name="v" kind="output"/><ssd:Connector name="f" kind="input"/></ssd:Connectors></ssd:Component>"#,
                r#"<ssd:Connections>
                <ssd:Connection startElement="m" startConnector="z" endElement="m" endConnector="f" suppressUnitConversion="true"/>
                <ssd:Connection startElement="m" startConnector="v" endElement="m" endConnector="f" suppressUnitConversion="true"/></ssd:Connections>"#,
            ),
            "<ssd:Connection>: connector 'f' is driven twice: also by the connection on line",
        ),
        (
            msd_system(
                r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu"><ssd:Connectors>
                <ssd:Connector name="z" kind="output"/><ssd:Connector name="f" kind="input"/></ssd:Connectors></ssd:Component>"#,
                r#"<ssd:Connections><ssd:Connection startElement="m" startConnector="f" endElement="m" endConnector="z" suppressUnitConversion="maybe"/></ssd:Connections>"#,
            ),
            "<ssd:Connection> attribute 'suppressUnitConversion': 'maybe' is not a boolean",
        ),
        // The scenario's own checks apply as for TOML: an algebraic loop through two
        // feedthrough controllers (the units suppressed to get that far).
        (
            msd_system(
                r#"<ssd:Component name="c1" source="resources/StateFeedback.fmu"><ssd:Connectors>
                <ssd:Connector name="f" kind="output"/><ssd:Connector name="z" kind="input"/></ssd:Connectors></ssd:Component>
                <ssd:Component name="c2" source="resources/StateFeedback.fmu"><ssd:Connectors>
                <ssd:Connector name="f" kind="output"/><ssd:Connector name="z" kind="input"/></ssd:Connectors></ssd:Component>"#,
                r#"<ssd:Connections>
                <ssd:Connection startElement="c1" startConnector="f" endElement="c2" endConnector="z" suppressUnitConversion="true"/>
                <ssd:Connection startElement="c2" startConnector="f" endElement="c1" endConnector="z" suppressUnitConversion="true"/></ssd:Connections>"#,
            ),
            "algebraic loop: c1.f -> c2.z => c2.f -> c1.z",
        ),
    ];
    for (ssd, expected) in cases {
        let e = load_error(&ssd, &[], &models);
        assert!(e.contains(expected), "expected '{expected}' in:\n{e}");
        assert!(e.contains("system.ssp"), "{e}");
    }
}

#[test]
fn a_bare_ssd_finds_its_fmus_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        fmu("MassSpringDamper"),
        dir.path().join("MassSpringDamper.fmu"),
    )
    .unwrap();
    let ssd = dir.path().join("plant.ssd");
    std::fs::write(
        &ssd,
        format!(
            "{HEAD}{}",
            msd_system(
                r#"<ssd:Component name="m" source="MassSpringDamper.fmu" implementation="CoSimulation"/>"#,
                "",
            )
        ),
    )
    .unwrap();
    let imported = ssp::load(&ssd).unwrap_or_else(|e| panic!("{e}"));
    assert!(imported.extracted.is_none());
    let rows = run(&imported.scenario);
    // Under its default force f = 1 N the mass moves off z = 0.
    assert!(rows.column("m.z").last().unwrap() > &0.01);
}

/// A MassSpringDamper whose start z is given inline as `value` in `unit` (defined in the set).
fn msd_with_z(value: &str, unit: &str, base: &str) -> String {
    msd_system(
        &format!(
            r#"<ssd:Component name="m" source="resources/MassSpringDamper.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p">
      <ssv:Parameters><ssv:Parameter name="z"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter></ssv:Parameters>
      <ssv:Units><ssc:Unit name="{unit}">{base}</ssc:Unit></ssv:Units>
    </ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#
        ),
        "",
    )
}

#[test]
fn a_parameter_value_is_converted_to_its_variables_unit() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = msd_with_z("250", "mm", r#"<ssc:BaseUnit m="1" factor="0.001"/>"#);
    let path = archive(dir.path(), &ssd, &[], &["MassSpringDamper"]);
    let imported = ssp::load(&path).unwrap_or_else(|e| panic!("{e}"));
    // 250 mm as the FMU's z [m].
    assert_eq!(
        imported.scenario.instances[0].start.get("z"),
        Some(&runner::system::Value::Real(0.25))
    );
    let e = load_error(
        &msd_with_z("3", "h", r#"<ssc:BaseUnit s="1" factor="3600"/>"#),
        &[],
        &["MassSpringDamper"],
    );
    assert!(
        e.contains("<ssv:Real>: for z: unit 'h' (s) and unit 'm' (m) have different dimensions"),
        "{e}"
    );
}
