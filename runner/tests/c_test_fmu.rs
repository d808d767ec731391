//! The importer against a hand-written C test FMU (runner/csrc/testfmu/lag.c, compiled with
//! the system C compiler): calls, messages, statuses, instances and libraries.

mod common;

use common::*;

// ---- the C test FMU --------------------------------------------------------------------------

#[test]
fn wrong_guid_is_an_error_carrying_the_fmus_message() {
    let dir = tempfile::tempdir().unwrap();
    let xml = lag_model_description().replace(LAG_GUID, "{00000000-0000-0000-0000-000000000000}");
    let path = lag_fmu_with(dir.path(), "wrongguid", &xml, false);
    let fmu = Fmu::open(&path).unwrap();
    let err = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap_err();
    assert_eq!(err.function, "fmi2Instantiate");
    assert_eq!(err.instance, "lag");
    let text = err.to_string();
    assert!(
        text.starts_with("instance 'lag': fmi2Instantiate returned fmi2Error: "),
        "{text}"
    );
    assert!(
        text.contains("wrong GUID \"{00000000-0000-0000-0000-000000000000}\""),
        "{text}"
    );
}

#[test]
fn co_simulation_of_the_lag_matches_its_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (x, u, t_const) = (real(&fmu, "x"), real(&fmu, "u"), real(&fmu, "T"));
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    assert_eq!(lag.name(), "lag");
    assert_eq!(lag.interface(), Interface::CoSimulation);
    lag.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    lag.enter_initialization_mode().unwrap();
    lag.set_real(&[u, t_const], &[2.0, 0.5]).unwrap();
    lag.exit_initialization_mode().unwrap();
    let h = 0.1;
    for step in 0..10 {
        let t = step as f64 * h;
        assert_eq!(lag.do_step(t, h, true).unwrap(), StepResult::Completed);
        let t = t + h;
        // T x' = u - x with x(0) = 1, u = 2: x(t) = 2 - exp(-t / T).
        let expected = 2.0 - (-t / 0.5f64).exp();
        let got = get1(&mut lag, x);
        assert!(
            (got - expected).abs() < 1e-12,
            "t = {t}: x = {got}, expected {expected}"
        );
    }
    let mut n = [0];
    lag.get_integer(&[IntegerRef(0)], &mut n).unwrap();
    assert_eq!(n[0], 10);
    let mut flag = [false];
    lag.set_boolean(&[BooleanRef(0)], &[true]).unwrap();
    lag.get_boolean(&[BooleanRef(0)], &mut flag).unwrap();
    assert!(flag[0]);
    assert_eq!(
        lag.get_string(&[StringRef(0)]).unwrap(),
        vec!["lag".to_owned()]
    );
    lag.terminate().unwrap();
}

#[test]
fn model_exchange_calls_reach_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (u, t_const) = (real(&fmu, "u"), real(&fmu, "T"));
    let mut lag = fmu
        .instantiate("lag", Interface::ModelExchange, false)
        .unwrap();
    lag.setup_experiment(Some(1e-6), 0.0, None).unwrap();
    lag.enter_initialization_mode().unwrap();
    lag.set_real(&[u, t_const], &[3.0, 2.0]).unwrap();
    lag.exit_initialization_mode().unwrap();
    let info = lag.new_discrete_states().unwrap();
    assert!(!info.new_discrete_states_needed && !info.terminate_simulation);
    assert_eq!(info.next_event_time, Some(2.5));
    lag.enter_continuous_time_mode().unwrap();
    lag.set_time(0.25).unwrap();
    lag.set_continuous_states(&[0.75]).unwrap();
    let mut x = [0.0];
    lag.get_continuous_states(&mut x).unwrap();
    assert_eq!(x, [0.75]);
    let mut dx = [0.0];
    lag.get_derivatives(&mut dx).unwrap();
    assert_eq!(dx, [(3.0 - 0.75) / 2.0]);
    let mut z = [0.0];
    lag.get_event_indicators(&mut z).unwrap();
    assert_eq!(z, [0.75 - 0.5]);
    let mut nominal = [0.0];
    lag.get_nominals_of_continuous_states(&mut nominal).unwrap();
    assert_eq!(nominal, [1.0]);
    let step = lag.completed_integrator_step(true).unwrap();
    assert!(!step.enter_event_mode && !step.terminate_simulation);
    lag.enter_event_mode().unwrap();
    // A state vector of the wrong length is refused before it reaches the FMU.
    let err = lag.set_continuous_states(&[1.0, 2.0]).unwrap_err();
    assert!(
        err.to_string().contains("got 2 values, expected 1"),
        "{err}"
    );
    // A Co-Simulation call on a Model Exchange instance is refused, naming the function.
    let err = lag.do_step(0.0, 0.1, true).unwrap_err();
    assert_eq!(err.function, "fmi2DoStep");
    assert!(err.to_string().contains("ModelExchange instance"), "{err}");
}

