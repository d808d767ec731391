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
//! its connected outputs into the other of two buffers. After a phase the master hands the
//! sample at t_n to the observers, then looks at the results of the step to t_n+1. Every FMU
//! sees the calls of the serial Jacobi master with the same values, so the results are bit for
//! bit the same; the observers get each sample one step later.
//!
//! The units are run by a [`Crew`] (master/crew.rs): threads that each keep a contiguous share
//! of them for the whole run and meet once per phase; the connected outputs cross between
//! threads through two buffers of atomics, and the master looks at the units' results only
//! when one of them did not complete its step.
//!
//! Used when every instance runs in process, every connection and external input is Real, and
//! the run is not paced (an FMU must not step ahead of the wall clock) nor rolled back; otherwise
//! the stepping is parallel and the exchange serial (`host::parallel::step_all`).

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use super::crew::{self, Crew, Leader, PaddedValues};
use super::run_state::{RunState, RunningUnit, UnitPlan};
use crate::importer::{FmiError, Instance, RealRef, StepResult};
use crate::system::RunError;
use crate::system::graph::{Port, Resolved};
use crate::system::scenario::LinkMap;

/// Where an input's value comes from.
enum Origin {
    /// A connected output: its place in the exchange buffers, through the link's map.
    Link(usize, Option<LinkMap>),
    /// An external input (its index in the scenario's).
    Input(usize),
}

impl Origin {
    fn value(&self, outputs: &[AtomicU64], inputs: &[AtomicU64]) -> f64 {
        match self {
            Origin::Link(at, map) => {
                let v = f64::from_bits(outputs[*at].load(Ordering::Relaxed));
                map.as_ref().map_or(v, |m| m.apply(v))
            }
            Origin::Input(k) => f64::from_bits(inputs[*k].load(Ordering::Relaxed)),
        }
    }
}

/// The Real values that cross one unit's boundary at a communication point.
#[derive(Default)]
struct Boundary {
    /// Its connected outputs (each once, several links may read one), read after its step
    /// into the exchange buffers from `out_at` on.
    outs: Vec<RealRef>,
    out_vals: PaddedValues,
    out_at: usize,
    /// Its inputs set at a communication point (connections' targets, external inputs; a
    /// target driven twice is refused by the resolution) and where each comes from.
    ins: Vec<RealRef>,
    in_vals: PaddedValues,
    origins: Vec<Origin>,
}

impl Boundary {
    /// This unit's part of the pending exchange: its inputs from their origins, set; then its
    /// recorded values read (with `sample`).
    fn exchange(
        &mut self,
        instance: &mut Instance,
        plan: &mut UnitPlan,
        outputs: &[AtomicU64],
        inputs: &[AtomicU64],
        sample: bool,
    ) -> Result<(), FmiError> {
        if !self.ins.is_empty() {
            for (v, origin) in self.in_vals.iter_mut().zip(&self.origins) {
                *v = origin.value(outputs, inputs);
            }
            instance.set_real(&self.ins, &self.in_vals)?;
        }
        if sample {
            plan.read(instance)?;
        }
        Ok(())
    }
}

/// What a phase does.
#[derive(Clone, Copy)]
struct Phase {
    t: f64,
    h: f64,
    /// The pending exchange (inputs set), and with `sample` the recorded values read.
    pending: bool,
    sample: bool,
    /// `fmi2DoStep(t, h)` after it (not at the end of the run).
    step: bool,
    /// The exchange buffer the phase reads (the other is written).
    cur: usize,
}

const PENDING: usize = 1;
const SAMPLE: usize = 2;
const STEP: usize = 4;
const CUR: usize = 8;

