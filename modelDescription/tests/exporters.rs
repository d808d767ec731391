//! Files shaped like those of other exporters, written here by hand, each read and checked
//! field by field.

mod common;

use common::fixtures::{BOUNCING_BALL, DYMOLA, OPENMODELICA};
use model_description::*;

#[test]
fn openmodelica_shaped_file_is_read_field_by_field() {
    let md = ModelDescription::from_xml(OPENMODELICA).unwrap();
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.model_name, "Tests.BouncingBall");
    assert_eq!(md.guid, "{8c4e810f-3df3-4a00-8276-176fa3c9f9e0}");
    assert_eq!(
        md.description.as_deref(),
        Some("ball & floor, \"elastic\" <contact>")
    );
    assert_eq!(
        md.generation_tool.as_deref(),
        Some("OpenModelica Compiler OMCompiler v1.22.1")
    );
    assert_eq!(
        md.generation_date_and_time.as_deref(),
        Some("2024-03-05T09:12:44Z")
    );
    assert_eq!(md.variable_naming_convention.as_deref(), Some("structured"));
    assert_eq!(md.number_of_event_indicators, 2);
    assert_eq!(md.author, None);

    let me = md.model_exchange.as_ref().unwrap();
    assert_eq!(me.model_identifier, "Tests_BouncingBall");
    assert_eq!(
        me.source_files,
        ["Tests_BouncingBall.c", "Tests_BouncingBall_functions.c"]
    );
    assert!(!me.can_get_and_set_fmu_state);
    let cs = md.co_simulation.as_ref().unwrap();
    assert!(cs.can_handle_variable_communication_step_size);
    assert!(!cs.can_interpolate_inputs);
    assert!(!cs.can_run_asynchronuously);
    assert_eq!(cs.max_output_derivative_order, 0);
    assert_eq!(cs.source_files, ["Tests_BouncingBall.c"]);

    let categories: Vec<_> = md.log_categories.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        categories,
        ["logEvents", "logSingularLinearSystems", "logStatusError"]
    );
    assert_eq!(md.log_categories[1].description, None);
    assert_eq!(
        md.default_experiment,
        Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(3.0),
            tolerance: Some(1e-6),
            step_size: Some(0.006),
        })
    );
    assert!(md.unit_definitions.is_empty());
    assert!(md.type_definitions.is_empty());

    // Comments and Annotations do not count as variables.
    assert_eq!(md.model_variables.len(), 9);
    let (index, h) = md.variable_by_name("h").unwrap();
    assert_eq!(index, 1);
    assert_eq!(h.value_reference, 0);
    assert_eq!(h.causality, Causality::Local);
    assert_eq!(h.variability, Variability::Continuous);
    assert_eq!(h.initial, Some(Initial::Exact));
    assert_eq!(h.real_start(), Some(1.0));
    let v = md.variable_at(2).unwrap();
    assert_eq!(
        v.description.as_deref(),
        Some("velocity,\npositive upwards")
    );
    let VariableKind::Real(v_real) = &v.kind else {
        panic!("v is not Real")
    };
    assert!(v_real.reinit);
    assert_eq!(md.variable_at(3).unwrap().derivative_of(), Some(1));
    assert_eq!(md.variable_at(4).unwrap().derivative_of(), Some(2));
    assert_eq!(md.continuous_states(), [1, 2]);
    assert_eq!(md.state_derivatives(), [3, 4]);

    let e = md.variable_at(5).unwrap();
    assert_eq!(
        (e.causality, e.variability),
        (Causality::Parameter, Variability::Fixed)
    );
    assert_eq!(e.real_start(), Some(0.8));
    let n = md.variable_at(7).unwrap();
    assert_eq!(
        n.kind,
        VariableKind::Integer(IntegerVariable {
            start: Some(0),
            ..IntegerVariable::default()
        })
    );
    assert_eq!(
        md.variable_at(8).unwrap().kind,
        VariableKind::Boolean(BooleanVariable {
            declared_type: None,
            start: Some(true)
        })
    );
    // A Boolean without variability is read as discrete (continuous is only for Real).
    let impact = md.variable_at(9).unwrap();
    assert_eq!(impact.variability, Variability::Discrete);
    assert_eq!(impact.initial, None);
    assert_eq!(impact.effective_initial(), Some(Initial::Calculated));

    let s = &md.model_structure;
    assert!(s.outputs.is_empty());
    assert_eq!(
        s.derivatives[0],
        Unknown {
            index: 3,
            dependencies: Some(vec![2]),
            dependencies_kind: Some(vec![DependencyKind::Dependent]),
        }
    );
    assert_eq!(s.derivatives[1].dependencies, Some(vec![]));
    assert_eq!(s.derivatives[1].dependencies_kind, Some(vec![]));
    // Newlines and tabs separate dependencies as well as spaces do.
    assert_eq!(s.initial_unknowns[1].dependencies, Some(vec![5, 6]));
    assert_eq!(
        s.initial_unknowns[1].dependencies_kind,
        Some(vec![DependencyKind::Dependent, DependencyKind::Dependent])
    );

    assert_eq!(md.rule_violations(), vec![]);
}

