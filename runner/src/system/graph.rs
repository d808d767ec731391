//! Resolving a scenario against the FMUs: names to value references (once, before the run),
//! type and causality checks, and the ordering of connections by direct feedthrough.
//!
//! Direct feedthrough comes from ModelStructure/Outputs (FMI 2.0 section 2.2.8): an output
//! depends on the knowns listed in its `dependencies`, or on all of them when the attribute is
//! absent. A connection `a.y -> b.u` must be propagated after every connection into an input of
//! `a` that `a.y` depends on; a cycle of such dependencies is an algebraic loop, which the
//! runner refuses, naming its variables.

use std::collections::HashMap;
use std::path::PathBuf;

use model_description::{
    Causality, Initial, ModelDescription, ScalarVariable, SimpleTypeKind, Variability, VariableKind,
};

use super::ScenarioError;
use super::inputs::InputSignal;
use super::scenario::{
    AnimationSpec, LinkMap, OutputFiles, Scenario, Value, glob_match, split_connection,
    split_qualified,
};
use crate::importer::{BooleanRef, Fmu, IntegerRef, Interface, RealRef, StringRef};
use crate::record::{Animation, Signal};

/// A typed value reference that can be read as and written from an f64.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Port {
    Real(RealRef),
    Integer(IntegerRef),
    Boolean(BooleanRef),
}

/// A parameter or start value to set before initialisation.
#[derive(Debug, Clone, PartialEq)]
pub enum Setting {
    Real(RealRef, f64),
    Integer(IntegerRef, i32),
    Boolean(BooleanRef, bool),
    String(StringRef, String),
}

impl Setting {
    /// The variable it sets (type and value reference).
    pub fn target(&self) -> (&'static str, u32) {
        match self {
            Setting::Real(r, _) => ("Real", r.0),
            Setting::Integer(r, _) => ("Integer", r.0),
            Setting::Boolean(r, _) => ("Boolean", r.0),
            Setting::String(r, _) => ("String", r.0),
        }
    }
}

/// One instance of the system, its FMU opened.
pub struct UnitSpec {
    pub name: String,
    pub fmu: Fmu,
    pub interface: Interface,
    pub n_states: usize,
    pub n_indicators: usize,
    /// Parameters and start values, with the text that named them (for messages).
    pub settings: Vec<(Setting, String)>,
    /// In a host process of its own ([`crate::host`]).
    pub isolate: bool,
}

/// A resolved connection `from_unit.from -> to_unit.to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    pub from_unit: usize,
    pub from: Port,
    pub to_unit: usize,
    pub to: Port,
    pub text: String,
    /// A unit conversion or transformation on the way (SSP), else the value as it is.
    pub map: Option<LinkMap>,
}

/// A resolved external input.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalInput {
    pub unit: usize,
    pub port: Port,
    pub signal: InputSignal,
    pub text: String,
}

/// A scenario resolved against its FMUs, ready to run.
pub struct Resolved {
    pub origin: String,
    pub units: Vec<UnitSpec>,
    /// In propagation order (every link after those its source depends on).
    pub links: Vec<Link>,
    pub inputs: Vec<ExternalInput>,
    pub signals: Vec<Signal>,
    /// Per signal: the unit and the port to read.
    pub recorded: Vec<(usize, Port)>,
    /// The Gauss-Seidel order of the units.
    pub step_order: Vec<usize>,
    /// No connected output depends directly (ModelStructure) on an input that is set at a
    /// communication point, a connection's target or an external input: every source can be
    /// read before any target is set, as the parallel Jacobi master does (master/jacobi.rs).
    pub exchange_independent: bool,
    pub interface: Interface,
    pub animations: Vec<Animation>,
    pub output: OutputFiles,
}

impl std::fmt::Debug for Resolved {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Resolved")
            .field("origin", &self.origin)
            .field(
                "units",
                &self.units.iter().map(|u| &u.name).collect::<Vec<_>>(),
            )
            .field("links", &self.links)
            .field("signals", &self.signals.len())
            .finish()
    }
}

