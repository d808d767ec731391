//! The loading layer (runner::importer) against bad input, against a hand-written C test FMU
//! (runner/csrc/testfmu/lag.c, compiled here with the system C compiler) and against our packaged
//! FMUs (target/fmus, made by `cargo run -p fmu --bin package-fmus`).

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use runner::importer::{
    BooleanRef, FmiError, Fmu, IntegerRef, Interface, LoadError, RealRef, Status, StepResult,
    StringRef, describe,
};

// ---- helpers -------------------------------------------------------------------------------

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if dir.is_absolute() {
                dir
            } else {
                manifest_dir().join("..").join(dir)
            }
        }
        None => manifest_dir().join("..").join("target"),
    }
}

/// One of our packaged FMUs; fails with the command to run when it is missing.
fn our_fmu(model: &str) -> PathBuf {
    let path = target_dir().join("fmus").join(format!("{model}.fmu"));
    assert!(
        path.is_file(),
        "{} is missing: run `cargo run -p fmu --bin package-fmus` first",
        path.display()
    );
    path
}

enum Entry<'a> {
    File(&'a [u8]),
    Symlink(&'a str),
}

fn write_zip(path: &Path, entries: &[(&str, Entry)]) {
    let file = fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default();
    for (name, entry) in entries {
        match entry {
            Entry::File(bytes) => {
                zip.start_file(*name, options).unwrap();
                zip.write_all(bytes).unwrap();
            }
            Entry::Symlink(target) => zip.add_symlink(*name, *target, options).unwrap(),
        }
    }
    zip.finish().unwrap();
}

/// Read every entry of a zip into memory (name, bytes).
fn read_zip(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut archive = zip::ZipArchive::new(fs::File::open(path).unwrap()).unwrap();
    (0..archive.len())
        .map(|i| {
            let mut entry = archive.by_index(i).unwrap();
            let mut bytes = Vec::new();
            entry.read_to_end(&mut bytes).unwrap();
            (entry.name().to_owned(), bytes)
        })
        .collect()
}

fn test_fmu_source(file: &str) -> PathBuf {
    manifest_dir().join("csrc").join("testfmu").join(file)
}

struct Libraries {
    _dir: tempfile::TempDir,
    full: PathBuf,
    partial: PathBuf,
    old_version: PathBuf,
    other_platform: PathBuf,
}

/// Compile the C test FMU once per test process: the full library, one lacking functions, and
/// two that report a wrong version or types platform.
fn lag_libraries() -> &'static Libraries {
    static LIBS: OnceLock<Libraries> = OnceLock::new();
    LIBS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let source = test_fmu_source("lag.c");
        let compile = |name: &str, extra: &[&str]| {
            let out = dir.path().join(name);
            let status = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
                .args(["-shared", "-fPIC", "-O1", "-o"])
                .arg(&out)
                .arg(&source)
                .args(extra)
                .arg("-lm")
                .status()
                .expect("the system C compiler `cc` is needed to build the test FMU");
            assert!(status.success(), "compiling {} failed", source.display());
            out
        };
        Libraries {
            full: compile("Lag.so", &[]),
            partial: compile("Lag-partial.so", &["-DOMIT_SOME_FUNCTIONS"]),
            old_version: compile("Lag-1.0.so", &["-DFMI_VERSION=\"1.0\""]),
            other_platform: compile("Lag-platform.so", &["-DTYPES_PLATFORM=\"standard32\""]),
            _dir: dir,
        }
    })
}

fn lag_model_description() -> String {
    fs::read_to_string(test_fmu_source("modelDescription.xml")).unwrap()
}

const LAG_GUID: &str = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";

/// Package the C test FMU into `dir/<name>.fmu` with the given modelDescription.xml text.
fn lag_fmu_with(dir: &Path, name: &str, model_description: &str, partial: bool) -> PathBuf {
    let libs = lag_libraries();
    let library = fs::read(if partial { &libs.partial } else { &libs.full }).unwrap();
    let path = dir.join(format!("{name}.fmu"));
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(model_description.as_bytes()),
            ),
            ("binaries/linux64/Lag.so", Entry::File(&library)),
            ("resources/data.txt", Entry::File(b"resource file")),
        ],
    );
    path
}

fn lag_fmu(dir: &Path) -> PathBuf {
    lag_fmu_with(dir, "Lag", &lag_model_description(), false)
}

