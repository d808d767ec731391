//! Bad input gives a typed error naming the place at fault, never a panic.

use std::io::Write;

use model_description::*;

const GOOD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Tiny" guid="{42}">
  <CoSimulation modelIdentifier="Tiny"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed">
      <Real start="2"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

#[test]
fn the_good_file_reads_and_is_valid() {
    let md = ModelDescription::from_xml(GOOD).unwrap();
    assert_eq!(md.model_variables.len(), 2);
    assert_eq!(md.rule_violations(), vec![]);
}

const FMI1: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="bouncingBall" modelIdentifier="bouncingBall"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f003}" numberOfContinuousStates="2" numberOfEventIndicators="1">
  <ModelVariables>
    <ScalarVariable name="h" valueReference="0" description="height, used as state">
      <Real start="1" fixed="true"/>
    </ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
"#;

const FMI3: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BouncingBall"
  instantiationToken="{1AE5E10D-9521-4DE3-80B9-D0EAAA7D5AF1}">
  <ModelExchange modelIdentifier="BouncingBall"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"#;

#[test]
fn fmi_1_and_3_are_refused_with_the_version_found() {
    match ModelDescription::from_xml(FMI1) {
        Err(Error::UnsupportedVersion(v)) => assert_eq!(v, "1.0"),
        other => panic!("expected UnsupportedVersion, got {other:?}"),
    }
    // FMI 3.0 has no guid: the version must be what is reported, not the missing guid.
    match ModelDescription::from_xml(FMI3) {
        Err(e @ Error::UnsupportedVersion(_)) => {
            assert!(matches!(&e, Error::UnsupportedVersion(v) if v == "3.0"));
            let message = e.to_string();
            assert!(
                message.contains("3.0") && message.contains("FMI 2.0"),
                "{message}"
            );
        }
        other => panic!("expected UnsupportedVersion, got {other:?}"),
    }
}

fn xml_error(text: &str) -> (XmlPosition, String) {
    match ModelDescription::from_xml(text) {
        Err(Error::Xml { position, message }) => (position, message),
        other => panic!("expected Error::Xml, got {other:?}"),
    }
}

#[test]
fn truncated_file_gives_xml_error_near_its_end() {
    // Cut in the middle of an attribute of the first ScalarVariable (line 5).
    let cut = GOOD.find("causality=\"parameter\"").unwrap() + 5;
    let (position, message) = xml_error(&GOOD[..cut]);
    assert_eq!(position.line, 5, "{message}");
    assert!(position.byte as usize <= cut, "{position}");

    // Cut between elements: the open elements are not closed.
    let cut = GOOD.find("  </ModelVariables>").unwrap();
    let (position, message) = xml_error(&GOOD[..cut]);
    assert_eq!(position.byte as usize, cut);
    assert!(message.contains("<ModelVariables>"), "{message}");
    assert!(message.contains("line 4"), "{message}");
}

#[test]
fn unclosed_and_mismatched_tags_give_xml_error_with_line() {
    // <Real start="2"> never closed: the parser meets </ScalarVariable> on line 7.
    let unclosed = GOOD.replacen("<Real start=\"2\"/>", "<Real start=\"2\">", 1);
    let (position, message) = xml_error(&unclosed);
    assert_eq!(position.line, 7, "{position}: {message}");
    assert!(message.contains("Real"), "{message}");

    let mismatched = GOOD.replacen("</ModelVariables>", "</ModelVariable>", 1);
    let (position, _) = xml_error(&mismatched);
    assert_eq!(position.line, 11);
    assert!(position.column > 1);
}

#[test]
fn other_malformed_texts_give_xml_errors() {
    for (text, line) in [
        ("", 1),
        ("   \n  ", 2),
        ("not xml at all", 1),
        (
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"a & b\" guid=\"x\"/>",
            1,
        ),
        (
            "<fmiModelDescription fmiVersion=\"2.0\" fmiVersion=\"2.0\" modelName=\"a\" guid=\"x\"/>",
            1,
        ),
        (
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"a\" guid=\"x\"/>\n<again/>",
            2,
        ),
        (
            "<?xml version=\"1.0\"?>\n<ModelDescription fmiVersion=\"2.0\"/>",
            2,
        ),
    ] {
        let (position, message) = xml_error(text);
        assert_eq!(position.line, line, "{text:?}: {message}");
        assert!(!message.is_empty());
    }
}

