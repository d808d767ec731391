//! Each rule of FMI 2.0 sections 2.2.1-2.2.8, broken once, gives a violation naming the
//! variable at fault; `to_xml` refuses to write it.
//!
//! Indices of `full_description()`: 1 time, 2 h, 3 der(h), 4 v, 5 der(v), 6 g, 7 e,
//! 8 n_bounce, 9 active, 10 label, 11 mode, 12 E_0.

mod common;

use common::{full_description, real, unknown, variable};
use model_description::*;

fn real_mut(md: &mut ModelDescription, index: usize) -> &mut RealVariable {
    match &mut md.model_variables[index - 1].kind {
        VariableKind::Real(r) => r,
        other => panic!("variable {index} is {other:?}"),
    }
}

/// Breaks the full description with `edit` and checks that a violation names `variable`
/// (index and name; `None` for whole-description rules) with a rule containing `fragment`.
#[track_caller]
fn expect_violation(
    edit: impl FnOnce(&mut ModelDescription),
    variable: Option<(u32, &str)>,
    fragment: &str,
) {
    let mut md = full_description();
    edit(&mut md);
    let violations = md.rule_violations();
    let wanted = variable.map(|(i, n)| (i, n.to_owned()));
    assert!(
        violations
            .iter()
            .any(|v| v.variable == wanted && v.rule.contains(fragment)),
        "no violation for {variable:?} containing {fragment:?}; found:\n{violations:#?}"
    );
    match md.to_xml() {
        Err(Error::Rules(from_writer)) => assert_eq!(from_writer, violations),
        other => panic!("to_xml must refuse a broken description, got {other:?}"),
    }
}

#[test]
fn valid_description_has_no_violation() {
    assert_eq!(full_description().rule_violations(), vec![]);
    assert!(full_description().validate().is_ok());
}

#[test]
fn causality_variability_combinations() {
    expect_violation(
        |md| md.model_variables[5].variability = Variability::Continuous,
        Some((6, "g")),
        "causality=\"parameter\" with variability=\"continuous\" is not allowed",
    );
    expect_violation(
        |md| md.model_variables[8].variability = Variability::Fixed,
        Some((9, "active")),
        "causality=\"input\" with variability=\"fixed\" is not allowed",
    );
    expect_violation(
        |md| md.model_variables[0].variability = Variability::Discrete,
        Some((1, "time")),
        "causality=\"independent\" with variability=\"discrete\"",
    );
    expect_violation(
        |md| md.model_variables[11].variability = Variability::Constant,
        Some((12, "E_0")),
        "is not allowed",
    );
    expect_violation(
        |md| md.model_variables[7].variability = Variability::Continuous,
        Some((8, "n_bounce")),
        "type Integer cannot be variability=\"continuous\"",
    );
}

#[test]
fn allowed_initial_per_combination() {
    expect_violation(
        |md| md.model_variables[5].initial = Some(Initial::Approx),
        Some((6, "g")),
        "initial=\"approx\" is not allowed with causality=\"parameter\"",
    );
    expect_violation(
        |md| md.model_variables[11].initial = Some(Initial::Exact),
        Some((12, "E_0")),
        "allowed: \"calculated\" or \"approx\"",
    );
    expect_violation(
        |md| md.model_variables[8].initial = Some(Initial::Exact),
        Some((9, "active")),
        "causality=\"input\" must not have an initial attribute",
    );
    expect_violation(
        |md| md.model_variables[0].initial = Some(Initial::Calculated),
        Some((1, "time")),
        "must not have an initial attribute",
    );
}

#[test]
fn default_initial_follows_the_table() {
    let md = full_description();
    let initial = |name: &str| md.variable_by_name(name).unwrap().1.effective_initial();
    assert_eq!(initial("der(v)"), Some(Initial::Calculated)); // local continuous
    assert_eq!(initial("e"), Some(Initial::Exact)); // parameter
    assert_eq!(initial("n_bounce"), Some(Initial::Calculated)); // output discrete
    assert_eq!(initial("active"), None); // input
    assert_eq!(initial("time"), None); // independent
    assert_eq!(
        InitialRule::for_combination(Causality::Local, Variability::Constant)
            .unwrap()
            .default_initial(),
        Some(Initial::Exact)
    );
    assert_eq!(
        InitialRule::for_combination(Causality::Local, Variability::Tunable).map(|r| r.allowed()),
        Some(&[Initial::Calculated, Initial::Approx][..])
    );
    assert_eq!(
        InitialRule::for_combination(Causality::Output, Variability::Fixed),
        None
    );
    // Exactly 15 of the 30 combinations are allowed (table of section 2.2.7).
    let allowed = Causality::ALL
        .iter()
        .flat_map(|c| Variability::ALL.iter().map(move |v| (*c, *v)))
        .filter(|(c, v)| InitialRule::for_combination(*c, *v).is_some())
        .count();
    assert_eq!(allowed, 15);
}

