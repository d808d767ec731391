//! The loading layer (runner::importer) against bad input, and its extraction cache. The C
//! test FMU is in c_test_fmu.rs, our packaged FMUs in our_fmus.rs, the allocation checks in
//! allocations.rs; their helpers in common/.

mod common;

use common::*;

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
    assert_lag_steps(&second);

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
