//! The Gauss-Seidel master moves a connection only where its value may have changed
//! (runner/src/system/master/gauss_seidel.rs). Its runs must be those of the master with
//! nothing left out, bit for bit: here that master is written out by hand over the importer
//! (every external input and connection into a unit before it steps, every one again at each
//! communication point) and compared with `system::run` on systems that take each branch of
//! the plan: connections skipped before a step and at the exchange, and ones moved again
//! because an input of their source was set in between.

mod common;

use common::*;
use runner::importer::Instance;
use runner::record::Collector;
use runner::system::graph::{Port, Resolved, Setting};
use runner::system::{self, RunSettings, Scenario, resolve};

fn real(port: &Port) -> RealRef {
    match port {
        Port::Real(r) => *r,
        other => panic!("this test moves Real values only, not {other:?}"),
    }
}

/// `runner::system::run` of the scenario, every value recorded.
fn run(scenario: &Scenario) -> (Resolved, RunSettings, Collector) {
    let resolved = resolve(scenario, None).unwrap();
    let settings = RunSettings::from_scenario(scenario, &resolved).unwrap();
    let mut data = Collector::new();
    system::run(&resolved, &settings, &mut data, &mut |_| {}).unwrap();
    (resolved, settings, data)
}

/// The Gauss-Seidel master with every move made: the samples (time, recorded values).
fn every_move(resolved: &Resolved, settings: &RunSettings) -> Vec<(f64, Vec<f64>)> {
    let mut units: Vec<Instance> = resolved
        .units
        .iter()
        .map(|u| u.fmu.instantiate(&u.name, u.interface, false).unwrap())
        .collect();
    let set_input = |units: &mut [Instance], k: usize, t: f64, jumps_at: f64| {
        let input = &resolved.inputs[k];
        let value = input.signal.value(t, jumps_at);
        units[input.unit]
            .set_real(&[real(&input.port)], &[value])
            .unwrap();
    };
    let move_link = |units: &mut [Instance], i: usize| {
        let link = &resolved.links[i];
        let value = get1(&mut units[link.from_unit], real(&link.from));
        units[link.to_unit]
            .set_real(&[real(&link.to)], &[value])
            .unwrap();
    };
    let sample = |units: &mut [Instance], t: f64| {
        let values = resolved.recorded.iter();
        (
            t,
            values.map(|(u, p)| get1(&mut units[*u], real(p))).collect(),
        )
    };
    let (t0, t_stop, h) = (settings.start_time, settings.stop_time, settings.step);
    for (instance, spec) in units.iter_mut().zip(&resolved.units) {
        for (setting, _) in &spec.settings {
            let Setting::Real(vr, value) = setting else {
                panic!("Real settings only")
            };
            instance.set_real(&[*vr], &[*value]).unwrap();
        }
        instance.setup_experiment(None, t0, Some(t_stop)).unwrap();
        instance.enter_initialization_mode().unwrap();
    }
    for k in 0..resolved.inputs.len() {
        set_input(&mut units, k, t0, t0);
    }
    // No algebraic loop: one sweep in propagation order settles, the second changes nothing.
    for _ in 0..2 {
        (0..resolved.links.len()).for_each(|i| move_link(&mut units, i));
    }
    for instance in &mut units {
        instance.exit_initialization_mode().unwrap();
    }
    let mut rows = vec![sample(&mut units, t0)];
    let (mut t, mut n) = (t0, 0u64);
    let eps = 1e-12 * t_stop.abs().max(1.0);
    while t < t_stop - eps {
        let mut t_next = t0 + (n + 1) as f64 * h;
        if t_next > t_stop - eps {
            t_next = t_stop;
        }
        for &u in &resolved.step_order {
            for k in (0..resolved.inputs.len()).filter(|&k| resolved.inputs[k].unit == u) {
                set_input(&mut units, k, t, t);
            }
            for i in (0..resolved.links.len()).filter(|&i| resolved.links[i].to_unit == u) {
                move_link(&mut units, i);
            }
            units[u].do_step(t, t_next - t, true).unwrap();
        }
        (t, n) = (t_next, n + 1);
        for k in 0..resolved.inputs.len() {
            set_input(&mut units, k, t, t);
        }
        (0..resolved.links.len()).for_each(|i| move_link(&mut units, i));
        rows.push(sample(&mut units, t));
    }
    rows
}

