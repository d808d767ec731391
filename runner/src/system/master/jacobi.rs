//! The Jacobi master on several cores (`--jobs N`, `parallel = true`), with the exchange done
//! by the threads that step.
//!
//! Stepping alone in parallel leaves the exchange between two steps serial: one fmi2GetReal and
//! one fmi2SetReal per connection, for a hundred small FMUs about half as long as their steps
//! (BENCHMARKS.md, ISO). When no connected output depends directly on an input that is set at a
//! communication point ([`Resolved::exchange_independent`]), the order of reads and sets across
//! units does not matter, only within a unit (its inputs set before its recorded values are
//! read, both before its next step). So one parallel phase per communication step does, for
//! each unit: take its inputs of t_n from the connected outputs read in the last phase (or the
//! external inputs' values), set them, read its recorded values at t_n, step it to t_n+1, read
//! its connected outputs into the other of two buffers. The thread that steps a unit also moves
//! its values, none passes through the master's core: moving them all there, between the
//! parallel phases, cost more than the parallel steps saved (BENCHMARKS.md, ISO). After a
//! phase the master hands the sample at t_n to the observers, then looks at the results of the
//! step to t_n+1. Every FMU sees the calls of the serial Jacobi master with the same values, so
//! the results are bit for bit the same; the observers get each sample one step later.
//!
//! Used when every instance runs in process, every connection and external input is Real, and
//! the run is not paced (an FMU must not step ahead of the wall clock) nor rolled back; otherwise
//! the stepping is parallel and the exchange serial (`host::parallel::step_all`).

use super::run_state::{RunState, UnitPlan, fmi};
use crate::host::parallel;
use crate::importer::{FmiError, Instance, RealRef, StepResult};
use crate::system::RunError;
use crate::system::graph::{Port, Resolved};
use crate::system::scenario::LinkMap;

/// The Real values that cross a unit's boundary at a communication point.
#[derive(Default, Clone)]
struct Side {
    refs: Vec<RealRef>,
    vals: Vec<f64>,
}

impl Side {
    /// The index of `r` in this side, added if new (several links may read one output).
    fn slot(&mut self, r: RealRef) -> usize {
        self.refs.iter().position(|&x| x == r).unwrap_or_else(|| {
            self.refs.push(r);
            self.vals.push(0.0);
            self.refs.len() - 1
        })
    }
}

/// Where an input's value comes from.
enum Origin {
    /// A connected output: (source unit, slot in its sources), through the link's map.
    Link(usize, usize, Option<LinkMap>),
    /// An external input (its index in the scenario's).
    Input(usize),
}

impl Origin {
    fn value(&self, sources: &[Side], inputs: &[f64]) -> f64 {
        match self {
            Origin::Link(u, s, map) => {
                let v = sources[*u].vals[*s];
                map.as_ref().map_or(v, |m| m.apply(v))
            }
            Origin::Input(k) => inputs[*k],
        }
    }
}

/// One unit's share of a phase.
struct Work<'a> {
    instance: &'a mut Instance,
    /// Its connected outputs, written after its step.
    out: &'a mut Side,
    /// Its inputs and where each comes from.
    targets: &'a mut Side,
    origins: &'a [Origin],
    plan: &'a mut UnitPlan,
    step: Option<Result<StepResult, FmiError>>,
    /// The exchange's set or the sample's read failed (the unit was not stepped).
    error: Option<FmiError>,
    read_error: Option<FmiError>,
}

pub(super) struct Exchange {
    /// Per unit, twice: its connected outputs; a phase reads `sources[cur]` (written by the
    /// phase before) and writes the other.
    sources: [Vec<Side>; 2],
    cur: usize,
    /// Per unit: its inputs set at a communication point (connections' targets, external
    /// inputs; a target driven twice is refused by the resolution) and their origins.
    targets: Vec<Side>,
    origins: Vec<Vec<Origin>>,
    /// The external inputs' values at the pending communication point.
    input_vals: Vec<f64>,
    /// Errors of the connected outputs' reads of the last step, reported at the next exchange.
    read_errors: Vec<Option<FmiError>>,
    /// An exchange (and the sample) waits for the next parallel phase.
    pending: bool,
    jobs: usize,
}

impl Exchange {
    /// The exchange of a run on `jobs` > 1 threads, when it can be done by the stepping threads
    /// (see the module documentation); None otherwise.
    pub(super) fn plan(rt: &RunState, resolved: &Resolved, jobs: usize) -> Option<Exchange> {
        let all_in_process = rt
            .units
            .iter()
            .all(|u| matches!(u.instance, Instance::InProcess(_)));
        if jobs < 2 || !resolved.exchange_independent || !all_in_process {
            return None;
        }
        let n = rt.units.len();
        let mut sources = vec![Side::default(); n];
        let mut targets = vec![Side::default(); n];
        let mut origins: Vec<Vec<Origin>> = (0..n).map(|_| Vec::new()).collect();
        for link in rt.links {
            let (Port::Real(from), Port::Real(to)) = (link.from, link.to) else {
                return None;
            };
            let s = sources[link.from_unit].slot(from);
            targets[link.to_unit].slot(to);
            origins[link.to_unit].push(Origin::Link(link.from_unit, s, link.map.clone()));
        }
        for (k, input) in rt.inputs.iter().enumerate() {
            let Port::Real(to) = input.port else {
                return None;
            };
            targets[input.unit].slot(to);
            origins[input.unit].push(Origin::Input(k));
        }
        Some(Exchange {
            sources: [sources.clone(), sources],
            cur: 0,
            targets,
            origins,
            input_vals: vec![0.0; rt.inputs.len()],
            read_errors: (0..n).map(|_| None).collect(),
            pending: false,
            jobs,
        })
    }