struct Lookup<'a> {
    origin: &'a str,
    names: Vec<&'a str>,
    mds: Vec<&'a ModelDescription>,
    files: Vec<&'a PathBuf>,
}

impl<'a> Lookup<'a> {
    fn err(&self, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin.to_string(),
            message,
        }
    }

    fn unit(&self, name: &str, context: &str) -> Result<usize, ScenarioError> {
        self.names.iter().position(|n| *n == name).ok_or_else(|| {
            self.err(format!(
                "{context}: unknown instance '{name}' (instances: {})",
                self.names.join(", ")
            ))
        })
    }

    /// `instance.variable` to (unit, 1-based index, variable).
    fn variable(
        &self,
        qualified: &str,
        context: &str,
    ) -> Result<(usize, u32, &'a ScalarVariable), ScenarioError> {
        let (instance, variable) = split_qualified(qualified).ok_or_else(|| {
            self.err(format!(
                "{context}: '{qualified}' is not of the form instance.variable"
            ))
        })?;
        let unit = self.unit(instance, context)?;
        self.variable_of(unit, variable, context)
            .map(|(i, v)| (unit, i, v))
    }

    fn variable_of(
        &self,
        unit: usize,
        variable: &str,
        context: &str,
    ) -> Result<(u32, &'a ScalarVariable), ScenarioError> {
        self.mds[unit].variable_by_name(variable).ok_or_else(|| {
            self.err(format!(
                "{context}: instance '{}' ({}) has no variable '{variable}'",
                self.names[unit],
                self.files[unit].display()
            ))
        })
    }
}

/// The port of a variable, or why it cannot be one.
pub fn port_of(variable: &ScalarVariable) -> Option<Port> {
    let vr = variable.value_reference;
    match variable.kind {
        VariableKind::Real(_) => Some(Port::Real(RealRef(vr))),
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => {
            Some(Port::Integer(IntegerRef(vr)))
        }
        VariableKind::Boolean(_) => Some(Port::Boolean(BooleanRef(vr))),
        VariableKind::String(_) => None,
    }
}

/// Type family for connection checks: Enumeration connects like Integer.
fn family(variable: &ScalarVariable) -> &'static str {
    match variable.kind {
        VariableKind::Real(_) => "Real",
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => "Integer",
        VariableKind::Boolean(_) => "Boolean",
        VariableKind::String(_) => "String",
    }
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

/// Resolves a scenario: opens the FMUs, resolves every name, checks types and causalities,
/// orders the connections. `interface_override` forces the interface of every instance. One
/// function per section: instances, settings, connections and inputs, order, what to record,
/// animations.
pub fn resolve(
    scenario: &Scenario,
    interface_override: Option<Interface>,
) -> Result<Resolved, ScenarioError> {
    let origin = scenario.origin();
    if scenario.instances.is_empty() {
        return Err(ScenarioError::Invalid {
            origin,
            message: "no [[instance]]: nothing to simulate".into(),
        });
    }
    let (fmus, interfaces, interface) = open_instances(scenario, interface_override, &origin)?;
    let files: Vec<&PathBuf> = scenario.instances.iter().map(|s| &s.fmu).collect();
    let lookup = Lookup {
        origin: &origin,
        names: scenario.instances.iter().map(|s| s.name.as_str()).collect(),
        mds: fmus.iter().map(|f| f.model_description()).collect(),
        files,
    };
    let all_settings = settings(scenario, &lookup)?;
    let (links, link_vars, inputs, input_vars) = connections(scenario, &lookup)?;
    let exchange_independent = exchange_independent(&lookup, &links, &link_vars, &input_vars);
    let (links, step_order) = order(scenario, &lookup, links, &link_vars)?;
    let (signals, recorded) = to_record(scenario, &lookup)?;
    let animations = animations(scenario, &lookup)?;

    let mut units = Vec::new();
    for (((spec, fmu), settings), interface) in scenario
        .instances
        .iter()
        .zip(fmus)
        .zip(all_settings)
        .zip(interfaces)
    {
        let md = fmu.model_description();
        let (n_states, n_indicators) = match interface {
            Interface::ModelExchange => (
                md.model_structure.derivatives.len(),
                md.number_of_event_indicators as usize,
            ),
            Interface::CoSimulation => (0, 0),
        };
        units.push(UnitSpec {
            name: spec.name.clone(),
            fmu,
            interface,
            n_states,
            n_indicators,
            settings,
            isolate: spec.isolate.or(scenario.isolate).unwrap_or(false),
        });
    }

    Ok(Resolved {
        origin,
        units,
        links,
        inputs,
        signals,
        recorded,
        step_order,
        exchange_independent,
        interface,
        animations,
        output: scenario.output.clone(),
    })
}

