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
//! The units are split once into contiguous shares, one per thread, and each thread keeps its
//! share for the whole run (the master's own thread steps the first): an instance stays in one
//! core's cache, and a phase costs the threads one meeting, the master waiting for the others'
//! count of finished phases. Between phases a thread spins for the next one, then sleeps (a run
//! whose observers take long between two steps does not keep a core busy). A communication
//! step of a hundred small FMUs lasts tens of microseconds, as long as waking a sleeping thread
//! does: handing each phase to a work-stealing pool, whose workers moved the instances between
//! cores and slept between steps, made `--jobs 2` no faster than `--jobs 1` (BENCHMARKS.md, ISO).
//!
//! Used when every instance runs in process, every connection and external input is Real, and
//! the run is not paced (an FMU must not step ahead of the wall clock) nor rolled back; otherwise
//! the stepping is parallel and the exchange serial (`host::parallel::step_all`).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

use super::run_state::{RunState, RunningUnit, UnitPlan};
use crate::importer::{FmiError, Instance, RealRef, StepResult};
use crate::system::RunError;
use crate::system::graph::{Port, Resolved};
use crate::system::scenario::LinkMap;

/// How long a thread spins for the next phase before it sleeps: the master's sampling and
/// checks between two phases take microseconds; an observer that writes a file may take longer.
const SPIN: Duration = Duration::from_micros(200);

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
    out_vals: Vec<f64>,
    out_at: usize,
    /// Its inputs set at a communication point (connections' targets, external inputs; a
    /// target driven twice is refused by the resolution) and where each comes from.
    ins: Vec<RealRef>,
    in_vals: Vec<f64>,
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

/// What a phase does; the master writes it before it starts the phase.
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

/// One unit on a thread: what it needs for a phase and what its last phase gave.
struct Member {
    unit: RunningUnit,
    plan: UnitPlan,
    bound: Boundary,
    step: Option<Result<StepResult, FmiError>>,
    /// The exchange's set or the sample's read failed (the unit was not stepped).
    error: Option<FmiError>,
    /// The read of its connected outputs after the step failed.
    read_error: Option<FmiError>,
}

