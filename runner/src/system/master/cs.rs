//! The CoSimulation masters: fmi2DoStep at the communication points t0 + n h (FMI 2.0 section
//! 4.2.2), Gauss-Seidel or Jacobi.

use super::adaptive;
use super::jacobi;
use super::run_state::{RunState, fmi, messages_of};
use super::{RunOutcome, RunSettings, Termination};
use crate::host::parallel;
use crate::importer::StepResult;
use crate::system::RunError;
use crate::system::graph::Resolved;
use crate::system::scenario::CsMaster;

pub(super) fn run(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    resolved: &Resolved,
) -> Result<RunOutcome, RunError> {
    let (t0, t_stop, h) = (settings.start_time, settings.stop_time, settings.step);
    rt.sample(t0)?;
    // Without rollback (min_step: states saved before each step, steps taken again) or pacing
    // (no FMU may step ahead of the wall clock), instances may be stepped ahead of what the
    // observers have seen: an instance nothing feeds gets the same calls up to the stop time
    // (StepPlan::next computes the points as this loop does), and the parallel Jacobi master
    // exchanges on its stepping threads, one step ahead of the samples.
    let ahead = settings.min_step.is_none() && settings.real_time.is_none();
    if ahead {
        rt.plan_unfed(crate::host::StepPlan::new(t0, h, t_stop));
    }
    let jacobi_jobs = settings.cs_master == CsMaster::Jacobi && settings.jobs > 1;
    match (jacobi_jobs && ahead)
        .then(|| jacobi::Plan::new(rt, resolved, settings.jobs))
        .flatten()
    {
        Some(plan) => plan.run(rt, |rt, x| steps(rt, settings, resolved, Some(x))),
        None => steps(rt, settings, resolved, None),
    }
}

/// The communication steps from the start time (sampled) to the stop time, with the exchange
/// on the stepping threads of the parallel Jacobi master when it is given. Gauss-Seidel steps
/// in the order of the resolution; Jacobi in the same order, from the values propagated at the
/// previous communication point.
fn steps(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    resolved: &Resolved,
    mut exchange: Option<&mut jacobi::Exchange<'_, '_>>,
) -> Result<RunOutcome, RunError> {
    let order = &resolved.step_order;
    let t0 = settings.start_time;
    let t_stop = settings.stop_time;
    let h = settings.step;
    let gauss_seidel = settings.cs_master == CsMaster::GaussSeidel;
    let jacobi_jobs = settings.cs_master == CsMaster::Jacobi && settings.jobs > 1;
    let mut n: u64 = 0;
    let mut t = t0;
    let eps = 1e-12 * t_stop.abs().max(1.0);
    while t < t_stop - eps {
        let mut t_next = t0 + (n + 1) as f64 * h;
        if t_next > t_stop - eps {
            t_next = t_stop;
        }
        let step = t_next - t;
        // With min_step, where every instance can: the states at t, to retry a refused step.
        let saved = adaptive::save_if_possible(rt, settings, t)?;
        // Jacobi on several cores: every unit steps at once, the results are taken in order.
        let mut stepped = match exchange.as_mut() {
            Some(x) => Some(x.step_all(rt, t, step)?),
            None if jacobi_jobs => {
                let instances = rt.units.iter_mut().map(|unit| &mut unit.instance);
                let steps = parallel::step_all(instances, t, step, settings.jobs);
                Some(steps.into_iter().map(Some).collect::<Vec<_>>())
            }
            None => None,
        };
        // The parallel Jacobi master gives no results when every unit completed its step.
        let all_completed = stepped.as_ref().is_some_and(Vec::is_empty);
        for (p, &u) in order.iter().enumerate().filter(|_| !all_completed) {
            if gauss_seidel {
                rt.before_gauss_seidel_step(t, u, p, n == 0)?;
            }
            let result = match stepped.as_mut().and_then(|all| all[u].take()) {
                Some(result) => fmi(t, result)?,
                None => fmi(t, rt.units[u].instance.do_step(t, step, true))?,
            };
            if let StepResult::Discarded {
                last_successful_time,
                terminated,
            } = result
            {
                if let Some(x) = exchange.as_mut() {
                    // The units back from the threads, to be named and sampled.
                    x.reclaim(rt);
                }
                if !terminated && saved {
                    return adaptive::retry_from(rt, settings, order, t, n);
                }
                let messages = messages_of(&rt.units[u].instance);
                if !terminated {
                    return Err(RunError::Discarded {
                        t,
                        h: step,
                        instance: rt.units[u].name.clone(),
                        messages: format!(
                            ", and it cannot be taken again smaller: {}; try a smaller step{}",
                            adaptive::why_no_rollback(rt, settings),
                            if messages.is_empty() {
                                String::new()
                            } else {
                                let texts: Vec<&str> =
                                    messages.iter().map(|m| m.message.as_str()).collect();
                                format!(": {}", texts.join("; "))
                            }
                        ),
                    });
                }
                // The model ended the simulation (e.g. it left its validity region): the last
                // sample where it says it got to, then a clean stop.
                let t_end = last_successful_time
                    .filter(|ts| *ts > t && *ts <= t_next)
                    .unwrap_or(t);
                rt.termination = Some(Termination {
                    t: t_end,
                    instance: rt.units[u].name.clone(),
                    messages,
                });
                if t_end > t {
                    if stepped.is_some() {
                        // Stepped all at once, the units after this one too: they are sampled
                        // as the serial master finds them, not yet stepped.
                        rt.sample_units(t_end, &order[..=p])?;
                    } else {
                        rt.sample(t_end)?;
                    }
                }
                return Ok(RunOutcome {
                    t_end,
                    terminated: rt.termination.take(),
                    samples: rt.samples,
                    solver: None,
                    communication_steps: n,
                    real_time: None,
                    rejected_steps: 0,
                });
            }
        }
        n += 1;
        t = t_next;
        match exchange.as_mut() {
            Some(x) => x.exchange(rt, t)?,
            None if gauss_seidel => {
                rt.exchange_after_gauss_seidel(t)?;
                rt.sample(t)?;
            }
            None => {
                rt.exchange_at(t)?;
                rt.sample(t)?;
            }
        }
    }
    if let Some(x) = exchange.as_mut() {
        x.finish(rt, t)?;
    }
    Ok(RunOutcome {
        t_end: t,
        terminated: None,
        samples: rt.samples,
        solver: None,
        communication_steps: n,
        real_time: None,
        rejected_steps: 0,
    })
}
