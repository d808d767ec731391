//! The system layer against our packaged FMUs (target/fmus, made by
//! `cargo run -p fmu --bin package-fmus`): scenario validation errors, and the masters against
//! closed forms (linear mass-spring-damper), an energy balance (undamped cart-pendulum), the
//! closed loop (StateFeedback balancing CartPendulum), and runs that end early.

mod common;

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

use runner::record::{Observer, RecordError, Signal};
use runner::system::{self, RunError, RunOutcome, RunSettings, Scenario, ScenarioError, resolve};

/// One of our packaged FMUs (see [`common::our_fmu`]), as text for scenarios.
fn our_fmu(model: &str) -> String {
    common::our_fmu(model).display().to_string()
}

/// A scenario from TOML text with {CartPendulum}, {StateFeedback}, {MassSpringDamper}, ...
/// replaced by the paths of our FMUs.
fn scenario(text: &str) -> Scenario {
    let mut text = text.to_string();
    for model in [
        "CartPendulum",
        "StateFeedback",
        "MassSpringDamper",
        "RateGyroscope",
        "PIDController",
    ] {
        let key = format!("{{{model}}}");
        if text.contains(&key) {
            text = text.replace(&key, &our_fmu(model));
        }
    }
    Scenario::from_toml(&text).unwrap_or_else(|e| panic!("bad test scenario: {e}\n{text}"))
}

