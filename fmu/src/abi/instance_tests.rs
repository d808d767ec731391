//! The instance over whole sequences of calls: what a step keeps for the next is used only
//! while nothing changed, a reset instance steps as a new one, an event at a validity root ends
//! the run.

use super::*;
use crate::abi::logger::Logger;
use crate::models::{CartPendulum, MassSpringDamper};

/// An instance of `M` in initialization mode (tolerance 1e-6, start 0), without a logger.
fn initializing<M: Model>(interface: Interface) -> Instance<M> {
    let common = Common {
        interface,
        state: State::Instantiated,
        logger: Logger::new(None, std::ptr::null_mut(), "test", false),
    };
    let mut inst = Instance::<M>::new(common, "test-guid");
    assert_eq!(inst.setup_experiment(Some(1e-6), 0.0, None), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    inst
}

/// An initialized CoSimulation instance of `M`, without a logger.
fn co_simulation<M: Model>() -> Instance<M> {
    let mut inst = initializing::<M>(Interface::CoSimulation);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    inst
}

fn vr_of<M: Model>(name: &str) -> u32 {
    M::INFO
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has no {name}", M::INFO.model_identifier))
        .vr
}

/// What fmi2DoStep keeps from one step for the next (the right-hand side at the end point,
/// the values it left) is used only while nothing was set in between: the same sequence of
/// sets, gets and steps gives bit for bit the same values as an instance restored from its
/// own FMU state after every step (a fresh integrator, nothing kept). The input holds for a
/// few steps at a time, set again to the same value in between, and one communication
/// point is off the FMU's time by less than the allowed slack.
fn reuse_across_steps_is_exact<M: Model>(input: &str, amplitude: f64) {
    let mut kept = co_simulation::<M>();
    let mut fresh = co_simulation::<M>();
    let u_vr = [vr_of::<M>(input)];
    let all: Vec<u32> = (0..M::INFO.variables.len() as u32).collect();
    let (mut a, mut b) = (vec![0.0; all.len()], vec![0.0; all.len()]);
    let h = 1e-3;
    let mut changes = 0;
    let mut u_last = f64::NAN;
    for i in 0..400 {
        // Communication points t_i = i h, steps t_(i+1) - t_i (as the runner computes them):
        // each step ends exactly where the next one starts.
        let mut t = i as f64 * h;
        if i == 250 {
            t += 1e-13; // within the slack of fmi2DoStep
        }
        let step = (i + 1) as f64 * h - t;
        // Piecewise constant input: changes every 7 steps, set before every step.
        let u = amplitude * (1.0 + ((i / 7) as f64).sin());
        changes += usize::from(u.to_bits() != u_last.to_bits());
        u_last = u;
        for inst in [&mut kept, &mut fresh] {
            assert_eq!(inst.set_real(&u_vr, &[u]), Status::Ok);
            if i % 5 == 0 {
                // A get between the set and the step evaluates, but the set still counts.
                let mut out = [0.0];
                assert_eq!(inst.get_real(&u_vr, &mut out), Status::Ok);
            }
            assert_eq!(inst.do_step(t, step), Status::Ok, "step {i}");
        }
        let snapshot = fresh.snapshot();
        assert_eq!(fresh.restore(&snapshot), Status::Ok);
        assert_eq!(kept.get_real(&all, &mut a), Status::Ok);
        assert_eq!(fresh.get_real(&all, &mut b), Status::Ok);
        for (j, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(
                x.to_bits(),
                y.to_bits(),
                "{} step {i}: {} = {x} kept, {y} fresh",
                M::INFO.model_identifier,
                M::INFO.variables[j].name
            );
        }
    }
    // The integrator never evaluates the first stage itself: it is the previous step's
    // last one, or (after a change) the derivatives of the values evaluated at the start.
    // Every trial step evaluates six stages, plus one evaluation for the starting step
    // size; nothing else.
    let s = kept.stepper.solver().stats;
    assert!(changes > 50, "{changes} input changes");
    assert_eq!(
        s.evaluations,
        6 * (s.accepted + s.rejected) + 1,
        "{} {s:?}",
        M::INFO.model_identifier
    );
    let s = fresh.stepper.solver().stats; // since the last restore: one step
    assert_eq!(s.evaluations, 6 * (s.accepted + s.rejected), "{s:?}");
}

#[test]
fn mass_spring_damper_reuse_across_steps_is_exact() {
    reuse_across_steps_is_exact::<MassSpringDamper>("f", 1.0);
}

#[test]
fn cart_pendulum_reuse_across_steps_is_exact() {
    reuse_across_steps_is_exact::<CartPendulum>("f", 0.5);
}

#[test]
fn an_event_at_a_validity_indicator_root_ends_the_run_from_either_side() {
    // Model Exchange: the importer found a root of z_max - z and stopped just short of it,
    // on it, or just past it. An event elsewhere (z = 0.5) goes on.
    let z_vr = vr_of::<MassSpringDamper>("z");
    for (z_event, ends) in [
        (1.0 - 1e-12, true),
        (1.0, true),
        (1.0 + 1e-12, true),
        (0.5, false),
    ] {
        let mut inst = initializing::<MassSpringDamper>(Interface::ModelExchange);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        let (status, update) = inst.new_discrete_states();
        assert!(status == Status::Ok && !update.terminate_simulation);
        assert_eq!(inst.enter_continuous_time_mode(), Status::Ok);
        assert_eq!(inst.set_time(0.06), Status::Ok);
        let mut x = [0.0; 2];
        assert_eq!(inst.get_continuous_states(&mut x), Status::Ok);
        x[(z_vr - 1) as usize] = z_event;
        assert_eq!(inst.set_continuous_states(&x), Status::Ok);
        assert_eq!(inst.enter_event_mode(), Status::Ok);
        let (status, update) = inst.new_discrete_states();
        assert_eq!(status, Status::Ok);
        assert_eq!(update.terminate_simulation, ends, "z = {z_event}");
        assert_eq!(inst.terminated(), ends);
    }
}

#[test]
fn a_phase_begun_on_the_bound_is_not_ended_by_a_later_event_inside() {
    // Model Exchange from z = z_max exactly (valid): moving inside, an event at z = 0.5 (an
    // input change, say) is not the indicator's root.
    let z_vr = vr_of::<MassSpringDamper>("z");
    let mut inst = initializing::<MassSpringDamper>(Interface::ModelExchange);
    assert_eq!(inst.set_real(&[z_vr], &[1.0]), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    assert!(!inst.new_discrete_states().1.terminate_simulation);
    assert_eq!(inst.enter_continuous_time_mode(), Status::Ok);
    let mut x = [0.0; 2];
    assert_eq!(inst.get_continuous_states(&mut x), Status::Ok);
    x[(z_vr - 1) as usize] = 0.5;
    assert_eq!(inst.set_continuous_states(&x), Status::Ok);
    assert_eq!(inst.enter_event_mode(), Status::Ok);
    let (status, update) = inst.new_discrete_states();
    assert!(status == Status::Ok && !update.terminate_simulation);
}

#[test]
fn a_reset_instance_steps_as_a_new_one() {
    // fmi2Reset drops what the last step kept: after a reset and a new initialization the
    // steps are those of a new instance, bit for bit.
    let mut reset = co_simulation::<CartPendulum>();
    let f_vr = [vr_of::<CartPendulum>("f")];
    for i in 0..30 {
        assert_eq!(reset.set_real(&f_vr, &[0.3]), Status::Ok);
        assert_eq!(reset.do_step(i as f64 * 1e-2, 1e-2), Status::Ok);
    }
    assert_eq!(reset.reset(), Status::Ok);
    assert_eq!(reset.setup_experiment(Some(1e-6), 0.0, None), Status::Ok);
    assert_eq!(reset.enter_initialization_mode(), Status::Ok);
    assert_eq!(reset.exit_initialization_mode(), Status::Ok);
    let mut new = co_simulation::<CartPendulum>();
    let all: Vec<u32> = (0..CartPendulum::INFO.variables.len() as u32).collect();
    let (mut a, mut b) = (vec![0.0; all.len()], vec![0.0; all.len()]);
    for i in 0..30 {
        for inst in [&mut reset, &mut new] {
            assert_eq!(inst.do_step(i as f64 * 1e-2, 1e-2), Status::Ok);
        }
        assert_eq!(reset.get_real(&all, &mut a), Status::Ok);
        assert_eq!(new.get_real(&all, &mut b), Status::Ok);
        let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "step {i}: {a:?} after reset, {b:?} new");
    }
}