/// What the units' threads read in a phase: the master writes it between phases.
struct Context {
    /// The connected outputs, twice (f64 bits): a phase reads one and writes the other. Each
    /// value is written by one thread in one phase and read in the next, after the crew's
    /// meeting (whose Release / Acquire orders these relaxed accesses).
    outputs: [Vec<AtomicU64>; 2],
    /// The external inputs' values at the pending communication point (f64 bits).
    inputs: Vec<AtomicU64>,
    t: AtomicU64,
    h: AtomicU64,
    flags: AtomicUsize,
}

impl Context {
    fn new(n_outputs: usize, n_inputs: usize) -> Context {
        let atomics = |n: usize| (0..n).map(|_| AtomicU64::new(0)).collect::<Vec<_>>();
        Context {
            outputs: [atomics(n_outputs), atomics(n_outputs)],
            inputs: atomics(n_inputs),
            t: AtomicU64::new(0),
            h: AtomicU64::new(0),
            flags: AtomicUsize::new(0),
        }
    }

    fn set(&self, phase: Phase) {
        self.t.store(phase.t.to_bits(), Ordering::Relaxed);
        self.h.store(phase.h.to_bits(), Ordering::Relaxed);
        let bits = [
            (phase.pending, PENDING),
            (phase.sample, SAMPLE),
            (phase.step, STEP),
            (phase.cur == 1, CUR),
        ];
        let flags = bits
            .iter()
            .filter(|(on, _)| *on)
            .fold(0, |f, (_, bit)| f | bit);
        self.flags.store(flags, Ordering::Relaxed);
    }

    fn phase(&self) -> Phase {
        let flags = self.flags.load(Ordering::Relaxed);
        Phase {
            t: f64::from_bits(self.t.load(Ordering::Relaxed)),
            h: f64::from_bits(self.h.load(Ordering::Relaxed)),
            pending: flags & PENDING != 0,
            sample: flags & SAMPLE != 0,
            step: flags & STEP != 0,
            cur: usize::from(flags & CUR != 0),
        }
    }
}

/// One unit on a thread: what it needs for a phase and what its last phase gave.
struct Unit {
    running: RunningUnit,
    plan: UnitPlan,
    bound: Boundary,
    step: Option<Result<StepResult, FmiError>>,
    /// The exchange's set or the sample's read failed (the unit was not stepped).
    error: Option<FmiError>,
    /// The read of its connected outputs after the step failed.
    read_error: Option<FmiError>,
}

impl crew::Member for Unit {
    type Context = Context;

    /// This unit's part of a phase; false if it did not complete its step (or its exchange,
    /// without a step) or something failed.
    fn run(&mut self, context: &Context) -> bool {
        let phase = context.phase();
        let (read, write) = (&context.outputs[phase.cur], &context.outputs[1 - phase.cur]);
        let instance = &mut self.running.instance;
        let b = &mut self.bound;
        if phase.pending
            && let Err(e) = b.exchange(
                instance,
                &mut self.plan,
                read,
                &context.inputs,
                phase.sample,
            )
        {
            (self.step, self.error) = (None, Some(e));
            return false;
        }
        if !phase.step {
            return true;
        }
        let result = instance.do_step(phase.t, phase.h, true);
        let mut completed = matches!(result, Ok(StepResult::Completed));
        if completed && !b.outs.is_empty() {
            match instance.get_real(&b.outs, &mut b.out_vals) {
                Ok(()) => {
                    for (slot, v) in write[b.out_at..].iter().zip(b.out_vals.iter()) {
                        slot.store(v.to_bits(), Ordering::Relaxed);
                    }
                }
                Err(e) => (self.read_error, completed) = (Some(e), false),
            }
        }
        self.step = Some(result);
        completed
    }
}

/// The parallel exchange of a run, before its threads start.
pub(super) struct Plan {
    bounds: Vec<Boundary>,
    n_outputs: usize,
    n_inputs: usize,
    threads: usize,
}