fn open_err(path: &Path) -> LoadError {
    match Fmu::open(path) {
        Ok(_) => panic!("{} opened, expected an error", path.display()),
        Err(e) => e,
    }
}

fn real(fmu: &Fmu, name: &str) -> RealRef {
    let (_, v) = fmu
        .model_description()
        .variable_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"));
    RealRef(v.value_reference)
}

fn get1(instance: &mut runner::importer::Instance, vr: RealRef) -> f64 {
    let mut out = [0.0];
    instance.get_real(&[vr], &mut out).unwrap();
    out[0]
}

/// Whether `text` contains `word` as a whole token (not inside a longer identifier).
fn has_token(text: &str, word: &str) -> bool {
    text.split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .any(|t| t == word)
}

// ---- bad input -----------------------------------------------------------------------------

#[test]
fn missing_fmu_names_the_path() {
    let path = Path::new("/nonexistent/dir/NoSuch.fmu");
    let err = open_err(path);
    assert!(matches!(err, LoadError::NotFound { .. }), "{err:?}");
    assert!(
        err.to_string().contains("/nonexistent/dir/NoSuch.fmu"),
        "{err}"
    );
}

#[test]
fn random_bytes_are_a_corrupt_archive() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("random.fmu");
    // Deterministic pseudo-random bytes (an LCG), no zip signature in them.
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let bytes: Vec<u8> = (0..4096)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 56) as u8
        })
        .collect();
    fs::write(&path, bytes).unwrap();
    let err = open_err(&path);
    assert!(matches!(err, LoadError::Corrupt { .. }), "{err:?}");
    assert!(err.to_string().contains("random.fmu"), "{err}");
}

#[test]
fn archive_without_model_description_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.fmu");
    write_zip(&path, &[("resources/readme.txt", Entry::File(b"hello"))]);
    let err = open_err(&path);
    assert!(
        matches!(err, LoadError::NoModelDescription { .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("empty.fmu") && text.contains("modelDescription.xml"),
        "{text}"
    );
}

#[test]
fn malformed_xml_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("malformed.fmu");
    let xml = r#"<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="x" guid="g"><ModelVariables><ScalarVariable name="a""#;
    write_zip(
        &path,
        &[("modelDescription.xml", Entry::File(xml.as_bytes()))],
    );
    let err = open_err(&path);
    assert!(matches!(err, LoadError::ModelDescription { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("malformed.fmu") && text.contains("modelDescription.xml"),
        "{text}"
    );
}

#[test]
fn fmi_versions_other_than_2_0_are_unsupported() {
    let dir = tempfile::tempdir().unwrap();
    for version in ["1.0", "3.0"] {
        let path = dir.path().join(format!("v{version}.fmu"));
        let xml = lag_model_description()
            .replace("fmiVersion=\"2.0\"", &format!("fmiVersion=\"{version}\""));
        write_zip(
            &path,
            &[("modelDescription.xml", Entry::File(xml.as_bytes()))],
        );
        let err = open_err(&path);
        match &err {
            LoadError::UnsupportedVersion { version: v, .. } => assert_eq!(v, version),
            other => panic!("expected UnsupportedVersion for {version}, got {other:?}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(version) && text.contains(&format!("v{version}.fmu")),
            "{text}"
        );
    }
}

#[test]
fn missing_linux64_binary_names_the_expected_path_and_the_platforms_present() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("winonly.fmu");
    let xml = lag_model_description();
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(xml.as_bytes())),
            ("binaries/win64/Lag.dll", Entry::File(b"MZ not really")),
            ("binaries/darwin64/Lag.dylib", Entry::File(b"not really")),
        ],
    );
    let err = open_err(&path);
    assert!(matches!(err, LoadError::MissingBinary { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.contains("winonly.fmu"), "{text}");
    assert!(text.contains("binaries/linux64/Lag.so"), "{text}");
    assert!(
        text.contains("darwin64 (Lag.dylib), win64 (Lag.dll)"),
        "{text}"
    );
}

#[test]
fn missing_symbol_names_the_symbol_and_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let path = lag_fmu_with(dir.path(), "partial", &lag_model_description(), true);
    let err = open_err(&path);
    match &err {
        LoadError::MissingSymbol {
            symbol, library, ..
        } => {
            assert_eq!(*symbol, "fmi2SetupExperiment");
            assert!(
                library.ends_with("binaries/linux64/Lag.so"),
                "{}",
                library.display()
            );
        }
        other => panic!("expected MissingSymbol, got {other:?}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("partial.fmu")
            && text.contains("fmi2SetupExperiment")
            && text.contains("Lag.so"),
        "{text}"
    );
}

#[test]
fn entries_escaping_the_folder_are_refused_and_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let unique = format!(
        "evil-{}-{:?}.txt",
        std::process::id(),
        std::time::SystemTime::now()
    );
    let unique = unique.replace([' ', ':', '{', '}', ','], "_");
    let xml = lag_model_description();
    let cases: Vec<(String, Entry)> = vec![
        (format!("../{unique}"), Entry::File(b"escaped")),
        (format!("resources/../../{unique}"), Entry::File(b"escaped")),
        (format!("/tmp/{unique}"), Entry::File(b"absolute")),
        ("/abs.txt".to_owned(), Entry::File(b"absolute")),
        ("resources/link".to_owned(), Entry::Symlink("/etc/passwd")),
    ];
    for (i, (name, entry)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("evil{i}.fmu"));
        write_zip(
            &path,
            &[
                ("modelDescription.xml", Entry::File(xml.as_bytes())),
                (&name, entry),
            ],
        );
        let err = open_err(&path);
        match &err {
            LoadError::UnsafeEntry { entry, .. } => assert_eq!(entry, &name),
            other => panic!("expected UnsafeEntry for {name}, got {other:?}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(&name) && text.contains(&format!("evil{i}.fmu")),
            "{text}"
        );
    }
    // Nothing landed next to the temporary folders or in /tmp.
    assert!(!std::env::temp_dir().join(&unique).exists());
    assert!(!Path::new("/tmp").join(&unique).exists());
    assert!(!dir.path().join(&unique).exists());
}

