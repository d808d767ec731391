//! The rules of FMI 2.0 that [`ModelDescription::validate`] checks.

use std::collections::{HashMap, HashSet};

use crate::query::InitialRule;
use crate::{
    Causality, DependencyKind, Error, Initial, ModelDescription, RuleViolation, ScalarVariable,
    SimpleTypeKind, Unknown, Variability, VariableKind,
};

/// A valid C identifier: a letter or underscore, then letters, digits or underscores.
/// (modelIdentifier is used as a C function-name prefix and file name, sections 3.3.1, 4.3.1.)
pub fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    match chars.next() {
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn initial_list(initials: &[Initial]) -> String {
    initials
        .iter()
        .map(|i| format!("\"{i}\""))
        .collect::<Vec<_>>()
        .join(" or ")
}

fn index_list(indices: &[u32]) -> String {
    if indices.is_empty() {
        return "none".to_owned();
    }
    indices
        .iter()
        .map(u32::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

struct Checker<'a> {
    md: &'a ModelDescription,
    /// 1-based indices of the continuous states: the variables some `derivative` names.
    states: HashSet<u32>,
    violations: Vec<RuleViolation>,
}

impl<'a> Checker<'a> {
    fn global(&mut self, rule: impl Into<String>) {
        self.violations.push(RuleViolation::global(rule));
    }

    fn var(&mut self, index: u32, v: &ScalarVariable, rule: impl Into<String>) {
        self.violations
            .push(RuleViolation::variable(index, &v.name, rule));
    }

    /// The variable at a 1-based index used in ModelStructure, for naming it in a violation.
    fn structure(&mut self, index: u32, rule: impl Into<String>) {
        match self.md.variable_at(index) {
            Some(v) => self.var(index, v, rule),
            None => self.global(rule),
        }
    }

    fn in_range(&self, index: u32) -> bool {
        index >= 1 && (index as usize) <= self.md.model_variables.len()
    }

    fn check_header(&mut self) {
        let md = self.md;
        if md.fmi_version != "2.0" {
            self.global(format!(
                "fmiVersion must be \"2.0\", found \"{}\" (section 2.2.1)",
                md.fmi_version
            ));
        }
        if md.model_name.trim().is_empty() {
            self.global("modelName must not be empty (section 2.2.1)");
        }
        if md.guid.trim().is_empty() {
            self.global("guid must not be empty (section 2.2.1)");
        }
        if let Some(convention) = &md.variable_naming_convention
            && convention != "flat"
            && convention != "structured"
        {
            self.global(format!(
                "variableNamingConvention must be \"flat\" or \"structured\", found \"{convention}\" \
                 (section 2.2.1)"
            ));
        }
        if md.model_exchange.is_none() && md.co_simulation.is_none() {
            self.global(
                "the description must declare at least one interface, ModelExchange or \
                 CoSimulation (section 2.2.1)",
            );
        }
        let identifiers = [
            (
                "ModelExchange",
                md.model_exchange.as_ref().map(|m| &m.model_identifier),
            ),
            (
                "CoSimulation",
                md.co_simulation.as_ref().map(|c| &c.model_identifier),
            ),
        ];
        for (element, identifier) in identifiers {
            if let Some(identifier) = identifier
                && !is_c_identifier(identifier)
            {
                self.global(format!(
                    "{element} modelIdentifier \"{identifier}\" must be a valid C identifier \
                     (letters, digits, underscore; not starting with a digit), since it prefixes \
                     the C function names and names the shared library (sections 3.3.1, 4.3.1)"
                ));
            }
        }
    }

    fn check_definitions(&mut self) {
        let md = self.md;
        let mut units = HashSet::new();
        for unit in &md.unit_definitions {
            if !units.insert(unit.name.as_str()) {
                self.global(format!(
                    "unit \"{}\" is defined twice in UnitDefinitions (section 2.2.2)",
                    unit.name
                ));
            }
        }
        let mut categories = HashSet::new();
        for category in &md.log_categories {
            if !categories.insert(category.name.as_str()) {
                self.global(format!(
                    "log category \"{}\" is defined twice in LogCategories (section 2.2.4)",
                    category.name
                ));
            }
        }
        let mut types = HashSet::new();
        for simple_type in &md.type_definitions {
            if !types.insert(simple_type.name.as_str()) {
                self.global(format!(
                    "type \"{}\" is defined twice in TypeDefinitions (section 2.2.3)",
                    simple_type.name
                ));
            }
            if md
                .model_variables
                .iter()
                .any(|v| v.name == simple_type.name)
            {
                self.global(format!(
                    "type \"{}\" has the name of a variable; SimpleType names must differ from \
                     all ScalarVariable names (section 2.2.3)",
                    simple_type.name
                ));
            }
            if let SimpleTypeKind::Enumeration(enumeration) = &simple_type.kind {
                let mut values = HashMap::new();
                for item in &enumeration.items {
                    if let Some(first) = values.insert(item.value, item.name.as_str()) {
                        self.global(format!(
                            "type \"{}\": items \"{first}\" and \"{}\" have the same value {}; \
                             item values must be unique in an enumeration (section 2.2.3)",
                            simple_type.name, item.name, item.value
                        ));
                    }
                }
            }
            if let SimpleTypeKind::Real(real) = &simple_type.kind {
                if let Some(rule) =
                    self.unit_problem(real.unit.as_deref(), real.display_unit.as_deref())
                {
                    self.global(format!("type \"{}\": {rule}", simple_type.name));
                }
                if let Some(nominal) = real.nominal
                    && !is_positive(nominal)
                {
                    self.global(format!(
                        "type \"{}\": nominal = {nominal} must be greater than 0 (section 2.2.3)",
                        simple_type.name
                    ));
                }
                if let (Some(min), Some(max)) = (real.min, real.max)
                    && min > max
                {
                    self.global(format!(
                        "type \"{}\": min = {min} is larger than max = {max} (section 2.2.3)",
                        simple_type.name
                    ));
                }
            }
        }
    }

    /// A unit that UnitDefinitions does not define, or a display unit the unit does not have.
    fn unit_problem(&self, unit: Option<&str>, display_unit: Option<&str>) -> Option<String> {
        let unit = unit?;
        let Some(definition) = self.md.unit_definitions.iter().find(|u| u.name == unit) else {
            return Some(format!(
                "unit \"{unit}\" is not defined in UnitDefinitions (section 2.2.2)"
            ));
        };
        let display = display_unit?;
        if definition.display_units.iter().any(|d| d.name == display) {
            None
        } else {
            Some(format!(
                "displayUnit \"{display}\" is not a DisplayUnit of unit \"{unit}\" in \
                 UnitDefinitions (section 2.2.2)"
            ))
        }
    }

    fn check_variables(&mut self) {
        let md = self.md;
        let mut names: HashMap<&str, u32> = HashMap::new();
        let mut independent: Option<u32> = None;
        let states = self.states.clone();
        for (v, index) in md.model_variables.iter().zip(1u32..) {
            if v.name.is_empty() {
                self.var(index, v, "name must not be empty (section 2.2.7)");
            } else if let Some(&first) = names.get(v.name.as_str()) {
                self.var(
                    index,
                    v,
                    format!(
                        "the name is already used by variable {first}; names must be unique \
                         (section 2.2.7)"
                    ),
                );
            } else {
                names.insert(v.name.as_str(), index);
            }

            self.check_combination(index, v);
            self.check_type(index, v, &states);

            if v.causality == Causality::Independent {
                if let Some(first) = independent {
                    self.var(
                        index,
                        v,
                        format!(
                            "only one variable may have causality=\"independent\", variable \
                             {first} already has it (section 2.2.7)"
                        ),
                    );
                } else {
                    independent = Some(index);
                }
                if !matches!(v.kind, VariableKind::Real(_)) {
                    self.var(
                        index,
                        v,
                        "the independent variable must be of type Real (section 2.2.7)",
                    );
                }
            }
        }
    }

    /// Causality x variability, `initial`, and start (section 2.2.7).
    fn check_combination(&mut self, index: u32, v: &ScalarVariable) {
        if v.variability == Variability::Continuous && !matches!(v.kind, VariableKind::Real(_)) {
            self.var(
                index,
                v,
                format!(
                    "a variable of type {} cannot be variability=\"continuous\" (only Real \
                     variables can); use \"discrete\" (section 2.2.7)",
                    v.type_name()
                ),
            );
        }
        let Some(rule) = InitialRule::for_combination(v.causality, v.variability) else {
            self.var(
                index,
                v,
                format!(
                    "causality=\"{}\" with variability=\"{}\" is not allowed by FMI 2.0 \
                     (table in section 2.2.7){}",
                    v.causality,
                    v.variability,
                    combination_hint(v.causality)
                ),
            );
            return;
        };
        if let Some(initial) = v.initial {
            let allowed = rule.allowed();
            if allowed.is_empty() {
                self.var(
                    index,
                    v,
                    format!(
                        "a variable with causality=\"{}\" must not have an initial attribute, \
                         found initial=\"{initial}\" (section 2.2.7)",
                        v.causality
                    ),
                );
            } else if !allowed.contains(&initial) {
                self.var(
                    index,
                    v,
                    format!(
                        "initial=\"{initial}\" is not allowed with causality=\"{}\" and \
                         variability=\"{}\"; allowed: {} (section 2.2.7)",
                        v.causality,
                        v.variability,
                        initial_list(allowed)
                    ),
                );
            }
        }
        let effective = v.initial.or(rule.default_initial());
        let start = v.has_start();
        match (rule, effective) {
            (InitialRule::NoneStartRequired, _) if !start => self.var(
                index,
                v,
                format!(
                    "a start value is required for causality=\"{}\" (section 2.2.7)",
                    v.causality
                ),
            ),
            (InitialRule::NoneStartForbidden, _) if start => self.var(
                index,
                v,
                "the independent variable must not have a start value (section 2.2.7)",
            ),
            (_, Some(initial @ (Initial::Exact | Initial::Approx))) if !start => self.var(
                index,
                v,
                format!(
                    "a start value is required because initial is \"{initial}\"{} (section 2.2.7)",
                    if v.initial.is_none() {
                        " (the default for this causality and variability)"
                    } else {
                        ""
                    }
                ),
            ),
            (_, Some(Initial::Calculated)) if start => self.var(
                index,
                v,
                format!(
                    "a start value is not allowed because initial is \"calculated\"{} (section \
                     2.2.7)",
                    if v.initial.is_none() {
                        " (the default for this causality and variability); set initial=\"approx\" \
                         or \"exact\" to give a start value"
                    } else {
                        ""
                    }
                ),
            ),
            _ => {}
        }
    }

    /// declaredType, units, min/max, derivative, reinit.
    fn check_type(&mut self, index: u32, v: &ScalarVariable, states: &HashSet<u32>) {
        let md = self.md;
        if let Some(declared) = v.declared_type() {
            match md.type_definitions.iter().find(|t| t.name == declared) {
                None => self.var(
                    index,
                    v,
                    format!(
                        "declaredType \"{declared}\" is not defined in TypeDefinitions (section \
                         2.2.3)"
                    ),
                ),
                Some(t) => {
                    let same_kind = matches!(
                        (&t.kind, &v.kind),
                        (SimpleTypeKind::Real(_), VariableKind::Real(_))
                            | (SimpleTypeKind::Integer(_), VariableKind::Integer(_))
                            | (SimpleTypeKind::Boolean, VariableKind::Boolean(_))
                            | (SimpleTypeKind::String, VariableKind::String(_))
                            | (SimpleTypeKind::Enumeration(_), VariableKind::Enumeration(_))
                    );
                    if !same_kind {
                        self.var(
                            index,
                            v,
                            format!(
                                "declaredType \"{declared}\" is a {} type but the variable is \
                                 {} (section 2.2.3)",
                                simple_type_kind_name(&t.kind),
                                v.type_name()
                            ),
                        );
                    }
                }
            }
        }

        let (min, max) = match &v.kind {
            VariableKind::Real(r) => (r.attributes.min, r.attributes.max),
            VariableKind::Integer(i) => (i.min.map(f64::from), i.max.map(f64::from)),
            VariableKind::Enumeration(e) => (e.min.map(f64::from), e.max.map(f64::from)),
            _ => (None, None),
        };
        if let (Some(min), Some(max)) = (min, max)
            && min > max
        {
            self.var(
                index,
                v,
                format!("min = {min} is larger than max = {max} (section 2.2.7)"),
            );
        }

        let VariableKind::Real(real) = &v.kind else {
            return;
        };
        if let Some(nominal) = real.attributes.nominal
            && !is_positive(nominal)
        {
            self.var(
                index,
                v,
                format!("nominal = {nominal} must be greater than 0 (section 2.2.7)"),
            );
        }
        if let Some(rule) = self.unit_problem(md.unit_of(v), md.display_unit_of(v)) {
            self.var(index, v, rule);
        }
        if let Some(state) = real.derivative {
            match md.variable_at(state) {
                None => self.var(
                    index,
                    v,
                    format!(
                        "derivative=\"{state}\" refers to no variable: ModelVariables has {} \
                         (section 2.2.7)",
                        md.model_variables.len()
                    ),
                ),
                Some(_) if state == index => self.var(
                    index,
                    v,
                    "derivative refers to the variable itself (section 2.2.7)",
                ),
                Some(s) if !matches!(s.kind, VariableKind::Real(_)) => self.var(
                    index,
                    v,
                    format!(
                        "derivative=\"{state}\" refers to \"{}\", which is {} and not Real \
                         (section 2.2.7)",
                        s.name,
                        s.type_name()
                    ),
                ),
                Some(s) if s.variability != Variability::Continuous => self.var(
                    index,
                    v,
                    format!(
                        "derivative=\"{state}\" refers to \"{}\", which is not continuous; a \
                         state must have variability=\"continuous\" (section 2.2.7)",
                        s.name
                    ),
                ),
                Some(_) => {}
            }
            if v.variability != Variability::Continuous {
                self.var(
                    index,
                    v,
                    "a state derivative must have variability=\"continuous\" (section 2.2.7)",
                );
            }
        }
        if real.reinit && !states.contains(&index) {
            self.var(
                index,
                v,
                "reinit=\"true\" is only allowed on a continuous-time state, and no variable \
                 declares this one as its derivative (section 2.2.7)",
            );
        }
    }

    /// Indices in range, dependencies in range and on knowns, dependenciesKind lengths.
    fn check_unknowns(&mut self, list: &str, unknowns: &[Unknown], initialization: bool) {
        let mut seen = HashSet::new();
        for (position, unknown) in unknowns.iter().enumerate() {
            let at = format!("ModelStructure/{list} entry {}", position + 1);
            if !self.in_range(unknown.index) {
                self.global(format!(
                    "{at}: index {} refers to no variable; ModelVariables has {} (section 2.2.8)",
                    unknown.index,
                    self.md.model_variables.len()
                ));
                continue;
            }
            if !seen.insert(unknown.index) {
                self.structure(
                    unknown.index,
                    format!("is listed more than once in ModelStructure/{list} (section 2.2.8)"),
                );
            }
            match (&unknown.dependencies, &unknown.dependencies_kind) {
                (None, Some(_)) => self.structure(
                    unknown.index,
                    format!(
                        "in ModelStructure/{list}: dependenciesKind is given without \
                         dependencies (section 2.2.8)"
                    ),
                ),
                (Some(deps), Some(kinds)) if deps.len() != kinds.len() => self.structure(
                    unknown.index,
                    format!(
                        "in ModelStructure/{list}: dependencies has {} entries but \
                         dependenciesKind has {} (section 2.2.8)",
                        deps.len(),
                        kinds.len()
                    ),
                ),
                _ => {}
            }
            if let Some(deps) = &unknown.dependencies
                && deps.windows(2).any(|w| w[0] >= w[1])
            {
                self.structure(
                    unknown.index,
                    format!(
                        "in ModelStructure/{list}: dependencies \"{}\" must be in increasing \
                         order without repetition (section 2.2.8)",
                        deps.iter()
                            .map(u32::to_string)
                            .collect::<Vec<_>>()
                            .join(" ")
                    ),
                );
            }
            if let (Some(deps), Some(kinds)) = (&unknown.dependencies, &unknown.dependencies_kind) {
                self.check_dependency_kinds(list, unknown.index, deps, kinds, initialization);
            }
            for &dependency in unknown.dependencies.iter().flatten() {
                if !self.in_range(dependency) {
                    self.structure(
                        unknown.index,
                        format!(
                            "in ModelStructure/{list}: dependency {dependency} refers to no \
                             variable; ModelVariables has {} (section 2.2.8)",
                            self.md.model_variables.len()
                        ),
                    );
                } else if !self.is_known(dependency, initialization) {
                    let name = self
                        .md
                        .variable_at(dependency)
                        .map_or("", |d| d.name.as_str());
                    let knowns = if initialization {
                        "inputs, the independent variable, and variables with initial=\"exact\""
                    } else {
                        "inputs, continuous states and the independent variable"
                    };
                    self.structure(
                        unknown.index,
                        format!(
                            "in ModelStructure/{list}: depends on variable {dependency} \
                             \"{name}\", which is not a known; dependencies may only name \
                             {knowns} (section 2.2.8)"
                        ),
                    );
                }
            }
        }
    }

    /// dependenciesKind other than "dependent" describes a factor c*v: only for Real unknowns
    /// and knowns; in InitialUnknowns only "dependent" and "constant" (section 2.2.8).
    fn check_dependency_kinds(
        &mut self,
        list: &str,
        index: u32,
        deps: &[u32],
        kinds: &[DependencyKind],
        initialization: bool,
    ) {
        let is_real = |i: u32| {
            self.md
                .variable_at(i)
                .is_some_and(|v| matches!(v.kind, VariableKind::Real(_)))
        };
        for (&dependency, &kind) in deps.iter().zip(kinds) {
            if kind == DependencyKind::Dependent {
                continue;
            }
            if initialization && kind != DependencyKind::Constant {
                self.structure(
                    index,
                    format!(
                        "in ModelStructure/{list}: dependenciesKind \"{kind}\" (on variable \
                         {dependency}) is not allowed in InitialUnknowns, only \"dependent\" or \
                         \"constant\" (section 2.2.8)"
                    ),
                );
            } else if self.in_range(dependency) && !(is_real(index) && is_real(dependency)) {
                self.structure(
                    index,
                    format!(
                        "in ModelStructure/{list}: dependenciesKind \"{kind}\" (on variable \
                         {dependency}) is only allowed between Real variables (section 2.2.8)"
                    ),
                );
            }
        }
    }

    /// Whether the variable at `index` may appear in a `dependencies` list (section 2.2.8).
    fn is_known(&self, index: u32, initialization: bool) -> bool {
        let Some(v) = self.md.variable_at(index) else {
            return false;
        };
        if matches!(v.causality, Causality::Input | Causality::Independent) {
            return true;
        }
        if initialization {
            v.effective_initial() == Some(Initial::Exact)
                && v.causality != Causality::CalculatedParameter
        } else {
            self.states.contains(&index)
        }
    }

    fn check_structure(&mut self) {
        let md = self.md;
        let structure = &md.model_structure;
        self.check_unknowns("Outputs", &structure.outputs, false);
        self.check_unknowns("Derivatives", &structure.derivatives, false);
        self.check_unknowns("InitialUnknowns", &structure.initial_unknowns, true);

        // Outputs: exactly the causality="output" variables, in the order of ModelVariables.
        let expected: Vec<u32> = md
            .variables_with_causality(Causality::Output)
            .map(|(i, _)| i)
            .collect();
        let listed: Vec<u32> = structure.outputs.iter().map(|u| u.index).collect();
        if listed != expected {
            for &i in missing_from(&expected, &listed) {
                self.structure(
                    i,
                    "has causality=\"output\" but is not listed in ModelStructure/Outputs \
                     (section 2.2.8)",
                );
            }
            for &i in missing_from(&listed, &expected) {
                if self.in_range(i) {
                    self.structure(
                        i,
                        "is listed in ModelStructure/Outputs but does not have \
                         causality=\"output\" (section 2.2.8)",
                    );
                }
            }
            if sorted_same(&listed, &expected) {
                self.global(format!(
                    "ModelStructure/Outputs must list the outputs in the order of \
                     ModelVariables ({}), found {} (section 2.2.8)",
                    index_list(&expected),
                    index_list(&listed)
                ));
            }
        }

        // Derivatives: exactly the variables with a `derivative` attribute (any order: the
        // order defines the state vector).
        let derivatives: Vec<u32> = md
            .model_variables
            .iter()
            .zip(1u32..)
            .filter(|(v, _)| v.derivative_of().is_some())
            .map(|(_, i)| i)
            .collect();
        let listed: Vec<u32> = structure.derivatives.iter().map(|u| u.index).collect();
        // "Exactly all state derivatives of a ModelExchange FMU must be in this list. A
        // CoSimulation FMU need not expose its state derivatives." (schema, section 2.2.8)
        let exhaustive = md.model_exchange.is_some();
        for &i in missing_from(&derivatives, &listed).filter(|_| exhaustive) {
            self.structure(
                i,
                "has a derivative attribute but is not listed in ModelStructure/Derivatives \
                 (section 2.2.8)",
            );
        }
        for &i in missing_from(&listed, &derivatives) {
            if self.in_range(i) {
                self.structure(
                    i,
                    "is listed in ModelStructure/Derivatives but has no derivative attribute \
                     naming its state (section 2.2.8)",
                );
            }
        }

        // InitialUnknowns: outputs with initial approx/calculated, calculated parameters, and
        // the states and derivatives with initial approx/calculated; in index order.
        let mut expected: Vec<u32> = Vec::new();
        let states = &self.states;
        for (v, i) in md.model_variables.iter().zip(1u32..) {
            let approx_or_calculated = matches!(
                v.effective_initial(),
                Some(Initial::Approx | Initial::Calculated)
            );
            let is_state_or_derivative = states.contains(&i) || v.derivative_of().is_some();
            if (v.causality == Causality::Output && approx_or_calculated)
                || v.causality == Causality::CalculatedParameter
                || (is_state_or_derivative && approx_or_calculated)
            {
                expected.push(i);
            }
        }
        let listed: Vec<u32> = structure.initial_unknowns.iter().map(|u| u.index).collect();
        if listed != expected {
            for &i in missing_from(&expected, &listed) {
                self.structure(
                    i,
                    "must be listed in ModelStructure/InitialUnknowns: it is an output with \
                     initial approx or calculated, a calculated parameter, or a state or state \
                     derivative with initial approx or calculated (section 2.2.8)",
                );
            }
            for &i in missing_from(&listed, &expected) {
                if self.in_range(i) {
                    self.structure(
                        i,
                        "is listed in ModelStructure/InitialUnknowns but is none of: an output \
                         with initial approx or calculated, a calculated parameter, a state or \
                         state derivative with initial approx or calculated (section 2.2.8)",
                    );
                }
            }
            if sorted_same(&listed, &expected) {
                self.global(format!(
                    "ModelStructure/InitialUnknowns must be ordered by variable index ({}), \
                     found {} (section 2.2.8)",
                    index_list(&expected),
                    index_list(&listed)
                ));
            }
        }
    }
}

/// Strictly greater than zero (false for NaN).
fn is_positive(x: f64) -> bool {
    x > 0.0
}

fn simple_type_kind_name(kind: &SimpleTypeKind) -> &'static str {
    match kind {
        SimpleTypeKind::Real(_) => "Real",
        SimpleTypeKind::Integer(_) => "Integer",
        SimpleTypeKind::Boolean => "Boolean",
        SimpleTypeKind::String => "String",
        SimpleTypeKind::Enumeration(_) => "Enumeration",
    }
}

/// The items of `items` that are not in `other`, in the order of `items`.
fn missing_from<'l>(items: &'l [u32], other: &[u32]) -> impl Iterator<Item = &'l u32> {
    let other: HashSet<u32> = other.iter().copied().collect();
    items.iter().filter(move |i| !other.contains(i))
}