impl Plan {
    /// The exchange of a run on `jobs` > 1 threads, when it can be done by the stepping threads
    /// (see the module documentation); None otherwise. At most one thread per core and per
    /// unit: a thread spinning for a phase on a core another thread needs delays both.
    pub(super) fn new(rt: &RunState, resolved: &Resolved, jobs: usize) -> Option<Plan> {
        let all_in_process = rt
            .units
            .iter()
            .all(|u| matches!(u.instance, Instance::InProcess(_)));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = jobs.min(cores).min(rt.units.len());
        if threads < 2 || !resolved.exchange_independent || !all_in_process {
            return None;
        }
        let mut bounds: Vec<Boundary> = (0..rt.units.len()).map(|_| Boundary::default()).collect();
        // The connected outputs of each unit first (their places are known once all are).
        let mut links = Vec::with_capacity(rt.links.len());
        for link in rt.links {
            let (Port::Real(from), Port::Real(to)) = (link.from, link.to) else {
                return None;
            };
            let outs = &mut bounds[link.from_unit].outs;
            let slot = outs.iter().position(|&r| r == from).unwrap_or_else(|| {
                outs.push(from);
                outs.len() - 1
            });
            links.push((link.to_unit, to, link.from_unit, slot, link.map.clone()));
        }
        let mut n_outputs = 0;
        for b in &mut bounds {
            (b.out_at, b.out_vals) = (n_outputs, PaddedValues::zeros(b.outs.len()));
            n_outputs += b.outs.len();
        }
        for (to_unit, to, from_unit, slot, map) in links {
            let at = bounds[from_unit].out_at + slot;
            let b = &mut bounds[to_unit];
            b.ins.push(to);
            b.origins.push(Origin::Link(at, map));
        }
        for (k, input) in rt.inputs.iter().enumerate() {
            let Port::Real(to) = input.port else {
                return None;
            };
            let b = &mut bounds[input.unit];
            b.ins.push(to);
            b.origins.push(Origin::Input(k));
        }
        for b in &mut bounds {
            b.in_vals = PaddedValues::zeros(b.ins.len());
        }
        Some(Plan {
            bounds,
            n_outputs,
            n_inputs: rt.inputs.len(),
            threads,
        })
    }

    /// Runs `body` (the master's loop) with the units moved to the threads of this plan;
    /// they are back in `rt` when this returns (or after [`Exchange::reclaim`]).
    pub(super) fn run<R>(
        self,
        rt: &mut RunState<'_>,
        body: impl FnOnce(&mut RunState<'_>, &mut Exchange<'_, '_>) -> Result<R, RunError>,
    ) -> Result<R, RunError> {
        let n = rt.units.len();
        let (units, plans) = (std::mem::take(&mut rt.units), std::mem::take(&mut rt.plans));
        let members = units.into_iter().zip(plans).zip(self.bounds);
        let members = members
            .map(|((running, plan), bound)| Unit {
                running,
                plan,
                bound,
                step: None,
                error: None,
                read_error: None,
            })
            .collect();
        let context = Context::new(self.n_outputs, self.n_inputs);
        let (result, left) = Crew::run(members, self.threads, context, |leader| {
            let mut exchange = Exchange {
                leader,
                read_errors: (0..n).map(|_| None).collect(),
                read_error_pending: false,
                pending: false,
                cur: 0,
            };
            body(rt, &mut exchange)
        });
        put_back(rt, left);
        result
    }
}

/// The units back in the run's state, in order.
fn put_back(rt: &mut RunState, units: Vec<Unit>) {
    for unit in units {
        rt.units.push(unit.running);
        rt.plans.push(unit.plan);
    }
}

/// The master's side of the exchange during the run.
pub(super) struct Exchange<'l, 'c> {
    leader: &'l mut Leader<'c, Unit>,
    /// Errors of the connected outputs' reads of the last step, reported at the next exchange.
    read_errors: Vec<Option<FmiError>>,
    read_error_pending: bool,
    /// An exchange (and the sample) waits for the next phase.
    pending: bool,
    cur: usize,
}

impl Exchange<'_, '_> {
    /// One phase on every unit: the step results in the order of the units, none when every
    /// unit completed (the common case), and the first exchange error; the read errors are
    /// kept for the next exchange.
    fn phase(
        &mut self,
        phase: Phase,
    ) -> (Vec<Option<Result<StepResult, FmiError>>>, Option<FmiError>) {
        self.leader.context().set(phase);
        let mut steps = Vec::new();
        if self.leader.phase() {
            return (steps, None);
        }
        steps.reserve(self.read_errors.len());
        let mut first_error = None;
        let (mut read_errors, pending) =
            (self.read_errors.iter_mut(), &mut self.read_error_pending);
        self.leader.for_each(|unit| {
            steps.push(unit.step.take());
            first_error = first_error.take().or(unit.error.take());
            if let Some(slot) = read_errors.next() {
                *slot = unit.read_error.take();
                *pending |= slot.is_some();
            }
        });
        (steps, first_error)
    }

