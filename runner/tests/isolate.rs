//! Isolation (runner/src/host/): an FMU in a host process of its own.
//!
//! - A C FMU built here (runner/csrc/testfmu/crash/crash.c) that segfaults, aborts, exits or
//!   hangs at t = 1 s: each becomes an error naming the instance, the function, the time and the
//!   cause, and the CSV holds every sample before it (the .rrd is read back by rerun-sdk in
//!   tests/test_isolation.py).
//! - Isolated runs equal runs in process bit for bit (the CSV text: shortest round-trip digits),
//!   on our FMUs and on a third-party one (the hand-written Lag, runner/csrc/testfmu/lag.c),
//!   ModelExchange with state and time events, and CoSimulation.
//! - The parallel Jacobi master equals the serial one bit for bit, in process and isolated.
//! - In a sweep, a sample whose FMU crashes is an error row and the other samples run.
//! - An instance nothing feeds steps ahead in chunks (runner/src/host/plan.rs): the same
//!   results, the crashes reported at the same step with every sample before it, far fewer
//!   round trips (counted by `runner::host::stats`), and a call off the plan while the host
//!   is ahead is an error saying why.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use runner::record::CsvRecorder;
use runner::system::{self, RunError, RunOutcome, RunSettings, Scenario};

/// One of our packaged FMUs (see [`common::our_fmu`]), as text for scenarios.
fn our_fmu(model: &str) -> String {
    common::our_fmu(model).display().to_string()
}

/// A C FMU compiled with the system C compiler and zipped into `dir`.
fn build_c_fmu(dir: &Path, source: &Path, xml: &Path, identifier: &str) -> String {
    let library = dir.join(format!("{identifier}.so"));
    let status = std::process::Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&library)
        .arg(source)
        .arg("-lm")
        .status()
        .expect("the system C compiler `cc` is needed to build the test FMUs");
    assert!(status.success(), "compiling {} failed", source.display());
    let path = dir.join(format!("{identifier}.fmu"));
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", options).unwrap();
    zip.write_all(&std::fs::read(xml).unwrap()).unwrap();
    zip.start_file(format!("binaries/linux64/{identifier}.so"), options)
        .unwrap();
    zip.write_all(&std::fs::read(&library).unwrap()).unwrap();
    zip.finish().unwrap();
    path.display().to_string()
}

fn test_fmus() -> &'static (tempfile::TempDir, String, String) {
    static FMUS: OnceLock<(tempfile::TempDir, String, String)> = OnceLock::new();
    FMUS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("csrc/testfmu");
        let crash = build_c_fmu(
            dir.path(),
            &src.join("crash/crash.c"),
            &src.join("crash/modelDescription.xml"),
            "Crash",
        );
        let lag = build_c_fmu(
            dir.path(),
            &src.join("lag.c"),
            &src.join("modelDescription.xml"),
            "Lag",
        );
        (dir, crash, lag)
    })
}

fn host_is_the_runner() {
    runner::host::set_program(PathBuf::from(env!("CARGO_BIN_EXE_runner")));
}

