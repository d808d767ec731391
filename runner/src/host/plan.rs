//! Steps planned ahead: a hosted CoSimulation instance that nothing feeds (no connection into
//! it, no external input) gets the same calls at every communication point until the stop
//! time: fmi2DoStep(t_n, h_n), then the same reads. The master says so ([`StepPlan`], told
//! before its loop); the host then runs a chunk of those steps per round trip, each followed by
//! the planned reads, and the master's calls are served from the answer without a round trip.
//!
//! - Learning: the first step goes as usual; the reads the master makes after it (fmi2GetReal,
//!   fmi2GetInteger, fmi2GetBoolean: its recorded outputs, the sources of its links) are the
//!   planned reads. Any other call before the second step ends the plan (nothing is lost: the
//!   host did only what the master asked).
//! - Running: from the second step on, the host is asked for chunks of steps (a few at first,
//!   so that a short run and its first samples are not delayed, doubling up to [`MAX_CHUNK`]).
//!   The next chunk is asked for as soon as one arrives, before it is served: the host steps
//!   while the master records. The host stops a chunk at the first call that is not ok (a
//!   discarded or terminated step, an error), which reaches the master at that step.
//! - A crash or a call timeout mid-chunk: the host publishes each completed call (shm's
//!   progress), so the steps before the fault are still served, and the fault is reported at
//!   the call that did not complete, at its time, as without a plan.
//! - Between two steps the master may make any of the planned reads, in any order, any number
//!   of times (a unit that another unit's termination ends is sampled without the exchange
//!   reads before): gets do not change the FMU's state, and nothing is set into an unfed
//!   instance, so each is served with what the host read after that step.
//! - Leaving the plan: any other call (anything but the planned fmi2DoStep and reads) ends it.
//!   When the host has taken no step beyond the master's, the call simply goes to the host.
//!   Otherwise the host has stepped ahead of the master: only fmi2Terminate, fmi2Reset and
//!   fmi2FreeInstance may follow, and any other call is an error saying why (never a value
//!   from a later time). The master leaves the plan early only when the run stops (cancelled,
//!   an error, an observer that failed, another unit that ended the run), which then makes
//!   none of these other calls.

use std::cell::Cell;
use std::collections::VecDeque;

use super::HostedInstance;
use super::shm::CAPACITY;
use super::wire::{Malformed, Put, Reader, function_name, op};
use crate::importer::{FmiError, Interface, LogMessage, Status, StepResult};

/// The most steps of one chunk.
const MAX_CHUNK: u32 = 256;
/// The steps of the first chunk (doubling from there).
const FIRST_CHUNK: u32 = 4;
/// The most reads after each step that a plan takes.
const MAX_READS: usize = 16;

/// The communication points of the CoSimulation master: t0 + n h, the last one the stop time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    pub t0: f64,
    /// The communication step [s].
    pub h: f64,
    pub t_stop: f64,
}

impl StepPlan {
    pub fn new(t0: f64, h: f64, t_stop: f64) -> StepPlan {
        StepPlan { t0, h, t_stop }
    }

    /// From the `n`th communication point `t`: the next point and the step to it, exactly as
    /// the master's loop computes them (system/master/cs.rs, bit for bit); None at the stop.
    pub fn next(&self, n: u64, t: f64) -> Option<(f64, f64)> {
        let eps = 1e-12 * self.t_stop.abs().max(1.0);
        // `t < t_stop - eps` is the loop's condition (false for a NaN as well).
        if t.partial_cmp(&(self.t_stop - eps)) != Some(std::cmp::Ordering::Less) {
            return None;
        }
        let mut t_next = self.t0 + (n + 1) as f64 * self.h;
        if t_next > self.t_stop - eps {
            t_next = self.t_stop;
        }
        Some((t_next, t_next - t))
    }
}

/// Requests, chunks and steps served from chunks on this thread (for tests: the planned path
/// is taken, and the round trips it saves).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanStats {
    /// Requests sent to hosts (round trips), chunks included.
    pub requests: u64,
    pub chunks: u64,
    /// fmi2DoStep calls answered from a chunk.
    pub planned_steps: u64,
}

thread_local! {
    static STATS: Cell<PlanStats> = const { Cell::new(PlanStats { requests: 0, chunks: 0, planned_steps: 0 }) };
}

/// The counts of this thread so far.
pub fn stats() -> PlanStats {
    STATS.with(Cell::get)
}

pub(super) fn count(f: impl FnOnce(&mut PlanStats)) {
    STATS.with(|s| {
        let mut v = s.get();
        f(&mut v);
        s.set(v);
    });
}

