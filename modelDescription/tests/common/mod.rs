//! A full, valid description used by several test files: every element of the schema and all
//! five variable types (Real, Integer, Boolean, String, Enumeration).
#![allow(dead_code)]

pub mod fixtures;

use model_description::*;

pub fn real(declared_type: Option<&str>, unit: Option<&str>, start: Option<f64>) -> VariableKind {
    VariableKind::Real(RealVariable {
        declared_type: declared_type.map(str::to_owned),
        attributes: RealType {
            unit: unit.map(str::to_owned),
            ..RealType::default()
        },
        start,
        derivative: None,
        reinit: false,
    })
}

pub fn variable(
    name: &str,
    value_reference: u32,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
    kind: VariableKind,
) -> ScalarVariable {
    ScalarVariable {
        name: name.to_owned(),
        value_reference,
        description: None,
        causality,
        variability,
        initial,
        can_handle_multiple_set_per_time_instant: None,
        kind,
    }
}

pub fn unknown(index: u32, dependencies: Option<&[u32]>) -> Unknown {
    Unknown {
        index,
        dependencies: dependencies.map(<[u32]>::to_vec),
        dependencies_kind: None,
    }
}

fn unit(name: &str, base: BaseUnit, display_units: Vec<DisplayUnit>) -> Unit {
    Unit {
        name: name.to_owned(),
        base_unit: Some(base),
        display_units,
    }
}

fn base(kg: i32, m: i32, s: i32) -> BaseUnit {
    BaseUnit {
        kg,
        m,
        s,
        factor: 1.0,
        ..BaseUnit::default()
    }
}