fn resolve_error(text: &str) -> String {
    match resolve(&scenario(text), None) {
        Ok(_) => panic!("the scenario was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const CLOSED_LOOP: &str = r#"
    connections = [
        "plant.z -> controller.z",
        "plant.z_dot -> controller.z_dot",
        "plant.beta -> controller.beta",
        "plant.beta_dot -> controller.beta_dot",
        "controller.f -> plant.f",
    ]
    [[instance]]
    name = "plant"
    fmu = "{CartPendulum}"
    start = { beta = 2.9415926535897931 }
    [[instance]]
    name = "controller"
    fmu = "{StateFeedback}"
    parameters = { beta_ref = 3.1415926535897931 }
    [[input]]
    to = "controller.z_ref"
    kind = "constant"
    value = 1.0
"#;

// ---- validation ----------------------------------------------------------------------------

#[test]
fn the_closed_loop_resolves_in_feedthrough_order() {
    let resolved = resolve(&scenario(CLOSED_LOOP), None).unwrap();
    assert_eq!(resolved.links.len(), 5);
    // The plant's outputs (no feedthrough) first, the controller's f (depends on them) last.
    assert_eq!(
        resolved.links.last().unwrap().text,
        "controller.f -> plant.f"
    );
    // Gauss-Seidel: the plant (no direct feedthrough) before the controller.
    assert_eq!(resolved.step_order, vec![0, 1]);
    // Default recording: every output of every instance, with units.
    let names: Vec<String> = resolved
        .signals
        .iter()
        .map(Signal::qualified_name)
        .collect();
    assert!(names.contains(&"plant.beta".to_string()), "{names:?}");
    assert!(names.contains(&"controller.f".to_string()), "{names:?}");
    let beta = resolved
        .signals
        .iter()
        .find(|s| s.variable == "beta")
        .unwrap();
    assert_eq!(beta.unit.as_deref(), Some("rad"));
}

#[test]
fn an_unknown_instance_is_named() {
    let e = resolve_error(&CLOSED_LOOP.replace("controller.f -> plant.f", "ctrl.f -> plant.f"));
    assert!(
        e.contains("connection 'ctrl.f -> plant.f'")
            && e.contains("unknown instance 'ctrl'")
            && e.contains("plant, controller"),
        "{e}"
    );
}

#[test]
fn an_unknown_variable_is_named_with_its_instance() {
    let e = resolve_error(&CLOSED_LOOP.replace("plant.z_dot -> ", "plant.zdot -> "));
    assert!(
        e.contains("instance 'plant'") && e.contains("no variable 'zdot'"),
        "{e}"
    );
    let e = resolve_error(&CLOSED_LOOP.replace("start = { beta", "start = { gamma"));
    assert!(
        e.contains("instance 'plant'") && e.contains("no variable 'gamma'"),
        "{e}"
    );
}

#[test]
fn a_connection_between_different_types_is_refused() {
    // The plant's input f declared Integer: Real -> Integer.
    let (_dir, plant) = common::patched_fmu(
        "CartPendulum",
        r#"<Real unit="N" start="0.0"/>"#,
        r#"<Integer start="0"/>"#,
    );
    let text = CLOSED_LOOP.replace("{CartPendulum}", &plant);
    let e = resolve_error(&text);
    assert!(
        e.contains("connection 'controller.f -> plant.f'")
            && e.contains("types differ")
            && e.contains("controller.f is Real")
            && e.contains("plant.f is Integer"),
        "{e}"
    );
}

#[test]
fn an_algebraic_loop_is_named_by_its_variables() {
    // Two StateFeedback units feeding each other: f depends directly on z in both.
    let e = resolve_error(
        r#"
        connections = ["a.f -> b.z", "b.f -> a.z"]
        [[instance]]
        name = "a"
        fmu = "{StateFeedback}"
        [[instance]]
        name = "b"
        fmu = "{StateFeedback}"
        "#,
    );
    assert!(e.contains("algebraic loop"), "{e}");
    assert!(e.contains("a.f -> b.z") && e.contains("b.f -> a.z"), "{e}");
}

#[test]
fn an_input_connected_twice_is_refused() {
    let e = resolve_error(&format!(
        "{}\n[[input]]\nto = \"plant.f\"\nkind = \"constant\"\nvalue = 1.0\n",
        CLOSED_LOOP
    ));
    assert!(
        e.contains("input plant.f is connected twice")
            && e.contains("connection 'controller.f -> plant.f'"),
        "{e}"
    );
    let e = resolve_error(&CLOSED_LOOP.replace(
        "\"controller.f -> plant.f\",",
        "\"controller.f -> plant.f\", \"controller.f -> plant.f\",",
    ));
    assert!(e.contains("connected twice"), "{e}");
}

#[test]
fn connecting_to_a_non_input_is_refused() {
    let e =
        resolve_error(&CLOSED_LOOP.replace("controller.f -> plant.f", "controller.f -> plant.z"));
    assert!(
        e.contains("plant.z is not an input (causality output)"),
        "{e}"
    );
    let e = resolve_error(
        &CLOSED_LOOP.replace("controller.f -> plant.f", "plant.f -> controller.z_ref"),
    );
    assert!(
        e.contains("plant.f is not an output (causality input)"),
        "{e}"
    );
}

#[test]
fn bad_values_and_patterns_are_named() {
    let e = resolve_error(&CLOSED_LOOP.replace(
        "start = { beta = 2.9415926535897931 }",
        "start = { beta = true }",
    ));
    assert!(e.contains("beta") && e.contains("needs a number"), "{e}");
    let e = resolve_error(&CLOSED_LOOP.replace("parameters = { beta_ref", "parameters = { f"));
    assert!(e.contains("'f' is not a parameter"), "{e}");
    let e = resolve_error(&format!("record = [\"plant.x*\"]\n{CLOSED_LOOP}"));
    assert!(
        e.contains("record pattern 'plant.x*' matches no variable"),
        "{e}"
    );
}

#[test]
fn a_mixed_system_keeps_each_instance_s_interface() {
    // ModelExchange plant, CoSimulation controller: run by master/mixed.rs (tests/test_mixed.py
    // checks the results); only the ModelExchange instance has states.
    let text = CLOSED_LOOP.replace(
        "fmu = \"{StateFeedback}\"",
        "fmu = \"{StateFeedback}\"\n    interface = \"cs\"",
    );
    let resolved = resolve(&scenario(&text), None).unwrap();
    let units: Vec<_> = resolved
        .units
        .iter()
        .map(|u| (u.name.as_str(), u.interface, u.n_states))
        .collect();
    assert!(units.contains(&("plant", runner::importer::Interface::ModelExchange, 4)));
    assert!(units.contains(&("controller", runner::importer::Interface::CoSimulation, 0)));
}

#[test]
fn a_missing_fmu_names_the_instance_and_the_file() {
    let e = resolve_error(&CLOSED_LOOP.replace("{StateFeedback}", "/nonexistent/Nope.fmu"));
    assert!(
        e.contains("instance 'controller'") && e.contains("/nonexistent/Nope.fmu"),
        "{e}"
    );
    assert!(matches!(
        resolve(
            &scenario(&CLOSED_LOOP.replace("{StateFeedback}", "/nonexistent/Nope.fmu")),
            None
        ),
        Err(ScenarioError::Load { .. })
    ));
}

// ---- masters ------------------------------------------------------------------------------

#[derive(Default)]
struct Tape {
    signals: Vec<Signal>,
    rows: Vec<(f64, Vec<f64>)>,
    finished: u32,
}

/// Records into a shared tape, so the test can read it after the run.
struct Memory(Rc<RefCell<Tape>>);

impl Observer for Memory {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.0.borrow_mut().signals = signals.to_vec();
        Ok(())
    }
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.0.borrow_mut().rows.push((t, values.to_vec()));
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.0.borrow_mut().finished += 1;
        Ok(())
    }
}

impl Tape {
    fn column(&self, name: &str) -> Vec<f64> {
        let i = self
            .signals
            .iter()
            .position(|s| s.qualified_name() == name)
            .unwrap_or_else(|| panic!("no signal {name}"));
        self.rows.iter().map(|(_, v)| v[i]).collect()
    }
    fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|(t, _)| *t).collect()
    }
}

