//! The hot-loop calls of the importer and the recorders allocate nothing (a counting global
//! allocator, in a test binary of its own).

mod common;

use common::*;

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

#[test]
fn a_model_exchange_run_allocates_nothing_per_integrator_step() {
    use runner::record::{Observer, RecordError, Signal};
    use runner::system::{self, RunSettings, Scenario, resolve};
    /// Counts the samples, keeps nothing.
    struct Count(u64);
    impl Observer for Count {
        fn start(&mut self, _: &[Signal]) -> Result<(), RecordError> {
            Ok(())
        }
        fn sample(&mut self, _: f64, _: &[f64]) -> Result<(), RecordError> {
            self.0 += 1;
            Ok(())
        }
        fn finish(&mut self) -> Result<(), RecordError> {
            Ok(())
        }
    }
    // The pendulum swinging from 1 rad, integrated by dopri5 with its output points.
    let run = |stop: f64| {
        let text = format!(
            "stop_time = {stop}\nstep = 0.01\nrecord = [\"plant.z\", \"plant.beta\"]\n\
             [[instance]]\nname = \"plant\"\nfmu = \"{}\"\ninterface = \"me\"\n\
             start = {{ beta = 1.0 }}\n",
            our_fmu("CartPendulum").display()
        );
        let scenario = Scenario::from_toml(&text).unwrap();
        let resolved = resolve(&scenario, None).unwrap();
        let settings = RunSettings::from_scenario(&scenario, &resolved).unwrap();
        let mut count = Count(0);
        let before = allocations();
        system::run(&resolved, &settings, &mut count, &mut |_| {}).unwrap();
        (allocations() - before, count.0)
    };
    let (short, short_samples) = run(1.0);
    let (long, long_samples) = run(20.0);
    assert!(
        long_samples >= 19 * short_samples,
        "{short_samples} -> {long_samples} samples"
    );
    // The set-up allocates the same for both; the steps and output points (about 2000 more
    // in the long run) nothing.
    assert!(
        long <= short + 20,
        "{short} allocations for 1 s, {long} for 20 s: the run allocates per step"
    );
}