#[test]
fn dymola_shaped_file_is_read_field_by_field() {
    let md = ModelDescription::from_xml(DYMOLA).unwrap();
    assert_eq!(md.model_name, "Drive.Inertia");
    assert_eq!(md.version.as_deref(), Some("1.4"));
    assert_eq!(md.number_of_event_indicators, 0);
    assert!(md.co_simulation.is_none());
    let me = md.model_exchange.as_ref().unwrap();
    assert_eq!(me.model_identifier, "Drive_Inertia");
    assert!(me.can_get_and_set_fmu_state && me.can_serialize_fmu_state);
    assert!(me.provides_directional_derivative);
    assert!(!me.completed_integrator_step_not_needed);
    assert!(me.source_files.is_empty());

    // Units: exponents, factor and offset with their defaults.
    assert_eq!(md.unit_definitions.len(), 6);
    let k = &md.unit_definitions[1];
    assert_eq!(k.name, "K");
    assert_eq!(
        k.base_unit,
        Some(BaseUnit {
            k: 1,
            factor: 1.0,
            ..BaseUnit::default()
        })
    );
    assert_eq!(
        k.display_units,
        [DisplayUnit {
            name: "degC".to_owned(),
            factor: 1.0,
            offset: -273.15
        }]
    );
    let torque = &md.unit_definitions[2];
    assert_eq!(torque.name, "N.m");
    let b = torque.base_unit.as_ref().unwrap();
    assert_eq!((b.kg, b.m, b.s, b.a, b.rad), (1, 2, -2, 0, 0));
    let rpm = &md.unit_definitions[4].display_units[0];
    assert_eq!(rpm.name, "rpm");
    assert_eq!(rpm.factor, 30.0 / std::f64::consts::PI);

    // TypeDefinitions.
    assert_eq!(md.type_definitions.len(), 6);
    let SimpleTypeKind::Enumeration(init) = &md.type_definitions[0].kind else {
        panic!("Init is not an enumeration")
    };
    assert_eq!(init.items.len(), 3);
    assert_eq!(init.items[2].name, "InitialState");
    assert_eq!(init.items[2].value, 3);
    assert_eq!(
        init.items[0].description.as_deref(),
        Some("No initialization (start values are used as guess values with fixed=false)")
    );
    assert_eq!(
        md.type_definitions[4].kind,
        SimpleTypeKind::Real(RealType {
            quantity: Some("ThermodynamicTemperature".to_owned()),
            unit: Some("K".to_owned()),
            display_unit: Some("degC".to_owned()),
            min: Some(0.0),
            nominal: Some(300.0),
            ..RealType::default()
        })
    );
    assert_eq!(
        md.default_experiment,
        Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(1.5),
            tolerance: Some(1e-4),
            step_size: None,
        })
    );

    // Variables: units come from the variable or from its declaredType.
    assert_eq!(md.model_variables.len(), 9);
    let (i, t_amb) = md.variable_by_name("T_amb").unwrap();
    assert_eq!(i, 2);
    assert_eq!(md.unit_of(t_amb), Some("K"));
    assert_eq!(md.display_unit_of(t_amb), Some("degC"));
    assert_eq!(t_amb.real_start(), Some(293.15));
    assert_eq!(t_amb.initial, None);
    assert_eq!(t_amb.effective_initial(), Some(Initial::Exact));
    let (_, freq) = md.variable_by_name("freqHz").unwrap();
    assert_eq!(freq.value_reference, 16_777_216);
    assert_eq!(freq.variability, Variability::Tunable);
    assert_eq!(md.unit_of(freq), Some("Hz"));
    let (_, w) = md.variable_by_name("J1.w").unwrap();
    assert_eq!(w.causality, Causality::Local);
    assert_eq!(w.variability, Variability::Continuous);
    assert_eq!(md.unit_of(w), Some("rad/s"));
    assert_eq!(md.display_unit_of(w), Some("rpm"));
    assert_eq!(w.real_start(), Some(10.0));
    let (_, der_phi) = md.variable_by_name("der(J1.phi)").unwrap();
    assert_eq!(md.unit_of(der_phi), Some("rad/s"));
    assert_eq!(der_phi.derivative_of(), Some(3));
    let tau = md.variable_at(7).unwrap();
    assert_eq!(tau.value_reference, 335_544_320);
    assert_eq!(md.unit_of(tau), Some("N.m"));
    assert_eq!(tau.effective_initial(), Some(Initial::Calculated));
    assert_eq!(
        md.variable_at(8).unwrap().kind,
        VariableKind::Enumeration(EnumerationVariable {
            declared_type: "Modelica.Blocks.Types.Init".to_owned(),
            start: Some(3),
            ..EnumerationVariable::default()
        })
    );
    let (_, load) = md.variable_by_name("tau_load").unwrap();
    assert_eq!(load.causality, Causality::Input);
    assert_eq!(load.effective_initial(), None);
    assert_eq!(md.unit_of(md.variable_at(9).unwrap()), Some("N.m"));
    assert!(md.variable_by_name("J2.w").is_none());
    assert!(md.variable_at(0).is_none() && md.variable_at(10).is_none());

    assert_eq!(md.continuous_states(), [3, 4]);
    let outputs = &md.model_structure.outputs;
    assert_eq!(outputs.len(), 1);
    assert_eq!(outputs[0].dependencies, Some(vec![3, 4, 9]));
    assert_eq!(
        outputs[0].dependencies_kind,
        Some(vec![
            DependencyKind::Dependent,
            DependencyKind::Dependent,
            DependencyKind::Constant
        ])
    );
    assert_eq!(md.model_structure.initial_unknowns.len(), 3);

    assert_eq!(md.rule_violations(), vec![]);
}

