//! The instances during a run: their values, the propagation of the links (in batches), the
//! external inputs, sampling for the observers and the event iteration; used by both masters.

use super::Termination;
use super::gauss_seidel::GaussSeidel;
use super::{Cancel, Override, RunSettings};
use crate::importer::{
    BooleanRef, FmiError, Instance, IntegerRef, Interface, LogMessage, RealRef, Status,
};
use crate::record::Observer;
use crate::solve::EventUpdate;
use crate::system::RunError;
use crate::system::graph::{ExternalInput, Link, Port, Resolved, Setting};

/// The most propagation sweeps at initialisation and at an event before giving up.
pub(super) const MAX_SWEEPS: usize = 100;

/// One instance during the run.
pub(super) struct RunningUnit {
    pub(super) name: String,
    pub(super) instance: Instance,
    pub(super) x_off: usize,
    pub(super) n_x: usize,
    pub(super) z_off: usize,
    pub(super) n_z: usize,
}

/// Recorded values of one unit, read in one call per type, each value reference once: the
/// slots are (index in the read buffer, signal slot), several slots for aliases.
#[derive(Default)]
pub(super) struct UnitPlan {
    reals: Vec<RealRef>,
    real_slots: Vec<(usize, usize)>,
    real_buf: Vec<f64>,
    ints: Vec<IntegerRef>,
    int_slots: Vec<(usize, usize)>,
    int_buf: Vec<i32>,
    bools: Vec<BooleanRef>,
    bool_slots: Vec<(usize, usize)>,
    bool_buf: Vec<bool>,
}

impl UnitPlan {
    /// The values last read into their signal slots of `values`.
    pub(super) fn write_into(&self, values: &mut [f64]) {
        for &(i, slot) in &self.real_slots {
            values[slot] = self.real_buf[i];
        }
        for &(i, slot) in &self.int_slots {
            values[slot] = self.int_buf[i] as f64;
        }
        for &(i, slot) in &self.bool_slots {
            values[slot] = if self.bool_buf[i] { 1.0 } else { 0.0 };
        }
    }

    /// Reads the unit's recorded values into the buffers: one call per type.
    pub(super) fn read(&mut self, instance: &mut Instance) -> Result<(), FmiError> {
        if !self.reals.is_empty() {
            instance.get_real(&self.reals, &mut self.real_buf)?;
        }
        if !self.ints.is_empty() {
            instance.get_integer(&self.ints, &mut self.int_buf)?;
        }
        if !self.bools.is_empty() {
            instance.get_boolean(&self.bools, &mut self.bool_buf)?;
        }
        Ok(())
    }
}

/// Adds `vr` to a read list (once) and maps its buffer index to `slot`.
fn plan_read<R: PartialEq + Copy, V: Default>(
    refs: &mut Vec<R>,
    buf: &mut Vec<V>,
    slots: &mut Vec<(usize, usize)>,
    vr: R,
    slot: usize,
) {
    let i = refs.iter().position(|r| *r == vr).unwrap_or_else(|| {
        refs.push(vr);
        buf.push(V::default());
        refs.len() - 1
    });
    slots.push((i, slot));
}

