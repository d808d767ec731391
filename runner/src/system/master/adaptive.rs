//! CoSimulation with variable communication steps and rollback (FMI 2.0 sections 2.1.8 and
//! 4.2.2): every instance's FMU state is saved at the start of a step, so that a rejected step
//! is taken again, smaller, from there.
//!
//! - Retry (the fixed-step masters after fmi2Discard without termination, when the scenario
//!   sets `min_step`: saving every state at every step is not free): all instances are set back
//!   to the step start and the step is halved until it is accepted (down to `min_step`), then
//!   doubled again after each accepted step up to the fixed step; samples stay on the grid
//!   t0 + n h.
//! - Adaptive (`master = "adaptive"`): the step is chosen from an estimate of the coupling
//!   error. An instance sees its inputs held over a step (zero-order hold); at the step end
//!   each exchanged value is compared with the value that was held, |u(t + h) - u(t)|, scaled
//!   by `tolerance * (1 + |u(t + h)|)`. The error is first order in h, so the next step is
//!   h * 0.9 / err (between 0.2 h and 2 h); a step with err > 1 is rolled back and retried.
//!   Samples at every accepted communication point.
//!
//! Instances are stepped in the Gauss-Seidel order, each from the newest outputs, or all from
//! the values of the step start (Jacobi): the adaptive master uses Gauss-Seidel.

use super::run_state::{RunState, fmi, messages_of};
use super::{RunOutcome, RunSettings, Termination};
use crate::importer::StepResult;
use crate::system::RunError;
use crate::system::scenario::CsMaster;

/// Growth and shrink limits of the adaptive step, and its safety factor.
const GROW_MAX: f64 = 2.0;
const SHRINK_MIN: f64 = 0.2;
const SAFETY: f64 = 0.9;

/// How one communication step of all instances ended.
enum Stepped {
    Completed,
    /// Refused by `unit` (fmi2Discard) without ending the simulation.
    Rejected {
        unit: usize,
    },
    /// `unit` ended the simulation at `t_end`.
    Terminated {
        unit: usize,
        t_end: f64,
    },
}

/// Whether every instance can get and set its FMU state (so that a step can be taken again).
pub(super) fn can_roll_back(rt: &RunState<'_>) -> bool {
    rt.units.iter().all(|u| u.instance.can_get_and_set_state())
}

/// Why a refused step cannot be taken again, for messages.
pub(super) fn why_no_rollback(rt: &RunState<'_>, settings: &RunSettings) -> String {
    if can_roll_back(rt) && settings.min_step.is_none() {
        return "the scenario sets no min_step (with one, every FMU state is saved at each step \
                and a refused step is retried halved down to min_step)"
            .to_owned();
    }
    let names: Vec<&str> = rt
        .units
        .iter()
        .filter(|u| !u.instance.can_get_and_set_state())
        .map(|u| u.name.as_str())
        .collect();
    format!(
        "instance(s) {} cannot get and set their FMU state (canGetAndSetFMUstate, \
         fmi2GetFMUstate / fmi2SetFMUstate)",
        names.join(", ")
    )
}

/// Saves every instance's state at `t` when the scenario asks for retries (`min_step`) and all
/// can roll back; true when saved. Opt-in: saving a state at every step costs (a fifth of a
/// mass-spring-damper step with our FMUs).
pub(super) fn save_if_possible(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    t: f64,
) -> Result<bool, RunError> {
    if settings.min_step.is_none() || !can_roll_back(rt) {
        return Ok(false);
    }
    fmi(t, save_all(rt))?;
    Ok(true)
}

fn restore(rt: &mut RunState<'_>, t: f64) -> Result<(), RunError> {
    for unit in &mut rt.units {
        fmi(t, unit.instance.restore_state())?;
    }
    // The connected values are those of the step start again.
    rt.apply_inputs(t, None)?;
    rt.propagate(t, None)?;
    Ok(())
}

/// One communication step of every instance from `t` over `h`.
fn step_all(
    rt: &mut RunState<'_>,
    master: CsMaster,
    order: &[usize],
    t: f64,
    h: f64,
) -> Result<Stepped, RunError> {
    for &u in order {
        if master != CsMaster::Jacobi {
            rt.apply_inputs(t, Some(u))?;
            rt.propagate(t, Some(u))?;
        }
        if let StepResult::Discarded {
            last_successful_time,
            terminated,
        } = fmi(t, rt.units[u].instance.do_step(t, h, false))?
        {
            return Ok(if terminated {
                let t_end = last_successful_time
                    .filter(|ts| *ts > t && *ts <= t + h)
                    .unwrap_or(t);
                Stepped::Terminated { unit: u, t_end }
            } else {
                Stepped::Rejected { unit: u }
            });
        }
    }
    Ok(Stepped::Completed)
}

/// The error of a refused step that cannot be made smaller.
fn discarded(rt: &RunState<'_>, unit: usize, t: f64, h: f64) -> RunError {
    let messages = messages_of(&rt.units[unit].instance);
    let texts: Vec<&str> = messages.iter().map(|m| m.message.as_str()).collect();
    RunError::Discarded {
        t,
        h,
        instance: rt.units[unit].name.clone(),
        messages: format!(
            ", even at the smallest step (min_step){}",
            if texts.is_empty() {
                String::new()
            } else {
                format!(": {}", texts.join("; "))
            }
        ),
    }
}

