//! Sweeps against single runs, on our packaged FMUs (target/fmus, made by
//! `cargo run -p fmu --bin package-fmus`): a sweep equals running each sample alone, whatever the
//! number of workers or shards; warm (reset) instances give the numbers of fresh ones; a
//! failing sample is a row; bad samples are refused before any run; a run can be cancelled.

mod common;

use std::path::PathBuf;

use runner::record::Collector;
use runner::study::{
    self, GridAxis, Prepared, SampleStatus, Samples, Shard, StudyError, SweepOptions, SweepTable,
};
use runner::system::{self, Cancel, RunError, RunOptions, Scenario, Value, WarmInstances};

/// One of our packaged FMUs (see [`common::our_fmu`]), as text for scenarios.
fn fmu(model: &str) -> String {
    common::our_fmu(model).display().to_string()
}

/// The closed loop of scenarios/cart_pendulum.toml, shortened to 3 s.
fn cart_pendulum() -> Scenario {
    let text = format!(
        r#"
        stop_time = 3.0
        step = 0.01
        tolerance = 1e-8
        connections = ["plant.z -> controller.z", "plant.z_dot -> controller.z_dot",
                       "plant.beta -> controller.beta", "plant.beta_dot -> controller.beta_dot",
                       "controller.f -> plant.f"]
        [[instance]]
        name = "plant"
        fmu = "{plant}"
        start = {{ beta = 2.9415926535897931 }}
        [[instance]]
        name = "controller"
        fmu = "{controller}"
        parameters = {{ beta_ref = 3.1415926535897931 }}
        [[input]]
        to = "controller.z_ref"
        kind = "step"
        time = 1.0
        after = 1.0
        "#,
        plant = fmu("CartPendulum"),
        controller = fmu("StateFeedback"),
    );
    Scenario::from_toml(&text).unwrap()
}

const OUTPUTS: [&str; 3] = ["plant.z", "plant.beta", "controller.f"];

fn outputs() -> Vec<String> {
    OUTPUTS.iter().map(|s| s.to_string()).collect()
}

/// 100 samples: 10 cart masses x 10 gains on the pendulum angle.
fn grid_100() -> Samples {
    Samples::grid(&[
        "plant.M=0.5:1.5:10".parse::<GridAxis>().unwrap(),
        "controller.K_beta=-80:-40:10".parse().unwrap(),
    ])
    .unwrap()
}

fn with_workers(workers: usize) -> SweepOptions {
    SweepOptions {
        workers: Some(workers),
        ..Default::default()
    }
}

/// Tables equal bit for bit (NaN included).
fn assert_same(a: &SweepTable, b: &SweepTable) {
    assert_eq!(a.parameters, b.parameters);
    assert_eq!(a.outputs, b.outputs);
    assert_eq!(a.rows.len(), b.rows.len());
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!(
            (x.sample, &x.values, x.status, &x.message),
            (y.sample, &y.values, y.status, &y.message)
        );
        assert_eq!(x.t_end.to_bits(), y.t_end.to_bits(), "sample {}", x.sample);
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.outputs), bits(&y.outputs), "sample {}", x.sample);
    }
}

/// The sample run alone: the scenario with the sample's values written in, resolved anew (the
/// FMUs opened again from the cache of extracted FMUs, as `runner run` does), fresh instances.
fn single_run(scenario: &Scenario, names: &[String], values: &[Value]) -> Collector {
    static CACHE: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let cache = CACHE.get_or_init(|| tempfile::tempdir().unwrap());
    runner::importer::set_extraction_cache(Some(cache.path().to_path_buf()));
    let mut s = scenario.clone();
    s.record = Some(outputs());
    for (n, v) in names.iter().zip(values) {
        s.set_value(n, v.clone()).unwrap();
    }
    let kept = study::run_kept(&s, &[], |_| {}, |_| Ok(None), None, &mut |_| {});
    kept.result.unwrap();
    kept.data
}