#[test]
fn an_fmu_without_the_requested_interface_refuses_to_instantiate() {
    let dir = tempfile::tempdir().unwrap();
    let xml = lag_model_description().replace("<ModelExchange modelIdentifier=\"Lag\"/>", "");
    let path = lag_fmu_with(dir.path(), "csonly", &xml, false);
    let fmu = Fmu::open(&path).unwrap();
    assert_eq!(fmu.interfaces(), vec![Interface::CoSimulation]);
    let err = fmu
        .instantiate("x", Interface::ModelExchange, false)
        .unwrap_err();
    assert_eq!(err.function, "fmi2Instantiate");
    assert!(err.to_string().contains("ModelExchange"), "{err}");
}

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

// ---- our packaged FMUs ------------------------------------------------------------------------

const OUR_MODELS: [&str; 6] = [
    "MassSpringDamper",
    "RateGyroscope",
    "CartPendulum",
    "CartPendulumLinear",
    "PIDController",
    "StateFeedback",
];

#[test]
fn our_fmus_open_and_initialise_with_both_interfaces() {
    for model in OUR_MODELS {
        let fmu = Fmu::open(&our_fmu(model)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(fmu.model_description().fmi_version, "2.0");
        assert_eq!(
            fmu.interfaces(),
            vec![Interface::ModelExchange, Interface::CoSimulation],
            "{model}"
        );
        for interface in [Interface::ModelExchange, Interface::CoSimulation] {
            let mut instance = fmu
                .instantiate(model, interface, false)
                .unwrap_or_else(|e| panic!("{model} {interface}: {e}"));
            instance.setup_experiment(None, 0.0, Some(1.0)).unwrap();
            instance.enter_initialization_mode().unwrap();
            instance.exit_initialization_mode().unwrap();
            instance.terminate().unwrap();
        }
        assert!(describe(&fmu).contains(&fmu.model_description().model_name));
    }
}

#[test]
fn mass_spring_damper_derivatives_follow_eq_2_6() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let (m, k, alpha, beta, f) = (
        real(&fmu, "M"),
        real(&fmu, "k"),
        real(&fmu, "alpha"),
        real(&fmu, "beta"),
        real(&fmu, "f"),
    );
    let mut msd = fmu
        .instantiate("msd", Interface::ModelExchange, false)
        .unwrap();
    msd.setup_experiment(None, 0.0, None).unwrap();
    msd.set_real(&[m, k, alpha, beta], &[2.0, 10.0, 0.5, 0.1])
        .unwrap();
    msd.enter_initialization_mode().unwrap();
    msd.set_real(&[f], &[3.0]).unwrap();
    msd.exit_initialization_mode().unwrap();
    let info = msd.new_discrete_states().unwrap();
    assert!(!info.terminate_simulation);
    msd.enter_continuous_time_mode().unwrap();
    msd.set_time(0.0).unwrap();
    let (z, v) = (0.1, 0.2);
    msd.set_continuous_states(&[z, v]).unwrap();
    let mut dx = [0.0; 2];
    msd.get_derivatives(&mut dx).unwrap();
    // x1' = x2, x2' = (-k x1 - alpha x2 - beta x2^3 + f) / M   (2.6)
    let expected = (-10.0 * z - 0.5 * v - 0.1 * v * v * v + 3.0) / 2.0;
    assert!((dx[0] - v).abs() < 1e-12, "{dx:?}");
    assert!((dx[1] - expected).abs() < 1e-12, "{dx:?} vs {expected}");
}