impl Member {
    /// This unit's part of a phase; false if it did not complete its step (or its exchange,
    /// without a step) or something failed.
    fn run(&mut self, phase: Phase, shared: &Shared) -> bool {
        let (read, write) = (&shared.outputs[phase.cur], &shared.outputs[1 - phase.cur]);
        let instance = &mut self.unit.instance;
        let b = &mut self.bound;
        if phase.pending
            && let Err(e) = b.exchange(instance, &mut self.plan, read, &shared.inputs, phase.sample)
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
                    for (slot, v) in write[b.out_at..].iter().zip(&b.out_vals) {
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

/// The units one thread steps (contiguous in the order of the units).
#[derive(Default)]
struct Share {
    members: VecDeque<Member>,
    /// Time spent in phases since the master last balanced the shares.
    busy: Duration,
}

impl Share {
    /// The phase on this share's units; false if one of them did not complete.
    fn run(&mut self, phase: Phase, shared: &Shared) -> bool {
        let start = Instant::now();
        let mut completed = true;
        for member in &mut self.members {
            completed &= member.run(phase, shared);
        }
        self.busy += start.elapsed();
        completed
    }

    /// The mean time of one unit's phase on this share's thread.
    fn per_unit(&self) -> f64 {
        self.busy.as_secs_f64() / self.members.len().max(1) as f64
    }
}

/// What the threads share during a run.
struct Shared {
    shares: Vec<Mutex<Share>>,
    /// The connected outputs, twice (f64 bits): a phase reads one and writes the other. Each
    /// value is written by one thread in one phase and read in the next, after the meeting
    /// (whose Release / Acquire orders these relaxed accesses).
    outputs: [Vec<AtomicU64>; 2],
    /// The external inputs' values at the pending communication point (f64 bits), written by
    /// the master between phases.
    inputs: Vec<AtomicU64>,
    /// The phase, written by the master before it counts up `generation`.
    t: AtomicU64,
    h: AtomicU64,
    flags: AtomicUsize,
    /// Phases started; per share the last phase someone started on it; shares finished (all
    /// phases counted together).
    generation: AtomicU64,
    claimed: Vec<AtomicU64>,
    finished: AtomicU64,
    /// Shares that finished a phase with a unit that did not complete (all phases counted):
    /// unchanged by a phase, the master need not look at the units' results (which then stay
    /// in their thread's cache).
    incomplete: AtomicU64,
    /// Per thread: it sleeps (or is about to) until unparked.
    sleeping: Vec<AtomicBool>,
    quit: AtomicBool,
    /// A thread panicked: the master must not wait for it.
    broken: AtomicBool,
}

/// Phases between two looks at the shares' balance, and the time in phases (all shares) that
/// must have passed since the last move.
const BALANCE_EVERY: u64 = 64;
const BALANCE_AFTER: Duration = Duration::from_millis(2);

const PENDING: usize = 1;
const SAMPLE: usize = 2;
const STEP: usize = 4;
const CUR: usize = 8;

impl Shared {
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

    /// Share `k`'s part of phase `g`, unless another thread started it already; with a thread
    /// per share that is its own, but a thread that is not running when the phase starts (the
    /// cores busy with other work) must not hold the others up: whoever is free first takes it.
    fn try_run(&self, k: usize, g: u64) -> bool {
        let claim = self.claimed[k].compare_exchange(g - 1, g, Ordering::AcqRel, Ordering::Relaxed);
        if claim.is_err() {
            return false;
        }
        // Claimed before phase g ended, so the phase read is g's (the master writes the next
        // one only when every share of g is finished).
        if !lock(&self.shares[k]).run(self.phase(), self) {
            self.incomplete.fetch_add(1, Ordering::Relaxed);
        }
        self.finished.fetch_add(1, Ordering::Release);
        true
    }

    /// Every share of phase `g` not yet started, `first` first.
    fn run_all(&self, first: usize, g: u64) {
        let n = self.shares.len();
        for k in (0..n).map(|j| (first + j) % n) {
            self.try_run(k, g);
        }
    }

    /// A thread's loop: each phase on its share (and any other not yet started), until the
    /// master quits.
    fn serve(&self, k: usize) {
        struct Leaving<'a>(&'a Shared);
        impl Drop for Leaving<'_> {
            fn drop(&mut self) {
                if thread::panicking() {
                    self.0.broken.store(true, Ordering::Release);
                }
            }
        }
        let _leaving = Leaving(self);
        let mut seen = 0;
        loop {
            let mut spins: u32 = 0;
            let mut since: Option<Instant> = None;
            loop {
                let g = self.generation.load(Ordering::Acquire);
                if g != seen {
                    seen = g;
                    break;
                }
                if self.quit.load(Ordering::Acquire) {
                    return;
                }
                std::hint::spin_loop();
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(64)
                    && since.get_or_insert_with(Instant::now).elapsed() > SPIN
                {
                    // SeqCst pairs with the master's: either it sees `sleeping` and unparks
                    // this thread, or this thread sees the new generation (or quit) here.
                    self.sleeping[k].store(true, Ordering::SeqCst);
                    if self.generation.load(Ordering::SeqCst) == seen
                        && !self.quit.load(Ordering::SeqCst)
                    {
                        thread::park();
                    }
                    self.sleeping[k].store(false, Ordering::SeqCst);
                    since = None;
                }
            }
            self.run_all(k, seen);
        }
    }
}

fn lock(share: &Mutex<Share>) -> MutexGuard<'_, Share> {
    // A poisoned share is one whose thread panicked; the master stops at `broken` first.
    share.lock().unwrap_or_else(|e| e.into_inner())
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
        let cores = thread::available_parallelism().map_or(1, |n| n.get());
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
            (b.out_at, b.out_vals) = (n_outputs, vec![0.0; b.outs.len()]);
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
            b.in_vals = vec![0.0; b.ins.len()];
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
        body: impl FnOnce(&mut RunState<'_>, &mut Exchange<'_>) -> Result<R, RunError>,
    ) -> Result<R, RunError> {
        let n = rt.units.len();
        let (units, plans) = (std::mem::take(&mut rt.units), std::mem::take(&mut rt.plans));
        let mut members =
            units
                .into_iter()
                .zip(plans)
                .zip(self.bounds)
                .map(|((unit, plan), bound)| {
                    let (step, error, read_error) = (None, None, None);
                    Member {
                        unit,
                        plan,
                        bound,
                        step,
                        error,
                        read_error,
                    }
                });
        // Contiguous shares of (nearly) equal size, the first thread's first.
        let shares = (0..self.threads)
            .map(|k| {
                let len = n * (k + 1) / self.threads - n * k / self.threads;
                let members = members.by_ref().take(len).collect();
                Mutex::new(Share {
                    members,
                    busy: Duration::ZERO,
                })
            })
            .collect();
        let atomics = |n: usize| (0..n).map(|_| AtomicU64::new(0)).collect::<Vec<_>>();
        let shared = Shared {
            shares,
            outputs: [atomics(self.n_outputs), atomics(self.n_outputs)],
            inputs: atomics(self.n_inputs),
            t: AtomicU64::new(0),
            h: AtomicU64::new(0),
            flags: AtomicUsize::new(0),
            generation: AtomicU64::new(0),
            claimed: (0..self.threads).map(|_| AtomicU64::new(0)).collect(),
            finished: AtomicU64::new(0),
            incomplete: AtomicU64::new(0),
            sleeping: (0..self.threads).map(|_| AtomicBool::new(false)).collect(),
            quit: AtomicBool::new(false),
            broken: AtomicBool::new(false),
        };
        let result = thread::scope(|scope| {
            let mut threads = Vec::with_capacity(self.threads - 1);
            for k in 1..self.threads {
                let shared = &shared;
                let spawned = thread::Builder::new()
                    .name(format!("runner-step-{k}"))
                    .spawn_scoped(scope, move || shared.serve(k));
                match spawned {
                    Ok(handle) => threads.push(handle.thread().clone()),
                    // No thread to be had: this one steps that share too.
                    Err(_) => break,
                }
            }
            let mut exchange = Exchange {
                shared: &shared,
                threads,
                read_errors: (0..n).map(|_| None).collect(),
                read_error_pending: false,
                incomplete: 0,
                pending: false,
                cur: 0,
                phases: 0,
            };
            let result = body(rt, &mut exchange);
            shared.quit.store(true, Ordering::SeqCst);
            for thread in &exchange.threads {
                thread.unpark();
            }
            result
        });
        Exchange::put_back(&shared, rt);
        result
    }
}

