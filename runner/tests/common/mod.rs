//! Helpers of the importer's integration tests: where the packaged FMUs are, zip archives
//! written by hand, the C test FMU (runner/csrc/testfmu/lag.c) compiled with the system C
//! compiler, and short accessors.
#![allow(dead_code, unused_imports)]

pub use std::fs;
pub use std::io::{Read, Write};
pub use std::path::{Path, PathBuf};
pub use std::process::Command;
pub use std::sync::OnceLock;

pub use runner::importer::{
    BooleanRef, FmiError, Fmu, IntegerRef, Interface, LoadError, RealRef, Status, StepResult,
    StringRef, describe,
};

pub fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn target_dir() -> PathBuf {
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
pub fn our_fmu(model: &str) -> PathBuf {
    let path = target_dir().join("fmus").join(format!("{model}.fmu"));
    assert!(
        path.is_file(),
        "{} is missing: run `cargo run -p fmu --bin package-fmus` first",
        path.display()
    );
    path
}

/// One of our packaged FMUs extracted to a folder with its modelDescription.xml edited
/// (`from` -> `to`): the folder, and its path as text for scenarios.
pub fn patched_fmu(model: &str, from: &str, to: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = fs::File::open(our_fmu(model)).unwrap();
    zip::ZipArchive::new(file)
        .unwrap()
        .extract(dir.path())
        .unwrap();
    let xml_path = dir.path().join("modelDescription.xml");
    let xml = fs::read_to_string(&xml_path).unwrap();
    assert!(
        xml.contains(from),
        "{model}: '{from}' not in modelDescription.xml"
    );
    fs::write(&xml_path, xml.replacen(from, to, 1)).unwrap();
    let path = dir.path().display().to_string();
    (dir, path)
}

pub enum Entry<'a> {
    File(&'a [u8]),
    Symlink(&'a str),
}

pub fn write_zip(path: &Path, entries: &[(&str, Entry)]) {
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
pub fn read_zip(path: &Path) -> Vec<(String, Vec<u8>)> {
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

pub fn test_fmu_source(file: &str) -> PathBuf {
    manifest_dir().join("csrc").join("testfmu").join(file)
}

pub struct Libraries {
    pub _dir: tempfile::TempDir,
    pub full: PathBuf,
    pub partial: PathBuf,
    pub old_version: PathBuf,
    pub other_platform: PathBuf,
}

/// Compile the C test FMU once per test process: the full library, one lacking functions, and
/// two that report a wrong version or types platform.
pub fn lag_libraries() -> &'static Libraries {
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

pub fn lag_model_description() -> String {
    fs::read_to_string(test_fmu_source("modelDescription.xml")).unwrap()
}

pub const LAG_GUID: &str = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";

/// Package the C test FMU into `dir/<name>.fmu` with the given modelDescription.xml text.
pub fn lag_fmu_with(dir: &Path, name: &str, model_description: &str, partial: bool) -> PathBuf {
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

pub fn lag_fmu(dir: &Path) -> PathBuf {
    lag_fmu_with(dir, "Lag", &lag_model_description(), false)
}

/// Asserts that a CoSimulation instance of the lag FMU steps as its closed form says:
/// x(0.1 s) = exp(-0.1) from x(0) = 1.
pub fn assert_lag_steps(fmu: &Fmu) {
    let x = real(fmu, "x");
    let mut cs = fmu
        .instantiate("cs", Interface::CoSimulation, false)
        .unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    cs.enter_initialization_mode().unwrap();
    cs.exit_initialization_mode().unwrap();
    cs.do_step(0.0, 0.1, true).unwrap();
    assert!((get1(&mut cs, x) - (-0.1f64).exp()).abs() < 1e-6);
}

pub fn open_err(path: &Path) -> LoadError {
    match Fmu::open(path) {
        Ok(_) => panic!("{} opened, expected an error", path.display()),
        Err(e) => e,
    }
}

pub fn real(fmu: &Fmu, name: &str) -> RealRef {
    let (_, v) = fmu
        .model_description()
        .variable_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"));
    RealRef(v.value_reference)
}

pub fn get1(instance: &mut runner::importer::Instance, vr: RealRef) -> f64 {
    let mut out = [0.0];
    instance.get_real(&[vr], &mut out).unwrap();
    out[0]
}

/// Whether `text` contains `word` as a whole token (not inside a longer identifier).
pub fn has_token(text: &str, word: &str) -> bool {
    text.split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .any(|t| t == word)
}

pub fn fmu_from(dir: &Path, name: &str, entries: &[(&str, &[u8])]) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    let entries: Vec<(&str, Entry)> = entries.iter().map(|(n, b)| (*n, Entry::File(b))).collect();
    write_zip(&path, &entries);
    path
}

/// The models of the FMU crate's registry, as `package-fmus` lists them (target/fmus/models.txt):
/// the one list every test over our FMUs runs over.
pub fn our_models() -> Vec<String> {
    let list = target_dir().join("fmus").join("models.txt");
    let text = fs::read_to_string(&list).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: run `cargo run -p fmu --bin package-fmus` first",
            list.display()
        )
    });
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect()
}