#[test]
fn mass_spring_damper_co_simulation_settles_at_f_over_k() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let (k, f, z) = (real(&fmu, "k"), real(&fmu, "f"), real(&fmu, "z"));
    // Two instances side by side with different springs: each settles at its own F / k.
    let mut soft = fmu
        .instantiate("soft", Interface::CoSimulation, false)
        .unwrap();
    let mut stiff = fmu
        .instantiate("stiff", Interface::CoSimulation, false)
        .unwrap();
    for (instance, k_value) in [(&mut soft, 10.0), (&mut stiff, 40.0)] {
        instance.setup_experiment(None, 0.0, None).unwrap();
        instance.set_real(&[k], &[k_value]).unwrap();
        instance.enter_initialization_mode().unwrap();
        instance.set_real(&[f], &[2.0]).unwrap();
        instance.exit_initialization_mode().unwrap();
    }
    let h = 0.05;
    for step in 0..1600 {
        let t = step as f64 * h;
        assert_eq!(soft.do_step(t, h, true).unwrap(), StepResult::Completed);
        assert_eq!(stiff.do_step(t, h, true).unwrap(), StepResult::Completed);
    }
    // After 80 s the transient (decay rate alpha / 2M = 0.25 1/s) is below 1e-8 of its start.
    let (z_soft, z_stiff) = (get1(&mut soft, z), get1(&mut stiff, z));
    assert!((z_soft - 2.0 / 10.0).abs() < 1e-6, "z = {z_soft}");
    assert!((z_stiff - 2.0 / 40.0).abs() < 1e-6, "z = {z_stiff}");
}

#[test]
fn zero_mass_is_refused_with_the_fmus_message_naming_m() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let m = real(&fmu, "M");
    let mut msd = fmu
        .instantiate("plant", Interface::CoSimulation, false)
        .unwrap();
    msd.setup_experiment(None, 0.0, None).unwrap();
    // The FMU may refuse the value when it is set or when initialisation ends.
    let err = msd
        .set_real(&[m], &[0.0])
        .and_then(|_| msd.enter_initialization_mode())
        .and_then(|_| msd.exit_initialization_mode())
        .expect_err("M = 0 must be refused");
    assert_eq!(err.instance, "plant");
    assert_eq!(err.status, Status::Error, "{err}");
    assert!(
        !err.messages.is_empty(),
        "the error carries the FMU's own text: {err}"
    );
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "instance 'plant': {} returned fmi2Error: ",
            err.function
        )),
        "{text}"
    );
    assert!(has_token(&err.messages.join(" "), "M"), "{text}");
    // The same text reached the message buffer, tagged with the instance.
    let messages = msd.last_messages();
    assert!(
        messages.iter().any(|m| m.instance == "plant"
            && m.status == Status::Error
            && has_token(&m.message, "M")),
        "{messages:?}"
    );
}

#[test]
fn wrong_guid_in_our_fmu_is_refused_by_fmi2_instantiate() {
    let source = our_fmu("MassSpringDamper");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("MassSpringDamper.fmu");
    let fake_guid = "{11111111-2222-3333-4444-555555555555}";
    let rewritten: Vec<(String, Vec<u8>)> = read_zip(&source)
        .into_iter()
        .map(|(name, bytes)| {
            if name == "modelDescription.xml" {
                let xml = String::from_utf8(bytes).unwrap();
                let start = xml.find("guid=\"").expect("a guid attribute") + 6;
                let end = start + xml[start..].find('"').unwrap();
                let xml = format!("{}{fake_guid}{}", &xml[..start], &xml[end..]);
                (name, xml.into_bytes())
            } else {
                (name, bytes)
            }
        })
        .collect();
    let borrowed: Vec<(&str, Entry)> = rewritten
        .iter()
        .map(|(n, b)| (n.as_str(), Entry::File(b)))
        .collect();
    write_zip(&path, &borrowed);
    let fmu = Fmu::open(&path).unwrap();
    assert_eq!(fmu.model_description().guid, fake_guid);
    let err = fmu
        .instantiate("plant", Interface::CoSimulation, false)
        .unwrap_err();
    assert_eq!(err.function, "fmi2Instantiate");
    let text = err.to_string();
    assert!(!err.messages.is_empty(), "{text}");
    assert!(text.to_lowercase().contains("guid"), "{text}");
}

