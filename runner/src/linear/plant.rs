//! The system at an operating point: every instance initialised (ModelExchange) at time `t`,
//! then evaluated at chosen states x and inputs u, der(x) and y read back, with the connections
//! closed; and the same for a direction (dx, du) through fmi2GetDirectionalDerivative.
//!
//! The time stays fixed: a linearisation is taken at one instant (FMI 2.0 section 3.2.1, the
//! continuous-time mode, where states and inputs may be set freely and discrete values do not
//! change, so only the Real connections need propagating).

use model_description::VariableKind;

use crate::importer::{FmiError, Instance, Interface, RealRef};
use crate::system::graph::{Port, Resolved, Setting};
use crate::system::scenario::LinkMap;

/// A Real variable of one unit: the linear model's inputs and outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub unit: usize,
    pub vr: RealRef,
    pub name: String,
    /// The variable's `nominal` (1 when not declared): scales finite-difference steps.
    pub nominal: f64,
}

struct Unit {
    instance: Instance,
    x_off: usize,
    /// Value references of the states and of their derivatives (ModelStructure/Derivatives).
    states: Vec<RealRef>,
    derivatives: Vec<RealRef>,
    /// Directional derivatives: the knowns are the states then `inputs` (those driven by a
    /// connection or a linear input), with their seeds.
    inputs: Vec<RealRef>,
    seed: Vec<f64>,
    /// The outputs of the linear model this unit provides: (index in y, value reference).
    outputs: Vec<(usize, RealRef)>,
    provides_directional_derivative: bool,
}

/// A Real connection, with where its target sits among the target's knowns.
struct RealLink {
    from_unit: usize,
    from: RealRef,
    to_unit: usize,
    to: RealRef,
    to_known: usize,
    /// An SSP unit conversion or LinearTransformation on the way: to = gain * from + offset.
    gain: f64,
    offset: f64,
}

pub(super) struct Plant {
    units: Vec<Unit>,
    links: Vec<RealLink>,
    /// Per linear input: (unit, index among that unit's knowns).
    input_knowns: Vec<(usize, usize)>,
    pub(super) inputs: Vec<Channel>,
    pub(super) outputs: Vec<Channel>,
    pub(super) state_names: Vec<String>,
    pub(super) state_nominals: Vec<f64>,
    pub(super) t: f64,
    pub(super) n_x: usize,
}

