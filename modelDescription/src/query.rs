//! Look-ups used by the runner and the packager.

use crate::{
    Causality, Initial, ModelDescription, ScalarVariable, SimpleTypeKind, Variability, VariableKind,
};

/// What FMI 2.0 section 2.2.7 allows for `initial` in one causality x variability combination
/// (the letters A..E of the standard's table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialRule {
    /// A: only `exact` (parameters, constants); the default is exact.
    Exact,
    /// B: `calculated` (the default) or `approx` (calculated parameters, fixed/tunable locals).
    CalculatedOrApprox,
    /// C: `calculated` (the default), `exact` or `approx` (discrete/continuous outputs and locals).
    Any,
    /// D: no `initial` attribute; a start value is required (inputs).
    NoneStartRequired,
    /// E: no `initial` attribute; a start value is forbidden (the independent variable).
    NoneStartForbidden,
}

impl InitialRule {
    /// The rule for a combination, or `None` if FMI 2.0 does not allow the combination at all
    /// (section 2.2.7, table of causality x variability).
    pub fn for_combination(causality: Causality, variability: Variability) -> Option<Self> {
        use Causality as C;
        use Variability as V;
        match (causality, variability) {
            (C::Parameter, V::Fixed | V::Tunable) => Some(InitialRule::Exact),
            (C::CalculatedParameter, V::Fixed | V::Tunable) => {
                Some(InitialRule::CalculatedOrApprox)
            }
            (C::Input, V::Discrete | V::Continuous) => Some(InitialRule::NoneStartRequired),
            (C::Output | C::Local, V::Constant) => Some(InitialRule::Exact),
            (C::Output | C::Local, V::Discrete | V::Continuous) => Some(InitialRule::Any),
            (C::Local, V::Fixed | V::Tunable) => Some(InitialRule::CalculatedOrApprox),
            (C::Independent, V::Continuous) => Some(InitialRule::NoneStartForbidden),
            _ => None,
        }
    }

    /// The values `initial` may take (empty: the attribute must be absent).
    pub fn allowed(self) -> &'static [Initial] {
        match self {
            InitialRule::Exact => &[Initial::Exact],
            InitialRule::CalculatedOrApprox => &[Initial::Calculated, Initial::Approx],
            InitialRule::Any => &[Initial::Calculated, Initial::Exact, Initial::Approx],
            InitialRule::NoneStartRequired | InitialRule::NoneStartForbidden => &[],
        }
    }

    /// The value `initial` takes when the attribute is absent.
    pub fn default_initial(self) -> Option<Initial> {
        match self {
            InitialRule::Exact => Some(Initial::Exact),
            InitialRule::CalculatedOrApprox | InitialRule::Any => Some(Initial::Calculated),
            InitialRule::NoneStartRequired | InitialRule::NoneStartForbidden => None,
        }
    }
}

/// The `initial` in force: `declared` if given, else the standard's default for the causality
/// and variability (FMI 2.0 section 2.2.7). `None` for inputs, the independent variable, and
/// combinations the standard does not allow. The one copy of the table's defaults, for a parsed
/// modelDescription ([`ScalarVariable::effective_initial`]) and for an exporter's declarations.
pub fn effective_initial(
    declared: Option<Initial>,
    causality: Causality,
    variability: Variability,
) -> Option<Initial> {
    declared.or_else(|| {
        InitialRule::for_combination(causality, variability).and_then(InitialRule::default_initial)
    })
}