/// A read the master makes after every step: fmi2GetReal, fmi2GetInteger or fmi2GetBoolean
/// (the operation code) of these value references.
pub(super) struct Read {
    code: u8,
    vrs: Vec<u32>,
}

/// The values of one planned read.
#[derive(Clone)]
pub(super) enum Values {
    Real(Vec<f64>),
    Integer(Vec<i32>),
    Boolean(Vec<bool>),
}

/// One step of a chunk as the host answered it.
struct Step {
    t: f64,
    h: f64,
    result: Result<StepResult, FmiError>,
    /// The planned reads after it, as far as the host got (it stops at an error).
    reads: Vec<Result<Values, FmiError>>,
    messages: Vec<LogMessage>,
}

/// Where a hosted instance is with its plan.
pub(super) enum Planned {
    /// Told; `stepped` once the first step went as usual: the reads since are the planned ones.
    Learning {
        plan: StepPlan,
        n: u64,
        t: f64,
        stepped: bool,
        reads: Vec<Read>,
    },
    Running(Box<Running>),
    /// Left while the host was ahead: only terminate, reset and free may follow.
    Abandoned {
        master_t: f64,
        host_t: f64,
    },
}

pub(super) struct Running {
    plan: StepPlan,
    reads: Vec<Read>,
    /// The next step to ask for (its index and time); None once the plan is over (the stop
    /// time, a call that was not ok, a crash).
    next: Option<(u64, f64)>,
    /// The chunk asked for: its first step's index and time.
    in_flight: Option<(u64, f64)>,
    chunk: u32,
    max_chunk: u32,
    steps: VecDeque<Step>,
    /// The answers to the planned reads after the step served last, in plan order (fewer
    /// when the host stopped or died among them).
    current: Vec<Result<Values, FmiError>>,
    master_t: f64,
    host_t: f64,
}

impl Running {
    /// Whether the host has taken no step beyond the master's (reads change nothing).
    fn in_sync(&self) -> bool {
        self.in_flight.is_none() && self.steps.is_empty()
    }
}

impl HostedInstance {
    /// The master's plan for this instance (see the module comment); ignored unless the
    /// instance is CoSimulation and has no plan yet.
    pub fn plan_steps(&mut self, plan: StepPlan) {
        if self.interface == Interface::CoSimulation && self.plan.is_none() {
            self.plan = Some(Planned::Learning {
                plan,
                n: 0,
                t: plan.t0,
                stepped: false,
                reads: Vec::new(),
            });
        }
    }

    /// Before a call that is not served by the plan (see `push`): ends the plan, and
    /// remembers the refusal that the call's sending reports when the host was ahead.
    pub(super) fn off_plan(&mut self, code: u8) {
        let Some(plan) = &self.plan else {
            return;
        };
        // While learning, the step and the reads go to the host as usual (they are checked
        // against the plan before).
        let planned = matches!(
            code,
            op::DO_STEP | op::GET_REAL | op::GET_INTEGER | op::GET_BOOLEAN
        );
        if planned && matches!(plan, Planned::Learning { .. }) {
            return;
        }
        self.refused = self.leave_plan(code).err();
    }

    /// Ends the plan before the call `code`: Err(refusal) when the host is ahead of the
    /// master and `code` may not follow.
    fn leave_plan(&mut self, code: u8) -> Result<(), FmiError> {
        let may_follow = matches!(code, op::TERMINATE | op::RESET | op::FREE);
        let (master_t, host_t) = match self.plan.take() {
            None | Some(Planned::Learning { .. }) => return Ok(()),
            Some(Planned::Running(mut r)) => {
                r.next = None;
                self.collect(&mut r);
                if self.crashed.is_some() || r.in_sync() || matches!(code, op::RESET | op::FREE) {
                    return Ok(());
                }
                (r.master_t, r.host_t)
            }
            Some(Planned::Abandoned { master_t, host_t }) => {
                if matches!(code, op::RESET | op::FREE) {
                    return Ok(());
                }
                (master_t, host_t)
            }
        };
        self.plan = Some(Planned::Abandoned { master_t, host_t });
        if may_follow {
            return Ok(());
        }
        Err(FmiError {
            instance: self.name.clone(),
            function: function_name(code),
            status: Status::Error,
            messages: vec![format!(
                "called after the master left the steps planned to the stop time at t = \
                 {master_t} s while the instance had stepped ahead to t = {host_t} s: only \
                 fmi2Terminate, fmi2Reset and fmi2FreeInstance may follow (the master leaves \
                 the plan only when the run stops)"
            )],
            crashed: false,
        })
    }