fn assert_same_as_every_move(text: &str) {
    let mut text = text.to_string();
    let models = [
        "CartPendulum",
        "StateFeedback",
        "MassSpringDamper",
        "PIDController",
    ];
    for model in models.into_iter().chain(["RateGyroscope"]) {
        let path = our_fmu(model).display().to_string();
        text = text.replace(&format!("{{{model}}}"), &path);
    }
    let scenario = Scenario::from_toml(&text).unwrap();
    let (resolved, settings, data) = run(&scenario);
    let rows = every_move(&resolved, &settings);
    assert_eq!(data.time.len(), rows.len());
    for (k, (t, values)) in rows.iter().enumerate() {
        assert_eq!(data.time[k].to_bits(), t.to_bits(), "sample {k}");
        for (j, value) in values.iter().enumerate() {
            let ours = data.columns[j][k];
            assert_eq!(
                ours.to_bits(),
                value.to_bits(),
                "{} at t = {t} s: {ours} with the plan, {value} with every move",
                data.signals[j].qualified_name()
            );
        }
    }
}

/// The cart-pendulum loop of the sweep benchmark: the plant steps first, so the controller's
/// force is not moved again before the plant's step nor the plant's outputs at the exchange.
#[test]
fn the_state_feedback_loop_skips_the_repeated_moves_and_is_unchanged() {
    assert_same_as_every_move(
        r#"
        stop_time = 4.0
        step = 0.01
        record = ["*"]
        connections = ["plant.z -> controller.z", "plant.z_dot -> controller.z_dot",
                       "plant.beta -> controller.beta", "plant.beta_dot -> controller.beta_dot",
                       "controller.f -> plant.f"]
        [[instance]]
        name = "plant"
        fmu = "{CartPendulum}"
        interface = "cs"
        start = { beta = 2.9415926535897931 }
        [[instance]]
        name = "controller"
        fmu = "{StateFeedback}"
        interface = "cs"
        parameters = { beta_ref = 3.1415926535897931 }
        [[input]]
        to = "controller.z_ref"
        kind = "step"
        time = 2.0
        before = 0.0
        after = 1.0
        "#,
    );
}

/// Three mass-spring-dampers in a ring, `s` declaring (wrongly) that its acceleration does not
/// depend on its force. They step in the order u, s, x, so the exchange reads `s.a` for `u`
/// before it sets the force of `s` from `x`, which stepped after `s`: that connection is moved
/// again before `u` steps, and `s -> x` again at the exchange.
#[test]
fn connections_whose_source_gets_a_set_in_between_are_moved_again() {
    let (_dir, lying) = patched_fmu(
        "MassSpringDamper",
        r#"<Unknown index="4" dependencies="1 2 3"/>"#,
        r#"<Unknown index="4" dependencies="2 3"/>"#,
    );
    assert_same_as_every_move(&format!(
        r#"
        stop_time = 3.0
        step = 0.01
        record = ["*"]
        connections = ["s.a -> u.f", "x.z -> s.f", "s.z -> x.f"]
        [[instance]]
        name = "u"
        fmu = "{{MassSpringDamper}}"
        interface = "cs"
        [[instance]]
        name = "s"
        fmu = "{lying}"
        interface = "cs"
        start = {{ z = 0.1 }}
        [[instance]]
        name = "x"
        fmu = "{{MassSpringDamper}}"
        interface = "cs"
        "#
    ));
}

/// A chain with feedthrough and a loop back through two PID controllers, one of them driven
/// from outside: skipped and repeated moves side by side.
#[test]
fn a_longer_chain_with_feedthrough_is_unchanged() {
    assert_same_as_every_move(
        r#"
        stop_time = 3.0
        step = 0.01
        record = ["*"]
        connections = ["m1.z -> pid.y", "pid.u -> m1.f", "m1.a -> gyro.omega",
                       "gyro.e_out -> m2.f", "m2.a -> pid2.r", "pid2.u -> pid.r"]
        [[instance]]
        name = "m1"
        fmu = "{MassSpringDamper}"
        interface = "cs"
        [[instance]]
        name = "pid"
        fmu = "{PIDController}"
        interface = "cs"
        parameters = { Kp = 20.0, Ki = 10.0, Kd = 2.0, u_min = -100.0, u_max = 100.0 }
        [[instance]]
        name = "gyro"
        fmu = "{RateGyroscope}"
        interface = "cs"
        [[instance]]
        name = "m2"
        fmu = "{MassSpringDamper}"
        interface = "cs"
        [[instance]]
        name = "pid2"
        fmu = "{PIDController}"
        interface = "cs"
        [[input]]
        to = "pid2.y"
        kind = "sine"
        amplitude = 0.3
        frequency = 0.5
        "#,
    );
}
