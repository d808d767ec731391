//! FMUs of the extraction cache kept open for the process (runner::importer's `kept`): in a
//! test binary of its own, since the extraction cache is set for the whole process.

mod common;

use common::*;

/// Whether `library` is mapped into this process (loaded).
fn loaded(library: &Path) -> bool {
    let maps = fs::read_to_string("/proc/self/maps").unwrap();
    maps.lines().any(|l| l.ends_with(library.to_str().unwrap()))
}

#[test]
fn an_fmu_of_the_extraction_cache_stays_loaded_and_a_rewritten_one_is_opened_anew() {
    let dir = tempfile::tempdir().unwrap();
    runner::importer::set_extraction_cache(Some(dir.path().join("cache")));
    let path = lag_fmu(dir.path());
    let first = Fmu::open(&path).unwrap();
    let library = first
        .library_path(Interface::CoSimulation)
        .unwrap()
        .to_owned();
    drop(first);
    // Nothing of the first open is held here any more, and the library is still loaded.
    assert!(loaded(&library), "{} was unloaded", library.display());

    // Opened again under another name for the same file: found loaded, named as asked, and
    // working (the lag's closed form).
    let again = dir.path().join(".").join("Lag.fmu");
    let second = Fmu::open(&again).unwrap();
    assert_eq!(second.path(), again);
    assert_eq!(
        second.library_path(Interface::CoSimulation).unwrap(),
        library
    );
    assert_lag_steps(&second);

    // Rewritten at the same path: its new description is read, not the kept one.
    let rebuilt = lag_model_description().replace("(the runner's test FMU)", "(rebuilt)");
    assert_ne!(rebuilt, lag_model_description());
    lag_fmu_with(dir.path(), "Lag", &rebuilt, false);
    let third = Fmu::open(&path).unwrap();
    assert!(
        third
            .model_description()
            .description
            .as_deref()
            .is_some_and(|d| d.contains("(rebuilt)")),
        "{:?}",
        third.model_description().description
    );
    assert_ne!(
        third.library_path(Interface::CoSimulation).unwrap(),
        library
    );

    // After an instance's fmi2Fatal no call may reach that library again (FMI 2.0 section
    // 2.1.3): the kept FMU is not handed out, the next open starts clean and steps.
    {
        let u = real(&third, "u");
        let mut lag = third
            .instantiate("lag", Interface::CoSimulation, false)
            .unwrap();
        let err = lag.set_real(&[u], &[f64::NAN]).unwrap_err();
        assert_eq!(err.status, Status::Fatal);
    }
    drop(third);
    assert_lag_steps(&Fmu::open(&path).unwrap());
}
