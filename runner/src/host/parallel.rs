//! Stepping the instances of a Jacobi master on several cores: every instance steps from the
//! values of the previous communication point, so their order does not matter and the results
//! are bit for bit those of stepping them one after the other.
//!
//! Hosted instances step in their own processes: each is sent its step, then all answers are
//! collected. Instances in process are split into `jobs` contiguous chunks, each stepped by a
//! thread of a pool kept from step to step (starting threads at every step would cost more than
//! stepping a hundred small FMUs).

use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use crate::importer::{FmiError, Instance, StepResult};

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
    let mut local: Vec<(usize, &mut crate::importer::InProcess)> = Vec::with_capacity(n);
    let mut hosted = Vec::new();
    for (k, instance) in instances.into_iter().enumerate() {
        match instance {
            Instance::InProcess(i) => local.push((k, i)),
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
    let jobs = jobs.clamp(1, local.len().max(1));
    let stepped: Vec<(usize, Result<StepResult, FmiError>)> = if jobs == 1 {
        local
            .iter_mut()
            .map(|(k, i)| (*k, i.do_step(t, h, true)))
            .collect()
    } else {
        let chunk = local.len().div_ceil(jobs);
        pool(jobs).install(|| {
            local
                .par_chunks_mut(chunk)
                .flat_map_iter(|c| {
                    c.iter_mut()
                        .map(|(k, i)| (*k, i.do_step(t, h, true)))
                        .collect::<Vec<_>>()
                })
                .collect()
        })
    };
    for (k, r) in stepped {
        results[k] = Some(r);
    }
    for (k, host) in sent {
        results[k] = Some(host.finish_do_step());
    }
    results
        .into_iter()
        .map(|r| r.expect("every instance was stepped"))
        .collect()
}

/// The worker threads for `jobs`: made once, kept for the next steps (and runs) with as many.
fn pool(jobs: usize) -> Arc<rayon::ThreadPool> {
    static POOL: Mutex<Option<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(None);
    let mut slot = POOL.lock().unwrap_or_else(|p| p.into_inner());
    match &*slot {
        Some((n, pool)) if *n == jobs => pool.clone(),
        _ => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(jobs)
                .thread_name(|k| format!("runner-step-{k}"))
                .build()
                .map(Arc::new)
                .unwrap_or_else(|_| {
                    // No threads to be had: one is always there, this one.
                    Arc::new(
                        rayon::ThreadPoolBuilder::new()
                            .num_threads(1)
                            .build()
                            .expect("a pool of the calling thread"),
                    )
                });
            *slot = Some((jobs, pool.clone()));
            pool
        }
    }
}