pub(super) struct RunState<'a> {
    pub(super) units: Vec<RunningUnit>,
    pub(super) links: &'a [Link],
    pub(super) inputs: &'a [ExternalInput],
    /// The links in propagation order, grouped into batches (see [`Batch`]).
    batches: Vec<Batch>,
    /// Per unit: the batches of links and the external inputs that drive it (in propagation
    /// order), so that stepping one unit (Gauss-Seidel) touches only its own, linear in N.
    batches_into: Vec<Vec<Batch>>,
    inputs_into: Vec<Vec<usize>>,
    /// What a Gauss-Seidel communication step moves after the first.
    pub(super) gauss_seidel: GaussSeidel,
    pub(super) plans: Vec<UnitPlan>,
    pub(super) values: Vec<f64>,
    pub(super) link_last: Vec<f64>,
    /// The time of the last event (ModelExchange) or communication point: where input jumps
    /// have taken effect.
    pub(super) jumps_applied_at: f64,
    observer: &'a mut dyn Observer,
    progress: &'a mut dyn FnMut(f64),
    cancel: Option<&'a Cancel>,
    pub(super) termination: Option<Termination>,
    pub(super) samples: u64,
    /// CoSimulation steps taken again (rolled back).
    pub(super) rejected_steps: u64,
    /// The time of the last sample (NaN before the first).
    pub(super) last_sample_t: f64,
    pub(super) event_samples: bool,
    /// The ModelExchange instances (all of them unless the system is mixed).
    pub(super) me_units: Vec<usize>,
    /// ModelExchange and CoSimulation instances together (see master/mixed.rs): the
    /// integrator propagates only into the ModelExchange instances and does not sample.
    pub(super) mixed: bool,
    /// The next time event the ModelExchange instances asked for at their last event.
    pub(super) next_time_event: Option<f64>,
    /// ModelExchange output points: when every recorded value is a continuous state or a
    /// parameter, the units that hold them, which alone get the time and states there (see
    /// master/me.rs); `None` when a recorded value may depend on inputs.
    pub(super) sampled_states_of: Option<Vec<usize>>,
    pub(super) n_x: usize,
    pub(super) n_z: usize,
}

pub(super) fn fmi<T>(t: f64, r: Result<T, FmiError>) -> Result<T, RunError> {
    r.map_err(|error| RunError::Fmi { t, error })
}

fn read_port(instance: &mut Instance, port: Port) -> Result<f64, FmiError> {
    match port {
        Port::Real(r) => {
            let mut v = [0.0];
            instance.get_real(&[r], &mut v)?;
            Ok(v[0])
        }
        Port::Integer(r) => {
            let mut v = [0];
            instance.get_integer(&[r], &mut v)?;
            Ok(v[0] as f64)
        }
        Port::Boolean(r) => {
            let mut v = [false];
            instance.get_boolean(&[r], &mut v)?;
            Ok(if v[0] { 1.0 } else { 0.0 })
        }
    }
}

fn write_port(instance: &mut Instance, port: Port, value: f64) -> Result<(), FmiError> {
    match port {
        Port::Real(r) => instance.set_real(&[r], &[value]),
        Port::Integer(r) => instance.set_integer(&[r], &[value.round() as i32]),
        Port::Boolean(r) => instance.set_boolean(&[r], &[value != 0.0]),
    }
}

/// The instance's recent messages other than informational ones.
pub(super) fn messages_of(instance: &Instance) -> Vec<LogMessage> {
    instance
        .last_messages()
        .into_iter()
        .filter(|m| m.status != Status::Ok)
        .collect()
}
/// Links moved together. FMI 2.0 get/set calls take any number of value references (section
/// 2.1.7), so consecutive Real links from one unit to another cost one fmi2GetReal and one
/// fmi2SetReal whatever their number, instead of one of each per link. Only consecutive links
/// (in propagation order) between two different units are grouped, so the values seen are the
/// same as link by link: setting the target's inputs cannot change the source's outputs.
/// A link with a map (a unit conversion or SSP transformation) moves alone.
pub(super) enum Batch {
    One(usize),
    Reals {
        from_unit: usize,
        to_unit: usize,
        links: Vec<usize>,
        from: Vec<RealRef>,
        to: Vec<RealRef>,
        buf: Vec<f64>,
    },
}

impl Batch {
    /// The batches of the links `ids` (indices into `links`, in propagation order).
    pub(super) fn group(links: &[Link], ids: &[usize]) -> Vec<Batch> {
        let reals = |l: &Link| match (l.from, l.to) {
            (Port::Real(from), Port::Real(to)) if l.from_unit != l.to_unit && l.map.is_none() => {
                Some((from, to))
            }
            _ => None,
        };
        let mut out = Vec::new();
        let mut k = 0;
        while k < ids.len() {
            let first = &links[ids[k]];
            let mut end = k + 1;
            if reals(first).is_some() {
                while end < ids.len() {
                    let l = &links[ids[end]];
                    if l.from_unit == first.from_unit
                        && l.to_unit == first.to_unit
                        && reals(l).is_some()
                    {
                        end += 1;
                    } else {
                        break;
                    }
                }
            }
            if end - k == 1 {
                out.push(Batch::One(ids[k]));
            } else {
                let (from, to) = ids[k..end].iter().filter_map(|&i| reals(&links[i])).unzip();
                out.push(Batch::Reals {
                    from_unit: first.from_unit,
                    to_unit: first.to_unit,
                    links: ids[k..end].to_vec(),
                    from,
                    to,
                    buf: vec![0.0; end - k],
                });
            }
            k = end;
        }
        out
    }