    /// The parallel phase: the pending exchange at `t` (see [`Exchange::exchange`]) and the
    /// reads of the sample at `t`, then `fmi2DoStep(t, h)` of every unit and the read of its
    /// connected outputs; the step results in the order of the units. With the pending
    /// exchange, the sample at `t` goes to the observers before this returns.
    pub(super) fn step_all(
        &mut self,
        rt: &mut RunState,
        t: f64,
        h: f64,
    ) -> Result<Vec<Option<Result<StepResult, FmiError>>>, RunError> {
        let pending = std::mem::take(&mut self.pending);
        let sample = pending && !rt.values.is_empty();
        let (jobs, mut read_errors) = (self.jobs, std::mem::take(&mut self.read_errors));
        let (mut work, read, inputs) = self.shares(rt);
        parallel::for_each(jobs, &mut work, |w| {
            if pending && let Err(e) = w.exchange(read, inputs, sample) {
                w.error = Some(e);
                return;
            }
            let step = w.instance.do_step(t, h, true);
            if matches!(step, Ok(StepResult::Completed)) && !w.out.refs.is_empty() {
                w.read_error = w.instance.get_real(&w.out.refs, &mut w.out.vals).err();
            }
            w.step = Some(step);
        });
        let mut steps = Vec::with_capacity(work.len());
        let mut exchange_error = None;
        for (w, e) in work.into_iter().zip(&mut read_errors) {
            exchange_error = exchange_error.or(w.error);
            *e = w.read_error;
            steps.push(w.step);
        }
        self.read_errors = read_errors;
        self.cur = 1 - self.cur;
        if let Some(e) = exchange_error {
            return Err(RunError::Fmi { t, error: e });
        }
        if pending {
            rt.publish(t)?;
        }
        Ok(steps)
    }

    /// At the communication point `t` after a step: input jumps at `t` take effect and the
    /// external inputs are evaluated; the next [`Exchange::step_all`] (or [`Exchange::finish`])
    /// sets the inputs and reads the sample at `t`.
    pub(super) fn exchange(&mut self, rt: &mut RunState, t: f64) -> Result<(), RunError> {
        if let Some(e) = self.read_errors.iter_mut().find_map(Option::take) {
            return Err(RunError::Fmi { t, error: e });
        }
        rt.jumps_applied_at = t;
        for (v, input) in self.input_vals.iter_mut().zip(rt.inputs) {
            *v = input.signal.value(t, rt.jumps_applied_at);
        }
        self.pending = true;
        Ok(())
    }

    /// The pending exchange and the sample at `t`, the end of the run (no step follows).
    pub(super) fn finish(&mut self, rt: &mut RunState, t: f64) -> Result<(), RunError> {
        self.pending = false;
        let sample = !rt.values.is_empty();
        let (mut work, read, inputs) = self.shares(rt);
        for w in &mut work {
            fmi(t, w.exchange(read, inputs, sample))?;
        }
        drop(work);
        rt.publish(t)
    }

    /// Every unit's share of a phase, in the order of the units (its connected outputs written
    /// into the buffer `1 - cur`), with what the phase reads: the outputs of the phase before
    /// (buffer `cur`) and the external inputs' values.
    fn shares<'a>(&'a mut self, rt: &'a mut RunState) -> (Vec<Work<'a>>, &'a [Side], &'a [f64]) {
        let [a, b] = &mut self.sources;
        let (read, write) = if self.cur == 0 { (&*a, b) } else { (&*b, a) };
        let work = rt
            .units
            .iter_mut()
            .zip(&mut rt.plans)
            .zip(write.iter_mut().zip(&mut self.targets).zip(&self.origins))
            .map(|((unit, plan), ((out, targets), origins))| Work {
                instance: &mut unit.instance,
                out,
                targets,
                origins,
                plan,
                step: None,
                error: None,
                read_error: None,
            })
            .collect();
        (work, read, &self.input_vals)
    }
}

impl Work<'_> {
    /// This unit's part of the pending exchange: its inputs from their origins, set; then its
    /// recorded values read (with `sample`).
    fn exchange(&mut self, sources: &[Side], inputs: &[f64], sample: bool) -> Result<(), FmiError> {
        if !self.targets.refs.is_empty() {
            for (v, origin) in self.targets.vals.iter_mut().zip(self.origins) {
                *v = origin.value(sources, inputs);
            }
            self.instance
                .set_real(&self.targets.refs, &self.targets.vals)?;
        }
        if sample {
            self.plan.read(self.instance)?;
        }
        Ok(())
    }
}