/// Instances: unique names, FMUs opened (each archive once), interfaces chosen and checked.
fn open_instances(
    scenario: &Scenario,
    interface_override: Option<Interface>,
    origin: &str,
) -> Result<(Vec<Fmu>, Vec<Interface>, Interface), ScenarioError> {
    let invalid = |message: String| ScenarioError::Invalid {
        origin: origin.to_string(),
        message,
    };
    let mut fmus = Vec::new();
    let mut opened: HashMap<PathBuf, Fmu> = HashMap::new();
    let mut interfaces = Vec::new();
    for (i, spec) in scenario.instances.iter().enumerate() {
        if spec.name.is_empty() || spec.name.contains('.') || spec.name.contains("->") {
            return Err(invalid(format!(
                "instance name '{}' must be non-empty and contain no '.'",
                spec.name
            )));
        }
        if scenario.instances[..i].iter().any(|s| s.name == spec.name) {
            return Err(invalid(format!(
                "instance '{}' is declared twice",
                spec.name
            )));
        }
        // One archive opened once, however many instances use it.
        let key = std::fs::canonicalize(&spec.fmu).unwrap_or_else(|_| spec.fmu.clone());
        let fmu = match opened.get(&key) {
            Some(fmu) => Fmu::clone(fmu),
            None => {
                let fmu = Fmu::open(&spec.fmu).map_err(|error| ScenarioError::Load {
                    origin: origin.to_string(),
                    instance: spec.name.clone(),
                    error: Box::new(error),
                })?;
                opened.insert(key, fmu.clone());
                fmu
            }
        };
        let md = fmu.model_description();
        let wanted = match interface_override {
            Some(i) => Some(i),
            None => Scenario::interface_of(spec).map_err(&invalid)?,
        };
        let interface = match wanted {
            Some(i) => i,
            None if md.model_exchange.is_some() => Interface::ModelExchange,
            None => Interface::CoSimulation,
        };
        let provided = match interface {
            Interface::ModelExchange => md.model_exchange.is_some(),
            Interface::CoSimulation => md.co_simulation.is_some(),
        };
        if !provided {
            return Err(invalid(format!(
                "instance '{}': {} does not provide the {interface} interface",
                spec.name,
                spec.fmu.display()
            )));
        }
        interfaces.push(interface);
        fmus.push(fmu);
    }
    // A mixed system (ModelExchange and CoSimulation instances) is co-simulated: its
    // ModelExchange instances form one unit between communication points (master/mixed.rs).
    let interface = if interfaces.iter().all(|i| *i == interfaces[0]) {
        interfaces[0]
    } else {
        Interface::CoSimulation
    };

    Ok((fmus, interfaces, interface))
}