/// A bouncing ball with a few extra variables so that every feature appears once.
///
/// Indices: 1 time, 2 h, 3 der(h), 4 v, 5 der(v), 6 g, 7 e, 8 n_bounce, 9 active, 10 label,
/// 11 mode, 12 E_0.
pub fn full_description() -> ModelDescription {
    use Causality as C;
    use Variability as V;

    let mut h = variable(
        "h",
        0,
        C::Output,
        V::Continuous,
        Some(Initial::Exact),
        real(None, Some("m"), Some(1.0)),
    );
    h.description = Some("height of the ball above the floor".to_owned());
    if let VariableKind::Real(r) = &mut h.kind {
        r.attributes.min = Some(0.0);
        r.attributes.display_unit = Some("cm".to_owned());
        r.attributes.quantity = Some("Length".to_owned());
        r.reinit = false;
    }
    let mut der_h = variable(
        "der(h)",
        1,
        C::Local,
        V::Continuous,
        Some(Initial::Calculated),
        real(None, Some("m/s"), None),
    );
    if let VariableKind::Real(r) = &mut der_h.kind {
        r.derivative = Some(2);
    }
    let mut v = variable(
        "v",
        2,
        C::Output,
        V::Continuous,
        Some(Initial::Exact),
        real(None, Some("m/s"), Some(-1.0 / 3.0)),
    );
    if let VariableKind::Real(r) = &mut v.kind {
        r.reinit = true;
        r.attributes.nominal = Some(2.5e-3);
        r.attributes.unbounded = true;
        r.attributes.relative_quantity = true;
    }
    let mut der_v = variable(
        "der(v)",
        3,
        C::Local,
        V::Continuous,
        None,
        real(Some("Acceleration"), None, None),
    );
    if let VariableKind::Real(r) = &mut der_v.kind {
        r.derivative = Some(4);
    }
    let g = variable(
        "g",
        4,
        C::Parameter,
        V::Fixed,
        Some(Initial::Exact),
        real(Some("Acceleration"), None, Some(9.81)),
    );
    let mut e = variable(
        "e",
        5,
        C::Parameter,
        V::Tunable,
        None,
        real(None, Some("1"), Some(0.7)),
    );
    if let VariableKind::Real(r) = &mut e.kind {
        r.attributes.min = Some(0.0);
        r.attributes.max = Some(1.0);
    }
    let n_bounce = variable(
        "n_bounce",
        0,
        C::Output,
        V::Discrete,
        None,
        VariableKind::Integer(IntegerVariable {
            declared_type: Some("Counter".to_owned()),
            quantity: Some("Count".to_owned()),
            min: Some(0),
            max: Some(i32::MAX),
            start: None,
        }),
    );
    let mut active = variable(
        "active",
        0,
        C::Input,
        V::Discrete,
        None,
        VariableKind::Boolean(BooleanVariable {
            declared_type: Some("Flag".to_owned()),
            start: Some(true),
        }),
    );
    active.can_handle_multiple_set_per_time_instant = Some(false);
    let label = variable(
        "label",
        0,
        C::Parameter,
        V::Fixed,
        None,
        VariableKind::String(StringVariable {
            declared_type: Some("Text".to_owned()),
            start: Some("ball <1> & \"2\"\n\ttab 'q' é".to_owned()),
        }),
    );
    let mode = variable(
        "mode",
        1,
        C::Parameter,
        V::Fixed,
        Some(Initial::Exact),
        VariableKind::Enumeration(EnumerationVariable {
            declared_type: "Mode".to_owned(),
            quantity: None,
            min: Some(1),
            max: Some(3),
            start: Some(2),
        }),
    );
    let energy = variable(
        "E_0",
        6,
        C::CalculatedParameter,
        V::Fixed,
        Some(Initial::Calculated),
        real(None, Some("J"), None),
    );

    let time = variable(
        "time",
        7,
        C::Independent,
        V::Continuous,
        None,
        real(None, Some("s"), None),
    );

    ModelDescription {
        fmi_version: "2.0".to_owned(),
        model_name: "Tests.BouncingBall".to_owned(),
        guid: "{1f2e3d4c-0000-4000-8000-0123456789ab}".to_owned(),
        description: Some("A ball & a floor: <bouncing>".to_owned()),
        author: Some("The team".to_owned()),
        version: Some("1.2.3".to_owned()),
        copyright: Some("(c) 2026".to_owned()),
        license: Some("MIT OR Apache-2.0".to_owned()),
        generation_tool: Some("model-description tests".to_owned()),
        generation_date_and_time: Some("2026-12-14T20:00:00Z".to_owned()),
        variable_naming_convention: Some("structured".to_owned()),
        number_of_event_indicators: 1,
        model_exchange: Some(ModelExchange {
            model_identifier: "BouncingBall".to_owned(),
            needs_execution_tool: false,
            completed_integrator_step_not_needed: true,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: true,
            source_files: vec!["bouncing_ball.c".to_owned(), "fmi2Functions.c".to_owned()],
        }),
        co_simulation: Some(CoSimulation {
            model_identifier: "BouncingBall".to_owned(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: true,
            max_output_derivative_order: 1,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: false,
            provides_directional_derivative: false,
            source_files: vec![],
        }),
        unit_definitions: vec![
            unit("1", base(0, 0, 0), vec![]),
            unit(
                "J",
                base(1, 2, -2),
                vec![DisplayUnit {
                    name: "kJ".to_owned(),
                    factor: 1e-3,
                    offset: 0.0,
                }],
            ),
            unit(
                "K",
                BaseUnit {
                    k: 1,
                    ..base(0, 0, 0)
                },
                vec![DisplayUnit {
                    name: "degC".to_owned(),
                    factor: 1.0,
                    offset: -273.15,
                }],
            ),
            unit(
                "m",
                base(0, 1, 0),
                vec![DisplayUnit {
                    name: "cm".to_owned(),
                    factor: 100.0,
                    offset: 0.0,
                }],
            ),
            unit("m/s", base(0, 1, -1), vec![]),
            unit("m/s2", base(0, 1, -2), vec![]),
            unit(
                "rpm",
                BaseUnit {
                    s: -1,
                    rad: 1,
                    factor: std::f64::consts::PI / 30.0,
                    ..base(0, 0, 0)
                },
                vec![],
            ),
            Unit {
                name: "s".to_owned(),
                base_unit: None,
                display_units: vec![],
            },
        ],
        type_definitions: vec![
            SimpleType {
                name: "Acceleration".to_owned(),
                description: Some("linear acceleration".to_owned()),
                kind: SimpleTypeKind::Real(RealType {
                    quantity: Some("Acceleration".to_owned()),
                    unit: Some("m/s2".to_owned()),
                    display_unit: None,
                    relative_quantity: false,
                    min: Some(-1e3),
                    max: Some(1e3),
                    nominal: Some(9.81),
                    unbounded: false,
                }),
            },
            SimpleType {
                name: "Counter".to_owned(),
                description: None,
                kind: SimpleTypeKind::Integer(IntegerType {
                    quantity: None,
                    min: Some(0),
                    max: None,
                }),
            },
            SimpleType {
                name: "Flag".to_owned(),
                description: None,
                kind: SimpleTypeKind::Boolean,
            },
            SimpleType {
                name: "Text".to_owned(),
                description: None,
                kind: SimpleTypeKind::String,
            },
            SimpleType {
                name: "Mode".to_owned(),
                description: Some("contact model".to_owned()),
                kind: SimpleTypeKind::Enumeration(EnumerationType {
                    quantity: Some("Mode".to_owned()),
                    items: vec![
                        EnumerationItem {
                            name: "elastic".to_owned(),
                            value: 1,
                            description: Some("no loss".to_owned()),
                        },
                        EnumerationItem {
                            name: "restitution".to_owned(),
                            value: 2,
                            description: None,
                        },
                        EnumerationItem {
                            name: "sticky".to_owned(),
                            value: 3,
                            description: None,
                        },
                    ],
                }),
            },
        ],
        log_categories: vec![
            Category {
                name: "logEvents".to_owned(),
                description: Some("events".to_owned()),
            },
            Category {
                name: "logStatusError".to_owned(),
                description: None,
            },
        ],
        default_experiment: Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(3.0),
            tolerance: Some(1e-6),
            step_size: Some(0.01),
        }),
        model_variables: vec![
            time, h, der_h, v, der_v, g, e, n_bounce, active, label, mode, energy,
        ],
        model_structure: ModelStructure {
            outputs: vec![
                Unknown {
                    index: 2,
                    dependencies: Some(vec![2]),
                    dependencies_kind: Some(vec![DependencyKind::Dependent]),
                },
                unknown(4, Some(&[4])),
                unknown(8, None),
            ],
            derivatives: vec![
                unknown(3, Some(&[4])),
                Unknown {
                    index: 5,
                    dependencies: Some(vec![]),
                    dependencies_kind: Some(vec![]),
                },
            ],
            initial_unknowns: vec![
                unknown(3, Some(&[4])),
                unknown(5, Some(&[6])),
                unknown(8, Some(&[])),
                Unknown {
                    index: 12,
                    dependencies: Some(vec![6, 7]),
                    dependencies_kind: Some(vec![
                        DependencyKind::Dependent,
                        DependencyKind::Dependent,
                    ]),
                },
            ],
        },
    }
}
