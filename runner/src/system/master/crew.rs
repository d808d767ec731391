//! Threads that each keep a contiguous share of a run's units for the whole run, and meet once
//! per phase (the parallel Jacobi master's communication steps, master/jacobi.rs).
//!
//! The leader (the master's own thread) starts a phase by counting up `generation`; every
//! thread then runs its own share and any other share nobody has started, and the leader waits
//! until every share is finished. A unit stays on one thread, in one core's cache, unless it
//! moves: the leader measures the time each share takes and moves units across the boundary
//! of two neighbouring shares when one takes longer than the other by more than one and a half
//! of their units (units differ in cost; on a shared machine one core may be slower for a
//! while). A share whose thread is not running when the phase starts (the cores busy with other
//! work) is taken by whoever is free first, so that a thread descheduled between two phases
//! does not hold up the others. Between phases a thread spins for the next one, then sleeps
//! until woken (a run whose observers take long between two steps keeps no core busy).
//!
//! Where the other threads do not pay (the cores busy with other work: a thread that is not
//! running when its share is due delays the phase, and spinning takes a core from the one
//! that runs), the leader runs the phases alone for a while, and tries the threads again
//! now and then: it keeps whichever way measured the shorter phases.
//!
//! Handing each phase to a work-stealing pool whose workers moved the units between cores and
//! slept between steps made `--jobs 2` no faster than `--jobs 1` on a hundred small FMUs (a
//! phase of tens of microseconds is as long as waking a sleeping thread; BENCHMARKS.md, ISO).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long a thread spins for the next phase before it sleeps, and the leader for the others
/// before it yields its core: the master's sampling and checks between two phases take
/// microseconds; an observer that writes a file may take longer.
const SPIN: Duration = Duration::from_micros(200);

/// Phases between two looks at the shares' balance, and the time in phases (all shares) that
/// must have been measured since the last look that moved units: too short a time says more
/// about the machine's noise than about the units.
const BALANCE_EVERY: u64 = 64;
const BALANCE_AFTER: Duration = Duration::from_millis(2);

/// Windows (of [`BALANCE_EVERY`] phases) the leader runs alone once that measured faster,
/// before it tries the threads again.
const ALONE_WINDOWS: u32 = 16;

/// Windows in a row on the threads that did not pay before the leader tries alone.
const SLOW_WINDOWS: u32 = 3;

/// Windows at the start of a run that are not judged.
const SETTLE_WINDOWS: u64 = 4;

/// One unit of work a phase runs; `context` holds what the leader set for the phase.
pub(super) trait Member: Send {
    type Context: Sync;
    /// This unit's part of a phase; false if the leader must look at its result.
    fn run(&mut self, context: &Self::Context) -> bool;
}

/// A value on cache lines of its own: 128-byte aligned and sized (a pair of 64-byte lines, as
/// the adjacent-line prefetcher fetches them). What one thread writes during a phase must not
/// share a line with what another reads or writes then: two cores writing one line take turns
/// owning it, which made the units of one share much slower (false sharing; BENCHMARKS.md,
/// "2026-12-23, false sharing").
#[repr(align(128))]
pub(super) struct Padded<T>(pub(super) T);

impl<T> std::ops::Deref for Padded<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> std::ops::DerefMut for Padded<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

/// f64 values on cache lines of their own (see [`Padded`]), for a unit's buffers written at
/// every phase: one vector with a line pair of padding before and after the values.
#[derive(Default)]
pub(super) struct PaddedValues {
    buf: Vec<f64>,
    len: usize,
}

/// A line pair in f64.
const PAD: usize = crate::LINE_PAIR / std::mem::size_of::<f64>();

impl PaddedValues {
    pub(super) fn zeros(len: usize) -> PaddedValues {
        let buf = if len == 0 {
            Vec::new()
        } else {
            vec![0.0; len + 2 * PAD]
        };
        PaddedValues { buf, len }
    }
}

impl std::ops::Deref for PaddedValues {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.buf.get(PAD..PAD + self.len).unwrap_or(&[])
    }
}