    /// Every batch of `batches` in turn ([`Batch::transfer`]); true when any value changed.
    pub(super) fn transfer_all(
        batches: &mut [Batch],
        t: f64,
        units: &mut [RunningUnit],
        links: &[Link],
        last: &mut [f64],
    ) -> Result<bool, RunError> {
        let mut changed = false;
        for batch in batches {
            changed |= batch.transfer(t, units, links, last)?;
        }
        Ok(changed)
    }

    /// Copies the sources' values to the targets; true when any changed.
    fn transfer(
        &mut self,
        t: f64,
        units: &mut [RunningUnit],
        links: &[Link],
        last: &mut [f64],
    ) -> Result<bool, RunError> {
        match self {
            Batch::One(i) => {
                let link = &links[*i];
                let mut value = fmi(t, read_port(&mut units[link.from_unit].instance, link.from))?;
                if let Some(map) = &link.map {
                    value = map.apply(value);
                }
                fmi(
                    t,
                    write_port(&mut units[link.to_unit].instance, link.to, value),
                )?;
                let changed = value.to_bits() != last[*i].to_bits();
                last[*i] = value;
                Ok(changed)
            }
            Batch::Reals {
                from_unit,
                to_unit,
                links,
                from,
                to,
                buf,
            } => {
                fmi(t, units[*from_unit].instance.get_real(from, buf))?;
                fmi(t, units[*to_unit].instance.set_real(to, buf))?;
                let mut changed = false;
                for (&i, &value) in links.iter().zip(buf.iter()) {
                    changed |= value.to_bits() != last[i].to_bits();
                    last[i] = value;
                }
                Ok(changed)
            }
        }
    }
}