/// Runs a scenario with every value recorded to CSV; the outcome and the CSV text.
fn run_to_csv(
    text: &str,
    adjust: impl FnOnce(&mut RunSettings),
) -> (Result<RunOutcome, RunError>, String) {
    host_is_the_runner();
    let scenario = Scenario::from_toml(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let resolved = system::resolve(&scenario, None).unwrap();
    let mut settings = RunSettings::from_scenario(&scenario, &resolved).unwrap();
    adjust(&mut settings);
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("out.csv");
    let mut csv = CsvRecorder::create(&csv_path).unwrap();
    let result = system::run(&resolved, &settings, &mut csv, &mut |_| {});
    drop(csv);
    (result, std::fs::read_to_string(&csv_path).unwrap())
}

fn crash_scenario(mode: i32) -> String {
    format!(
        r#"
        stop_time = 2.0
        step = 0.1
        isolate = true
        [[instance]]
        name = "crash"
        fmu = "{}"
        start = {{ mode = {mode}, fault_at = 1.0 }}
        "#,
        test_fmus().1
    )
}

/// What `run` did on this thread: (round trips, steps served from planned chunks).
fn counted<T>(run: impl FnOnce() -> T) -> (T, u64, u64) {
    let before = runner::host::stats();
    let value = run();
    let after = runner::host::stats();
    (
        value,
        after.requests - before.requests,
        after.planned_steps - before.planned_steps,
    )
}

/// The run fails with `expected` in its message, after the samples at 0, 0.1, ..., 1 s; the
/// steps from 0.1 s on came from planned chunks (the first one teaches the plan its reads).
fn assert_fails_after_one_second(mode: i32, timeout: Option<f64>, expected: &str) {
    let ((result, csv), requests, planned) =
        counted(|| run_to_csv(&crash_scenario(mode), |s| s.call_timeout = timeout));
    assert_eq!(planned, 9, "the steps at 0.1 ..= 0.9 s from the plan");
    assert!(requests < 10, "{requests} round trips");
    let text = result.unwrap_err().to_string();
    assert!(text.contains(expected), "{text}");
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], r#""time","crash.y""#, "{csv}");
    assert_eq!(
        rows.len(),
        12,
        "the header and the samples at 0..=1 s:\n{csv}"
    );
    for (k, row) in rows[1..].iter().enumerate() {
        let values: Vec<f64> = row.split(',').map(|v| v.parse().unwrap()).collect();
        let t = k as f64 * 0.1;
        assert!(
            (values[0] - t).abs() < 1e-12 && (values[1] - t).abs() < 1e-12,
            "{row}"
        );
    }
}

#[test]
fn a_segfault_is_an_error_naming_instance_function_time_and_signal() {
    assert_fails_after_one_second(
        1,
        None,
        "instance 'crash' crashed in fmi2DoStep at t = 1 s: SIGSEGV",
    );
}

#[test]
fn an_abort_is_reported_with_its_signal() {
    assert_fails_after_one_second(
        2,
        None,
        "instance 'crash' crashed in fmi2DoStep at t = 1 s: SIGABRT",
    );
}

#[test]
fn an_exit_is_reported_with_its_status() {
    assert_fails_after_one_second(
        3,
        None,
        "instance 'crash' crashed in fmi2DoStep at t = 1 s: the host process exited with status 3",
    );
}

#[test]
fn a_crash_in_a_planned_read_is_reported_at_that_read_with_every_sample_before() {
    // Mode 5: the step to 1 s completes, the read of y at 1 s segfaults: the host dies inside
    // a step of its chunk, after the step's own answer, which the master still gets. Without
    // the plan (min_step) the read went ahead with the step (host/client.rs), so the crash is
    // reported at that step's start; the samples are the same.
    for (min_step, planned_steps, at) in [(None, 9, "1 s"), (Some(0.01), 0, "0.9 s")] {
        let ((result, csv), _, planned) =
            counted(|| run_to_csv(&crash_scenario(5), |s| s.min_step = min_step));
        assert_eq!(planned, planned_steps);
        let text = result.unwrap_err().to_string();
        let expected = format!("instance 'crash' crashed in fmi2GetReal at t = {at}: SIGSEGV");
        assert!(text.contains(&expected), "min_step {min_step:?}: {text}");
        assert_eq!(
            csv.lines().count(),
            11,
            "the header and 0 ..= 0.9 s:\n{csv}"
        );
    }
}

#[test]
fn a_hang_ends_at_the_call_timeout() {
    let started = std::time::Instant::now();
    assert_fails_after_one_second(
        4,
        Some(0.5),
        "instance 'crash' crashed in fmi2DoStep at t = 1 s: no return within 0.5 s",
    );
    assert!(started.elapsed().as_secs_f64() < 30.0);
}

/// MassSpringDamper CS alone, 2 s in 2000 steps, as the bench's work 1.
fn lone_mass_spring_damper(extra: &str) -> String {
    format!(
        r#"
        stop_time = 2.0
        step = 0.001
        [[instance]]
        name = "msd"
        fmu = "{}"
        interface = "cs"
        {extra}
        "#,
        our_fmu("MassSpringDamper")
    )
}

#[test]
fn an_instance_nothing_feeds_steps_in_chunks_with_the_same_results() {
    let text = lone_mass_spring_damper("");
    let (_, requests, planned) = counted(|| assert_isolated_equals_in_process(&text, |_| {}));
    assert_eq!(planned, 1999, "every step after the first from the plan");
    assert!(requests < 40, "{requests} round trips for 2000 steps");
    // The steps the runner knows (pacing, rollback) do not plan ahead: still the same results.
    let (_, _, planned) =
        counted(|| assert_isolated_equals_in_process(&text, |s| s.min_step = Some(1e-4)));
    assert_eq!(planned, 0);
}