impl Plant {
    /// Instantiates and initialises every unit of `resolved` at time `t` (sections 2.1.6 and
    /// 3.2.3: parameters and start values, fmi2SetupExperiment, initialisation mode with the
    /// external inputs at `t` and the connections settled, the event iteration, continuous-time
    /// mode). `qualify` names states `instance.variable` (a system) instead of `variable`.
    pub(super) fn new(
        resolved: &Resolved,
        inputs: Vec<Channel>,
        outputs: Vec<Channel>,
        t: f64,
        qualify: bool,
    ) -> Result<Plant, String> {
        let fmi = |e: FmiError| e.to_string();
        let mut units = Vec::with_capacity(resolved.units.len());
        let mut state_names = Vec::new();
        let mut x_off = 0;
        for spec in &resolved.units {
            let md = spec.fmu.model_description();
            let mut instance = spec
                .fmu
                .instantiate(&spec.name, Interface::ModelExchange, false)
                .map_err(fmi)?;
            for (setting, _) in &spec.settings {
                match setting {
                    Setting::Real(vr, v) => instance.set_real(&[*vr], &[*v]),
                    Setting::Integer(vr, v) => instance.set_integer(&[*vr], &[*v]),
                    Setting::Boolean(vr, v) => instance.set_boolean(&[*vr], &[*v]),
                    Setting::String(vr, v) => instance.set_string(&[*vr], &[v.as_str()]),
                }
                .map_err(fmi)?;
            }
            instance.setup_experiment(None, t, None).map_err(fmi)?;
            instance.enter_initialization_mode().map_err(fmi)?;
            let vr_at = |index: u32| md.variable_at(index).map(|v| RealRef(v.value_reference));
            let states: Vec<RealRef> = md
                .continuous_states()
                .into_iter()
                .filter_map(vr_at)
                .collect();
            let derivatives: Vec<RealRef> = md
                .state_derivatives()
                .into_iter()
                .filter_map(vr_at)
                .collect();
            if states.len() != spec.n_states || derivatives.len() != spec.n_states {
                return Err(format!(
                    "instance '{}' ({}): ModelStructure/Derivatives lists {} derivatives but only \
                     {} name their state (the `derivative` attribute)",
                    spec.name,
                    spec.fmu.path().display(),
                    spec.n_states,
                    states.len()
                ));
            }
            for index in md.continuous_states() {
                let name = md.variable_at(index).map_or("?", |v| v.name.as_str());
                state_names.push(if qualify {
                    format!("{}.{name}", spec.name)
                } else {
                    name.to_owned()
                });
            }
            let provides = md
                .model_exchange
                .as_ref()
                .is_some_and(|me| me.provides_directional_derivative)
                && instance.has_directional_derivative();
            units.push(Unit {
                instance,
                x_off,
                states,
                derivatives,
                inputs: Vec::new(),
                seed: Vec::new(),
                outputs: Vec::new(),
                provides_directional_derivative: provides,
            });
            x_off += spec.n_states;
        }

        // The knowns of each unit beyond its states: inputs driven by a connection or the model.
        let known_of = |units: &mut Vec<Unit>, unit: usize, vr: RealRef| -> usize {
            let u = &mut units[unit];
            let at = u.inputs.iter().position(|r| *r == vr).unwrap_or_else(|| {
                u.inputs.push(vr);
                u.inputs.len() - 1
            });
            u.states.len() + at
        };
        let mut links = Vec::new();
        for link in &resolved.links {
            if let (Port::Real(from), Port::Real(to)) = (link.from, link.to) {
                let to_known = known_of(&mut units, link.to_unit, to);
                let (gain, offset) = match link.map {
                    Some(LinkMap::Linear { factor, offset }) => (factor, offset),
                    _ => (1.0, 0.0),
                };
                links.push(RealLink {
                    from_unit: link.from_unit,
                    from,
                    to_unit: link.to_unit,
                    to,
                    to_known,
                    gain,
                    offset,
                });
            }
        }
        let input_knowns = inputs
            .iter()
            .map(|c| (c.unit, known_of(&mut units, c.unit, c.vr)))
            .collect();
        for (k, c) in outputs.iter().enumerate() {
            units[c.unit].outputs.push((k, c.vr));
        }
        for u in &mut units {
            u.seed = vec![0.0; u.states.len() + u.inputs.len()];
        }

        let mut plant = Plant {
            units,
            links,
            input_knowns,
            inputs,
            outputs,
            state_names,
            state_nominals: vec![1.0; x_off],
            t,
            n_x: x_off,
        };
        plant.initialise(resolved).map_err(fmi)?;
        Ok(plant)
    }

    fn initialise(&mut self, resolved: &Resolved) -> Result<(), FmiError> {
        let t = self.t;
        for input in &resolved.inputs {
            write(
                &mut self.units[input.unit].instance,
                input.port,
                input.signal.value(t, t),
            )?;
        }
        // Every connection (of any type) until the values agree, as the master does.
        let mut last = vec![f64::NAN; resolved.links.len()];
        for _ in 0..=resolved.links.len() {
            let mut changed = false;
            for (link, last) in resolved.links.iter().zip(&mut last) {
                let mut value = read(&mut self.units[link.from_unit].instance, link.from)?;
                if let Some(map) = &link.map {
                    value = map.apply(value);
                }
                write(&mut self.units[link.to_unit].instance, link.to, value)?;
                changed |= value.to_bits() != last.to_bits();
                *last = value;
            }
            if !changed {
                break;
            }
        }
        for u in &mut self.units {
            u.instance.exit_initialization_mode()?;
        }
        for _ in 0..100 {
            let mut needed = false;
            for u in &mut self.units {
                needed |= u.instance.new_discrete_states()?.new_discrete_states_needed;
            }
            if !needed {
                break;
            }
        }
        for u in &mut self.units {
            u.instance.enter_continuous_time_mode()?;
            let n = u.states.len();
            if n > 0 {
                let mut nominals = vec![1.0; n];
                u.instance
                    .get_nominals_of_continuous_states(&mut nominals)?;
                for (slot, n) in self.state_nominals[u.x_off..].iter_mut().zip(nominals) {
                    *slot = if n.is_finite() && n > 0.0 { n } else { 1.0 };
                }
            }
        }
        Ok(())
    }