impl RunState<'_> {
    pub(super) fn apply_inputs(&mut self, t: f64, only: Option<usize>) -> Result<(), RunError> {
        match only {
            Some(u) => {
                for k in 0..self.inputs_into[u].len() {
                    self.apply_input(t, self.inputs_into[u][k])?;
                }
            }
            None => {
                for k in 0..self.inputs.len() {
                    self.apply_input(t, k)?;
                }
            }
        }
        Ok(())
    }

    fn apply_input(&mut self, t: f64, k: usize) -> Result<(), RunError> {
        let input = &self.inputs[k];
        let value = input.signal.value(t, self.jumps_applied_at);
        let unit = &mut self.units[input.unit];
        fmi(t, write_port(&mut unit.instance, input.port, value))
    }

    /// Propagates the connections (into `only`, or all in feedthrough order); true when a value
    /// changed since the last propagation.
    #[inline]
    pub(super) fn propagate(&mut self, t: f64, only: Option<usize>) -> Result<bool, RunError> {
        if self.links.is_empty() {
            return Ok(false);
        }
        let RunState {
            units,
            links,
            link_last,
            batches,
            batches_into,
            ..
        } = self;
        let list = match only {
            Some(u) => &mut batches_into[u],
            None => batches,
        };
        Batch::transfer_all(list, t, units, links, link_last)
    }

    /// Propagates until nothing changes (bounded), for initialisation and event iteration.
    pub(super) fn settle(&mut self, t: f64) -> Result<(), RunError> {
        for _ in 0..MAX_SWEEPS.max(self.links.len() + 1) {
            if !self.propagate(t, None)? {
                return Ok(());
            }
        }
        Err(RunError::Solver {
            t,
            message: format!("the connected values did not settle after {MAX_SWEEPS} sweeps"),
        })
    }

    pub(super) fn sample(&mut self, t: f64) -> Result<(), RunError> {
        if !self.values.is_empty() {
            for (unit, plan) in self.units.iter_mut().zip(&mut self.plans) {
                fmi(t, plan.read(&mut unit.instance))?;
            }
        }
        self.publish(t)
    }

    /// The sample at `t` with only `units` read again: the others keep the values of the last
    /// sample (a parallel step that one unit ended, where the serial master would not yet have
    /// stepped the units after it).
    pub(super) fn sample_units(&mut self, t: f64, units: &[usize]) -> Result<(), RunError> {
        if !self.values.is_empty() {
            for &u in units {
                fmi(t, self.plans[u].read(&mut self.units[u].instance))?;
            }
        }
        self.publish(t)
    }

    /// The values the plans read (by [`UnitPlan::read`]) to the observers, as the sample at `t`.
    pub(super) fn publish(&mut self, t: f64) -> Result<(), RunError> {
        for plan in &self.plans {
            plan.write_into(&mut self.values);
        }
        self.observe(t)
    }

    /// The signal values as they are to the observers, as the sample at `t`.
    pub(super) fn observe(&mut self, t: f64) -> Result<(), RunError> {
        self.last_sample_t = t;
        // With no signals the observers still get the time.
        self.observer.sample(t, &self.values)?;
        self.samples += 1;
        (self.progress)(t);
        self.check_cancel(t)
    }

    /// After a sample (which the observers keep): stop when asked to.
    #[inline]
    fn check_cancel(&self, t: f64) -> Result<(), RunError> {
        match self.cancel {
            Some(c) if c.is_cancelled() => Err(RunError::Cancelled { t }),
            _ => Ok(()),
        }
    }

    /// CoSimulation: tells every instance that nothing feeds (no link, no external input into
    /// it) the communication points of `plan`; its calls until the stop time are then known
    /// (the step, then the same reads), and a hosted one steps ahead (see host/plan.rs).
    pub(super) fn plan_unfed(&mut self, plan: crate::host::StepPlan) {
        for (u, unit) in self.units.iter_mut().enumerate() {
            if self.inputs_into[u].is_empty() && self.batches_into[u].is_empty() {
                unit.instance.plan_steps(plan);
            }
        }
    }

    /// ModelExchange: time and states into every instance, inputs, connections.
    pub(super) fn set_point(&mut self, t: f64, x: &[f64]) -> Result<(), RunError> {
        for &u in &self.me_units {
            let unit = &mut self.units[u];
            fmi(t, unit.instance.set_time(t))?;
            if unit.n_x > 0 {
                fmi(
                    t,
                    unit.instance
                        .set_continuous_states(&x[unit.x_off..unit.x_off + unit.n_x]),
                )?;
            }
        }
        self.propagate_me(t)?;
        Ok(())
    }

    /// The inputs and connections into the ModelExchange instances (all of them unless the
    /// system is mixed: there only the ModelExchange instances move, in dependency order, and
    /// the CoSimulation ones keep the inputs of the communication point); true when a
    /// connected value changed.
    fn propagate_me(&mut self, t: f64) -> Result<bool, RunError> {
        if !self.mixed {
            self.apply_inputs(t, None)?;
            return self.propagate(t, None);
        }
        let mut changed = false;
        for k in 0..self.me_units.len() {
            self.apply_inputs(t, Some(self.me_units[k]))?;
            changed |= self.propagate(t, Some(self.me_units[k]))?;
        }
        Ok(changed)
    }

    /// At a communication point: input jumps at t take effect, the values are exchanged.
    pub(super) fn exchange_at(&mut self, t: f64) -> Result<(), RunError> {
        self.jumps_applied_at = t;
        self.apply_inputs(t, None)?;
        self.propagate(t, None)?;
        Ok(())
    }

    /// The coupling error of the step just taken: for every link, the source's value now
    /// against the value its target held over the step, |u_now - u_held| / (tol (1 + |u_now|));
    /// the largest.
    pub(super) fn coupling_error(&mut self, t: f64, tol: f64) -> Result<f64, RunError> {
        let mut err: f64 = 0.0;
        for (link, held) in self.links.iter().zip(&self.link_last) {
            let mut now = fmi(
                t,
                read_port(&mut self.units[link.from_unit].instance, link.from),
            )?;
            // As the target saw it (after a unit conversion or transformation).
            if let Some(map) = &link.map {
                now = map.apply(now);
            }
            err = err.max((now - held).abs() / (tol * (1.0 + now.abs())));
        }
        Ok(err)
    }

    pub(super) fn terminate_by(&mut self, t: f64, unit: usize) {
        if self.termination.is_none() {
            let live = &self.units[unit];
            self.termination = Some(Termination {
                t,
                instance: live.name.clone(),
                messages: messages_of(&live.instance),
            });
        }
    }

    /// The event iteration of every ModelExchange instance (already in event mode), then
    /// continuous-time mode and the new states. Returns the next time event (instances and
    /// inputs) and whether a model asked to terminate.
    pub(super) fn event_iteration(
        &mut self,
        t: f64,
        x: &mut [f64],
    ) -> Result<EventUpdate, RunError> {
        self.propagate_me(t)?;
        let mut next: Option<f64> = None;
        let mut settled = false;
        for _ in 0..MAX_SWEEPS {
            let mut needed = false;
            next = None;
            for k in 0..self.me_units.len() {
                let u = self.me_units[k];
                let info = fmi(t, self.units[u].instance.new_discrete_states())?;
                if info.terminate_simulation {
                    self.terminate_by(t, u);
                    return Ok(EventUpdate {
                        terminate: true,
                        next_event_time: None,
                    });
                }
                needed |= info.new_discrete_states_needed;
                if let Some(te) = info.next_event_time {
                    next = Some(next.map_or(te, |n: f64| n.min(te)));
                }
            }
            let changed = self.propagate_me(t)?;
            if !needed && !changed {
                settled = true;
                break;
            }
        }
        if !settled {
            return Err(RunError::Solver {
                t,
                message: format!(
                    "the event iteration did not converge in {MAX_SWEEPS} rounds of \
                     fmi2NewDiscreteStates"
                ),
            });
        }
        for &u in &self.me_units {
            let unit = &mut self.units[u];
            fmi(t, unit.instance.enter_continuous_time_mode())?;
            if unit.n_x > 0 {
                fmi(
                    t,
                    unit.instance
                        .get_continuous_states(&mut x[unit.x_off..unit.x_off + unit.n_x]),
                )?;
            }
        }
        for input in self.inputs {
            if let Some(tj) = input.signal.next_jump_after(t) {
                next = Some(next.map_or(tj, |n| n.min(tj)));
            }
        }
        Ok(EventUpdate {
            terminate: false,
            next_event_time: next.filter(|te| *te > t),
        })
    }
}