    /// The sample read in the last phase to the observers.
    fn publish(&self, rt: &mut RunState, t: f64, sample: bool) -> Result<(), RunError> {
        if sample {
            self.leader
                .for_each(|unit| unit.plan.write_into(&mut rt.values));
        }
        rt.observe(t)
    }

    /// The parallel phase: the pending exchange at `t` (see [`Exchange::exchange`]) and the
    /// reads of the sample at `t`, then `fmi2DoStep(t, h)` of every unit and the read of its
    /// connected outputs; the step results in the order of the units, or none when every unit
    /// completed its step. With the pending exchange, the sample at `t` goes to the observers
    /// before this returns.
    pub(super) fn step_all(
        &mut self,
        rt: &mut RunState,
        t: f64,
        h: f64,
    ) -> Result<Vec<Option<Result<StepResult, FmiError>>>, RunError> {
        let pending = std::mem::take(&mut self.pending);
        let sample = pending && !rt.values.is_empty();
        let cur = self.cur;
        let (steps, error) = self.phase(Phase {
            t,
            h,
            pending,
            sample,
            step: true,
            cur,
        });
        self.cur = 1 - cur;
        if let Some(error) = error {
            return Err(RunError::Fmi { t, error });
        }
        if pending {
            self.publish(rt, t, sample)?;
        }
        Ok(steps)
    }

    /// At the communication point `t` after a step: input jumps at `t` take effect and the
    /// external inputs are evaluated; the next [`Exchange::step_all`] (or [`Exchange::finish`])
    /// sets the inputs and reads the sample at `t`.
    pub(super) fn exchange(&mut self, rt: &mut RunState, t: f64) -> Result<(), RunError> {
        if std::mem::take(&mut self.read_error_pending)
            && let Some(error) = self.read_errors.iter_mut().find_map(Option::take)
        {
            return Err(RunError::Fmi { t, error });
        }
        rt.jumps_applied_at = t;
        for (v, input) in self.leader.context().inputs.iter().zip(rt.inputs) {
            let value = input.signal.value(t, rt.jumps_applied_at);
            v.store(value.to_bits(), Ordering::Relaxed);
        }
        self.pending = true;
        Ok(())
    }

    /// The pending exchange and the sample at `t`, the end of the run (no step follows).
    pub(super) fn finish(&mut self, rt: &mut RunState, t: f64) -> Result<(), RunError> {
        self.pending = false;
        let sample = !rt.values.is_empty();
        let phase = Phase {
            t,
            h: 0.0,
            pending: true,
            sample,
            step: false,
            cur: self.cur,
        };
        if let Some(error) = self.phase(phase).1 {
            return Err(RunError::Fmi { t, error });
        }
        self.publish(rt, t, sample)
    }

    /// The units back in `rt` (no phase may follow): where the run ends early, to report and
    /// sample them as the serial master does.
    pub(super) fn reclaim(&mut self, rt: &mut RunState) {
        put_back(rt, self.leader.take());
    }
}