#[test]
fn invalid_utf8_is_an_xml_error_at_the_bad_byte() {
    let mut bytes = GOOD.as_bytes().to_vec();
    let at = GOOD.find("Tiny").unwrap();
    bytes[at] = 0xff;
    match ModelDescription::from_slice(&bytes) {
        Err(Error::Xml { position, message }) => {
            assert_eq!(position.byte as usize, at);
            assert_eq!(position.line, 2);
            assert!(message.contains("UTF-8"));
        }
        other => panic!("expected Error::Xml, got {other:?}"),
    }
    // A byte-order mark is fine.
    let mut with_bom = b"\xef\xbb\xbf".to_vec();
    with_bom.extend_from_slice(GOOD.as_bytes());
    assert!(ModelDescription::from_slice(&with_bom).is_ok());
}

fn missing(text: &str) -> (String, String) {
    match ModelDescription::from_xml(text) {
        Err(Error::MissingAttribute { element, attribute }) => (element, attribute),
        other => panic!("expected MissingAttribute, got {other:?}"),
    }
}

#[test]
fn missing_required_attributes_name_element_and_attribute() {
    let (element, attribute) = missing(&GOOD.replacen(" guid=\"{42}\"", "", 1));
    assert_eq!(attribute, "guid");
    assert!(element.starts_with("fmiModelDescription"), "{element}");

    let (element, attribute) = missing(&GOOD.replacen(" modelName=\"Tiny\"", "", 1));
    assert_eq!(
        (element.as_str(), attribute.as_str()),
        ("fmiModelDescription (line 2)", "modelName")
    );

    let (element, attribute) = missing(&GOOD.replacen(" fmiVersion=\"2.0\"", "", 1));
    assert_eq!(attribute, "fmiVersion");
    assert!(element.starts_with("fmiModelDescription"));

    let (element, attribute) = missing(&GOOD.replacen("name=\"y\" ", "", 1));
    assert_eq!(
        (element.as_str(), attribute.as_str()),
        ("ScalarVariable 2 (line 8)", "name")
    );

    let (element, attribute) = missing(&GOOD.replacen(" valueReference=\"1\"", "", 1));
    assert_eq!(
        (element.as_str(), attribute.as_str()),
        ("ScalarVariable 2 \"y\" (line 8)", "valueReference")
    );

    let (element, attribute) = missing(&GOOD.replacen(" modelIdentifier=\"Tiny\"", "", 1));
    assert_eq!(
        (element.as_str(), attribute.as_str()),
        ("CoSimulation (line 3)", "modelIdentifier")
    );

    let (element, attribute) = missing(&GOOD.replacen("<Unknown index=\"2\"/>", "<Unknown/>", 1));
    assert_eq!(attribute, "index");
    assert_eq!(
        element,
        "Unknown 1 of ModelStructure/InitialUnknowns (line 17)"
    );

    let message = ModelDescription::from_xml(&GOOD.replacen("name=\"y\" ", "", 1))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("ScalarVariable 2") && message.contains("name"),
        "{message}"
    );
}

#[test]
fn a_variable_without_type_element_is_an_error_naming_it() {
    let text = GOOD.replacen("      <Real/>\n", "", 1);
    let (position, message) = xml_error(&text);
    assert_eq!(position.line, 8);
    assert!(message.contains("ScalarVariable 2 \"y\""), "{message}");
}

fn invalid(text: &str) -> (String, String, String, String) {
    match ModelDescription::from_xml(text) {
        Err(Error::InvalidValue {
            element,
            attribute,
            value,
            expected,
        }) => (element, attribute, value, expected),
        other => panic!("expected InvalidValue, got {other:?}"),
    }
}