impl<'a> RunState<'a> {
    /// Plans the recording and the propagation of the links over the given instances (one per
    /// unit, in order).
    pub(super) fn new(
        resolved: &'a Resolved,
        settings: &RunSettings,
        instances: Vec<Instance>,
        cancel: Option<&'a Cancel>,
        observer: &'a mut dyn Observer,
        progress: &'a mut dyn FnMut(f64),
    ) -> RunState<'a> {
        let t0 = settings.start_time;
        let mut units = Vec::with_capacity(resolved.units.len());
        let (mut x_off, mut z_off) = (0, 0);
        for (spec, instance) in resolved.units.iter().zip(instances) {
            units.push(RunningUnit {
                name: spec.name.clone(),
                instance,
                x_off,
                n_x: spec.n_states,
                z_off,
                n_z: spec.n_indicators,
            });
            x_off += spec.n_states;
            z_off += spec.n_indicators;
        }

        // The recording plan: one read per type and unit.
        let mut plans: Vec<UnitPlan> = (0..units.len()).map(|_| UnitPlan::default()).collect();
        for (slot, (u, port)) in resolved.recorded.iter().enumerate() {
            let plan = &mut plans[*u];
            match *port {
                Port::Real(r) => plan_read(
                    &mut plan.reals,
                    &mut plan.real_buf,
                    &mut plan.real_slots,
                    r,
                    slot,
                ),
                Port::Integer(r) => plan_read(
                    &mut plan.ints,
                    &mut plan.int_buf,
                    &mut plan.int_slots,
                    r,
                    slot,
                ),
                Port::Boolean(r) => plan_read(
                    &mut plan.bools,
                    &mut plan.bool_buf,
                    &mut plan.bool_slots,
                    r,
                    slot,
                ),
            }
        }