impl std::ops::DerefMut for PaddedValues {
    fn deref_mut(&mut self) -> &mut [f64] {
        self.buf.get_mut(PAD..PAD + self.len).unwrap_or(&mut [])
    }
}

/// The units one thread runs (contiguous in the order of the units), each on lines of its own
/// (a unit moved to the next share sits beside that share's units).
struct Share<M> {
    members: VecDeque<Padded<M>>,
    /// Time spent in phases since the last balance.
    busy: Duration,
}

impl<M: Member> Share<M> {
    fn run(&mut self, context: &M::Context) -> bool {
        let start = Instant::now();
        let mut completed = true;
        for member in &mut self.members {
            completed &= member.0.run(context);
        }
        self.busy += start.elapsed();
        completed
    }

    /// The mean time of one unit's phase on this share.
    fn per_unit(&self) -> f64 {
        self.busy.as_secs_f64() / self.members.len().max(1) as f64
    }
}

/// What the threads share.
pub(super) struct Crew<M: Member> {
    shares: Vec<Padded<Mutex<Share<M>>>>,
    context: Padded<M::Context>,
    /// Phases started; per share the last phase someone started on it; shares finished (all
    /// phases counted together).
    generation: Padded<AtomicU64>,
    claimed: Vec<Padded<AtomicU64>>,
    finished: Padded<AtomicU64>,
    /// Shares that finished a phase with a unit to look at (all phases counted).
    incomplete: Padded<AtomicU64>,
    /// Per thread: it sleeps (or is about to) until unparked.
    sleeping: Vec<Padded<AtomicBool>>,
    quit: AtomicBool,
    /// A thread panicked: the leader must not wait for it.
    broken: AtomicBool,
}

fn lock<M>(share: &Mutex<Share<M>>) -> MutexGuard<'_, Share<M>> {
    // A poisoned share is one whose thread panicked; the leader stops at `broken` first.
    share.lock().unwrap_or_else(|e| e.into_inner())
}