fn simulate(text: &str) -> (Result<RunOutcome, RunError>, Tape) {
    let scenario = scenario(text);
    let resolved = resolve(&scenario, None).unwrap();
    let settings = RunSettings::from_scenario(&scenario, &resolved).unwrap();
    let tape = Rc::new(RefCell::new(Tape::default()));
    let mut observer = Memory(tape.clone());
    let result = system::run(&resolved, &settings, &mut observer, &mut |_| {});
    drop(observer);
    let tape = Rc::try_unwrap(tape).ok().unwrap().into_inner();
    (result, tape)
}

/// z(t) of M z'' + alpha z' + k z = F from rest (underdamped).
fn linear_msd(t: f64, m: f64, k: f64, alpha: f64, force: f64) -> f64 {
    let wn = (k / m).sqrt();
    let zeta = alpha / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    force / k * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()))
}

fn linear_msd_scenario(interface: &str, solver: &str) -> String {
    format!(
        r#"
        stop_time = 5.0
        step = 0.01
        solver = "{solver}"
        tolerance = 1e-9
        [[instance]]
        name = "msd"
        fmu = "{{MassSpringDamper}}"
        interface = "{interface}"
        parameters = {{ M = 2.0, k = 8.0, alpha = 0.6, beta = 0.0, z_min = -10.0, z_max = 10.0 }}
        start = {{ z = 0.0, v = 0.0 }}
        [[input]]
        to = "msd.f"
        kind = "constant"
        value = 3.0
        "#
    )
}

#[test]
fn model_exchange_matches_the_closed_form_of_the_linear_mass_spring_damper() {
    for (solver, bound) in [("dopri5", 1e-7), ("rk4", 1e-7), ("euler", 2e-2)] {
        let (result, tape) = simulate(&linear_msd_scenario("me", solver));
        let outcome = result.unwrap();
        assert!(outcome.terminated.is_none());
        assert_eq!(tape.finished, 1);
        assert_eq!(tape.rows.len(), 501, "{solver}");
        let z = tape.column("msd.z");
        let worst = tape
            .times()
            .iter()
            .zip(&z)
            .map(|(t, z)| (z - linear_msd(*t, 2.0, 8.0, 0.6, 3.0)).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < bound,
            "{solver}: worst |z - closed form| = {worst:e}"
        );
        // The last sample is at the stop time exactly.
        assert_eq!(*tape.times().last().unwrap(), 5.0);
    }
}