/// The master's side of the threads during the run.
pub(super) struct Exchange<'s> {
    shared: &'s Shared,
    /// The other threads (share k + 1 each); a share without one is stepped by the master.
    threads: Vec<Thread>,
    /// Errors of the connected outputs' reads of the last step, reported at the next exchange.
    read_errors: Vec<Option<FmiError>>,
    read_error_pending: bool,
    /// `Shared::incomplete` after the last phase.
    incomplete: u64,
    /// An exchange (and the sample) waits for the next phase.
    pending: bool,
    cur: usize,
    phases: u64,
}

impl Exchange<'_> {
    /// One phase on every share (this thread's and those without a thread, then waiting for
    /// the others): the step results in the order of the units, none when every unit completed
    /// (the common case), and the first exchange error; the read errors are kept for the next
    /// exchange.
    fn phase(
        &mut self,
        phase: Phase,
    ) -> (Vec<Option<Result<StepResult, FmiError>>>, Option<FmiError>) {
        let s = self.shared;
        s.t.store(phase.t.to_bits(), Ordering::Relaxed);
        s.h.store(phase.h.to_bits(), Ordering::Relaxed);
        let flags = [
            (phase.pending, PENDING),
            (phase.sample, SAMPLE),
            (phase.step, STEP),
        ]
        .iter()
        .fold(if phase.cur == 1 { CUR } else { 0 }, |f, &(on, bit)| {
            if on { f | bit } else { f }
        });
        s.flags.store(flags, Ordering::Relaxed);
        self.phases += 1;
        s.generation.fetch_add(1, Ordering::SeqCst);
        for (k, thread) in self.threads.iter().enumerate() {
            if s.sleeping[k + 1].load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        s.run_all(0, self.phases);
        let target = self.phases * s.shares.len() as u64;
        let start = Instant::now();
        let mut spins: u32 = 0;
        while s.finished.load(Ordering::Acquire) < target {
            assert!(
                !s.broken.load(Ordering::Acquire),
                "a stepping thread of the parallel Jacobi master panicked"
            );
            spins = spins.wrapping_add(1);
            if spins >= 64 && start.elapsed() > SPIN {
                // The other thread is not running (more threads than free cores): let it.
                thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        if self.phases.is_multiple_of(BALANCE_EVERY) {
            self.balance();
        }
        // Each share's units' results are looked at only if one of them did not complete.
        let mut steps = Vec::new();
        let mut first_error = None;
        let incomplete = s.incomplete.load(Ordering::Relaxed);
        if incomplete == self.incomplete {
            return (steps, None);
        }
        self.incomplete = incomplete;
        steps.reserve(self.read_errors.len());
        let mut read_errors = self.read_errors.iter_mut();
        for share in &s.shares {
            let mut share = lock(share);
            let share = &mut *share;
            for member in &mut share.members {
                steps.push(member.step.take());
                first_error = first_error.or(member.error.take());
                if let Some(slot) = read_errors.next() {
                    *slot = member.read_error.take();
                    self.read_error_pending |= slot.is_some();
                }
            }
        }
        (steps, first_error)
    }

    /// Between two phases: where a share took longer than the next one by more than one and a
    /// half of their units, units move across their boundary (the shares stay
    /// contiguous, in the order of the units). Units differ in cost and cores in speed (on a
    /// shared machine one core may be slower for a while): equal counts would leave the
    /// others waiting for the slowest.
    fn balance(&mut self) {
        let s = self.shared;
        // Too short a time measured says more about the machine's noise than the units.
        let measured: Duration = s.shares.iter().map(|share| lock(share).busy).sum();
        if measured < BALANCE_AFTER {
            return;
        }
        for pair in s.shares.windows(2) {
            let (mut a, mut b) = (lock(&pair[0]), lock(&pair[1]));
            // Each unit moved narrows the gap by about the two threads' costs of a unit; only
            // a gap of more than 1.5 units' worth moves any (none to and fro).
            let (ta, tb) = (a.busy.as_secs_f64(), b.busy.as_secs_f64());
            let per_pair = a.per_unit() + b.per_unit();
            if per_pair <= 0.0 {
                continue;
            }
            let moves = ((ta - tb).abs() / per_pair + 0.25) as usize;
            if ta > tb {
                for _ in 0..moves.min(a.members.len().saturating_sub(1)) {
                    if let Some(last) = a.members.pop_back() {
                        b.members.push_front(last);
                    }
                }
            } else {
                for _ in 0..moves.min(b.members.len().saturating_sub(1)) {
                    a.members.extend(b.members.pop_front());
                }
            }
        }
        for share in &s.shares {
            lock(share).busy = Duration::ZERO;
        }
    }

    /// The sample read in the last phase to the observers.
    fn publish(&self, rt: &mut RunState, t: f64, sample: bool) -> Result<(), RunError> {
        if sample {
            for share in &self.shared.shares {
                for member in &lock(share).members {
                    member.plan.write_into(&mut rt.values);
                }
            }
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
        for (v, input) in self.shared.inputs.iter().zip(rt.inputs) {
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
        Self::put_back(self.shared, rt);
    }

    fn put_back(shared: &Shared, rt: &mut RunState) {
        for share in &shared.shares {
            let mut share = lock(share);
            for member in share.members.drain(..) {
                rt.units.push(member.unit);
                rt.plans.push(member.plan);
            }
        }
    }
}