/// Parameters and start values, per instance, with the qualified name they were given as.
fn settings(
    scenario: &Scenario,
    lookup: &Lookup,
) -> Result<Vec<Vec<(Setting, String)>>, ScenarioError> {
    let mut all_settings = Vec::new();
    for (u, spec) in scenario.instances.iter().enumerate() {
        let mut settings = Vec::new();
        for (table, values, parameters) in [
            ("parameters", &spec.parameters, true),
            ("start", &spec.start, false),
        ] {
            for (name, value) in values {
                let context = format!("instance '{}', {table} {name} = {value}", spec.name);
                let (_, var) = lookup.variable_of(u, name, &context)?;
                let setting = setting_for(lookup.mds[u], var, value, parameters)
                    .map_err(|m| lookup.err(format!("{context}: {m}")))?;
                settings.push((setting, format!("{}.{name}", spec.name)));
            }
        }
        all_settings.push(settings);
    }

    Ok(all_settings)
}

/// Connections and external inputs: types and causalities checked, one driver per input.
/// Returns the links, their (from, to) variable indices and the inputs.
#[allow(clippy::type_complexity)]
/// The links with their ends' variable indices, the external inputs with theirs.
type Connections = (
    Vec<Link>,
    Vec<(u32, u32)>,
    Vec<ExternalInput>,
    Vec<(usize, u32)>,
);