// ---- allocation-free hot calls ----------------------------------------------------------------

/// Counts the allocations made by the current thread, to check that the hot-loop calls do not
/// allocate (other tests run on other threads and are not counted).
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; the counter is a const-initialised
// thread-local Cell without destructor, so touching it never allocates or re-enters.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn hot_loop_calls_do_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&lag_fmu(dir.path())).unwrap();
    let (x, u) = (real(&fmu, "x"), real(&fmu, "u"));
    let mut cs = fmu
        .instantiate("cs", Interface::CoSimulation, false)
        .unwrap();
    let mut me = fmu
        .instantiate("me", Interface::ModelExchange, false)
        .unwrap();
    for instance in [&mut cs, &mut me] {
        instance.setup_experiment(None, 0.0, None).unwrap();
        instance.enter_initialization_mode().unwrap();
        instance.exit_initialization_mode().unwrap();
    }
    me.new_discrete_states().unwrap();
    me.enter_continuous_time_mode().unwrap();
    let (mut out, mut states, mut dx) = ([0.0; 2], [0.0], [0.0]);
    let before = allocations();
    for step in 0..1000 {
        let t = step as f64 * 1e-3;
        cs.set_real(&[u], &[1.0]).unwrap();
        cs.do_step(t, 1e-3, true).unwrap();
        cs.get_real(&[x, u], &mut out).unwrap();
        me.set_time(t).unwrap();
        me.get_continuous_states(&mut states).unwrap();
        me.set_continuous_states(&states).unwrap();
        me.get_derivatives(&mut dx).unwrap();
        me.completed_integrator_step(true).unwrap();
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations in 1000 hot-loop iterations"
    );
    // The counter does count: a failing call allocates its error.
    let before = allocations();
    assert!(cs.get_real(&[x], &mut [0.0; 2]).is_err());
    assert!(allocations() > before);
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
fn fmu_from(dir: &Path, name: &str, entries: &[(&str, &[u8])]) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    let entries: Vec<(&str, Entry)> = entries.iter().map(|(n, b)| (*n, Entry::File(b))).collect();
    write_zip(&path, &entries);
    path
}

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