impl<M: Member> Crew<M> {
    /// Runs `body` with `members` split into `threads` contiguous shares of (nearly) equal
    /// size, one per thread, the calling thread the leader and the first share's thread;
    /// returns what `body` returned and the members still in the shares, in order.
    pub(super) fn run<R>(
        members: Vec<M>,
        threads: usize,
        context: M::Context,
        body: impl FnOnce(&mut Leader<'_, M>) -> R,
    ) -> (R, Vec<M>) {
        let n = members.len();
        let threads = threads.clamp(1, n.max(1));
        let mut members = members.into_iter();
        let shares = (0..threads)
            .map(|k| {
                let len = n * (k + 1) / threads - n * k / threads;
                let members = members.by_ref().take(len).map(Padded).collect();
                Padded(Mutex::new(Share {
                    members,
                    busy: Duration::ZERO,
                }))
            })
            .collect();
        let crew = Crew {
            shares,
            context: Padded(context),
            generation: Padded(AtomicU64::new(0)),
            claimed: (0..threads).map(|_| Padded(AtomicU64::new(0))).collect(),
            finished: Padded(AtomicU64::new(0)),
            incomplete: Padded(AtomicU64::new(0)),
            sleeping: (0..threads)
                .map(|_| Padded(AtomicBool::new(false)))
                .collect(),
            quit: AtomicBool::new(false),
            broken: AtomicBool::new(false),
        };
        let result = thread::scope(|scope| {
            let mut handles = Vec::with_capacity(threads - 1);
            for k in 1..threads {
                let crew = &crew;
                let spawned = thread::Builder::new()
                    .name(format!("runner-step-{k}"))
                    .spawn_scoped(scope, move || crew.serve(k));
                match spawned {
                    Ok(handle) => handles.push(handle.thread().clone()),
                    // No thread to be had: the leader runs the shares without one.
                    Err(_) => break,
                }
            }
            let mut leader = Leader {
                crew: &crew,
                threads: handles,
                phases: 0,
                started: 0,
                incomplete: 0,
                pace: Pace::new(),
            };
            let result = body(&mut leader);
            crew.quit.store(true, Ordering::SeqCst);
            for thread in &leader.threads {
                thread.unpark();
            }
            result
        });
        (result, crew.drain())
    }

    /// Every member still in the shares, in order; the shares are empty afterwards.
    fn drain(&self) -> Vec<M> {
        let mut all = Vec::new();
        for share in &self.shares {
            all.extend(lock(share).members.drain(..).map(|m| m.0));
        }
        all
    }

    /// Share `k`'s part of phase `g`, unless another thread started it already.
    fn try_run(&self, k: usize, g: u64) {
        let claim = self.claimed[k].compare_exchange(g - 1, g, Ordering::AcqRel, Ordering::Relaxed);
        if claim.is_err() {
            return;
        }
        // Claimed while phase g runs: the context is g's (the leader writes the next one only
        // when every share of g is finished).
        if !lock(&self.shares[k]).run(&self.context) {
            self.incomplete.fetch_add(1, Ordering::Relaxed);
        }
        self.finished.fetch_add(1, Ordering::Release);
    }

    /// Every share of phase `g` not yet started, `first` first.
    fn run_all(&self, first: usize, g: u64) {
        let n = self.shares.len();
        for k in (0..n).map(|j| (first + j) % n) {
            self.try_run(k, g);
        }
    }

    /// Thread `k`'s loop: each phase on its share (and any other not yet started), until the
    /// leader quits.
    fn serve(&self, k: usize) {
        struct Leaving<'a>(&'a AtomicBool);
        impl Drop for Leaving<'_> {
            fn drop(&mut self) {
                if thread::panicking() {
                    self.0.store(true, Ordering::Release);
                }
            }
        }
        let _leaving = Leaving(&self.broken);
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
                    // SeqCst pairs with the leader's: either it sees `sleeping` and unparks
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

/// The leader's side of a crew, for the run.
pub(super) struct Leader<'c, M: Member> {
    crew: &'c Crew<M>,
    /// The other threads (share k + 1 each); shares without one are run by whoever is free.
    threads: Vec<Thread>,
    /// Phases run, and of them those started on the threads (`Crew::generation`).
    phases: u64,
    started: u64,
    /// `Crew::incomplete` after the last phase.
    incomplete: u64,
    pace: Pace,
}

/// Whether the leader runs the phases alone, and how it decides.
struct Pace {
    way: Way,
    /// Windows left before the way is judged again.
    left: u32,
    /// The start of the current window.
    window: Instant,
    /// The shares' busy time (summed) at the start of the window.
    busy: Duration,
}

/// The way the phases run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Way {
    /// On the threads; `strikes` windows in a row did not pay.
    Threads { strikes: u32 },
    /// Alone for one window, to compare.
    Trying,
    /// Back on the threads for one window after a try alone that took `by_one` [s] a phase.
    Checking { by_one: f64 },
    /// Alone for a while.
    Alone,
}

impl Pace {
    fn new() -> Pace {
        Pace {
            way: Way::Threads { strikes: 0 },
            left: 1,
            window: Instant::now(),
            busy: Duration::ZERO,
        }
    }

    fn alone(&self) -> bool {
        matches!(self.way, Way::Trying | Way::Alone)
    }