        let mut links_into = vec![Vec::new(); units.len()];
        for (i, link) in resolved.links.iter().enumerate() {
            links_into[link.to_unit].push(i);
        }
        let all: Vec<usize> = (0..resolved.links.len()).collect();
        let batches = Batch::group(&resolved.links, &all);
        let batches_into = links_into
            .iter()
            .map(|ids| Batch::group(&resolved.links, ids))
            .collect();
        let mut inputs_into = vec![Vec::new(); units.len()];
        for (k, input) in resolved.inputs.iter().enumerate() {
            inputs_into[input.unit].push(k);
        }
        let has_inputs: Vec<bool> = inputs_into.iter().map(|k| !k.is_empty()).collect();
        let gauss_seidel = GaussSeidel::plan(&resolved.links, &resolved.step_order, &has_inputs);
        RunState {
            units,
            links: &resolved.links,
            inputs: &resolved.inputs,
            batches,
            batches_into,
            inputs_into,
            gauss_seidel,
            plans,
            values: vec![0.0; resolved.recorded.len()],
            link_last: vec![f64::NAN; resolved.links.len()],
            jumps_applied_at: t0,
            observer,
            progress,
            cancel,
            termination: None,
            samples: 0,
            rejected_steps: 0,
            last_sample_t: f64::NAN,
            event_samples: settings.event_samples,
            me_units: resolved
                .units
                .iter()
                .enumerate()
                .filter(|(_, u)| u.interface == Interface::ModelExchange)
                .map(|(i, _)| i)
                .collect(),
            mixed: false,
            next_time_event: None,
            sampled_states_of: None,
            n_x: x_off,
            n_z: z_off,
        }
    }

    /// The parameters and start values: the scenario's, then the overrides (a variable that
    /// is overridden gets only the override, as if the scenario had said so).
    pub(super) fn apply_settings(
        &mut self,
        resolved: &Resolved,
        overrides: &[Override],
        t0: f64,
    ) -> Result<(), RunError> {
        for (u, spec) in resolved.units.iter().enumerate() {
            let mine = || {
                overrides
                    .iter()
                    .filter(move |o| o.unit == u)
                    .map(|o| &o.setting)
            };
            let scenario = spec
                .settings
                .iter()
                .map(|(s, _)| s)
                .filter(|s| !mine().any(|o| o.target() == s.target()));
            let instance = &mut self.units[u].instance;
            for setting in scenario.chain(mine()) {
                let r = match setting {
                    Setting::Real(vr, v) => instance.set_real(&[*vr], &[*v]),
                    Setting::Integer(vr, v) => instance.set_integer(&[*vr], &[*v]),
                    Setting::Boolean(vr, v) => instance.set_boolean(&[*vr], &[*v]),
                    Setting::String(vr, v) => instance.set_string(&[*vr], &[v.as_str()]),
                };
                fmi(t0, r)?;
            }
        }
        Ok(())
    }

    /// The instances, to keep for the next run.
    pub(super) fn into_instances(self) -> Vec<Instance> {
        self.units.into_iter().map(|u| u.instance).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_are_read_once_into_every_slot() {
        let (mut refs, mut buf, mut slots) = (Vec::new(), Vec::<f64>::new(), Vec::new());
        // x (vr 0) in slot 0, its alias (vr 0) in slot 1, y (vr 3) in slot 2.
        for (vr, slot) in [(0, 0), (0, 1), (3, 2)] {
            plan_read(&mut refs, &mut buf, &mut slots, RealRef(vr), slot);
        }
        assert_eq!(refs, vec![RealRef(0), RealRef(3)]);
        assert_eq!(buf.len(), 2);
        assert_eq!(slots, vec![(0, 0), (0, 1), (1, 2)]);
    }
}