#[test]
fn a_planned_run_that_the_model_ends_midway_ends_at_the_same_time_with_the_same_samples() {
    // f = 20 N drives the cart past z_max = 1 m at about 0.35 s (fmi2Discard, fmi2Terminated).
    let text =
        lone_mass_spring_damper("start = { f = 20.0 }").replace("step = 0.001", "step = 0.01");
    let (_, _, planned) = counted(|| assert_isolated_equals_in_process(&text, |_| {}));
    assert!(planned > 30, "{planned} planned steps");
    let (outcome, _) = run_to_csv(&text, |s| s.isolate = true);
    let end = outcome.unwrap().terminated.expect("the model ends the run");
    assert!(end.t > 0.3 && end.t < 0.4, "{}", end.t);
    assert!(end.messages.iter().any(|m| m.message.contains("z_max")));
}

#[test]
fn in_a_cascade_only_the_unfed_head_is_planned_and_results_stay_the_same() {
    for master in ["jacobi", "gauss-seidel"] {
        let text = cascade(3, false).replace("\"jacobi\"", &format!("\"{master}\""));
        let (_, _, planned) = counted(|| assert_isolated_equals_in_process(&text, |_| {}));
        assert_eq!(planned, 99, "{master}: m1's steps after the first");
    }
    // Hosts stepped at once (parallel Jacobi) take their planned steps the same way.
    let (_, _, planned) =
        counted(|| assert_isolated_equals_in_process(&cascade(3, false), |s| s.jobs = 2));
    assert_eq!(planned, 99);
}

#[test]
fn a_planned_unit_is_sampled_where_another_unit_ends_the_run() {
    // m2 (fed by m1) leaves its validity region; m1 (planned, ahead in its host) is sampled
    // at that time without the exchange reads that follow a step: its values after the step
    // are among those the plan read.
    let msd = our_fmu("MassSpringDamper");
    for (master, jobs) in [("gauss-seidel", 1), ("jacobi", 1), ("jacobi", 2)] {
        let text = format!(
            r#"
            stop_time = 5.0
            step = 0.01
            master = "{master}"
            connections = ["m1.z -> m2.f"]
            [[instance]]
            name = "m1"
            fmu = "{msd}"
            interface = "cs"
            [[instance]]
            name = "m2"
            fmu = "{msd}"
            interface = "cs"
            start = {{ z_max = 0.02 }}
            "#
        );
        let (_, _, planned) =
            counted(|| assert_isolated_equals_in_process(&text, |s| s.jobs = jobs));
        assert!(
            planned > 10,
            "{master}, jobs {jobs}: {planned} planned steps"
        );
        let (outcome, _) = run_to_csv(&text, |s| s.jobs = jobs);
        let end = outcome.unwrap().terminated.expect("m2 ends the run");
        assert_eq!(end.instance, "m2");
    }
}