#[test]
fn fmi2_error_carries_the_fmus_formatted_message() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let t_const = real(&fmu, "T");
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    let err: FmiError = lag.set_real(&[t_const], &[0.0]).unwrap_err();
    assert_eq!(err.function, "fmi2SetReal");
    assert_eq!(err.status, Status::Error);
    assert_eq!(
        err.to_string(),
        "instance 'lag': fmi2SetReal returned fmi2Error: T = 0 s is not allowed: the time constant must be > 0 (logError)"
    );
    let last = lag.last_messages();
    let m = last.last().unwrap();
    assert_eq!(
        (m.instance.as_str(), m.status, m.category.as_str()),
        ("lag", Status::Error, "logError")
    );
}

#[test]
fn long_messages_are_formatted_in_full() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    let label: String = (0..1500)
        .map(|i| char::from(b'a' + (i % 26) as u8))
        .collect();
    lag.set_string(&[StringRef(0)], &[&label]).unwrap();
    let last = lag.last_messages();
    let m = last.last().unwrap();
    assert_eq!(
        m.message,
        format!("label set to '{label}' (1500 characters)")
    );
    assert_eq!(m.status, Status::Ok);
    assert_eq!(lag.get_string(&[StringRef(0)]).unwrap(), vec![label]);
}

#[test]
fn the_resource_location_is_a_file_uri_of_the_extracted_resources() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let lag = fmu
        .instantiate("lag", Interface::CoSimulation, true)
        .unwrap();
    let messages = lag.last_messages();
    let m = messages
        .iter()
        .find(|m| m.message.starts_with("resources at "))
        .expect("the FMU logs its resource location when logging is on");
    let uri = m.message.trim_start_matches("resources at ");
    let path = uri.strip_prefix("file://").expect("a file:// URI");
    assert_eq!(Path::new(path), fmu.directory().join("resources"));
    assert_eq!(
        fs::read(Path::new(path).join("data.txt")).unwrap(),
        b"resource file"
    );
}

#[test]
fn discard_is_a_value_of_do_step() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (x, h_max) = (real(&fmu, "x"), real(&fmu, "h_max"));
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    lag.setup_experiment(None, 0.0, None).unwrap();
    lag.enter_initialization_mode().unwrap();
    lag.exit_initialization_mode().unwrap();
    assert_eq!(lag.do_step(0.0, 0.1, true).unwrap(), StepResult::Completed);
    lag.set_real(&[h_max], &[0.05]).unwrap();
    let result = lag.do_step(0.1, 0.1, true).unwrap();
    assert_eq!(
        result,
        StepResult::Discarded {
            last_successful_time: Some(0.1),
            terminated: false
        }
    );
    let m = lag.last_messages().pop().unwrap();
    assert_eq!(m.status, Status::Warning);
    assert_eq!(m.message, "step 0.1 s is longer than h_max = 0.05 s");
    // The instance is still usable after a discarded step.
    lag.set_real(&[h_max], &[1.0]).unwrap();
    assert_eq!(lag.do_step(0.1, 0.1, true).unwrap(), StepResult::Completed);
    assert!((get1(&mut lag, x) - (-0.2f64).exp()).abs() < 1e-12);
}

#[test]
fn after_fatal_no_further_call_reaches_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (x, u) = (real(&fmu, "x"), real(&fmu, "u"));
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    let mut other = fmu
        .instantiate("other", Interface::CoSimulation, false)
        .unwrap();
    let err = lag.set_real(&[u], &[f64::NAN]).unwrap_err();
    assert_eq!(err.status, Status::Fatal);
    assert!(err.to_string().contains("u is NaN"), "{err}");
    // Section 2.1.3: after fmi2Fatal no function of any instance may be called.
    let err = other.get_real(&[x], &mut [0.0]).unwrap_err();
    assert_eq!(err.status, Status::Fatal);
    assert!(err.to_string().contains("fmi2Fatal before"), "{err}");
    assert!(
        fmu.instantiate("third", Interface::CoSimulation, false)
            .is_err()
    );
    // Dropping both must not call into the FMU (nor crash).
}

