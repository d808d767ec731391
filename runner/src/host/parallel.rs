//! Stepping the instances of a Jacobi master on several cores where the exchange stays serial
//! (hosted instances, or a connected output that depends directly on an input; otherwise the
//! master's own threads step and exchange: system/master/crew.rs): every instance steps from
//! the values of the previous communication point, so their order does not matter and the
//! results are bit for bit those of stepping them one after the other.
//!
//! Hosted instances step in their own processes: each is sent its step, then all answers are
//! collected. Instances in process are stepped by a pool of threads kept from step to step
//! (starting threads at every step would cost more than stepping a hundred small FMUs) in which
//! the master's own thread is worker 0: it steps a share itself and takes back what the others
//! have not started, instead of handing the step to the pool and sleeping until it is done. A
//! communication step of a hundred small FMUs lasts tens of microseconds, as long as waking a
//! sleeping thread does: with the master outside the pool (rayon's `install` from a foreign
//! thread) every step cost two wake-ups and `--jobs 2` was slower than `--jobs 1` (BENCHMARKS.md).
//!
//! Why a pool beside the crew of master/crew.rs: the crew owns its units for the run, while the
//! serial exchange needs them in the run's state between two steps; on the crew that meant
//! moving every unit to its thread and back at each step, slower than this pool, or boxing the
//! units, which made the serial master slower (BENCHMARKS.md, "2026-12-23 afternoon").

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::importer::{FmiError, InProcess, Instance, StepResult};

/// `fmi2DoStep(t, h)` of every instance, on up to `jobs` threads; the results in the order of
/// `instances`.
pub fn step_all<'a>(
    instances: impl Iterator<Item = &'a mut Instance>,
    t: f64,
    h: f64,
    jobs: usize,
) -> Vec<Result<StepResult, FmiError>> {
    let instances: Vec<&mut Instance> = instances.collect();
    let n = instances.len();
    let mut results: Vec<Option<Result<StepResult, FmiError>>> = (0..n).map(|_| None).collect();
    type Local<'i> = (
        usize,
        &'i mut InProcess,
        Option<Result<StepResult, FmiError>>,
    );
    let mut local: Vec<Local> = Vec::with_capacity(n);
    let mut hosted = Vec::new();
    for (k, instance) in instances.into_iter().enumerate() {
        match instance {
            Instance::InProcess(i) => local.push((k, i, None)),
            Instance::Hosted(h) => hosted.push((k, h)),
        }
    }
    // The hosts first: they work while the threads below step the local instances.
    let mut sent = Vec::with_capacity(hosted.len());
    for (k, host) in hosted {
        match host.start_do_step(t, h, true) {
            Ok(()) => sent.push((k, host)),
            Err(e) => results[k] = Some(Err(e)),
        }
    }
    for_each(jobs, &mut local, |(_, i, r)| {
        *r = Some(i.do_step(t, h, true))
    });
    for (k, _, r) in local {
        results[k] = r;
    }
    for (k, host) in sent {
        results[k] = Some(host.finish_do_step());
    }
    results
        .into_iter()
        .map(|r| r.expect("every instance was stepped"))
        .collect()
}

/// Runs `f` on every item, on up to `jobs` threads of which this is one, in pieces of a few
/// items: whichever thread is free takes the next (work stealing), so that a worker that
/// starts late costs its share of the step, not the whole of it. (Contiguous chunks, one per
/// thread, keep an instance in one core's cache, but the master then waits for the late one:
/// slower on W4, BENCHMARKS.md ISO.) Serially with one job, or when no thread can be started.
pub(crate) fn for_each<T: Send>(jobs: usize, items: &mut [T], f: impl Fn(&mut T) + Sync) {
    let jobs = jobs.clamp(1, items.len().max(1));
    let crew = if jobs > 1 { crew(jobs) } else { None };
    let Some(crew) = crew else {
        items.iter_mut().for_each(f);
        return;
    };
    crew.generation.fetch_add(1, Ordering::Release);
    let piece = (items.len() / (4 * jobs)).max(1);
    crew.pool
        .install(|| items.par_iter_mut().with_min_len(piece).for_each(&f));
    crew.keep_warm();
}

/// How long the workers stay awake after a step for the next one: the master's exchange and
/// sampling between two steps take microseconds, and a worker that went to sleep in between
/// wakes too late to take its share (rayon's own idle spinning is shorter than that).
const WARM: Duration = Duration::from_micros(200);

/// A pool of `jobs` threads in which the calling thread is worker 0, and the number of the
/// current step.
struct Crew {
    pool: rayon::ThreadPool,
    generation: Arc<AtomicU64>,
    /// Workers in their keep-warm job.
    awake: Arc<AtomicUsize>,
    jobs: usize,
}

impl Crew {
    /// Keeps the other workers busy between steps: each runs a job that takes the next step's
    /// pieces as soon as they are there (`rayon::yield_now`), and ends after [`WARM`] without
    /// a new step, so that no worker goes through rayon's sleep between two steps.
    fn keep_warm(&self) {
        while self.awake.load(Ordering::Acquire) < self.jobs - 1 {
            self.awake.fetch_add(1, Ordering::AcqRel);
            let (generation, awake) = (self.generation.clone(), self.awake.clone());
            self.pool.spawn(move || {
                let mut seen = generation.load(Ordering::Acquire);
                let mut since = Instant::now();
                let mut k: u32 = 0;
                loop {
                    if rayon::yield_now() == Some(rayon::Yield::Executed) {
                        since = Instant::now();
                        continue;
                    }
                    let now = generation.load(Ordering::Acquire);
                    if now != seen {
                        seen = now;
                        since = Instant::now();
                    }
                    std::hint::spin_loop();
                    k = k.wrapping_add(1);
                    if k.is_multiple_of(64) && since.elapsed() >= WARM {
                        break;
                    }
                }
                awake.fetch_sub(1, Ordering::AcqRel);
            });
        }
    }
}

/// The crew for `jobs` threads of this thread, made once per thread and kept for the next
/// steps and runs with as many jobs. A thread that is already a worker of another pool gets a
/// pool of its own threads instead (it then waits for them as rayon's `install` does).
fn crew(jobs: usize) -> Option<Rc<Crew>> {
    thread_local! {
        static CREW: RefCell<Option<Rc<Crew>>> = const { RefCell::new(None) };
    }
    CREW.with(|slot| {
        let mut slot = slot.borrow_mut();
        if let Some(crew) = &*slot
            && crew.jobs == jobs
        {
            return Some(crew.clone());
        }
        let builder = || {
            rayon::ThreadPoolBuilder::new()
                .num_threads(jobs)
                .thread_name(|k| format!("runner-step-{k}"))
        };
        // No threads to be had: the caller steps them all itself.
        let pool = builder()
            .use_current_thread()
            .build()
            .or_else(|_| builder().build())
            .ok()?;
        let crew = Rc::new(Crew {
            pool,
            generation: Arc::new(AtomicU64::new(0)),
            awake: Arc::new(AtomicUsize::new(0)),
            jobs,
        });
        *slot = Some(crew.clone());
        Some(crew)
    })
}