#[test]
fn start_required_or_forbidden() {
    expect_violation(
        |md| real_mut(md, 2).start = None,
        Some((2, "h")),
        "start value is required because initial is \"exact\"",
    );
    expect_violation(
        |md| real_mut(md, 7).start = None,
        Some((7, "e")),
        "initial is \"exact\" (the default for this causality and variability)",
    );
    expect_violation(
        |md| {
            if let VariableKind::Boolean(b) = &mut md.model_variables[8].kind {
                b.start = None;
            }
        },
        Some((9, "active")),
        "start value is required for causality=\"input\"",
    );
    expect_violation(
        |md| {
            md.model_variables[3].initial = Some(Initial::Approx);
            real_mut(md, 4).start = None;
        },
        Some((4, "v")),
        "initial is \"approx\"",
    );
    expect_violation(
        |md| real_mut(md, 3).start = Some(0.0),
        Some((3, "der(h)")),
        "start value is not allowed because initial is \"calculated\"",
    );
    expect_violation(
        |md| real_mut(md, 5).start = Some(0.0),
        Some((5, "der(v)")),
        "not allowed because initial is \"calculated\" (the default",
    );
    expect_violation(
        |md| real_mut(md, 1).start = Some(0.0),
        Some((1, "time")),
        "independent variable must not have a start value",
    );
}

#[test]
fn at_most_one_independent_variable_and_it_is_real() {
    expect_violation(
        |md| {
            md.model_variables.push(variable(
                "t2",
                99,
                Causality::Independent,
                Variability::Continuous,
                None,
                real(None, None, None),
            ))
        },
        Some((13, "t2")),
        "only one variable may have causality=\"independent\", variable 1 already has it",
    );
    expect_violation(
        |md| {
            md.model_variables[0].kind = VariableKind::Integer(IntegerVariable::default());
        },
        Some((1, "time")),
        "independent variable must be of type Real",
    );
}

#[test]
fn variable_names_are_unique_and_not_empty() {
    expect_violation(
        |md| md.model_variables[6].name = "g".to_owned(),
        Some((7, "g")),
        "already used by variable 6",
    );
    expect_violation(
        |md| md.model_variables[9].name = String::new(),
        Some((10, "")),
        "name must not be empty",
    );
}

#[test]
fn derivative_refers_to_an_existing_continuous_real() {
    expect_violation(
        |md| real_mut(md, 3).derivative = Some(99),
        Some((3, "der(h)")),
        "derivative=\"99\" refers to no variable: ModelVariables has 12",
    );
    expect_violation(
        |md| real_mut(md, 3).derivative = Some(8),
        Some((3, "der(h)")),
        "refers to \"n_bounce\", which is Integer and not Real",
    );
    expect_violation(
        |md| real_mut(md, 3).derivative = Some(3),
        Some((3, "der(h)")),
        "refers to the variable itself",
    );
    expect_violation(
        |md| real_mut(md, 3).derivative = Some(6),
        Some((3, "der(h)")),
        "refers to \"g\", which is not continuous",
    );
    expect_violation(
        |md| real_mut(md, 3).reinit = true,
        Some((3, "der(h)")),
        "reinit=\"true\" is only allowed on a continuous-time state",
    );
}