#[test]
fn a_call_off_the_plan_while_the_host_is_ahead_is_an_error_saying_why() {
    use runner::host::{HostOptions, StepPlan};
    use runner::importer::{Fmu, Interface, RealRef};
    host_is_the_runner();
    let fmu = Fmu::open(&common::our_fmu("MassSpringDamper")).unwrap();
    let z = [RealRef(
        fmu.model_description()
            .variable_by_name("z")
            .unwrap()
            .1
            .value_reference,
    )];
    let start = |hosted: bool| {
        let options = HostOptions::default();
        let mut i = fmu
            .instantiate_with(
                "msd",
                Interface::CoSimulation,
                false,
                hosted.then_some(&options),
            )
            .unwrap();
        i.setup_experiment(None, 0.0, Some(1.0)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    };
    let plan = StepPlan::new(0.0, 0.01, 1.0);
    let (mut hosted, mut local) = (start(true), start(false));
    hosted.plan_steps(plan);
    let (mut t, mut a, mut b) = (0.0, [0.0], [0.0]);
    for n in 0..5 {
        let (t_next, h) = plan.next(n, t).unwrap();
        hosted.do_step(t, h, true).unwrap();
        local.do_step(t, h, true).unwrap();
        hosted.get_real(&z, &mut a).unwrap();
        local.get_real(&z, &mut b).unwrap();
        assert_eq!(a[0].to_bits(), b[0].to_bits(), "t = {t_next}");
        t = t_next;
    }
    // The host is ahead (the next chunk was asked for): a set, or a read it did not plan,
    // would act on a later state.
    let e = hosted.set_real(&z, &[0.5]).unwrap_err().to_string();
    assert!(
        e.contains("fmi2SetReal") && e.contains("stepped ahead"),
        "{e}"
    );
    let e = hosted.get_real(&z, &mut a).unwrap_err().to_string();
    assert!(
        e.contains("only fmi2Terminate, fmi2Reset and fmi2FreeInstance"),
        "{e}"
    );
    // fmi2Terminate may follow; values read after it would still be a later time's.
    hosted.terminate().unwrap();
    assert!(hosted.get_real(&z, &mut a).is_err());
    // fmi2Reset makes a fresh instance of it, without plan.
    hosted.reset().unwrap();
    hosted.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    hosted.enter_initialization_mode().unwrap();
    hosted.exit_initialization_mode().unwrap();
    hosted.do_step(0.0, 0.01, true).unwrap();
    hosted.get_real(&z, &mut a).unwrap();
    assert!(a[0].is_finite());
}

#[test]
fn without_a_fault_the_isolated_crash_fmu_runs_to_the_end() {
    let (result, csv) = run_to_csv(&crash_scenario(0), |_| {});
    assert_eq!(result.unwrap().communication_steps, 20);
    assert_eq!(csv.lines().count(), 22);
}

#[test]
fn the_runner_binary_exits_with_status_1_and_one_error_line() {
    host_is_the_runner();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_runner"))
        .args([
            "simulate",
            &test_fmus().1,
            "--isolate",
            "--start",
            "mode=1",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("error: simulating")
            && stderr.contains("instance 'Crash' crashed in fmi2DoStep at t = 1 s: SIGSEGV"),
        "{stderr}"
    );
    // The FMU's warning before the fault arrived formatted and tagged, from the host.
    assert!(
        stderr.contains("[Crash] warning logStatusWarning: failing on purpose at t = 1 s"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 12);
}

/// The CSV of a scenario run in process, and isolated: they must be the same text.
fn assert_isolated_equals_in_process(text: &str, adjust: impl Fn(&mut RunSettings)) {
    let (a, csv_a) = run_to_csv(text, &adjust);
    let (b, csv_b) = run_to_csv(text, |s| {
        adjust(s);
        s.isolate = true;
    });
    let (a, b) = (a.unwrap(), b.unwrap());
    assert_eq!(a, b, "outcomes");
    assert!(csv_a.lines().count() > 10, "{csv_a}");
    assert!(csv_a == csv_b, "the isolated run differs");
}

/// StateFeedback balancing CartPendulum, both `interface`, 2 s.
fn closed_loop(interface: &str) -> String {
    format!(
        r#"
        stop_time = 2.0
        step = 0.01
        connections = ["plant.z -> controller.z", "plant.z_dot -> controller.z_dot",
                       "plant.beta -> controller.beta", "plant.beta_dot -> controller.beta_dot",
                       "controller.f -> plant.f"]
        [[instance]]
        name = "plant"
        fmu = "{}"
        interface = "{interface}"
        start = {{ beta = 3.04 }}
        [[instance]]
        name = "controller"
        fmu = "{}"
        interface = "{interface}"
        "#,
        our_fmu("CartPendulum"),
        our_fmu("StateFeedback")
    )
}

#[test]
fn isolated_equals_in_process_on_our_fmus_me_and_cs() {
    assert_isolated_equals_in_process(&closed_loop("me"), |_| {});
    assert_isolated_equals_in_process(&closed_loop("cs"), |_| {});
    // The adaptive master saves and restores every FMU's state (fmi2GetFMUstate /
    // fmi2SetFMUstate, kept in the host) to roll back rejected steps.
    let adaptive = cascade(3, false).replace("master = \"jacobi\"", "master = \"adaptive\"");
    assert_isolated_equals_in_process(&adaptive, |_| {});
}

#[test]
fn isolated_equals_in_process_on_a_third_party_fmu_with_events() {
    let lag = |interface: &str| {
        format!(
            r#"
            stop_time = 4.0
            step = 0.1
            tolerance = 1e-10
            [[instance]]
            name = "lag"
            fmu = "{}"
            interface = "{interface}"
            start = {{ flag = true, label = "isolated" }}
            "#,
            test_fmus().2
        )
    };
    // ModelExchange: a state event at ln 2 and a time event at 2.5 s (the event iteration).
    let (outcome, _) = run_to_csv(&lag("me"), |s| s.isolate = true);
    let stats = outcome.unwrap().solver.unwrap();
    assert_eq!((stats.state_events, stats.time_events), (1, 1), "{stats:?}");
    assert_isolated_equals_in_process(&lag("me"), |_| {});
    // CoSimulation goes through the plan, its reads an fmi2GetReal and an fmi2GetInteger.
    let (_, _, planned) = counted(|| assert_isolated_equals_in_process(&lag("cs"), |_| {}));
    assert_eq!(planned, 39);
}

fn cascade(n: usize, isolate: bool) -> String {
    let mut text = format!(
        "stop_time = 1.0\nstep = 0.01\nmaster = \"jacobi\"\nisolate = {isolate}\nconnections = [{}]\n",
        (1..n)
            .map(|i| format!("\"m{i}.z -> m{}.f\"", i + 1))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for i in 1..=n {
        text += &format!(
            "[[instance]]\nname = \"m{i}\"\nfmu = \"{}\"\ninterface = \"cs\"\n",
            our_fmu("MassSpringDamper")
        );
    }
    text
}

#[test]
fn parallel_jacobi_equals_serial_jacobi_bit_for_bit() {
    let (serial, csv_serial) = run_to_csv(&cascade(5, false), |s| s.jobs = 1);
    let serial = serial.unwrap();
    assert_eq!(serial.communication_steps, 100);
    for (isolate, jobs) in [(false, 2), (false, 3), (true, 2)] {
        let (parallel, csv) = run_to_csv(&cascade(5, isolate), |s| s.jobs = jobs);
        assert_eq!(parallel.unwrap(), serial, "isolate {isolate}, jobs {jobs}");
        assert!(
            csv == csv_serial,
            "isolate {isolate}, jobs {jobs}: the results differ"
        );
    }
}

/// The parallel Jacobi master, with the exchange on the stepping threads, on an external input
/// and on a unit leaving its validity region midway (the run ends at the same crossing, the
/// units after it in the step order sampled unstepped as the serial master finds them); and on
/// a closed loop with direct feedthrough (the serial exchange): the serial results bit for bit.
#[test]
fn parallel_jacobi_with_inputs_and_a_termination_equals_serial_jacobi() {
    let driven = cascade(6, false).replacen(
        "[[instance]]",
        "[[input]]\nto = \"m1.f\"\nkind = \"step\"\ntime = 0.3\nbefore = 0.0\nafter = 2.0\n\n[[instance]]",
        1,
    );
    // m1 heads for z = 2 N / k = 0.2 m after the input's step: beyond its validity range.
    let leaving = driven.replace(
        "name = \"m1\"\n",
        "name = \"m1\"\nstart = { z_max = 0.05 }\n",
    );
    let closed_loop = closed_loop("cs").replace("step = 0.01", "step = 0.01\nmaster = \"jacobi\"");
    for (name, text, independent) in [
        ("driven cascade", &driven, true),
        ("leaving cascade", &leaving, true),
        ("closed loop", &closed_loop, false),
    ] {
        // Independent: the parallel master exchanges on its stepping threads (master/jacobi.rs);
        // the closed loop has direct feedthrough and keeps the serial exchange.
        let scenario = Scenario::from_toml(text).unwrap();
        let resolved = system::resolve(&scenario, None).unwrap();
        assert_eq!(resolved.exchange_independent, independent, "{name}");
        let (serial, csv_serial) = run_to_csv(text, |s| s.jobs = 1);
        let serial = serial.unwrap();
        for jobs in [2, 4] {
            let (parallel, csv) = run_to_csv(text, |s| s.jobs = jobs);
            assert_eq!(parallel.unwrap(), serial, "{name}, jobs {jobs}");
            assert!(csv == csv_serial, "{name}, jobs {jobs}: the results differ");
        }
        if name == "leaving cascade" {
            let end = serial.terminated.expect("m4 leaves its validity region");
            assert_eq!(end.instance, "m1");
            assert!(end.t < 1.0, "{}", end.t);
        } else {
            assert!(serial.terminated.is_none(), "{name}");
        }
    }
}

/// Units of unequal cost (CartPendulum steps cost several MassSpringDamper steps) for 2000
/// communication steps: the parallel master moves units between its threads' shares as it
/// measures them (every 64 steps), and the results stay those of the serial master.
#[test]
fn parallel_jacobi_with_units_of_unequal_cost_equals_serial_jacobi() {
    let mut text = cascade(12, false).replace(
        "stop_time = 1.0\nstep = 0.01",
        "stop_time = 2.0\nstep = 0.001",
    );
    for i in 1..=6 {
        text = text.replace(
            &format!("name = \"m{i}\"\nfmu = \"{}\"", our_fmu("MassSpringDamper")),
            &format!("name = \"m{i}\"\nfmu = \"{}\"", our_fmu("CartPendulum")),
        );
    }
    assert_eq!(text.matches("CartPendulum").count(), 6, "{text}");
    let (serial, csv_serial) = run_to_csv(&text, |s| s.jobs = 1);
    let serial = serial.unwrap();
    assert_eq!(serial.communication_steps, 2000);
    for jobs in [2, 3] {
        let (parallel, csv) = run_to_csv(&text, |s| s.jobs = jobs);
        assert_eq!(parallel.unwrap(), serial, "jobs {jobs}");
        assert!(csv == csv_serial, "jobs {jobs}: the results differ");
    }
}

#[test]
fn a_crash_in_a_parallel_step_is_reported_like_a_serial_one() {
    let text = crash_scenario(1).replace("isolate = true", "isolate = true\nmaster = \"jacobi\"");
    let (result, csv) = run_to_csv(&text, |s| s.jobs = 2);
    let message = result.unwrap_err().to_string();
    assert!(
        message.contains("instance 'crash' crashed in fmi2DoStep at t = 1 s: SIGSEGV"),
        "{message}"
    );
    assert_eq!(csv.lines().count(), 12);
}

#[test]
fn an_fmu_error_reads_the_same_isolated_with_the_fmu_message() {
    // Lag refuses steps longer than h_max with fmi2Discard and a message (read through the
    // instance's recent messages, which the host sends after each batch).
    let text = format!(
        r#"
        stop_time = 1.0
        step = 0.1
        [[instance]]
        name = "lag"
        fmu = "{}"
        interface = "cs"
        start = {{ h_max = 0.01 }}
        "#,
        test_fmus().2
    );
    let (in_process, _) = run_to_csv(&text, |_| {});
    let (isolated, csv) = run_to_csv(&text, |s| s.isolate = true);
    let (a, b) = (
        in_process.unwrap_err().to_string(),
        isolated.unwrap_err().to_string(),
    );
    assert!(a.contains("h_max = 0.01"), "{a}");
    assert_eq!(a, b);
    assert_eq!(csv.lines().count(), 2, "{csv}");
}

#[test]
fn in_a_sweep_a_crashing_sample_fails_and_the_sweep_goes_on() {
    use runner::study::{self, SampleStatus, Samples, SweepOptions};
    use runner::system::Value;
    host_is_the_runner();
    let scenario = Scenario::from_toml(&crash_scenario(0)).unwrap();
    let modes = [0, 1, 0, 2, 0];
    let samples = Samples::from_columns(vec![(
        "crash.mode".into(),
        modes.iter().map(|m| Value::Integer(*m)).collect(),
    )])
    .unwrap();
    let options = SweepOptions {
        workers: Some(2),
        ..SweepOptions::default()
    };
    let table = study::sweep(&scenario, &samples, &["crash.y".into()], &options).unwrap();
    for (row, mode) in table.rows.iter().zip(modes) {
        if mode == 0 {
            assert_eq!(row.status, SampleStatus::Ok, "{}", row.message);
            assert!((row.outputs[0] - 2.0).abs() < 1e-12, "{:?}", row.outputs);
        } else {
            assert_eq!(row.status, SampleStatus::Error);
            assert!(
                row.message
                    .contains("instance 'crash' crashed in fmi2DoStep at t = 1 s"),
                "{}",
                row.message
            );
        }
    }
}