#[test]
fn co_simulation_matches_the_closed_form_of_the_linear_mass_spring_damper() {
    let (result, tape) = simulate(&linear_msd_scenario("cs", "dopri5"));
    let outcome = result.unwrap();
    assert_eq!(outcome.communication_steps, 500);
    let z = tape.column("msd.z");
    let worst = tape
        .times()
        .iter()
        .zip(&z)
        .map(|(t, z)| (z - linear_msd(*t, 2.0, 8.0, 0.6, 3.0)).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "worst |z - closed form| = {worst:e}");
    // Communication points at t0 + n h.
    for (n, t) in tape.times().iter().enumerate() {
        assert_eq!(*t, n as f64 * 0.01);
    }
}

/// A cascade of three mass-spring-dampers of one FMU, `m1.z -> m2.f -> ...`: every instance
/// comes to rest at its static gain, z_i = z_(i-1) / k (and z_1 = F / k). The three instances
/// share one opened archive and library, and must still keep their own states.
#[test]
fn a_cascade_of_one_fmu_settles_at_the_static_gains_in_both_interfaces() {
    for interface in ["me", "cs"] {
        let text = format!(
            r#"
            stop_time = 30.0
            step = 0.01
            tolerance = 1e-9
            connections = ["m1.z -> m2.f", "m2.z -> m3.f"]
            [[instance]]
            name = "m1"
            fmu = "{{MassSpringDamper}}"
            interface = "{interface}"
            parameters = {{ k = 2.0, alpha = 2.0, beta = 0.0 }}
            [[instance]]
            name = "m2"
            fmu = "{{MassSpringDamper}}"
            interface = "{interface}"
            parameters = {{ k = 2.0, alpha = 2.0, beta = 0.0 }}
            [[instance]]
            name = "m3"
            fmu = "{{MassSpringDamper}}"
            interface = "{interface}"
            parameters = {{ k = 2.0, alpha = 2.0, beta = 0.0 }}
            [[input]]
            to = "m1.f"
            kind = "constant"
            value = 1.6
            "#
        );
        let (result, tape) = simulate(&text);
        result.unwrap();
        let last = |name: &str| *tape.column(name).last().unwrap();
        let (z1, z2, z3) = (last("m1.z"), last("m2.z"), last("m3.z"));
        assert!((z1 - 0.8).abs() < 1e-4, "{interface}: z1 = {z1}");
        assert!((z2 - 0.4).abs() < 1e-4, "{interface}: z2 = {z2}");
        assert!((z3 - 0.2).abs() < 1e-4, "{interface}: z3 = {z3}");
        // Each instance has its own trajectory: the later ones lag behind.
        let at = |name: &str| tape.column(name)[100];
        assert!(
            at("m1.z") > at("m2.z") && at("m2.z") > at("m3.z"),
            "{interface}"
        );
    }
}

#[test]
fn the_undamped_cart_pendulum_keeps_its_energy() {
    // D = 0 and f = 0 (input left at its start value): dE/dt = f z' - D z'^2 = 0.
    let (result, tape) = simulate(
        r#"
        stop_time = 5.0
        step = 0.01
        tolerance = 1e-10
        [[instance]]
        name = "plant"
        fmu = "{CartPendulum}"
        parameters = { D = 0.0 }
        start = { beta = 2.0, z_dot = 0.3 }
        "#,
    );
    result.unwrap();
    let e = tape.column("plant.E");
    let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max);
    assert!(
        drift < 1e-7 * e[0].abs().max(1.0),
        "energy drift {drift:e} J of {} J",
        e[0]
    );
    // And it does swing (the test is not vacuous).
    let beta = tape.column("plant.beta");
    let swing = beta.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - beta.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(swing > 1.0, "beta range {swing}");
}