#[test]
fn a_sweep_of_100_samples_equals_100_single_runs() {
    let scenario = cart_pendulum();
    let samples = grid_100();
    let table = study::sweep(&scenario, &samples, &outputs(), &with_workers(2)).unwrap();
    assert_eq!(table.rows.len(), 100);
    assert_eq!(table.outputs, outputs());
    for (row, values) in table.rows.iter().zip(&samples.rows) {
        assert_eq!(row.status, SampleStatus::Ok, "{}", row.message);
        assert_eq!(&row.values, values);
        let alone = single_run(&scenario, &samples.names, values);
        assert_eq!(row.t_end.to_bits(), alone.time.last().unwrap().to_bits());
        for (j, name) in OUTPUTS.iter().enumerate() {
            let last = *alone.column(name).unwrap().last().unwrap();
            assert_eq!(
                row.outputs[j].to_bits(),
                last.to_bits(),
                "sample {} {name}: {} vs {last}",
                row.sample,
                row.outputs[j]
            );
        }
    }
    // The samples differ: the table is not one run repeated.
    let z: Vec<f64> = table.rows.iter().map(|r| r.outputs[0]).collect();
    assert!(z.iter().any(|v| (v - z[0]).abs() > 1e-6), "{z:?}");
}

#[test]
fn one_and_two_workers_give_identical_tables() {
    let scenario = cart_pendulum();
    let samples = Samples::grid(&[
        "plant.M=0.5:1.5:4".parse().unwrap(),
        "controller.K_z=-2:-20:5".parse().unwrap(),
    ])
    .unwrap();
    let one = study::sweep(&scenario, &samples, &outputs(), &with_workers(1)).unwrap();
    let two = study::sweep(&scenario, &samples, &outputs(), &with_workers(2)).unwrap();
    assert_same(&one, &two);
}

#[test]
fn a_failing_sample_is_a_row_and_the_sweep_goes_on() {
    let scenario = cart_pendulum();
    let samples = Samples::from_columns(vec![(
        "plant.M".into(),
        vec![Value::Real(1.0), Value::Real(-1.0), Value::Real(1.2)],
    )])
    .unwrap();
    let table = study::sweep(&scenario, &samples, &outputs(), &with_workers(1)).unwrap();
    let status: Vec<SampleStatus> = table.rows.iter().map(|r| r.status).collect();
    assert_eq!(
        status,
        [SampleStatus::Ok, SampleStatus::Error, SampleStatus::Ok]
    );
    let bad = &table.rows[1];
    assert!(bad.message.contains("M must be > 0"), "{}", bad.message);
    assert!(bad.outputs.iter().all(|v| v.is_nan()));
    // The sample after the failure (which dropped its worker's instances) equals its run alone.
    let alone = single_run(&scenario, &samples.names, &samples.rows[2]);
    let z = *alone.column("plant.z").unwrap().last().unwrap();
    assert_eq!(table.rows[2].outputs[0].to_bits(), z.to_bits());
}

#[test]
fn a_sample_leaving_the_validity_region_is_terminated_with_the_models_message() {
    for interface in ["me", "cs"] {
        let text = format!(
            r#"
            stop_time = 2.0
            step = 0.01
            [[instance]]
            name = "msd"
            fmu = "{}"
            interface = "{interface}"
            "#,
            fmu("MassSpringDamper")
        );
        let scenario = Scenario::from_toml(&text).unwrap();
        let samples = Samples::from_columns(vec![(
            "msd.f".into(),
            vec![Value::Real(1.0), Value::Real(20.0), Value::Real(2.0)],
        )])
        .unwrap();
        let table = study::sweep(&scenario, &samples, &["msd.z".into()], &with_workers(2)).unwrap();
        let status: Vec<SampleStatus> = table.rows.iter().map(|r| r.status).collect();
        assert_eq!(
            status,
            [SampleStatus::Ok, SampleStatus::Terminated, SampleStatus::Ok],
            "{interface}"
        );
        let end = &table.rows[1];
        assert!(
            end.message.contains("z_max"),
            "{interface}: {}",
            end.message
        );
        assert!(
            end.t_end > 0.3 && end.t_end < 0.4,
            "{interface}: {}",
            end.t_end
        );
        assert!(
            (end.outputs[0] - 1.0).abs() < 1e-6,
            "{interface}: {:?}",
            end.outputs
        );
        assert_eq!(table.rows[0].t_end, 2.0);
    }
}