#[test]
fn types_units_and_bounds() {
    expect_violation(
        |md| real_mut(md, 5).declared_type = Some("Accel".to_owned()),
        Some((5, "der(v)")),
        "declaredType \"Accel\" is not defined in TypeDefinitions",
    );
    expect_violation(
        |md| {
            if let VariableKind::Integer(i) = &mut md.model_variables[7].kind {
                i.declared_type = Some("Flag".to_owned());
            }
        },
        Some((8, "n_bounce")),
        "declaredType \"Flag\" is a Boolean type but the variable is Integer",
    );
    expect_violation(
        |md| real_mut(md, 2).attributes.unit = Some("mm".to_owned()),
        Some((2, "h")),
        "unit \"mm\" is not defined in UnitDefinitions",
    );
    expect_violation(
        |md| real_mut(md, 2).attributes.display_unit = Some("km".to_owned()),
        Some((2, "h")),
        "displayUnit \"km\" is not a DisplayUnit of unit \"m\"",
    );
    expect_violation(
        |md| {
            let e = &mut real_mut(md, 7).attributes;
            e.min = Some(2.0);
            e.max = Some(1.0);
        },
        Some((7, "e")),
        "min = 2 is larger than max = 1",
    );
    expect_violation(
        |md| real_mut(md, 4).attributes.nominal = Some(0.0),
        Some((4, "v")),
        "nominal = 0 must be greater than 0",
    );
    expect_violation(
        |md| real_mut(md, 4).attributes.nominal = Some(f64::NAN),
        Some((4, "v")),
        "nominal = NaN must be greater than 0",
    );
    expect_violation(
        |md| {
            if let SimpleTypeKind::Real(r) = &mut md.type_definitions[0].kind {
                r.nominal = Some(-9.81);
            }
        },
        None,
        "type \"Acceleration\": nominal = -9.81 must be greater than 0",
    );
    expect_violation(
        |md| {
            if let SimpleTypeKind::Enumeration(e) = &mut md.type_definitions[4].kind {
                e.items[2].value = 1;
            }
        },
        None,
        "items \"elastic\" and \"sticky\" have the same value 1",
    );
    expect_violation(
        |md| md.type_definitions[1].name = "h".to_owned(),
        None,
        "type \"h\" has the name of a variable",
    );
    expect_violation(
        |md| md.log_categories[1].name = "logEvents".to_owned(),
        None,
        "log category \"logEvents\" is defined twice",
    );
    expect_violation(
        |md| {
            md.type_definitions[0].name = "Counter".to_owned();
        },
        None,
        "type \"Counter\" is defined twice",
    );
}

#[test]
fn outputs_list_exactly_the_outputs_in_order() {
    expect_violation(
        |md| md.model_structure.outputs.retain(|u| u.index != 8),
        Some((8, "n_bounce")),
        "has causality=\"output\" but is not listed in ModelStructure/Outputs",
    );
    expect_violation(
        |md| md.model_structure.outputs.push(unknown(3, None)),
        Some((3, "der(h)")),
        "is listed in ModelStructure/Outputs but does not have causality=\"output\"",
    );
    expect_violation(
        |md| md.model_structure.outputs.swap(0, 1),
        None,
        "must list the outputs in the order of ModelVariables (2, 4, 8), found 4, 2, 8",
    );
    expect_violation(
        |md| md.model_structure.outputs.push(unknown(4, None)),
        Some((4, "v")),
        "is listed more than once in ModelStructure/Outputs",
    );
}

#[test]
fn derivatives_list_exactly_the_variables_with_a_derivative_attribute() {
    expect_violation(
        |md| md.model_structure.derivatives.truncate(1),
        Some((5, "der(v)")),
        "has a derivative attribute but is not listed in ModelStructure/Derivatives",
    );
    expect_violation(
        |md| md.model_structure.derivatives.push(unknown(7, None)),
        Some((7, "e")),
        "is listed in ModelStructure/Derivatives but has no derivative attribute",
    );
}

#[test]
fn a_co_simulation_fmu_need_not_list_its_derivatives() {
    let mut md = full_description();
    md.model_exchange = None;
    md.model_structure.derivatives.clear();
    assert_eq!(md.rule_violations(), vec![]);
    // Listing something that is not a derivative is still wrong.
    md.model_structure.derivatives.push(unknown(7, None));
    assert!(
        md.rule_violations()
            .iter()
            .any(|v| v.variable == Some((7, "e".to_owned())))
    );
}

#[test]
fn initial_unknowns_as_the_standard_requires() {
    expect_violation(
        |md| {
            md.model_structure
                .initial_unknowns
                .retain(|u| u.index != 12)
        },
        Some((12, "E_0")),
        "must be listed in ModelStructure/InitialUnknowns",
    );
    expect_violation(
        |md| md.model_structure.initial_unknowns.retain(|u| u.index != 8),
        Some((8, "n_bounce")),
        "must be listed in ModelStructure/InitialUnknowns",
    );
    expect_violation(
        |md| md.model_structure.initial_unknowns.push(unknown(6, None)),
        Some((6, "g")),
        "is listed in ModelStructure/InitialUnknowns but is none of",
    );
    // A state with initial="approx" becomes an initial unknown.
    expect_violation(
        |md| md.model_variables[1].initial = Some(Initial::Approx),
        Some((2, "h")),
        "must be listed in ModelStructure/InitialUnknowns",
    );
    expect_violation(
        |md| md.model_structure.initial_unknowns.swap(0, 1),
        None,
        "must be ordered by variable index (3, 5, 8, 12), found 5, 3, 8, 12",
    );
}