#[test]
fn recorders_allocate_nothing_per_sample_on_the_simulation_thread() {
    use runner::record::{BLOCK_ROWS, CsvRecorder, Observer, Signal};
    let signals: Vec<Signal> = ["z", "v", "a"]
        .iter()
        .map(|v| Signal {
            instance: "plant".into(),
            variable: v.to_string(),
            unit: Some("m".into()),
            description: None,
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let rows = 10 * BLOCK_ROWS;
    let mut observers: Vec<(&str, Box<dyn Observer>)> = vec![(
        "csv",
        Box::new(CsvRecorder::create(&dir.path().join("a.csv")).unwrap()),
    )];
    #[cfg(feature = "rerun")]
    observers.push((
        "rrd",
        Box::new(
            runner::record::RerunRecorder::create(
                &dir.path().join("a.rrd"),
                "test",
                vec![],
                runner::record::Compression::None,
            )
            .unwrap(),
        ),
    ));
    for (name, observer) in &mut observers {
        observer.start(&signals).unwrap();
        let before = allocations();
        for k in 0..rows {
            let t = k as f64 * 1e-3;
            observer.sample(t, &[t.sin(), t.cos(), -t]).unwrap();
        }
        let during = allocations() - before;
        observer.finish().unwrap();
        // The .rrd recorder hands each full block to its chunk thread and takes a recycled one
        // back, or allocates a fresh block (one Vec per signal plus the times) when none has
        // come back yet: at most that per block. One allocation per sample would be 40960.
        let bound = (rows / BLOCK_ROWS + 1) * (signals.len() + 1);
        assert!(
            during <= bound as u64,
            "{name}: {during} allocations for {rows} samples (at most {bound})"
        );
    }
}

// ---- the extraction cache --------------------------------------------------------------------

/// The cache folder's entries (not the partial ones).
fn cache_entries(root: &Path) -> Vec<PathBuf> {
    let mut entries: Vec<PathBuf> = fs::read_dir(root)
        .map(|dir| dir.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    entries.sort();
    entries
}

#[test]
fn the_extraction_cache_is_reused_for_the_same_content_only() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let fmu_path = lag_fmu(dir.path());
    let first = Fmu::open_with_cache(&fmu_path, Some(&cache)).unwrap();
    let entries = cache_entries(&cache);
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(first.directory(), entries[0]);
    let library = first
        .library_path(Interface::CoSimulation)
        .unwrap()
        .to_owned();
    assert!(library.starts_with(&entries[0]), "{}", library.display());
    let written = fs::metadata(&library).unwrap().modified().unwrap();
    drop(first);
    // Still there after the FMU is dropped, and found again without extracting (the library
    // file is the one written the first time).
    let second = Fmu::open_with_cache(&fmu_path, Some(&cache)).unwrap();
    assert_eq!(second.directory(), entries[0]);
    assert_eq!(fs::metadata(&library).unwrap().modified().unwrap(), written);
    // It works: the lag's closed form through the cached library.
    let x = real(&second, "x");
    let mut cs = second
        .instantiate("cs", Interface::CoSimulation, false)
        .unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    cs.enter_initialization_mode().unwrap();
    cs.exit_initialization_mode().unwrap();
    cs.do_step(0.0, 0.1, true).unwrap();
    assert!((get1(&mut cs, x) - (-0.1f64).exp()).abs() < 1e-6);
    drop(cs);

    // A rebuilt FMU at the same path (other content) gets an entry of its own.
    let other = lag_fmu_with(
        dir.path(),
        "Lag",
        &lag_model_description().replace("(the runner's test FMU)", "(rebuilt)"),
        false,
    );
    assert_eq!(other, fmu_path);
    let rebuilt = Fmu::open_with_cache(&other, Some(&cache)).unwrap();
    assert_ne!(rebuilt.directory(), second.directory());
    assert_eq!(cache_entries(&cache).len(), 2);

    // A damaged entry (a file gone) is extracted again rather than used.
    drop(rebuilt);
    let rebuilt_dir = cache_entries(&cache)
        .into_iter()
        .find(|p| p != &entries[0])
        .unwrap();
    fs::remove_file(rebuilt_dir.join("resources/data.txt")).unwrap();
    let repaired = Fmu::open_with_cache(&other, Some(&cache)).unwrap();
    assert_eq!(repaired.directory(), rebuilt_dir);
    assert_eq!(
        fs::read(rebuilt_dir.join("resources/data.txt")).unwrap(),
        b"resource file"
    );
}

#[test]
fn an_unusable_cache_falls_back_to_a_private_folder_and_bad_archives_are_still_named() {
    let dir = tempfile::tempdir().unwrap();
    // The cache "folder" is a file: nothing can be created in it.
    let blocked = dir.path().join("not-a-folder");
    fs::write(&blocked, b"").unwrap();
    let fmu_path = lag_fmu(dir.path());
    let fmu = Fmu::open_with_cache(&fmu_path, Some(&blocked)).unwrap();
    assert!(!fmu.directory().starts_with(&blocked));
    let private = fmu.directory().to_owned();
    drop(fmu);
    assert!(
        !private.exists(),
        "the private folder is removed with the FMU"
    );

    // An archive with an escaping entry is refused with the same error, cache or not, and
    // leaves nothing in the cache.
    let cache = dir.path().join("cache");
    let evil = dir.path().join("evil.fmu");
    write_zip(
        &evil,
        &[
            (
                "modelDescription.xml",
                Entry::File(lag_model_description().as_bytes()),
            ),
            ("../escape.txt", Entry::File(b"x")),
        ],
    );
    let e = match Fmu::open_with_cache(&evil, Some(&cache)) {
        Ok(_) => panic!("an escaping entry was accepted"),
        Err(e) => e,
    };
    assert!(matches!(e, LoadError::UnsafeEntry { .. }), "{e}");
    assert!(
        cache_entries(&cache).is_empty(),
        "{:?}",
        cache_entries(&cache)
    );
    assert!(!dir.path().join("escape.txt").exists());
}