#[test]
fn drop_terminates_an_initialised_instance_then_frees_it() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let t_const = real(&fmu, "T");
    let run = |initialise: bool, fail: bool| -> String {
        let trace = dir.path().join(format!("trace-{initialise}-{fail}.txt"));
        {
            let mut lag = fmu
                .instantiate("lag", Interface::CoSimulation, false)
                .unwrap();
            lag.set_string(&[StringRef(1)], &[trace.to_str().unwrap()])
                .unwrap();
            if initialise {
                lag.setup_experiment(None, 0.0, None).unwrap();
                lag.enter_initialization_mode().unwrap();
                lag.exit_initialization_mode().unwrap();
            }
            if fail {
                assert!(lag.set_real(&[t_const], &[-1.0]).is_err());
            }
        }
        fs::read_to_string(&trace).unwrap()
    };
    assert_eq!(run(true, false), "fmi2Terminate\nfmi2FreeInstance\n");
    assert_eq!(run(false, false), "fmi2FreeInstance\n");
    // After fmi2Error only fmi2FreeInstance (or fmi2Reset) may be called.
    assert_eq!(run(true, true), "fmi2FreeInstance\n");
}

#[test]
fn two_instances_side_by_side_are_independent() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (x, u, t_const) = (real(&fmu, "x"), real(&fmu, "u"), real(&fmu, "T"));
    let mut fast = fmu
        .instantiate("fast", Interface::CoSimulation, false)
        .unwrap();
    let mut slow = fmu
        .instantiate("slow", Interface::CoSimulation, false)
        .unwrap();
    for (instance, t) in [(&mut fast, 0.2), (&mut slow, 3.0)] {
        instance.setup_experiment(None, 0.0, None).unwrap();
        instance.enter_initialization_mode().unwrap();
        instance.set_real(&[u, t_const], &[0.0, t]).unwrap();
        instance.exit_initialization_mode().unwrap();
    }
    for step in 0..20 {
        let t = step as f64 * 0.05;
        fast.do_step(t, 0.05, true).unwrap();
        slow.do_step(t, 0.05, true).unwrap();
    }
    assert!((get1(&mut fast, x) - (-1.0f64 / 0.2).exp()).abs() < 1e-12);
    assert!((get1(&mut slow, x) - (-1.0f64 / 3.0).exp()).abs() < 1e-12);
    // An error in one instance is tagged with its name and does not leak into the other.
    let err = fast.set_real(&[t_const], &[0.0]).unwrap_err();
    assert_eq!(err.instance, "fast");
    assert!(fast.last_messages().iter().all(|m| m.instance == "fast"));
    assert!(slow.last_messages().is_empty());
}

#[test]
fn an_instance_can_move_to_another_thread() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let x = real(&fmu, "x");
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    drop(fmu); // the instance keeps the library and the extracted files alive
    let value = std::thread::spawn(move || {
        lag.setup_experiment(None, 0.0, None).unwrap();
        lag.enter_initialization_mode().unwrap();
        lag.exit_initialization_mode().unwrap();
        lag.do_step(0.0, 1.0, true).unwrap();
        get1(&mut lag, x)
    })
    .join()
    .unwrap();
    assert!((value - (-1.0f64).exp()).abs() < 1e-12);
}

#[test]
fn an_extracted_folder_opens_like_the_archive() {
    let dir = tempfile::tempdir().unwrap();
    let archive = lag_fmu(dir.path());
    let folder = dir.path().join("extracted");
    for (name, bytes) in read_zip(&archive) {
        let target = folder.join(name);
        fs::create_dir_all(target.parent().unwrap()).unwrap();
        fs::write(target, bytes).unwrap();
    }
    let fmu = Fmu::open(&folder).unwrap();
    assert_eq!(fmu.model_description().model_name, "Lag");
    let mut lag = fmu
        .instantiate("lag", Interface::CoSimulation, false)
        .unwrap();
    lag.setup_experiment(None, 0.0, None).unwrap();
    drop(lag);
    drop(fmu);
    assert!(
        folder.join("modelDescription.xml").is_file(),
        "a user's folder is left alone"
    );
}