#[test]
fn unknown_indices_and_dependencies() {
    expect_violation(
        |md| md.model_structure.derivatives.push(unknown(40, None)),
        None,
        "ModelStructure/Derivatives entry 3: index 40 refers to no variable",
    );
    expect_violation(
        |md| md.model_structure.outputs[1].dependencies = Some(vec![4, 99]),
        Some((4, "v")),
        "dependency 99 refers to no variable",
    );
    expect_violation(
        |md| md.model_structure.outputs[0].dependencies_kind = Some(vec![]),
        Some((2, "h")),
        "dependencies has 1 entries but dependenciesKind has 0",
    );
    expect_violation(
        |md| md.model_structure.outputs[2].dependencies_kind = Some(vec![DependencyKind::Fixed]),
        Some((8, "n_bounce")),
        "dependenciesKind is given without dependencies",
    );
    expect_violation(
        |md| md.model_structure.initial_unknowns[3].dependencies = Some(vec![7, 6]),
        Some((12, "E_0")),
        "dependencies \"7 6\" must be in increasing order without repetition",
    );
    expect_violation(
        |md| md.model_structure.outputs[1].dependencies = Some(vec![4, 4]),
        Some((4, "v")),
        "must be in increasing order without repetition",
    );
    expect_violation(
        |md| {
            md.model_structure.initial_unknowns[3].dependencies_kind =
                Some(vec![DependencyKind::Dependent, DependencyKind::Tunable])
        },
        Some((12, "E_0")),
        "dependenciesKind \"tunable\" (on variable 7) is not allowed in InitialUnknowns",
    );
    expect_violation(
        |md| {
            let n_bounce = &mut md.model_structure.outputs[2];
            n_bounce.dependencies = Some(vec![4]);
            n_bounce.dependencies_kind = Some(vec![DependencyKind::Constant]);
        },
        Some((8, "n_bounce")),
        "dependenciesKind \"constant\" (on variable 4) is only allowed between Real variables",
    );
    // In continuous-time mode only inputs, states and time are knowns.
    expect_violation(
        |md| md.model_structure.outputs[0].dependencies = Some(vec![12]),
        Some((2, "h")),
        "depends on variable 12 \"E_0\", which is not a known",
    );
    // In Initialization Mode, a calculated variable is not a known.
    expect_violation(
        |md| md.model_structure.initial_unknowns[0].dependencies = Some(vec![5]),
        Some((3, "der(h)")),
        "depends on variable 5 \"der(v)\", which is not a known",
    );
}

#[test]
fn whole_description_rules() {
    expect_violation(
        |md| {
            md.model_exchange = None;
            md.co_simulation = None;
        },
        None,
        "at least one interface, ModelExchange or CoSimulation",
    );
    expect_violation(
        |md| md.model_exchange.as_mut().unwrap().model_identifier = "Bouncing-Ball".to_owned(),
        None,
        "ModelExchange modelIdentifier \"Bouncing-Ball\" must be a valid C identifier",
    );
    expect_violation(
        |md| md.co_simulation.as_mut().unwrap().model_identifier = "2ball".to_owned(),
        None,
        "CoSimulation modelIdentifier \"2ball\"",
    );
    expect_violation(
        |md| md.fmi_version = "2.0.1".to_owned(),
        None,
        "fmiVersion must be \"2.0\", found \"2.0.1\"",
    );
    expect_violation(
        |md| md.guid = " ".to_owned(),
        None,
        "guid must not be empty",
    );
    expect_violation(
        |md| md.model_name.clear(),
        None,
        "modelName must not be empty",
    );
    expect_violation(
        |md| md.variable_naming_convention = Some("tree".to_owned()),
        None,
        "variableNamingConvention must be \"flat\" or \"structured\"",
    );
    expect_violation(
        |md| md.unit_definitions[1].name = "1".to_owned(),
        None,
        "unit \"1\" is defined twice",
    );
}

#[test]
fn every_violation_is_reported_and_displayed_with_the_variable() {
    let mut md = full_description();
    real_mut(&mut md, 2).start = None;
    md.model_variables[8].initial = Some(Initial::Exact);
    md.guid.clear();
    let err = md.validate().unwrap_err();
    let Error::Rules(violations) = &err else {
        panic!("{err:?}")
    };
    assert_eq!(violations.len(), 3, "{violations:#?}");
    let text = err.to_string();
    assert!(
        text.starts_with("the model description breaks 3 rules of FMI 2.0:"),
        "{text}"
    );
    assert!(
        text.contains("\n  - variable 2 \"h\": a start value is required"),
        "{text}"
    );
    assert!(text.contains("\n  - variable 9 \"active\": "), "{text}");
    assert!(text.contains("\n  - guid must not be empty"), "{text}");
}