#[test]
fn shards_concatenate_into_the_whole_table() {
    let scenario = cart_pendulum();
    let samples = Samples::random(
        &[
            "plant.M=0.8:1.2".parse().unwrap(),
            "plant.D=0:0.2".parse().unwrap(),
        ],
        7,
        42,
    )
    .unwrap();
    let whole = study::sweep(&scenario, &samples, &outputs(), &with_workers(2)).unwrap();
    let mut rows = Vec::new();
    for index in 0..3 {
        let options = SweepOptions {
            workers: Some(1),
            shard: Some(Shard { index, count: 3 }),
            ..Default::default()
        };
        let part = study::sweep(&scenario, &samples, &outputs(), &options).unwrap();
        rows.extend(part.rows);
    }
    let concatenated = SweepTable {
        rows,
        ..whole.clone()
    };
    assert_same(&whole, &concatenated);
    assert_eq!(
        whole.rows.iter().map(|r| r.sample).collect::<Vec<_>>(),
        (0..7).collect::<Vec<u64>>()
    );
}

#[test]
fn bad_samples_are_refused_before_any_run_naming_what_is_wrong() {
    let scenario = cart_pendulum();
    let dir = tempfile::tempdir().unwrap();
    let rrd_dir = dir.path().join("rrd");
    let options = SweepOptions {
        rrd_dir: Some(rrd_dir.clone()),
        ..Default::default()
    };
    let refused = |samples: Samples, outputs: &[String]| {
        let e = study::sweep(&scenario, &samples, outputs, &options).unwrap_err();
        assert!(
            matches!(e, StudyError::Samples(_) | StudyError::Scenario(_)),
            "{e}"
        );
        e.to_string()
    };
    let one = |name: &str, v: Value| Samples::new(vec![name.into()], vec![vec![v]]).unwrap();
    let e = refused(one("plant.MM", Value::Real(1.0)), &outputs());
    assert!(e.contains("no variable 'MM'"), "{e}");
    let e = refused(one("cart.M", Value::Real(1.0)), &outputs());
    assert!(e.contains("unknown instance 'cart'"), "{e}");
    let e = refused(one("plant.M", Value::String("heavy".into())), &outputs());
    assert!(e.contains("'plant.M'") && e.contains("heavy"), "{e}");
    let e = refused(one("plant.M", Value::Real(1.0)), &["plant.zz".into()]);
    assert!(e.contains("plant.zz"), "{e}");
    // A bad value in a later sample is found before the first runs.
    let later = Samples::new(
        vec!["plant.M".into()],
        vec![vec![Value::Real(1.0)], vec![Value::Bool(true)]],
    )
    .unwrap();
    let e = refused(later, &outputs());
    assert!(e.contains("sample 1") && e.contains("true"), "{e}");
    assert!(!rrd_dir.exists(), "a sample ran");

    let e = Samples::from_columns(vec![
        ("plant.M".into(), vec![Value::Real(1.0), Value::Real(2.0)]),
        ("plant.D".into(), vec![Value::Real(0.1)]),
    ])
    .unwrap_err()
    .to_string();
    assert!(e.contains("unequal") && e.contains("plant.D"), "{e}");
    let e = Samples::from_columns(vec![("plant.M".into(), vec![])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty"), "{e}");
    let e = Samples::from_records(vec![
        vec![("plant.M".into(), Value::Real(1.0))],
        vec![("plant.D".into(), Value::Real(1.0))],
    ])
    .unwrap_err()
    .to_string();
    assert!(e.contains("sample 1") && e.contains("plant.M"), "{e}");
    let e = Samples::new(vec!["a.x".into(), "a.x".into()], vec![])
        .unwrap_err()
        .to_string();
    assert!(e.contains("'a.x' is named twice"), "{e}");
    for (text, expected) in [
        ("plant.M=1:2", "NAME=START:STOP:COUNT"),
        ("plant.M=1:2:x", "'x' is not a count"),
    ] {
        let e = text.parse::<GridAxis>().unwrap_err();
        assert!(e.contains(expected), "{e}");
    }
    assert!("3/3".parse::<Shard>().is_err());
    assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
}

#[test]
fn warm_instances_are_reset_and_give_the_numbers_of_fresh_ones() {
    let scenario = cart_pendulum();
    let prepared = Prepared::new(&scenario).unwrap();
    let mut warm = WarmInstances::new();
    let run = |warm: Option<&mut WarmInstances>, m: f64| {
        let overrides = [prepared.override_for("plant.M", &Value::Real(m)).unwrap()];
        let mut data = Collector::new();
        system::run_with(
            &prepared.resolved,
            &prepared.settings,
            &mut data,
            &mut |_| {},
            RunOptions {
                warm,
                overrides: &overrides,
                cancel: None,
            },
        )
        .unwrap();
        data
    };
    let fresh = run(None, 1.3);
    let first = run(Some(&mut warm), 0.7);
    let again = run(Some(&mut warm), 1.3);
    assert_eq!((warm.instantiated, warm.reused), (2, 2));
    assert_ne!(first, fresh);
    assert_eq!(again.time, fresh.time);
    for (a, b) in again.columns.iter().zip(&fresh.columns) {
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a), bits(b));
    }
}