#[test]
fn invalid_values_name_element_attribute_value_and_expectation() {
    let (element, attribute, value, expected) =
        invalid(&GOOD.replacen("causality=\"output\"", "causality=\"Output\"", 1));
    assert_eq!(element, "ScalarVariable 2 \"y\" (line 8)");
    assert_eq!(
        (attribute.as_str(), value.as_str()),
        ("causality", "Output")
    );
    assert!(expected.contains("\"output\""), "{expected}");

    let (_, attribute, value, _) =
        invalid(&GOOD.replacen("valueReference=\"1\"", "valueReference=\"-1\"", 1));
    assert_eq!(
        (attribute.as_str(), value.as_str()),
        ("valueReference", "-1")
    );

    let (element, attribute, value, _) = invalid(&GOOD.replacen("start=\"2\"", "start=\"2,5\"", 1));
    assert_eq!(element, "Real of ScalarVariable 1 \"k\" (line 6)");
    assert_eq!((attribute.as_str(), value.as_str()), ("start", "2,5"));

    let (element, attribute, value, _) =
        invalid(&GOOD.replacen("dependencies=\"\"", "dependencies=\"1 x\"", 1));
    assert_eq!(element, "Unknown 1 of ModelStructure/Outputs (line 14)");
    assert_eq!(
        (attribute.as_str(), value.as_str()),
        ("dependencies", "1 x")
    );

    let (_, attribute, value, _) = invalid(&GOOD.replacen(
        "dependencies=\"\"",
        "dependencies=\"1\" dependenciesKind=\"depends\"",
        1,
    ));
    assert_eq!(
        (attribute.as_str(), value.as_str()),
        ("dependenciesKind", "depends")
    );

    let (_, attribute, value, _) = invalid(&GOOD.replacen(
        "modelIdentifier=\"Tiny\"",
        "modelIdentifier=\"Tiny\" canGetAndSetFMUstate=\"yes\"",
        1,
    ));
    assert_eq!(
        (attribute.as_str(), value.as_str()),
        ("canGetAndSetFMUstate", "yes")
    );

    let (_, attribute, _, _) = invalid(&GOOD.replacen(
        "guid=\"{42}\"",
        "guid=\"{42}\" numberOfEventIndicators=\"two\"",
        1,
    ));
    assert_eq!(attribute, "numberOfEventIndicators");
}

#[test]
fn xs_boolean_and_xs_double_spellings_are_accepted() {
    let text = GOOD
        .replacen(
            "start=\"2\"",
            "start=\" -INF \" max=\"INF\" nominal=\"1.5E3\"",
            1,
        )
        .replacen(
            "modelIdentifier=\"Tiny\"",
            "modelIdentifier=\"Tiny\" canGetAndSetFMUstate=\"1\" canSerializeFMUstate=\"0\"",
            1,
        );
    let md = ModelDescription::from_xml(&text).unwrap();
    let k = md.variable_at(1).unwrap();
    assert_eq!(k.real_start(), Some(f64::NEG_INFINITY));
    let VariableKind::Real(r) = &k.kind else {
        panic!()
    };
    assert_eq!(r.attributes.max, Some(f64::INFINITY));
    assert_eq!(r.attributes.nominal, Some(1500.0));
    let cs = md.co_simulation.unwrap();
    assert!(cs.can_get_and_set_fmu_state && !cs.can_serialize_fmu_state);
}

#[test]
fn from_file_names_the_file() {
    let dir = tempfile::tempdir().unwrap();

    let missing_path = dir.path().join("nowhere").join("modelDescription.xml");
    match ModelDescription::from_file(&missing_path) {
        Err(e @ Error::Io { .. }) => {
            assert!(e.to_string().contains("nowhere"), "{e}");
        }
        other => panic!("expected Io, got {other:?}"),
    }

    let good = dir.path().join("good.xml");
    std::fs::write(&good, GOOD).unwrap();
    assert_eq!(
        ModelDescription::from_file(&good).unwrap(),
        ModelDescription::from_xml(GOOD).unwrap()
    );

    let fmi3 = dir.path().join("fmi3_modelDescription.xml");
    std::fs::File::create(&fmi3)
        .unwrap()
        .write_all(FMI3.as_bytes())
        .unwrap();
    let err = ModelDescription::from_file(&fmi3).unwrap_err();
    assert!(
        err.to_string().contains("fmi3_modelDescription.xml"),
        "{err}"
    );
    assert!(matches!(err.innermost(), Error::UnsupportedVersion(v) if v == "3.0"));

    let broken = dir.path().join("broken.xml");
    std::fs::write(&broken, &GOOD[..GOOD.len() / 2]).unwrap();
    let err = ModelDescription::from_file(&broken).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("broken.xml") && message.contains("line"),
        "{message}"
    );
    assert!(matches!(err.innermost(), Error::Xml { .. }));
}

#[test]
fn every_truncation_is_an_xml_error_never_a_panic() {
    // Cut the file at every character boundary before the end of the root's closing tag: the
    // root is then unclosed (or a tag or attribute is cut), which must be Error::Xml with a
    // position inside the text that was given.
    let end = GOOD.find("</fmiModelDescription>").unwrap() + "</fmiModelDescription>".len();
    for cut in (0..end).filter(|&i| GOOD.is_char_boundary(i)) {
        match ModelDescription::from_xml(&GOOD[..cut]) {
            Err(Error::Xml { position, .. }) => {
                assert!(position.byte as usize <= cut, "cut {cut}: {position}")
            }
            other => panic!("cut at byte {cut}: expected Error::Xml, got {other:?}"),
        }
    }
    // Only the final newline removed: still a complete document.
    assert!(ModelDescription::from_xml(&GOOD[..end]).is_ok());
}