#[test]
fn the_state_feedback_balances_the_pendulum_in_both_interfaces() {
    for interface in ["me", "cs"] {
        let text = format!("stop_time = 12.0\nstep = 0.01\ntolerance = 1e-8\n{CLOSED_LOOP}")
            .replace(
                "fmu = \"{CartPendulum}\"",
                &format!("fmu = \"{{CartPendulum}}\"\n    interface = \"{interface}\""),
            )
            .replace(
                "fmu = \"{StateFeedback}\"",
                &format!("fmu = \"{{StateFeedback}}\"\n    interface = \"{interface}\""),
            );
        let (result, tape) = simulate(&text);
        result.unwrap();
        let beta = *tape.column("plant.beta").last().unwrap();
        let z = *tape.column("plant.z").last().unwrap();
        assert!(
            (beta - std::f64::consts::PI).abs() < 1e-3,
            "{interface}: beta(12) = {beta}"
        );
        assert!((z - 1.0).abs() < 1e-2, "{interface}: z(12) = {z}");
        // It started 0.2 rad off.
        assert!((tape.column("plant.beta")[0] - (std::f64::consts::PI - 0.2)).abs() < 1e-12);
    }
}

/// ModelExchange output points where only states and parameters are recorded set the time and
/// states of the instances that hold them and nothing else (master/me.rs): the same samples,
/// bit for bit, as recording the outputs too, which sets and propagates everything there.
#[test]
fn recording_only_states_and_parameters_samples_what_a_full_recording_does() {
    let step = "kind = \"step\"\n    time = 2.0\n    before = 0.0\n    after = 1.0";
    let run = |record: &str| {
        let text =
            format!("stop_time = 4.0\nstep = 0.01\ntolerance = 1e-8\n{record}\n{CLOSED_LOOP}")
                .replace("kind = \"constant\"\n    value = 1.0", step);
        let (result, tape) = simulate(&text);
        result.unwrap();
        tape
    };
    let all = run(r#"record = ["plant.*", "controller.*"]"#);
    let states = run(r#"record = ["plant.z", "plant.beta", "controller.K_z"]"#);
    assert_eq!(all.times(), states.times());
    assert!(
        all.times().len() > 400,
        "with the samples around the time event"
    );
    for name in ["plant.z", "plant.beta", "controller.K_z"] {
        let bits = |tape: &Tape| {
            tape.column(name)
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&all), bits(&states), "{name}");
    }
}

#[test]
fn a_step_input_is_a_time_event() {
    // f steps 0 -> 3 N at t = 0.5 s: the response is the closed form shifted by 0.5 s.
    let text = linear_msd_scenario("me", "dopri5").replace(
        "kind = \"constant\"\n        value = 3.0",
        "kind = \"step\"\n        time = 0.5\n        after = 3.0",
    );
    let (result, tape) = simulate(&text);
    let outcome = result.unwrap();
    assert_eq!(outcome.solver.unwrap().time_events, 1);
    let z = tape.column("msd.z");
    for (t, z) in tape.times().iter().zip(&z) {
        let expected = if *t <= 0.5 {
            0.0
        } else {
            linear_msd(t - 0.5, 2.0, 8.0, 0.6, 3.0)
        };
        assert!(
            (z - expected).abs() < 1e-7,
            "t = {t}: z = {z}, expected {expected}"
        );
    }
}

#[test]
fn leaving_the_validity_region_ends_the_run_cleanly_with_every_sample() {
    for interface in ["me", "cs"] {
        let text = format!(
            r#"
            stop_time = 5.0
            step = 0.01
            tolerance = 1e-9
            [[instance]]
            name = "msd"
            fmu = "{{MassSpringDamper}}"
            interface = "{interface}"
            start = {{ f = 20.0 }}
            "#
        );
        let (result, tape) = simulate(&text);
        let outcome = result.unwrap();
        let end = outcome.terminated.expect("the model ends the run");
        assert_eq!(end.instance, "msd");
        assert!(
            end.messages.iter().any(|m| m.message.contains("z_max")),
            "{:?}",
            end.messages
        );
        assert_eq!(tape.finished, 1);
        // Every output point before the crossing, then the crossing itself (z = z_max = 1 m).
        let times = tape.times();
        let z = tape.column("msd.z");
        assert!(
            end.t > 0.3 && end.t < 0.4,
            "{interface}: ended at {}",
            end.t
        );
        assert_eq!(*times.last().unwrap(), end.t);
        assert!(
            (z.last().unwrap() - 1.0).abs() < 1e-6,
            "{interface}: z = {}",
            z.last().unwrap()
        );
        assert_eq!(
            times.len(),
            (end.t / 0.01).floor() as usize + 2,
            "{interface}"
        );
        assert!(z[..z.len() - 1].iter().all(|z| *z < 1.0));
    }
}

#[test]
fn a_value_refused_at_initialisation_is_an_error_naming_the_call() {
    let (result, tape) = simulate(
        r#"
        [[instance]]
        name = "msd"
        fmu = "{MassSpringDamper}"
        parameters = { M = -1.0 }
        "#,
    );
    let e = result.unwrap_err();
    assert!(
        matches!(&e, RunError::Fmi { error, .. } if error.instance == "msd"),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("instance 'msd'") && text.contains("M = -1"),
        "{text}"
    );
    assert_eq!(
        tape.finished, 1,
        "the observers are finished even on failure"
    );
    assert!(tape.rows.is_empty());
}

fn pid_loop(interface: &str, master: &str) -> Tape {
    // A PID controller (with an integrator state) holding the mass-spring-damper at r = 0.3 m.
    let text = format!(
        r#"
        stop_time = 20.0
        step = 0.01
        tolerance = 1e-9
        master = "{master}"
        connections = ["msd.z -> pid.y", "pid.u -> msd.f"]
        [[instance]]
        name = "msd"
        fmu = "{{MassSpringDamper}}"
        interface = "{interface}"
        [[instance]]
        name = "pid"
        fmu = "{{PIDController}}"
        interface = "{interface}"
        parameters = {{ Kp = 20.0, Ki = 10.0, Kd = 2.0, u_min = -100.0, u_max = 100.0 }}
        [[input]]
        to = "pid.r"
        kind = "constant"
        value = 0.3
        "#
    );
    let (result, tape) = simulate(&text);
    result.unwrap();
    tape
}

#[test]
fn gauss_seidel_and_jacobi_both_follow_the_delay_free_model_exchange_loop() {
    let me = pid_loop("me", "gauss-seidel");
    let gs = pid_loop("cs", "gauss-seidel");
    let jacobi = pid_loop("cs", "jacobi");
    let (z_me, z_gs, z_j) = (
        me.column("msd.z"),
        gs.column("msd.z"),
        jacobi.column("msd.z"),
    );
    assert_eq!(z_me.len(), z_gs.len());
    // The integral action brings all three to the set point.
    for z in [&z_me, &z_gs, &z_j] {
        assert!(
            (z.last().unwrap() - 0.3).abs() < 1e-3,
            "z(20) = {}",
            z.last().unwrap()
        );
    }
    let max_diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let (d_gs, d_j) = (max_diff(&z_me, &z_gs), max_diff(&z_me, &z_j));
    eprintln!("max |z_cs - z_me|: Gauss-Seidel {d_gs:e} m, Jacobi {d_j:e} m");
    // The co-simulation loops carry a one-step delay: close to the ME loop, not equal to it,
    // and the two masters differ (the controller sees z(t + h) in Gauss-Seidel, z(t) in Jacobi).
    assert!(d_gs < 0.02 && d_j < 0.02, "GS {d_gs:e}, Jacobi {d_j:e}");
    assert!(d_gs > 1e-9 && d_j > 1e-9, "GS {d_gs:e}, Jacobi {d_j:e}");
    assert!(max_diff(&z_gs, &z_j) > 1e-9);
}

// ---- a hand-written C FMU (runner/csrc/testfmu/lag.c): T x' = u - x, event indicator x - 0.5,
// ---- nextEventTime 2.5 s, an Integer output, Discard for steps longer than h_max.

/// The Lag test FMU, compiled with the system C compiler and zipped once per test process.
fn lag_fmu() -> String {
    use std::io::Write;
    use std::sync::OnceLock;
    static FMU: OnceLock<(tempfile::TempDir, String)> = OnceLock::new();
    FMU.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("csrc/testfmu");
        let library = dir.path().join("Lag.so");
        let status =
            std::process::Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
                .args(["-shared", "-fPIC", "-O1", "-o"])
                .arg(&library)
                .arg(src.join("lag.c"))
                .arg("-lm")
                .status()
                .expect("the system C compiler `cc` is needed to build the test FMU");
        assert!(status.success(), "compiling lag.c failed");
        let path = dir.path().join("Lag.fmu");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let options = zip::write::SimpleFileOptions::default();
        zip.start_file("modelDescription.xml", options).unwrap();
        zip.write_all(&std::fs::read(src.join("modelDescription.xml")).unwrap())
            .unwrap();
        zip.start_file("binaries/linux64/Lag.so", options).unwrap();
        zip.write_all(&std::fs::read(&library).unwrap()).unwrap();
        zip.finish().unwrap();
        let path = path.display().to_string();
        (dir, path)
    })
    .1
    .clone()
}