fn connections(scenario: &Scenario, lookup: &Lookup) -> Result<Connections, ScenarioError> {
    let mut driven: HashMap<(usize, u32, &'static str), String> = HashMap::new();
    let mut links = Vec::new();
    let mut link_vars: Vec<(u32, u32)> = Vec::new(); // (from index1, to index1)
    if let Some(k) = scenario
        .connection_maps
        .keys()
        .find(|&&k| k >= scenario.connections.len())
    {
        return Err(lookup.err(format!(
            "a connection map is given for connection {k}, but there are only {}",
            scenario.connections.len()
        )));
    }
    for (k, text) in scenario.connections.iter().enumerate() {
        let context = format!("connection '{text}'");
        let (from, to) = split_connection(text).ok_or_else(|| {
            lookup.err(format!(
                "{context}: expected 'instance.output -> instance.input'"
            ))
        })?;
        let (fu, fi, fv) = lookup.variable(from, &context)?;
        let (tu, ti, tv) = lookup.variable(to, &context)?;
        if fv.causality != Causality::Output {
            return Err(lookup.err(format!(
                "{context}: {from} is not an output (causality {})",
                causality_name(fv.causality)
            )));
        }
        if tv.causality != Causality::Input {
            return Err(lookup.err(format!(
                "{context}: {to} is not an input (causality {}); only inputs can be connected to",
                causality_name(tv.causality)
            )));
        }
        if family(fv) != family(tv) {
            return Err(lookup.err(format!(
                "{context}: the types differ: {from} is {}, {to} is {}",
                fv.type_name(),
                tv.type_name()
            )));
        }
        let (Some(fp), Some(tp)) = (port_of(fv), port_of(tv)) else {
            return Err(lookup.err(format!("{context}: String connections are not supported")));
        };
        let key = (tu, tv.value_reference, family(tv));
        if let Some(previous) = driven.insert(key, context.clone()) {
            return Err(lookup.err(format!(
                "input {to} is connected twice: by {previous} and by {context}"
            )));
        }
        let map = scenario.connection_maps.get(&k).cloned();
        if let Some(map) = &map
            && map.family() != family(tv)
        {
            return Err(lookup.err(format!(
                "{context}: a {} transformation cannot map {} values",
                map.family(),
                tv.type_name()
            )));
        }
        links.push(Link {
            from_unit: fu,
            from: fp,
            to_unit: tu,
            to: tp,
            text: format!("{from} -> {to}"),
            map,
        });
        link_vars.push((fi, ti));
    }
    let mut inputs = Vec::new();
    let mut input_vars = Vec::new();
    for spec in &scenario.inputs {
        let context = format!("input to '{}'", spec.to);
        let (u, index, var) = lookup.variable(&spec.to, &context)?;
        if var.causality != Causality::Input {
            return Err(lookup.err(format!(
                "{context}: {} is not an input (causality {})",
                spec.to,
                causality_name(var.causality)
            )));
        }
        let Some(port) = port_of(var) else {
            return Err(lookup.err(format!(
                "{context}: String inputs cannot be driven by a signal"
            )));
        };
        let key = (u, var.value_reference, family(var));
        if let Some(previous) = driven.insert(key, context.clone()) {
            return Err(lookup.err(format!(
                "input {} is connected twice: by {previous} and by {context}",
                spec.to
            )));
        }
        let signal = InputSignal::from_spec(&spec.signal, &var.name)?;
        // Integer and Boolean inputs are discrete: a table is held, not interpolated.
        let signal = match port {
            Port::Real(_) => signal,
            Port::Integer(_) | Port::Boolean(_) => signal.held(),
        };
        inputs.push(ExternalInput {
            unit: u,
            port,
            signal,
            text: spec.to.clone(),
        });
        input_vars.push((u, index));
    }

    Ok((links, link_vars, inputs, input_vars))
}

/// See [`Resolved::exchange_independent`]: `link_vars` and `input_vars` are the variables'
/// 1-based indices (as ModelStructure names them) of the links' ends and the driven inputs.
fn exchange_independent(
    lookup: &Lookup,
    links: &[Link],
    link_vars: &[(u32, u32)],
    input_vars: &[(usize, u32)],
) -> bool {
    let driven = links
        .iter()
        .zip(link_vars)
        .map(|(l, &(_, to))| (l.to_unit, to))
        .chain(input_vars.iter().copied());
    let driven: Vec<(usize, u32)> = driven.collect();
    links.iter().zip(link_vars).all(|(l, &(from, _))| {
        driven
            .iter()
            .all(|&(u, input)| u != l.from_unit || !depends_on(lookup.mds[u], from, input))
    })
}

/// The connections ordered by direct feedthrough (an algebraic loop refused), and the order in
/// which the units step.
fn order(
    scenario: &Scenario,
    lookup: &Lookup,
    links: Vec<Link>,
    link_vars: &[(u32, u32)],
) -> Result<(Vec<Link>, Vec<usize>), ScenarioError> {
    let order = order_links(&links, link_vars, &lookup.mds).map_err(|cycle| {
        let names: Vec<String> = cycle.iter().map(|&l| links[l].text.clone()).collect();
        lookup.err(format!(
            "algebraic loop: {} (each output depends directly on the input connected before it, \
             per ModelStructure/Outputs); break it with a unit without direct feedthrough",
            names.join(" => ")
        ))
    })?;
    // A unit has direct feedthrough when one of its connected outputs depends on one of its
    // connected inputs.
    let feedthrough: Vec<bool> = (0..scenario.instances.len())
        .map(|u| {
            links.iter().zip(link_vars).any(|(out, (out_var, _))| {
                out.from_unit == u
                    && links.iter().zip(link_vars).any(|(inp, (_, in_var))| {
                        inp.to_unit == u && depends_on(lookup.mds[u], *out_var, *in_var)
                    })
            })
        })
        .collect();
    let links: Vec<Link> = order.iter().map(|&i| links[i].clone()).collect();
    let step_order = gauss_seidel_order(scenario.instances.len(), &links, &feedthrough);

    Ok((links, step_order))
}

/// What to record: the signals and the port each is read from.
#[allow(clippy::type_complexity)]
fn to_record(
    scenario: &Scenario,
    lookup: &Lookup,
) -> Result<(Vec<Signal>, Vec<(usize, Port)>), ScenarioError> {
    let mut signals = Vec::new();
    let mut recorded = Vec::new();
    // Every name asked for is recorded, aliases (names sharing a value reference, as
    // OpenModelica exports them) too; the run reads each value reference once.
    let mut named: std::collections::HashSet<(usize, String)> = Default::default();
    let mut push = |u: usize, var: &ScalarVariable| {
        if let Some(port) = port_of(var)
            && named.insert((u, var.name.clone()))
        {
            recorded.push((u, port));
            signals.push(Signal {
                instance: lookup.names[u].to_string(),
                variable: var.name.clone(),
                unit: lookup.mds[u].unit_of(var).map(str::to_string),
                description: var.description.clone(),
            });
        }
    };
    match &scenario.record {
        None => {
            for u in 0..lookup.names.len() {
                for var in &lookup.mds[u].model_variables {
                    if var.causality == Causality::Output {
                        push(u, var);
                    }
                }
            }
        }
        Some(patterns) => {
            for pattern in patterns {
                let mut matched = false;
                for u in 0..lookup.names.len() {
                    for var in &lookup.mds[u].model_variables {
                        let name = format!("{}.{}", lookup.names[u], var.name);
                        if glob_match(pattern, &name) && port_of(var).is_some() {
                            push(u, var);
                            matched = true;
                        }
                    }
                }
                if !matched {
                    return Err(lookup.err(format!(
                        "record pattern '{pattern}' matches no variable (Real, Integer or \
                         Boolean) of the instances {}",
                        lookup.names.join(", ")
                    )));
                }
            }
        }
    }

    Ok((signals, recorded))
}

/// The animations, their variables checked.
fn animations(scenario: &Scenario, lookup: &Lookup) -> Result<Vec<Animation>, ScenarioError> {
    let mut animations = Vec::new();
    for spec in &scenario.animations {
        match spec {
            AnimationSpec::CartPendulum {
                instance,
                z,
                beta,
                rod_length,
            } => {
                let context = format!("animation cart_pendulum of '{instance}'");
                let u = lookup.unit(instance, &context)?;
                lookup.variable_of(u, z, &context)?;
                lookup.variable_of(u, beta, &context)?;
                animations.push(Animation::CartPendulum {
                    instance: instance.clone(),
                    z: z.clone(),
                    beta: beta.clone(),
                    rod_length: *rod_length,
                });
            }
        }
    }

    Ok(animations)
}

/// The value to set for `var`, checked against its type and causality (FMI 2.0 section 2.2.7:
/// before initialisation only variables with initial = exact or approx, and inputs, may be set).
pub(crate) fn setting_for(
    md: &ModelDescription,
    var: &ScalarVariable,
    value: &Value,
    parameter: bool,
) -> Result<Setting, String> {
    if parameter && var.causality != Causality::Parameter {
        return Err(format!(
            "'{}' is not a parameter (causality {}); set it under start",
            var.name,
            causality_name(var.causality)
        ));
    }
    if var.variability == Variability::Constant {
        return Err(format!("'{}' is a constant and cannot be set", var.name));
    }
    if var.causality != Causality::Input && var.effective_initial() == Some(Initial::Calculated) {
        return Err(format!(
            "'{}' has initial = calculated: the FMU computes it, it cannot be set",
            var.name
        ));
    }
    if var.causality == Causality::Independent {
        return Err(format!("'{}' is the independent variable", var.name));
    }
    let vr = var.value_reference;
    let wrong = |expected: &str| {
        format!(
            "'{}' is {} and needs {expected}, got {value}",
            var.name,
            var.type_name()
        )
    };
    Ok(match &var.kind {
        VariableKind::Real(_) => match value {
            Value::Real(x) => Setting::Real(RealRef(vr), *x),
            Value::Integer(i) => Setting::Real(RealRef(vr), *i as f64),
            _ => return Err(wrong("a number")),
        },
        VariableKind::Integer(_) => match value {
            Value::Integer(i) => Setting::Integer(
                IntegerRef(vr),
                i32::try_from(*i).map_err(|_| wrong("a 32-bit integer"))?,
            ),
            Value::Real(x) if x.fract() == 0.0 && x.abs() <= i32::MAX as f64 => {
                Setting::Integer(IntegerRef(vr), *x as i32)
            }
            _ => return Err(wrong("an integer")),
        },
        VariableKind::Enumeration(e) => match value {
            Value::Integer(i) => Setting::Integer(
                IntegerRef(vr),
                i32::try_from(*i).map_err(|_| wrong("a 32-bit integer"))?,
            ),
            Value::String(item) => {
                let items = md
                    .type_definitions
                    .iter()
                    .find(|t| t.name == e.declared_type)
                    .and_then(|t| match &t.kind {
                        SimpleTypeKind::Enumeration(en) => Some(&en.items),
                        _ => None,
                    });
                let found = items.and_then(|items| items.iter().find(|it| it.name == *item));
                match found {
                    Some(it) => Setting::Integer(IntegerRef(vr), it.value),
                    None => return Err(wrong("an item of its enumeration")),
                }
            }
            _ => return Err(wrong("an integer or an item name")),
        },
        VariableKind::Boolean(_) => match value {
            Value::Bool(b) => Setting::Boolean(BooleanRef(vr), *b),
            _ => return Err(wrong("true or false")),
        },
        VariableKind::String(_) => match value {
            Value::String(s) => Setting::String(StringRef(vr), s.clone()),
            _ => return Err(wrong("a string")),
        },
    })
}

/// Whether output `output` (1-based index) of `md` depends directly on input `input`.
fn depends_on(md: &ModelDescription, output: u32, input: u32) -> bool {
    match md
        .model_structure
        .outputs
        .iter()
        .find(|u| u.index == output)
    {
        // Not listed, or listed without `dependencies`: depends on all knowns (section 2.2.8).
        None => true,
        Some(unknown) => match &unknown.dependencies {
            None => true,
            Some(deps) => deps.contains(&input),
        },
    }
}

/// Topological order of the links (Kahn, stable in declaration order); on a cycle, the links of
/// one cycle in order.
fn order_links(
    links: &[Link],
    vars: &[(u32, u32)],
    mds: &[&ModelDescription],
) -> Result<Vec<usize>, Vec<usize>> {
    let n = links.len();
    // succ[a] = links that must come after a.
    let mut succ = vec![Vec::new(); n];
    let mut indegree = vec![0usize; n];
    for a in 0..n {
        for b in 0..n {
            if links[a].to_unit == links[b].from_unit
                && depends_on(mds[links[b].from_unit], vars[b].0, vars[a].1)
            {
                succ[a].push(b);
                indegree[b] += 1;
            }
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut done = vec![false; n];
    while let Some(next) = (0..n).find(|&i| !done[i] && indegree[i] == 0) {
        done[next] = true;
        order.push(next);
        for &b in &succ[next] {
            indegree[b] -= 1;
        }
    }
    if order.len() == n {
        return Ok(order);
    }
    // A cycle among the rest: follow successors within the rest until a link repeats.
    let rest: Vec<usize> = (0..n).filter(|&i| !done[i]).collect();
    let mut path = vec![rest[0]];
    loop {
        let current = *path.last().unwrap();
        let next = succ[current]
            .iter()
            .copied()
            .find(|&b| !done[b])
            .expect("every remaining link has a remaining successor");
        if let Some(pos) = path.iter().position(|&p| p == next) {
            return Err(path[pos..].to_vec());
        }
        path.push(next);
    }
}

/// Units in dependency order of the connections (Kahn, stable in declaration order). A feedback
/// cycle is broken at the first remaining unit without direct feedthrough (its outputs do not
/// depend on its connected inputs: a plant), else at the first remaining unit.
fn gauss_seidel_order(n_units: usize, links: &[Link], feedthrough: &[bool]) -> Vec<usize> {
    let mut done = vec![false; n_units];
    let mut order = Vec::with_capacity(n_units);
    while order.len() < n_units {
        let ready = (0..n_units).find(|&u| {
            !done[u]
                && !links
                    .iter()
                    .any(|l| l.to_unit == u && l.from_unit != u && !done[l.from_unit])
        });
        let next = ready
            .or_else(|| (0..n_units).find(|&u| !done[u] && !feedthrough[u]))
            .or_else(|| (0..n_units).find(|&u| !done[u]))
            .expect("a unit remains while the order is incomplete");
        done[next] = true;
        order.push(next);
    }
    order
}