    /// Whether every unit provides fmi2GetDirectionalDerivative.
    pub(super) fn provides_directional_derivatives(&self) -> bool {
        self.units.iter().all(|u| u.provides_directional_derivative)
    }

    /// The states and inputs the initialisation left.
    pub(super) fn operating_point(&mut self) -> Result<(Vec<f64>, Vec<f64>), FmiError> {
        let mut x = vec![0.0; self.n_x];
        for u in &mut self.units {
            if !u.states.is_empty() {
                let n = u.states.len();
                u.instance
                    .get_continuous_states(&mut x[u.x_off..u.x_off + n])?;
            }
        }
        let mut values = vec![0.0; self.inputs.len()];
        for (k, c) in self.inputs.iter().enumerate() {
            let mut v = [0.0];
            self.units[c.unit].instance.get_real(&[c.vr], &mut v)?;
            values[k] = v[0];
        }
        Ok((x, values))
    }

    /// Sets the point (x, u) in every unit and propagates the Real connections in order.
    pub(super) fn set_point(&mut self, x: &[f64], u: &[f64]) -> Result<(), FmiError> {
        let t = self.t;
        for unit in &mut self.units {
            unit.instance.set_time(t)?;
            let n = unit.states.len();
            if n > 0 {
                unit.instance
                    .set_continuous_states(&x[unit.x_off..unit.x_off + n])?;
            }
        }
        for (c, value) in self.inputs.iter().zip(u) {
            self.units[c.unit].instance.set_real(&[c.vr], &[*value])?;
        }
        for link in &self.links {
            let mut v = [0.0];
            self.units[link.from_unit]
                .instance
                .get_real(&[link.from], &mut v)?;
            v[0] = link.gain * v[0] + link.offset;
            self.units[link.to_unit].instance.set_real(&[link.to], &v)?;
        }
        Ok(())
    }

    /// der(x) and y at (x, u).
    pub(super) fn evaluate(
        &mut self,
        x: &[f64],
        u: &[f64],
        dx: &mut [f64],
        y: &mut [f64],
    ) -> Result<(), FmiError> {
        self.set_point(x, u)?;
        for unit in &mut self.units {
            let n = unit.states.len();
            if n > 0 {
                unit.instance
                    .get_derivatives(&mut dx[unit.x_off..unit.x_off + n])?;
            }
            if !unit.outputs.is_empty() {
                let vrs: Vec<RealRef> = unit.outputs.iter().map(|(_, vr)| *vr).collect();
                let mut values = vec![0.0; vrs.len()];
                unit.instance.get_real(&vrs, &mut values)?;
                for (&(k, _), v) in unit.outputs.iter().zip(values) {
                    y[k] = v;
                }
            }
        }
        Ok(())
    }