    /// The way of the next window after one of [`BALANCE_EVERY`] phases that took `wall` [s]
    /// with `busy` [s] of share time (summed), `settled` once past the run's first windows
    /// (while the threads find their cores). Where the threads did the work of
    /// [`SLOW_WINDOWS`] windows in a row less than 1.33 times as fast as one would, the leader
    /// tries a window alone, then the threads again for one: it stays alone for
    /// [`ALONE_WINDOWS`] windows if it was faster than those, then tries the threads again.
    /// Compared with the window right after it, not with the slow ones before it: a stall of
    /// a few milliseconds (the host taking a core) makes windows look several times slower
    /// than the threads are once it is over, a core busy with other work stays busy.
    fn judge(&mut self, wall: f64, busy: f64, settled: bool) {
        self.left = self.left.saturating_sub(1);
        if self.left > 0 {
            return;
        }
        let per_phase = wall / BALANCE_EVERY as f64;
        (self.way, self.left) = match self.way {
            Way::Threads { strikes } => {
                // A window can be slow by a moment's noise (another process on a core): only
                // three in a row try the leader alone.
                let slow = settled && wall > 0.75 * busy;
                match if slow { strikes + 1 } else { 0 } {
                    strikes if strikes >= SLOW_WINDOWS => (Way::Trying, 1),
                    strikes => (Way::Threads { strikes }, 1),
                }
            }
            Way::Trying => (Way::Checking { by_one: per_phase }, 1),
            Way::Checking { by_one } if by_one < per_phase => (Way::Alone, ALONE_WINDOWS),
            // The threads paid again, or after a while alone they are tried again.
            Way::Checking { .. } | Way::Alone => (Way::Threads { strikes: 0 }, 1),
        };
    }
}