#[test]
fn describe_lists_interfaces_and_variables() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let text = describe(&fmu);
    for needle in [
        "Lag",
        LAG_GUID,
        "hand-written C",
        "ModelExchange",
        "CoSimulation",
        "canHandleVariableCommunicationStepSize",
        "stopTime 5 s",
        "Continuous states:  1 (x)",
        "Event indicators:   1",
        "Variables (9):",
        "Log categories:     logAll, logError, logStatusDiscard",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
    }
    let t_row = text
        .lines()
        .find(|l| l.trim_start().starts_with("T "))
        .unwrap_or_else(|| panic!("no row for T in:\n{text}"));
    let cells: Vec<&str> = t_row.split_whitespace().collect();
    assert_eq!(
        &cells[..8],
        &["T", "3", "Real", "parameter", "fixed", "exact", "1", "s"],
        "{t_row}"
    );
    assert!(t_row.ends_with("time constant"), "{t_row}");
}

#[test]
fn can_be_instantiated_only_once_per_process_is_honoured() {
    let dir = tempfile::tempdir().unwrap();
    let xml = lag_model_description().replace(
        "<CoSimulation modelIdentifier=\"Lag\"",
        "<CoSimulation modelIdentifier=\"Lag\" canBeInstantiatedOnlyOncePerProcess=\"true\"",
    );
    let fmu = Fmu::open(&lag_fmu_with(dir.path(), "once", &xml, false)).unwrap();
    let first = fmu
        .instantiate("first", Interface::CoSimulation, false)
        .unwrap();
    let err = fmu
        .instantiate("second", Interface::CoSimulation, false)
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("canBeInstantiatedOnlyOncePerProcess"),
        "{err}"
    );
    drop(first);
    let mut again = fmu
        .instantiate("again", Interface::CoSimulation, false)
        .unwrap();
    again.set_debug_logging(true, &["logAll"]).unwrap();
    again.set_debug_logging(false, &[]).unwrap();
}

/// An FMU whose files are given explicitly: (entry name, bytes).
#[test]
fn wrong_version_or_types_platform_of_the_library_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let libs = lag_libraries();
    let xml = lag_model_description();
    for (library, function, found) in [
        (&libs.old_version, "fmi2GetVersion", "1.0"),
        (&libs.other_platform, "fmi2GetTypesPlatform", "standard32"),
    ] {
        let bytes = fs::read(library).unwrap();
        let path = fmu_from(
            dir.path(),
            function,
            &[
                ("modelDescription.xml", xml.as_bytes()),
                ("binaries/linux64/Lag.so", &bytes),
            ],
        );
        let err = open_err(&path);
        assert!(matches!(err, LoadError::WrongPlatform { .. }), "{err:?}");
        let text = err.to_string();
        assert!(
            text.contains(function) && text.contains(&format!("\"{found}\"")),
            "{text}"
        );
        assert!(
            text.contains(&format!("{function}.fmu")) && text.contains("Lag.so"),
            "{text}"
        );
    }
}

#[test]
fn model_exchange_and_co_simulation_may_have_different_identifiers() {
    let dir = tempfile::tempdir().unwrap();
    let library = fs::read(&lag_libraries().full).unwrap();
    let xml = lag_model_description().replace(
        "<ModelExchange modelIdentifier=\"Lag\"",
        "<ModelExchange modelIdentifier=\"LagME\"",
    );
    let both = fmu_from(
        dir.path(),
        "both",
        &[
            ("modelDescription.xml", xml.as_bytes()),
            ("binaries/linux64/Lag.so", &library),
            ("binaries/linux64/LagME.so", &library),
        ],
    );
    let fmu = Fmu::open(&both).unwrap();
    assert!(
        fmu.library_path(Interface::ModelExchange)
            .unwrap()
            .ends_with("LagME.so")
    );
    assert!(
        fmu.library_path(Interface::CoSimulation)
            .unwrap()
            .ends_with("Lag.so")
    );
    let mut me = fmu
        .instantiate("me", Interface::ModelExchange, false)
        .unwrap();
    let mut cs = fmu
        .instantiate("cs", Interface::CoSimulation, false)
        .unwrap();
    me.setup_experiment(None, 0.0, None).unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    // Without the Model Exchange binary the FMU does not open, and the error names it.
    let cs_only = fmu_from(
        dir.path(),
        "cs_binary_only",
        &[
            ("modelDescription.xml", xml.as_bytes()),
            ("binaries/linux64/Lag.so", &library),
        ],
    );
    let err = open_err(&cs_only);
    assert!(
        err.to_string().contains("binaries/linux64/LagME.so"),
        "{err}"
    );
    assert!(err.to_string().contains("linux64 (Lag.so)"), "{err}");
}