    /// The directional derivative of (der(x), y) along (seed_x, seed_u) at the point last set
    /// by [`Plant::set_point`]: every unit's fmi2GetDirectionalDerivative, the seeds carried
    /// along the connections in their propagation order (a connection's source depends only on
    /// connections before it).
    pub(super) fn directional(
        &mut self,
        seed_x: &[f64],
        seed_u: &[f64],
        d_dx: &mut [f64],
        d_y: &mut [f64],
    ) -> Result<(), FmiError> {
        for unit in &mut self.units {
            let n = unit.states.len();
            unit.seed[..n].copy_from_slice(&seed_x[unit.x_off..unit.x_off + n]);
            unit.seed[n..].fill(0.0);
        }
        for (&(unit, known), &s) in self.input_knowns.iter().zip(seed_u) {
            self.units[unit].seed[known] = s;
        }
        let mut known = Vec::new();
        for link in &self.links {
            let from = &mut self.units[link.from_unit];
            known.clear();
            known.extend_from_slice(&from.states);
            known.extend_from_slice(&from.inputs);
            let mut d = [0.0];
            from.instance
                .get_directional_derivative(&[link.from], &known, &from.seed, &mut d)?;
            self.units[link.to_unit].seed[link.to_known] = link.gain * d[0];
        }
        let mut unknown = Vec::new();
        let mut result = Vec::new();
        for unit in &mut self.units {
            unknown.clear();
            unknown.extend_from_slice(&unit.derivatives);
            unknown.extend(unit.outputs.iter().map(|(_, vr)| *vr));
            if unknown.is_empty() {
                continue;
            }
            known.clear();
            known.extend_from_slice(&unit.states);
            known.extend_from_slice(&unit.inputs);
            result.resize(unknown.len(), 0.0);
            unit.instance
                .get_directional_derivative(&unknown, &known, &unit.seed, &mut result)?;
            let n = unit.derivatives.len();
            d_dx[unit.x_off..unit.x_off + n].copy_from_slice(&result[..n]);
            for (&(k, _), v) in unit.outputs.iter().zip(&result[n..]) {
                d_y[k] = *v;
            }
        }
        Ok(())
    }
}

fn read(instance: &mut Instance, port: Port) -> Result<f64, FmiError> {
    Ok(match port {
        Port::Real(r) => {
            let mut v = [0.0];
            instance.get_real(&[r], &mut v)?;
            v[0]
        }
        Port::Integer(r) => {
            let mut v = [0];
            instance.get_integer(&[r], &mut v)?;
            v[0] as f64
        }
        Port::Boolean(r) => {
            let mut v = [false];
            instance.get_boolean(&[r], &mut v)?;
            f64::from(u8::from(v[0]))
        }
    })
}

fn write(instance: &mut Instance, port: Port, value: f64) -> Result<(), FmiError> {
    match port {
        Port::Real(r) => instance.set_real(&[r], &[value]),
        Port::Integer(r) => instance.set_integer(&[r], &[value.round() as i32]),
        Port::Boolean(r) => instance.set_boolean(&[r], &[value != 0.0]),
    }
}

/// The Real variables of `unit` with the given causality, as channels (names qualified with the
/// instance name when `qualify`).
pub(super) fn channels_of(
    resolved: &Resolved,
    unit: usize,
    causality: model_description::Causality,
    qualify: bool,
) -> Vec<Channel> {
    let spec = &resolved.units[unit];
    let md = spec.fmu.model_description();
    md.model_variables
        .iter()
        .filter(|v| v.causality == causality)
        .filter_map(|v| channel(resolved, unit, &v.name, qualify).filter(|_| real(v)))
        .collect()
}

fn real(v: &model_description::ScalarVariable) -> bool {
    matches!(v.kind, VariableKind::Real(_))
}

/// The Real variable `name` of `unit` as a channel, with its nominal.
pub(super) fn channel(
    resolved: &Resolved,
    unit: usize,
    name: &str,
    qualify: bool,
) -> Option<Channel> {
    let spec = &resolved.units[unit];
    let md = spec.fmu.model_description();
    let (_, v) = md.variable_by_name(name)?;
    let VariableKind::Real(r) = &v.kind else {
        return None;
    };
    let declared = r.declared_type.as_deref().and_then(|t| {
        md.type_definitions
            .iter()
            .find(|d| d.name == t)
            .and_then(|d| match &d.kind {
                model_description::SimpleTypeKind::Real(rt) => rt.nominal,
                _ => None,
            })
    });
    let nominal = r
        .attributes
        .nominal
        .or(declared)
        .filter(|n| n.is_finite() && *n > 0.0);
    Some(Channel {
        unit,
        vr: RealRef(v.value_reference),
        name: if qualify {
            format!("{}.{}", spec.name, v.name)
        } else {
            v.name.clone()
        },
        nominal: nominal.unwrap_or(1.0),
    })
}