impl ScalarVariable {
    /// The type element's name: "Real", "Integer", "Boolean", "String" or "Enumeration".
    pub fn type_name(&self) -> &'static str {
        match &self.kind {
            VariableKind::Real(_) => "Real",
            VariableKind::Integer(_) => "Integer",
            VariableKind::Boolean(_) => "Boolean",
            VariableKind::String(_) => "String",
            VariableKind::Enumeration(_) => "Enumeration",
        }
    }

    /// The `initial` in force: the attribute if given, else the standard's default for the
    /// variable's causality and variability (section 2.2.7). `None` for inputs, the independent
    /// variable, and combinations the standard does not allow.
    pub fn effective_initial(&self) -> Option<Initial> {
        effective_initial(self.initial, self.causality, self.variability)
    }

    /// Whether the variable has a start value.
    pub fn has_start(&self) -> bool {
        match &self.kind {
            VariableKind::Real(r) => r.start.is_some(),
            VariableKind::Integer(i) => i.start.is_some(),
            VariableKind::Boolean(b) => b.start.is_some(),
            VariableKind::String(s) => s.start.is_some(),
            VariableKind::Enumeration(e) => e.start.is_some(),
        }
    }

    /// The `declaredType` attribute of the type element, if any.
    pub fn declared_type(&self) -> Option<&str> {
        match &self.kind {
            VariableKind::Real(r) => r.declared_type.as_deref(),
            VariableKind::Integer(i) => i.declared_type.as_deref(),
            VariableKind::Boolean(b) => b.declared_type.as_deref(),
            VariableKind::String(s) => s.declared_type.as_deref(),
            VariableKind::Enumeration(e) => Some(e.declared_type.as_str()),
        }
    }

    /// The start value of a Real variable.
    pub fn real_start(&self) -> Option<f64> {
        match &self.kind {
            VariableKind::Real(r) => r.start,
            _ => None,
        }
    }

    /// For a Real state derivative: the 1-based index of its state (`derivative` attribute).
    pub fn derivative_of(&self) -> Option<u32> {
        match &self.kind {
            VariableKind::Real(r) => r.derivative,
            _ => None,
        }
    }
}

impl ModelDescription {
    /// The variable called `name`, with its 1-based index in ModelVariables.
    pub fn variable_by_name(&self, name: &str) -> Option<(u32, &ScalarVariable)> {
        self.model_variables
            .iter()
            .enumerate()
            .find(|(_, v)| v.name == name)
            .and_then(|(i, v)| Some((u32::try_from(i + 1).ok()?, v)))
    }

    /// The variable at 1-based `index` (as used by `derivative` and ModelStructure).
    pub fn variable_at(&self, index: u32) -> Option<&ScalarVariable> {
        let i = usize::try_from(index).ok()?.checked_sub(1)?;
        self.model_variables.get(i)
    }

    /// The unit of a variable: its own `unit`, or else the `unit` of its declaredType.
    /// Only Real variables have units.
    pub fn unit_of<'a>(&'a self, variable: &'a ScalarVariable) -> Option<&'a str> {
        let VariableKind::Real(real) = &variable.kind else {
            return None;
        };
        if let Some(unit) = real.attributes.unit.as_deref() {
            return Some(unit);
        }
        let declared = real.declared_type.as_deref()?;
        self.type_definitions
            .iter()
            .find(|t| t.name == declared)
            .and_then(|t| match &t.kind {
                SimpleTypeKind::Real(r) => r.unit.as_deref(),
                _ => None,
            })
    }

    /// The display unit of a Real variable: its own `displayUnit`, or its declaredType's.
    pub fn display_unit_of<'a>(&'a self, variable: &'a ScalarVariable) -> Option<&'a str> {
        let VariableKind::Real(real) = &variable.kind else {
            return None;
        };
        if let Some(unit) = real.attributes.display_unit.as_deref() {
            return Some(unit);
        }
        let declared = real.declared_type.as_deref()?;
        self.type_definitions
            .iter()
            .find(|t| t.name == declared)
            .and_then(|t| match &t.kind {
                SimpleTypeKind::Real(r) => r.display_unit.as_deref(),
                _ => None,
            })
    }

    /// 1-based indices of the continuous states, in the order of ModelStructure/Derivatives
    /// (which is the order of `fmi2GetContinuousStates`, section 2.2.8). A derivative whose
    /// `derivative` attribute is missing is skipped.
    pub fn continuous_states(&self) -> Vec<u32> {
        self.model_structure
            .derivatives
            .iter()
            .filter_map(|unknown| self.variable_at(unknown.index)?.derivative_of())
            .collect()
    }

    /// 1-based indices of the state derivatives, in the order of ModelStructure/Derivatives.
    pub fn state_derivatives(&self) -> Vec<u32> {
        self.model_structure
            .derivatives
            .iter()
            .map(|unknown| unknown.index)
            .collect()
    }

    /// The variables with causality `causality`, with their 1-based indices.
    pub fn variables_with_causality(
        &self,
        causality: Causality,
    ) -> impl Iterator<Item = (u32, &ScalarVariable)> {
        self.model_variables
            .iter()
            .zip(1u32..)
            .filter(move |(v, _)| v.causality == causality)
            .map(|(v, i)| (i, v))
    }
}