#[test]
fn a_cancelled_run_stops_at_the_next_output_point_keeping_its_samples() {
    let prepared = Prepared::new(&cart_pendulum()).unwrap();
    let cancel = Cancel::new();
    let mut data = Collector::new();
    let flag = cancel.clone();
    let mut progress = |t: f64| {
        if t >= 1.0 {
            flag.cancel();
        }
    };
    let e = system::run_with(
        &prepared.resolved,
        &prepared.settings,
        &mut data,
        &mut progress,
        RunOptions {
            cancel: Some(&cancel),
            ..Default::default()
        },
    )
    .unwrap_err();
    let RunError::Cancelled { t } = e else {
        panic!("{e}")
    };
    assert!((t - 1.0).abs() < 1e-9, "{t}");
    assert_eq!(*data.time.last().unwrap(), t);
    assert_eq!(data.time.len(), 101);

    // A cancelled sweep keeps the rows it finished.
    let cancel = Cancel::new();
    cancel.cancel();
    let options = SweepOptions {
        cancel: Some(cancel),
        ..Default::default()
    };
    let e = study::sweep(&cart_pendulum(), &grid_100(), &outputs(), &options).unwrap_err();
    let StudyError::Cancelled(table) = e else {
        panic!("{e}")
    };
    assert!(table.rows.is_empty());
}

#[test]
fn cosimulation_and_mixed_sweeps_equal_single_runs_for_any_worker_count() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    for file in ["cart_pendulum_cs.toml", "mixed_cart_pendulum.toml"] {
        let mut scenario = Scenario::from_file(&root.join("scenarios").join(file)).unwrap();
        scenario.stop_time = Some(3.0);
        let samples = Samples::grid(&["plant.M=0.8:1.2:4".parse().unwrap()]).unwrap();
        let one = study::sweep(&scenario, &samples, &outputs(), &with_workers(1)).unwrap();
        let two = study::sweep(&scenario, &samples, &outputs(), &with_workers(2)).unwrap();
        assert_same(&one, &two);
        for (row, values) in one.rows.iter().zip(&samples.rows) {
            assert_eq!(row.status, SampleStatus::Ok, "{file}: {}", row.message);
            let alone = single_run(&scenario, &samples.names, values);
            let z = *alone.column("plant.z").unwrap().last().unwrap();
            assert_eq!(
                row.outputs[0].to_bits(),
                z.to_bits(),
                "{file} sample {}",
                row.sample
            );
        }
    }
}