fn lag_scenario(interface: &str, extra: &str) -> String {
    format!(
        r#"
        stop_time = 4.0
        step = 0.1
        tolerance = 1e-10
        [[instance]]
        name = "lag"
        fmu = "{}"
        interface = "{interface}"
        start = {{ flag = true, label = "from the scenario" {extra} }}
        "#,
        lag_fmu()
    )
}

#[test]
fn a_foreign_fmu_with_state_and_time_events_follows_its_closed_form() {
    // x = exp(-t): the indicator x - 0.5 changes sign at ln 2; the FMU asks for a time event at
    // 2.5 s. Both are handled and the solution is unaffected.
    let (result, tape) = simulate(&lag_scenario("me", ""));
    let outcome = result.unwrap();
    let stats = outcome.solver.unwrap();
    assert_eq!(stats.state_events, 1, "{stats:?}");
    assert_eq!(stats.time_events, 1, "{stats:?}");
    let x = tape.column("lag.x");
    for (t, x) in tape.times().iter().zip(&x) {
        assert!((x - (-t).exp()).abs() < 1e-8, "t = {t}: x = {x}");
    }
    // The Integer output is recorded too (ME takes no doStep).
    assert!(tape.column("lag.n_steps").iter().all(|n| *n == 0.0));
}

#[test]
fn a_foreign_fmu_in_co_simulation_takes_exact_steps_at_t0_plus_n_h() {
    let (result, tape) = simulate(&lag_scenario("cs", ""));
    assert_eq!(result.unwrap().communication_steps, 40);
    let (x, n) = (tape.column("lag.x"), tape.column("lag.n_steps"));
    for (k, t) in tape.times().iter().enumerate() {
        assert_eq!(*t, k as f64 * 0.1);
        assert!((x[k] - (-t).exp()).abs() < 1e-14, "t = {t}: x = {}", x[k]);
        assert_eq!(n[k], k as f64, "Integer output n_steps");
    }
}

#[test]
fn a_discarded_step_without_termination_is_an_error_with_the_fmu_message() {
    let (result, tape) = simulate(&lag_scenario("cs", ", h_max = 0.01"));
    let e = result.unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, RunError::Discarded { .. }), "{text}");
    assert!(
        text.contains("instance 'lag'")
            && text.contains("h_max = 0.01")
            && text.contains("at t = 0 s"),
        "{text}"
    );
    // The initial sample was written, and the observers finished.
    assert_eq!(tape.rows.len(), 1);
    assert_eq!(tape.finished, 1);
}
