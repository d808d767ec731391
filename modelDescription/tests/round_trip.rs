//! Writing then reading gives back the same description, byte for byte on the second write.

mod common;

use common::full_description;
use model_description::*;

#[test]
fn full_description_round_trips_exactly() {
    let md = full_description();
    let xml = md.to_xml().unwrap();
    let back = ModelDescription::from_xml(&xml).unwrap();
    assert_eq!(back, md);
    assert_eq!(back.to_xml().unwrap(), xml);
}

#[test]
fn awkward_reals_round_trip_bit_for_bit() {
    let values = [
        1.0 / 3.0,
        -2.0 / 7.0,
        1e-300,
        -5e-324,
        1.7976931348623157e308,
        123456789.12345679,
        0.1 + 0.2,
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut md = full_description();
    for (i, x) in values.iter().enumerate() {
        md.model_variables.push(ScalarVariable {
            name: format!("p{i}"),
            value_reference: 100 + i as u32,
            description: None,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: None,
            can_handle_multiple_set_per_time_instant: None,
            kind: VariableKind::Real(RealVariable {
                start: Some(*x),
                ..RealVariable::default()
            }),
        });
    }
    let back = ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap();
    for (i, x) in values.iter().enumerate() {
        let (_, v) = back.variable_by_name(&format!("p{i}")).unwrap();
        assert_eq!(
            v.real_start().unwrap().to_bits(),
            x.to_bits(),
            "p{i} = {x:?}"
        );
    }
}

#[test]
fn nan_start_round_trips_as_nan() {
    let mut md = full_description();
    if let VariableKind::Real(r) = &mut md.model_variables[6].kind {
        r.start = Some(f64::NAN);
    }
    let xml = md.to_xml().unwrap();
    assert!(xml.contains("start=\"NaN\""), "{xml}");
    let back = ModelDescription::from_xml(&xml).unwrap();
    assert!(back.model_variables[6].real_start().unwrap().is_nan());
}

#[test]
fn minimal_description_round_trips() {
    let md = ModelDescription {
        fmi_version: "2.0".to_owned(),
        model_name: "Empty".to_owned(),
        guid: "{0}".to_owned(),
        co_simulation: Some(CoSimulation {
            model_identifier: "Empty".to_owned(),
            ..CoSimulation::default()
        }),
        ..ModelDescription::default()
    };
    let xml = md.to_xml().unwrap();
    assert_eq!(
        xml,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <fmiModelDescription fmiVersion=\"2.0\" modelName=\"Empty\" guid=\"{0}\">\n  \
         <CoSimulation modelIdentifier=\"Empty\"/>\n  \
         <ModelVariables/>\n  \
         <ModelStructure/>\n\
         </fmiModelDescription>\n"
    );
    assert_eq!(ModelDescription::from_xml(&xml).unwrap(), md);
}