impl<M: Member> Leader<'_, M> {
    /// What the phases read; set it (through its atomics) before [`Leader::phase`].
    pub(super) fn context(&self) -> &M::Context {
        &self.crew.context
    }

    /// One phase on every share; true if every member's `run` returned true.
    pub(super) fn phase(&mut self) -> bool {
        let c = self.crew;
        self.phases += 1;
        if self.pace.alone() {
            for share in &c.shares {
                if !lock(share).run(&c.context) {
                    c.incomplete.fetch_add(1, Ordering::Relaxed);
                }
            }
        } else {
            self.on_the_threads();
        }
        if self.phases.is_multiple_of(BALANCE_EVERY) {
            self.end_window();
        }
        let incomplete = c.incomplete.load(Ordering::Relaxed);
        let completed = incomplete == self.incomplete;
        self.incomplete = incomplete;
        completed
    }

    /// A phase started on every thread, the leader's share first.
    fn on_the_threads(&mut self) {
        let c = self.crew;
        self.started += 1;
        c.generation.fetch_add(1, Ordering::SeqCst);
        for (k, thread) in self.threads.iter().enumerate() {
            if c.sleeping[k + 1].load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        c.run_all(0, self.started);
        let target = self.started * c.shares.len() as u64;
        let (start, mut spins) = (Instant::now(), 0u32);
        while c.finished.load(Ordering::Acquire) < target {
            assert!(
                !c.broken.load(Ordering::Acquire),
                "a stepping thread of the parallel Jacobi master panicked"
            );
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(64) && start.elapsed() > SPIN {
                // The other thread is not running (more threads than free cores): let it.
                thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
    }

    /// After a window of phases: its time per phase for the way it ran, the shares balanced
    /// (on the threads), and the way of the next window ([`Pace::judge`]).
    fn end_window(&mut self) {
        let busy: Duration = self.crew.shares.iter().map(|share| lock(share).busy).sum();
        let window_busy = busy.saturating_sub(self.pace.busy);
        let wall = self.pace.window.elapsed();
        let alone = self.pace.alone();
        let settled = self.phases > SETTLE_WINDOWS * BALANCE_EVERY;
        self.pace
            .judge(wall.as_secs_f64(), window_busy.as_secs_f64(), settled);
        self.pace.busy = if alone {
            for share in &self.crew.shares {
                lock(share).busy = Duration::ZERO;
            }
            Duration::ZERO
        } else if self.balance(busy) {
            Duration::ZERO
        } else {
            busy
        };
        self.pace.window = Instant::now();
    }

    /// Every member, in order (between phases).
    pub(super) fn for_each(&self, mut f: impl FnMut(&mut M)) {
        for share in &self.crew.shares {
            lock(share).members.iter_mut().for_each(|m| f(&mut m.0));
        }
    }

    /// The members, taken out in order: no phase may follow.
    pub(super) fn take(&self) -> Vec<M> {
        self.crew.drain()
    }

    /// Where a share took longer than the next one by more than one and a half of their units,
    /// units move across their boundary (the shares stay contiguous and in order).
    /// `measured`: the shares' busy time since the last balance; false if too short to tell
    /// (nothing moved, the times kept for the next look).
    fn balance(&mut self, measured: Duration) -> bool {
        let shares = &self.crew.shares;
        if measured < BALANCE_AFTER {
            return false;
        }
        for pair in shares.windows(2) {
            let (mut a, mut b) = (lock(&pair[0]), lock(&pair[1]));
            // Each unit moved narrows the gap by about the two shares' costs of a unit.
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
                    if let Some(first) = b.members.pop_front() {
                        a.members.push_back(first);
                    }
                }
            }
        }
        for share in shares {
            lock(share).busy = Duration::ZERO;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit that checks it runs once per phase, and costs `cost` rounds of arithmetic.
    struct Counted {
        id: usize,
        runs: u64,
        cost: u32,
    }

    impl Member for Counted {
        /// The number of the phase the leader started.
        type Context = AtomicU64;

        fn run(&mut self, phase: &AtomicU64) -> bool {
            self.runs += 1;
            let mut x = self.id as f64;
            for _ in 0..self.cost {
                x = std::hint::black_box(x * 0.999 + 1.0);
            }
            // Once per phase, whichever thread runs it.
            self.runs == phase.load(Ordering::Relaxed) && x.is_finite()
        }
    }

    fn members(n: usize) -> Vec<Counted> {
        // The first half costs ten times the second: the balancer must move units.
        let cost = |id| if id < n / 2 { 2000 } else { 200 };
        (0..n)
            .map(|id| Counted {
                id,
                runs: 0,
                cost: cost(id),
            })
            .collect()
    }

    /// `phases` phases of 12 units on `threads` threads, the leader kept alone or on the
    /// threads for the whole run; the units, whether all completed, the smallest size the
    /// first share had after a phase.
    fn run(threads: usize, phases: u64, alone: bool) -> (Vec<Counted>, bool, usize) {
        let ((all, smallest), left) =
            Crew::run(members(12), threads, AtomicU64::new(0), |leader| {
                leader.pace.way = if alone {
                    Way::Alone
                } else {
                    Way::Threads { strikes: 0 }
                };
                leader.pace.left = u32::MAX;
                let (mut all, mut smallest) = (true, usize::MAX);
                for k in 1..=phases {
                    leader.context().store(k, Ordering::Relaxed);
                    all &= leader.phase();
                    smallest = smallest.min(lock(&leader.crew.shares[0]).members.len());
                }
                let mut ids = Vec::new();
                leader.for_each(|m| ids.push(m.id));
                assert_eq!(ids, (0..12).collect::<Vec<_>>(), "the shares stay in order");
                (all, smallest)
            });
        (left, all, smallest)
    }

    #[test]
    fn every_unit_runs_once_per_phase_in_order_on_any_number_of_threads() {
        for (threads, alone) in [(1, false), (2, false), (3, false), (2, true)] {
            let (left, all, smallest) = run(threads, 700, alone);
            assert!(
                all,
                "threads {threads}, alone {alone}: a unit ran twice or not at all"
            );
            let runs: Vec<(usize, u64)> = left.iter().map(|m| (m.id, m.runs)).collect();
            assert_eq!(runs, (0..12).map(|id| (id, 700)).collect::<Vec<_>>());
            if threads == 2 && !alone {
                // The first six units cost ten times the others: the first share gave some
                // (at some point: on a loaded machine a share's measured time is noisy, and
                // where its thread was preempted units may move back).
                assert!(smallest < 6, "{smallest}");
            }
        }
    }

    #[test]
    fn padded_values_hold_their_values_away_from_both_ends_of_their_allocation() {
        let mut v = PaddedValues::zeros(3);
        assert_eq!(&*v, &[0.0; 3]);
        v.copy_from_slice(&[1.0, 2.0, 3.0]);
        assert_eq!(&*v, &[1.0, 2.0, 3.0]);
        let (start, end) = (
            v.buf.as_ptr() as usize,
            v.buf.as_ptr() as usize + v.buf.len() * 8,
        );
        let values = v.as_ptr() as usize;
        let pair = crate::LINE_PAIR;
        assert!(values - start >= pair && end - (values + 3 * 8) >= pair);
        assert!(PaddedValues::zeros(0).is_empty());
        assert!(PaddedValues::default().is_empty());
        assert_eq!(std::mem::align_of::<Padded<AtomicU64>>(), crate::LINE_PAIR);
    }

    /// A pace on the threads after `windows` of (wall, busy) [s] per window, settled.
    fn judged(windows: &[(f64, f64)]) -> Pace {
        let mut pace = Pace::new();
        for &(wall, busy) in windows {
            pace.judge(wall, busy, true);
        }
        pace
    }

    #[test]
    fn the_leader_stays_alone_only_where_it_beats_the_threads_right_after_its_try() {
        // Windows of phases taking `us` microseconds of wall time, `work` of share time.
        let w = BALANCE_EVERY as f64;
        let window = |us: f64, work: f64| (us * 1e-6 * w, work * 1e-6 * w);
        // 20 us a phase on two threads for 40 us of work: the threads pay.
        let normal = [window(20.0, 40.0); 5];
        let pace = judged(&normal);
        assert_eq!(pace.way, Way::Threads { strikes: 0 });
        // A stall: three slow windows (the other core taken for milliseconds, its share run
        // by the leader), a try alone at 39 us a phase, then the threads at 20 us again.
        let stall = [
            window(33.0, 42.0),
            window(87.0, 107.0),
            window(149.0, 169.0),
        ];
        let mut pace = judged(&[&normal[..], &stall].concat());
        assert!(pace.alone(), "three slow windows in a row try alone");
        let alone = window(39.0, 39.0);
        pace.judge(alone.0, alone.1, true);
        assert!(!pace.alone(), "after the try the threads again, to compare");
        pace.judge(normal[0].0, normal[0].1, true);
        assert_eq!(
            pace.way,
            Way::Threads { strikes: 0 },
            "a stall keeps no one alone"
        );
        // A core busy with other work: the window after the try as slow as those before it;
        // alone is kept for ALONE_WINDOWS windows, then the threads are tried again.
        let busy = [window(60.0, 70.0); 4];
        let mut pace = judged(&[&normal[..], &busy[..3]].concat());
        pace.judge(alone.0, alone.1, true);
        pace.judge(busy[3].0, busy[3].1, true);
        for k in 0..ALONE_WINDOWS {
            assert_eq!(pace.way, Way::Alone, "window {k} alone");
            pace.judge(alone.0, alone.1, true);
        }
        assert_eq!(
            pace.way,
            Way::Threads { strikes: 0 },
            "the threads are tried again"
        );
        // Windows before the run settled are not judged; nor a slow one between fast ones.
        let mut pace = Pace::new();
        for _ in 0..10 {
            pace.judge(busy[0].0, busy[0].1, false);
        }
        assert_eq!(pace.way, Way::Threads { strikes: 0 });
        let mut pace = judged(&[busy[0], busy[0], normal[0], busy[0], busy[0]]);
        assert_eq!(pace.way, Way::Threads { strikes: 2 });
        pace.judge(busy[0].0, busy[0].1, false);
        assert_eq!(pace.way, Way::Threads { strikes: 0 });
    }

    #[test]
    fn a_unit_that_asks_to_be_looked_at_is_reported_for_its_phase_only() {
        struct Once(u64);
        impl Member for Once {
            type Context = AtomicU64;
            fn run(&mut self, phase: &AtomicU64) -> bool {
                self.0 += 1;
                phase.load(Ordering::Relaxed) != 5
            }
        }
        let (reports, _) = Crew::run(
            (0..4).map(|_| Once(0)).collect(),
            2,
            AtomicU64::new(0),
            |l| {
                (1..=8)
                    .map(|k| {
                        l.context().store(k, Ordering::Relaxed);
                        l.phase()
                    })
                    .collect::<Vec<_>>()
            },
        );
        let expected: Vec<bool> = (1..=8).map(|k| k != 5).collect();
        assert_eq!(reports, expected);
    }
}