/// Same elements (as multisets), different order.
fn sorted_same(a: &[u32], b: &[u32]) -> bool {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_unstable();
    b.sort_unstable();
    a == b
}

fn combination_hint(causality: Causality) -> &'static str {
    match causality {
        Causality::Parameter | Causality::CalculatedParameter => {
            "; a parameter must be \"fixed\" or \"tunable\""
        }
        Causality::Input => "; an input must be \"discrete\" or \"continuous\"",
        Causality::Output | Causality::Local => {
            "; use \"constant\", \"discrete\" or \"continuous\" (locals may also be \"fixed\" or \
             \"tunable\")"
        }
        Causality::Independent => "; the independent variable must be \"continuous\"",
    }
}

impl ModelDescription {
    /// Checks the rules of FMI 2.0 (sections 2.2.1 to 2.2.8) and returns every violation found,
    /// each naming the variable (1-based index and name) where there is one.
    ///
    /// Checked: fmiVersion, guid, modelName, at least one interface, modelIdentifier a C
    /// identifier; unique variable names; the causality x variability table; allowed and
    /// default `initial`; start required (initial exact/approx, inputs, parameters) or
    /// forbidden (initial calculated, independent); only Real may be continuous; at most one
    /// independent variable; `derivative` names an existing continuous Real variable;
    /// declaredType, unit and displayUnit defined; min <= max; ModelStructure Outputs,
    /// Derivatives and InitialUnknowns listing exactly the variables the standard requires,
    /// with indices and dependencies in range and dependenciesKind of the same length.
    pub fn validate(&self) -> Result<(), Error> {
        let violations = self.rule_violations();
        if violations.is_empty() {
            Ok(())
        } else {
            Err(Error::Rules(violations))
        }
    }

    /// Every broken rule (empty when the description is valid). See [`ModelDescription::validate`].
    pub fn rule_violations(&self) -> Vec<RuleViolation> {
        let mut checker = Checker {
            md: self,
            states: self
                .model_variables
                .iter()
                .filter_map(ScalarVariable::derivative_of)
                .collect(),
            violations: Vec::new(),
        };
        checker.check_header();
        checker.check_definitions();
        checker.check_variables();
        checker.check_structure();
        checker.violations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_identifiers() {
        for ok in ["BouncingBall", "_x1", "a", "Mass_Spring_Damper2"] {
            assert!(is_c_identifier(ok), "{ok}");
        }
        for bad in ["", "1ball", "mass-spring", "a b", "Ü", "x.y"] {
            assert!(!is_c_identifier(bad), "{bad}");
        }
    }
}
