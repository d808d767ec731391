//! Stepping the instances of a Jacobi master on several cores: every instance steps from the
//! values of the previous communication point, so their order does not matter and the results
//! are bit for bit those of stepping them one after the other.
//!
//! Hosted instances step in their own processes: each is sent its step, then all answers are
//! collected. Instances in process are split into `jobs` contiguous chunks, each stepped by a
//! thread (the calling thread takes the first).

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
    let chunk = local.len().div_ceil(jobs).max(1);
    let mut chunks = local.chunks_mut(chunk);
    let first = chunks.next();
    let stepped: Vec<(usize, Result<StepResult, FmiError>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = chunks
            .map(|c| scope.spawn(move || step_chunk(c, t, h)))
            .collect();
        let mut all = first.map(|c| step_chunk(c, t, h)).unwrap_or_default();
        for w in workers {
            // A panic inside a worker is a bug of the runner; re-raised on this thread.
            all.extend(w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        }
        all
    });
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

fn step_chunk(
    chunk: &mut [(usize, &mut crate::importer::InProcess)],
    t: f64,
    h: f64,
) -> Vec<(usize, Result<StepResult, FmiError>)> {
    chunk
        .iter_mut()
        .map(|(k, i)| (*k, i.do_step(t, h, true)))
        .collect()
}