/// The smallest step the scenario allows (`min_step`, default the step / 1024).
fn min_step(settings: &RunSettings) -> f64 {
    settings.min_step.unwrap_or(settings.step / 1024.0)
}

/// The adaptive master, from the initialised system at the start time.
pub(super) fn run(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    order: &[usize],
) -> Result<RunOutcome, RunError> {
    if !can_roll_back(rt) {
        return Err(RunError::Solver {
            t: settings.start_time,
            message: format!(
                "master = \"adaptive\" rolls rejected steps back, but {}; use gauss-seidel or \
                 jacobi",
                why_no_rollback(rt, settings)
            ),
        });
    }
    rt.sample(settings.start_time)?;
    let tolerance = Some(settings.tolerance);
    run_from(rt, settings, order, settings.start_time, 0, tolerance)
}

/// Continues a fixed-step run from `t` (where every state was saved, the step from there was
/// refused), retrying with halved steps; `n` communication steps were taken before.
pub(super) fn retry_from(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    order: &[usize],
    t: f64,
    n: u64,
) -> Result<RunOutcome, RunError> {
    restore(rt, t)?;
    rt.rejected_steps += 1;
    run_from(rt, settings, order, t, n, None)
}

/// Steps from `t` to the stop time: on the grid t0 + k h with halving on refusal
/// (`tolerance` None), or error-controlled (`tolerance` given).
fn run_from(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    order: &[usize],
    mut t: f64,
    mut n: u64,
    tolerance: Option<f64>,
) -> Result<RunOutcome, RunError> {
    let (t0, t_stop, grid) = (settings.start_time, settings.stop_time, settings.step);
    let eps = 1e-12 * t_stop.abs().max(1.0);
    let h_min = min_step(settings);
    let h_max = match tolerance {
        Some(_) => settings.max_step.unwrap_or((t_stop - t0) / 50.0).max(h_min),
        None => grid,
    };
    let master = match tolerance {
        Some(_) => CsMaster::GaussSeidel,
        None => settings.cs_master,
    };
    // Retry mode starts at half the refused step.
    let mut h = match tolerance {
        Some(_) => grid.min(h_max),
        None => grid / 2.0,
    };
    let mut k = ((t - t0) / grid).round() as u64; // the grid point at or before t
    while t < t_stop - eps {
        let target = match tolerance {
            Some(_) => t_stop,
            None => (t0 + (k + 1) as f64 * grid).min(t_stop),
        };
        let mut step = h.min(target - t);
        if target - (t + step) < h_min {
            step = target - t; // no sliver before the target
        }
        fmi(t, save_all(rt))?;
        match step_all(rt, master, order, t, step)? {
            Stepped::Rejected { unit } => {
                if step <= h_min * (1.0 + 1e-9) {
                    return Err(discarded(rt, unit, t, step));
                }
                restore(rt, t)?;
                rt.rejected_steps += 1;
                h = (step / 2.0).max(h_min);
                continue;
            }
            Stepped::Terminated { unit, t_end } => {
                rt.termination = Some(Termination {
                    t: t_end,
                    instance: rt.units[unit].name.clone(),
                    messages: messages_of(&rt.units[unit].instance),
                });
                if t_end > t {
                    rt.sample(t_end)?;
                }
                return Ok(outcome(rt, t_end, n));
            }
            Stepped::Completed => {}
        }
        let t_next = if (target - (t + step)).abs() <= eps {
            target
        } else {
            t + step
        };
        if let Some(tol) = tolerance {
            let err = rt.coupling_error(t_next, tol)?;
            if err > 1.0 && step > h_min * (1.0 + 1e-9) {
                restore(rt, t)?;
                rt.rejected_steps += 1;
                h = (step * (SAFETY / err).max(SHRINK_MIN)).max(h_min);
                continue;
            }
            h = (step * (SAFETY / err.max(1e-10)).clamp(SHRINK_MIN, GROW_MAX)).clamp(h_min, h_max);
        } else {
            h = (step * 2.0).min(h_max);
        }
        n += 1;
        t = t_next;
        rt.exchange_at(t)?;
        let on_grid = (t - target).abs() <= eps;
        if tolerance.is_some() || on_grid {
            rt.sample(t)?;
        }
        if on_grid {
            k += 1;
        }
    }
    Ok(outcome(rt, t, n))
}

fn save_all(rt: &mut RunState<'_>) -> Result<(), crate::importer::FmiError> {
    for unit in &mut rt.units {
        unit.instance.save_state()?;
    }
    Ok(())
}

fn outcome(rt: &mut RunState<'_>, t_end: f64, n: u64) -> RunOutcome {
    RunOutcome {
        t_end,
        terminated: rt.termination.take(),
        samples: rt.samples,
        solver: None,
        communication_steps: n,
        rejected_steps: rt.rejected_steps,
        real_time: None,
    }
}