    /// fmi2DoStep(t, h) on the plan: Some(result) when served by it, None when the call goes
    /// to the host as usual.
    pub(super) fn planned_step(
        &mut self,
        t: f64,
        h: f64,
        no_set_fmu_state_prior: bool,
    ) -> Option<Result<StepResult, FmiError>> {
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        match self.plan.take()? {
            Planned::Learning {
                plan,
                n,
                t: t_plan,
                stepped,
                reads,
            } => {
                let point = plan.next(n, t_plan);
                let planned = no_set_fmu_state_prior
                    && self.ops.is_empty()
                    && point.is_some_and(|(_, step)| same(t, t_plan) && same(h, step));
                let (Some((t_next, _)), true) = (point, planned) else {
                    return None;
                };
                if !stepped {
                    self.plan = Some(Planned::Learning {
                        plan,
                        n: n + 1,
                        t: t_next,
                        stepped: true,
                        reads,
                    });
                    return None;
                }
                let per_step: usize = 16 + reads.iter().map(|r| 8 + 8 * r.vrs.len()).sum::<usize>();
                let mut running = Box::new(Running {
                    plan,
                    reads,
                    next: Some((n, t)),
                    in_flight: None,
                    chunk: FIRST_CHUNK,
                    max_chunk: ((CAPACITY / 4 / per_step) as u32).clamp(1, MAX_CHUNK),
                    steps: VecDeque::new(),
                    current: Vec::new(),
                    master_t: t,
                    host_t: t,
                });
                if let Err(e) = self.request(&mut running) {
                    return Some(Err(e));
                }
                self.serve_step(running, t, h)
            }
            Planned::Running(running) => {
                if !no_set_fmu_state_prior {
                    self.plan = Some(Planned::Running(running));
                    return self.leave_plan(op::DO_STEP).err().map(Err);
                }
                self.serve_step(running, t, h)
            }
            abandoned => {
                self.plan = Some(abandoned);
                None
            }
        }
    }

    fn serve_step(
        &mut self,
        mut r: Box<Running>,
        t: f64,
        h: f64,
    ) -> Option<Result<StepResult, FmiError>> {
        if r.steps.is_empty() {
            self.collect(&mut r);
        }
        let planned = r
            .steps
            .front()
            .is_some_and(|s| s.t.to_bits() == t.to_bits() && s.h.to_bits() == h.to_bits());
        if !planned {
            if r.steps.is_empty() {
                if let Some(crashed) = &self.crashed {
                    return Some(Err(crashed.clone()));
                }
                // The plan is over and the host did just what the master asked.
                if r.in_sync() {
                    return None;
                }
            }
            self.plan = Some(Planned::Running(r));
            return self.leave_plan(op::DO_STEP).err().map(Err);
        }
        let step = r.steps.pop_front()?;
        self.remember(step.messages);
        r.master_t = t + h;
        r.current = step.reads;
        count(|s| s.planned_steps += 1);
        self.plan = Some(Planned::Running(r));
        Some(step.result)
    }

    /// A read (`code`, `vrs`) on the plan: Some(values) when served by it.
    pub(super) fn planned_read(
        &mut self,
        code: u8,
        vrs: impl ExactSizeIterator<Item = u32> + Clone,
    ) -> Option<Result<Values, FmiError>> {
        match self.plan.as_mut()? {
            Planned::Learning {
                stepped: true,
                reads,
                ..
            } => {
                if reads.len() < MAX_READS {
                    reads.push(Read {
                        code,
                        vrs: vrs.collect(),
                    });
                } else {
                    self.plan = None;
                }
                None
            }
            Planned::Learning { .. } | Planned::Abandoned { .. } => None,
            Planned::Running(r) => {
                let Some(k) = r
                    .reads
                    .iter()
                    .position(|read| read.code == code && read.vrs.iter().copied().eq(vrs.clone()))
                else {
                    // Ok: the plan ended in sync with the host, the call goes as usual.
                    return self.leave_plan(code).err().map(Err);
                };
                match (r.current.get(k), &self.crashed) {
                    (Some(values), _) => Some(values.clone()),
                    (None, Some(crashed)) => Some(Err(crashed.clone())),
                    // The host stopped before this read (at an error or a step not completed),
                    // in sync with the master: the read goes as usual.
                    (None, None) => self.leave_plan(code).err().map(Err),
                }
            }
        }
    }

    fn malformed_plan(&self, code: u8) -> FmiError {
        FmiError {
            instance: self.name.clone(),
            function: function_name(code),
            status: Status::Fatal,
            messages: vec!["the host's planned steps are malformed (a bug in the runner)".into()],
            crashed: false,
        }
    }

