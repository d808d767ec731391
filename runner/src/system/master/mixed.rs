//! A mixed system: ModelExchange and CoSimulation instances together. The ModelExchange
//! instances are integrated together between communication points by [`crate::solve`], as one
//! internal co-simulation unit (the ModelExchange master of me.rs over [t, t + h], their own
//! events handled inside); the CoSimulation instances take fmi2DoStep (FMI 2.0 section 4.2.2).
//! Values are exchanged at the communication points t0 + n h:
//!
//! - the ModelExchange unit goes first, seeing the CoSimulation outputs held over the interval
//!   (they have not stepped yet; connections between ModelExchange instances stay delay-free);
//! - then the CoSimulation instances in the Gauss-Seidel order, each from the newest outputs
//!   (the ModelExchange ones at t + h), or for Jacobi all from the values at t.
//!
//! Samples are taken at the communication points, once every instance reached them.

use super::me::{integrator_options, solver_error};
use super::run_state::{RunState, fmi, messages_of};
use super::{RunOutcome, RunSettings, Termination};
use crate::importer::{Interface, StepResult};
use crate::solve::{self, Integrator};
use crate::system::RunError;
use crate::system::scenario::CsMaster;

pub(super) fn run(
    rt: &mut RunState<'_>,
    settings: &RunSettings,
    order: &[usize],
) -> Result<RunOutcome, RunError> {
    let (t0, t_stop, h) = (settings.start_time, settings.stop_time, settings.step);
    if settings.cs_master == CsMaster::Adaptive {
        return Err(RunError::Solver {
            t: t0,
            message: "master = \"adaptive\" steps CoSimulation instances only; a system with \
                      ModelExchange instances runs with gauss-seidel or jacobi"
                .into(),
        });
    }
    rt.mixed = true;
    // The ModelExchange instances in dependency order, for the propagation between them.
    rt.me_units = order
        .iter()
        .copied()
        .filter(|&u| rt.units[u].instance.interface() == Interface::ModelExchange)
        .collect();
    let mut x = vec![0.0; rt.n_x];
    // After fmi2ExitInitializationMode a ModelExchange FMU is in event mode (section 3.2.3).
    let init = rt.event_iteration(t0, &mut x)?;
    rt.next_time_event = init.next_event_time;
    let mut stats = solve::Outcome::start(t0);
    let outcome = |rt: &mut RunState<'_>, t_end, n, stats| RunOutcome {
        t_end,
        terminated: rt.termination.take(),
        samples: rt.samples,
        solver: Some(stats),
        communication_steps: n,
        rejected_steps: 0,
        real_time: None,
    };
    if init.terminate {
        rt.sample(t0)?;
        return Ok(outcome(rt, t0, 0, stats));
    }
    rt.set_point(t0, &x)?;
    rt.sample(t0)?;
    let options = integrator_options(rt, settings)?;

    let mut n: u64 = 0;
    let mut t = t0;
    let eps = 1e-12 * t_stop.abs().max(1.0);
    while t < t_stop - eps {
        let t_next = (t0 + (n + 1) as f64 * h).min(t_stop);
        let t_next = if t_next > t_stop - eps {
            t_stop
        } else {
            t_next
        };
        // The ModelExchange unit over [t, t_next].
        if rt.n_x > 0 || rt.n_z > 0 || !rt.me_units.is_empty() {
            let mut integrator = Integrator::new(rt.n_x, rt.n_z, options.clone())
                .map_err(|message| RunError::Solver { t, message })?;
            let part = integrator
                .integrate(
                    rt,
                    t,
                    &mut x,
                    t_next,
                    rt.next_time_event.filter(|te| *te > t),
                )
                .map_err(|e| solver_error(e, t))?;
            add(&mut stats, &part);
            if part.terminated {
                rt.sample(part.t_end)?;
                return Ok(outcome(rt, part.t_end, n, stats));
            }
            rt.set_point(t_next, &x)?;
        }
        // The CoSimulation instances over the same interval.
        for &u in order {
            if rt.units[u].instance.interface() != Interface::CoSimulation {
                continue;
            }
            if settings.cs_master == CsMaster::GaussSeidel {
                rt.apply_inputs(t, Some(u))?;
                rt.propagate(t, Some(u))?;
            }
            if let StepResult::Discarded { terminated, .. } =
                fmi(t, rt.units[u].instance.do_step(t, t_next - t, true))?
            {
                let messages = messages_of(&rt.units[u].instance);
                if !terminated {
                    return Err(RunError::Discarded {
                        t,
                        h: t_next - t,
                        instance: rt.units[u].name.clone(),
                        messages: ", and a mixed system does not retry steps".into(),
                    });
                }
                rt.termination = Some(Termination {
                    t,
                    instance: rt.units[u].name.clone(),
                    messages,
                });
                return Ok(outcome(rt, t, n, stats));
            }
        }
        n += 1;
        t = t_next;
        rt.exchange_at(t)?;
        rt.sample(t)?;
    }
    Ok(outcome(rt, t, n, stats))
}

/// Adds one interval's integrator statistics to the run's.
fn add(total: &mut solve::Outcome, part: &solve::Outcome) {
    total.t_end = part.t_end;
    total.accepted_steps += part.accepted_steps;
    total.rejected_steps += part.rejected_steps;
    total.derivative_evaluations += part.derivative_evaluations;
    total.state_events += part.state_events;
    total.time_events += part.time_events;
    total.step_events += part.step_events;
    total.terminated |= part.terminated;
}