#[test]
fn reference_fmus_bouncing_ball_is_read_field_by_field() {
    let md = ModelDescription::from_xml(BOUNCING_BALL).unwrap();
    assert_eq!(md.model_name, "BouncingBall");
    assert_eq!(md.guid, "{1AE5E10D-9521-4DE3-80B9-D0EAAA7D5AF1}");
    assert_eq!(md.number_of_event_indicators, 1);
    assert_eq!(md.generation_tool, None);

    // Both interfaces, whatever their order in the file.
    let cs = md.co_simulation.as_ref().unwrap();
    assert_eq!(cs.model_identifier, "BouncingBall");
    assert!(cs.can_handle_variable_communication_step_size);
    assert!(cs.can_not_use_memory_management_functions);
    assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
    assert!(!cs.can_interpolate_inputs && !cs.provides_directional_derivative);
    assert_eq!(cs.source_files, ["all.c"]);
    let me = md.model_exchange.as_ref().unwrap();
    assert_eq!(me.model_identifier, "BouncingBall");
    assert!(me.can_get_and_set_fmu_state);
    assert!(!me.completed_integrator_step_not_needed);

    let names: Vec<_> = md
        .unit_definitions
        .iter()
        .map(|u| u.name.as_str())
        .collect();
    assert_eq!(names, ["m", "m/s", "m/s2"]);
    let accel = md.unit_definitions[2].base_unit.as_ref().unwrap();
    assert_eq!(
        (accel.m, accel.s, accel.factor, accel.offset),
        (1, -2, 1.0, 0.0)
    );
    assert_eq!(md.type_definitions[1].name, "Velocity");
    assert_eq!(
        md.log_categories[1].description.as_deref(),
        Some("Log error messages")
    );
    let experiment = md.default_experiment.clone().unwrap();
    assert_eq!(experiment.start_time, Some(0.0));
    assert_eq!(experiment.stop_time, Some(3.0));
    assert_eq!(experiment.step_size, Some(0.01));
    assert_eq!(experiment.tolerance, None);

    assert_eq!(md.model_variables.len(), 8);
    let time = md.variable_at(1).unwrap();
    assert_eq!(time.causality, Causality::Independent);
    assert!(!time.has_start());
    let (i, h) = md.variable_by_name("h").unwrap();
    assert_eq!(i, 2);
    assert_eq!(h.value_reference, 1);
    assert_eq!(h.causality, Causality::Output);
    assert_eq!(h.real_start(), Some(1.0));
    assert_eq!(md.unit_of(h), Some("m"));
    let (_, v) = md.variable_by_name("v").unwrap();
    assert_eq!(md.unit_of(v), Some("m/s"));
    let VariableKind::Real(v_real) = &v.kind else {
        panic!("v is not Real")
    };
    assert!(v_real.reinit);
    assert_eq!(v_real.declared_type.as_deref(), Some("Velocity"));
    let (_, g) = md.variable_by_name("g").unwrap();
    assert_eq!(g.real_start(), Some(-9.81));
    assert_eq!(md.unit_of(g), Some("m/s2"));
    let (_, e) = md.variable_by_name("e").unwrap();
    assert_eq!(e.variability, Variability::Tunable);
    assert_eq!(md.unit_of(e), None);
    let VariableKind::Real(e_real) = &e.kind else {
        panic!("e is not Real")
    };
    assert_eq!(
        (e_real.attributes.min, e_real.attributes.max),
        (Some(0.5), Some(1.0))
    );
    let (_, v_min) = md.variable_by_name("v_min").unwrap();
    assert_eq!(v_min.causality, Causality::Local);
    assert_eq!(v_min.variability, Variability::Constant);

    // The state vector order is that of ModelStructure/Derivatives.
    assert_eq!(md.continuous_states(), [2, 4]);
    assert_eq!(md.state_derivatives(), [3, 5]);
    let s = &md.model_structure;
    assert_eq!(
        s.outputs,
        [
            Unknown {
                index: 2,
                dependencies: None,
                dependencies_kind: None
            },
            Unknown {
                index: 4,
                dependencies: None,
                dependencies_kind: None
            }
        ]
    );
    let initial: Vec<u32> = s.initial_unknowns.iter().map(|u| u.index).collect();
    assert_eq!(initial, [3, 5]);

    assert_eq!(md.rule_violations(), vec![]);
}

#[test]
fn exporter_files_survive_our_writer() {
    // What we read from another tool, we can write back (valid) and read again unchanged.
    for text in [OPENMODELICA, DYMOLA, BOUNCING_BALL] {
        let md = ModelDescription::from_xml(text).unwrap();
        let again = ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap();
        assert_eq!(again, md);
    }
}