    /// Asks the host for the next chunk of steps (if the plan has more).
    fn request(&mut self, r: &mut Running) -> Result<(), FmiError> {
        let Some((n, t)) = r.next else {
            return Ok(());
        };
        let b = self.push(op::STEPS);
        b.put_f64(r.plan.t0);
        b.put_f64(r.plan.h);
        b.put_f64(r.plan.t_stop);
        b.put_u64(n);
        b.put_f64(t);
        b.put_u32(r.chunk);
        b.put_u32(r.reads.len() as u32);
        for read in &r.reads {
            b.put_u8(read.code);
            b.put_u32s(read.vrs.iter().copied());
        }
        r.chunk = (r.chunk * 2).min(r.max_chunk);
        self.region.clear_progress();
        self.send()?;
        r.in_flight = Some((n, t));
        count(|s| s.chunks += 1);
        Ok(())
    }

    /// Waits for the chunk in flight and queues its steps; asks for the next chunk at once
    /// (unless the plan is over). A host that died or hung: the steps it completed, then the
    /// crash at the call that did not complete.
    fn collect(&mut self, r: &mut Running) {
        let Some((n0, t0)) = r.in_flight.take() else {
            return;
        };
        let died = self.wait_answer().err();
        let mut response = std::mem::take(&mut self.response);
        match died {
            None => {
                self.region
                    .read(super::shm::Direction::ToRunner, &mut response);
                // Planned steps send their messages with each step; the trailer is empty.
                response.truncate(response.len().saturating_sub(8));
            }
            Some(_) => self.region.read_progress(&mut response),
        }
        self.in_flight.clear();
        let parsed = self.parse_steps(r, &response, n0, t0);
        self.response = response;
        match (died, parsed) {
            (Some(cause), parsed) => {
                r.next = None;
                self.crashed = Some(FmiError {
                    instance: self.name.clone(),
                    function: parsed.unwrap_or(function_name(op::DO_STEP)),
                    status: Status::Fatal,
                    messages: vec![cause],
                    crashed: true,
                });
            }
            (None, Err(Malformed)) => {
                r.next = None;
                self.crashed = Some(self.malformed_plan(op::DO_STEP));
            }
            (None, Ok(_)) => {
                if let Err(e) = self.request(r) {
                    self.crashed = Some(e);
                    r.next = None;
                }
            }
        }
    }

    /// Queues the steps of an answer (or of the part a dead host completed) from step `n`
    /// at `t`; sets where the plan goes on. Returns the function the answer stops in when it
    /// stops inside a step (the host died there), else fmi2DoStep.
    fn parse_steps(
        &self,
        r: &mut Running,
        bytes: &[u8],
        mut n: u64,
        mut t: f64,
    ) -> Result<&'static str, Malformed> {
        let mut rd = Reader::new(bytes);
        while !rd.is_empty() {
            let (t_next, h) = r.plan.next(n, t).ok_or(Malformed)?;
            let result = match rd.u8()? {
                0 => Ok(rd.step()?),
                _ => Err(rd.error(&self.name)?),
            };
            let mut ok = matches!(result, Ok(StepResult::Completed));
            let mut reads = Vec::new();
            if ok {
                for read in &r.reads {
                    if rd.is_empty() {
                        r.steps.push_back(Step {
                            t,
                            h,
                            result,
                            reads,
                            messages: Vec::new(),
                        });
                        return Ok(function_name(read.code));
                    }
                    if rd.u8()? != 0 {
                        reads.push(Err(rd.error(&self.name)?));
                        ok = false;
                        break;
                    }
                    reads.push(Ok(values(read.code, &mut rd)?));
                }
            }
            let messages = if rd.is_empty() {
                Vec::new()
            } else {
                rd.messages()?
            };
            r.steps.push_back(Step {
                t,
                h,
                result,
                reads,
                messages,
            });
            r.host_t = t_next;
            if !ok {
                r.next = None;
                return Ok(function_name(op::DO_STEP));
            }
            n += 1;
            t = t_next;
        }
        r.next = r.next.and(r.plan.next(n, t).map(|_| (n, t)));
        Ok(function_name(op::DO_STEP))
    }
}

/// The values of a read as the host answered it (the encoding of `host::child`).
fn values(code: u8, rd: &mut Reader<'_>) -> Result<Values, Malformed> {
    Ok(match code {
        op::GET_REAL => {
            let mut v = Vec::new();
            rd.f64s_into(&mut v)?;
            Values::Real(v)
        }
        op::GET_INTEGER => {
            let mut v = Vec::new();
            rd.u32s_into(&mut v)?;
            Values::Integer(v.into_iter().map(|x| x as i32).collect())
        }
        _ => {
            let mut v = Vec::new();
            rd.bools_into(&mut v)?;
            Values::Boolean(v)
        }
    })
}
