//! The per-step calls of the FMU allocate nothing: a master calling fmi2SetReal, fmi2DoStep and
//! fmi2GetReal once per communication step (CoSimulation), or fmi2SetTime,
//! fmi2SetContinuousStates, fmi2GetDerivatives, fmi2GetReal, fmi2GetEventIndicators and
//! fmi2CompletedIntegratorStep once per integrator step (ModelExchange), makes no heap
//! allocation after the first step.
//!
//! The exported `extern "C"` functions are called in-process (the rlib exports them too); the
//! library's own allocator counts (abi/memory.rs). The count is per thread, so tests running in
//! parallel do not see each other's allocations.
#![allow(non_snake_case)]

use fmu::abi::memory::calls;
use fmu::abi::types::{fmi2CallbackFunctions, fmi2Component, fmi2EventInfo};
use fmu::abi::{
    fmi2CompletedIntegratorStep, fmi2DoStep, fmi2EnterContinuousTimeMode,
    fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2FreeInstance, fmi2GetDerivatives,
    fmi2GetEventIndicators, fmi2GetReal, fmi2Instantiate, fmi2NewDiscreteStates,
    fmi2SetContinuousStates, fmi2SetReal, fmi2SetTime, fmi2SetupExperiment,
};
use fmu::model::Model;
use fmu::models::{CartPendulum, MassSpringDamper};
use std::ffi::CString;
use std::ptr::null_mut;

/// Allocations (including frees and reallocations) made by `body` on this thread.
fn allocations_in(body: impl FnOnce()) -> usize {
    let before = calls();
    body();
    (calls() - before) as usize
}

const OK: i32 = 0;

fn vr<M: Model>(name: &str) -> u32 {
    M::INFO
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has no variable {name}", M::INFO.model_identifier))
        .vr
}

/// An initialized instance (no logger: nothing is formatted for it anyway).
fn instantiate<M: Model>(fmu_type: i32) -> fmi2Component {
    let name = CString::new("no_alloc").unwrap();
    let guid = CString::new(fmu::describe::guid::<M>()).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    // SAFETY: valid NUL-terminated strings and callbacks that outlive the call.
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            fmu_type,
            guid.as_ptr(),
            null_mut(),
            &callbacks,
            0,
            0,
        )
    };
    assert!(
        !c.is_null(),
        "fmi2Instantiate of {}",
        M::INFO.model_identifier
    );
    assert_eq!(fmi2SetupExperiment(c, 1, 1e-6, 0.0, 0, 0.0), OK);
    assert_eq!(fmi2EnterInitializationMode(c), OK);
    assert_eq!(fmi2ExitInitializationMode(c), OK);
    c
}

fn free(c: fmi2Component) {
    // SAFETY: `c` came from fmi2Instantiate and is not used afterwards.
    unsafe { fmi2FreeInstance(c) }
}

/// fmi2SetReal (input), fmi2DoStep, fmi2GetReal (outputs) `steps` times after one warm-up step.
/// Returns the allocations and the outputs at the end.
fn co_simulation<M: Model>(
    input: &str,
    input_value: f64,
    outputs: &[&str],
    steps: usize,
) -> (usize, Vec<f64>) {
    let c = instantiate::<M>(fmu::abi::types::fmi2CoSimulation);
    let input_vr = [vr::<M>(input)];
    let output_vrs: Vec<u32> = outputs.iter().map(|n| vr::<M>(n)).collect();
    let mut y = vec![0.0; output_vrs.len()];
    let h = 1e-3;
    let mut t = 0.0;
    let one_step = |t: &mut f64, y: &mut [f64]| {
        let u = [input_value * (1.0 + (*t).sin())];
        // SAFETY: the pointers point at arrays of the lengths passed.
        unsafe {
            assert_eq!(fmi2SetReal(c, input_vr.as_ptr(), 1, u.as_ptr()), OK);
            assert_eq!(fmi2DoStep(c, *t, h, 1), OK, "fmi2DoStep at t = {t}");
            assert_eq!(
                fmi2GetReal(c, output_vrs.as_ptr(), y.len(), y.as_mut_ptr()),
                OK
            );
        }
        *t += h;
    };
    one_step(&mut t, &mut y);
    let n = allocations_in(|| {
        for _ in 0..steps {
            one_step(&mut t, &mut y);
        }
    });
    free(c);
    (n, y)
}

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_in(|| {
        let v = std::hint::black_box(vec![1.0f64; 16]);
        drop(v);
    });
    assert_eq!(n, 2, "one allocation and one free");
}

#[test]
fn mass_spring_damper_do_step_allocates_nothing() {
    let (n, y) = co_simulation::<MassSpringDamper>("f", 1.0, &["z", "v", "a"], 2000);
    assert_eq!(n, 0, "allocations in 2000 fmi2DoStep calls");
    // The force moved the mass (the steps did integrate something).
    assert!(y[0] > 1e-3 && y[0].is_finite(), "z = {}", y[0]);
}

#[test]
fn cart_pendulum_do_step_allocates_nothing() {
    let (n, y) = co_simulation::<CartPendulum>("f", 0.1, &["z", "beta", "E"], 2000);
    assert_eq!(n, 0, "allocations in 2000 fmi2DoStep calls");
    // Released at beta = 0.5 rad (default start): the pendulum has swung away from it.
    assert!(
        (y[1] - 0.5).abs() > 1e-3 && y[1].is_finite(),
        "beta = {}",
        y[1]
    );
}

/// One explicit Euler step per iteration through the ModelExchange calls of a master's
/// integrator loop.
fn model_exchange<M: Model>(outputs: &[&str], steps: usize) -> (usize, Vec<f64>) {
    let c = instantiate::<M>(fmu::abi::types::fmi2ModelExchange);
    let mut info = fmi2EventInfo::default();
    // SAFETY: `info` is a valid fmi2EventInfo.
    unsafe {
        assert_eq!(fmi2NewDiscreteStates(c, &mut info), OK);
    }
    assert_eq!(fmi2EnterContinuousTimeMode(c), OK);
    let (x_vrs, _) = fmu::cosim::states_and_derivatives(M::INFO.variables);
    let nz = M::INFO.number_of_event_indicators;
    let output_vrs: Vec<u32> = outputs.iter().map(|n| vr::<M>(n)).collect();
    let mut y = vec![0.0; output_vrs.len()];
    let mut x = vec![0.0; x_vrs.len()];
    // SAFETY: the pointers point at arrays of the lengths passed.
    unsafe {
        assert_eq!(fmi2GetReal(c, x_vrs.as_ptr(), x.len(), x.as_mut_ptr()), OK);
    }
    let mut dx = vec![0.0; x.len()];
    let mut z = vec![0.0; nz];
    let h = 1e-4;
    let mut t = 0.0;
    let mut one_step = |t: &mut f64, x: &mut [f64], y: &mut [f64]| {
        let (mut enter_event_mode, mut terminate) = (0, 0);
        // SAFETY: the pointers point at arrays of the lengths passed.
        unsafe {
            assert_eq!(fmi2GetDerivatives(c, dx.as_mut_ptr(), dx.len()), OK);
            for (xi, dxi) in x.iter_mut().zip(&dx) {
                *xi += h * dxi;
            }
            *t += h;
            assert_eq!(fmi2SetTime(c, *t), OK);
            assert_eq!(fmi2SetContinuousStates(c, x.as_ptr(), x.len()), OK);
            assert_eq!(
                fmi2GetReal(c, output_vrs.as_ptr(), y.len(), y.as_mut_ptr()),
                OK
            );
            assert_eq!(fmi2GetEventIndicators(c, z.as_mut_ptr(), z.len()), OK);
            assert_eq!(
                fmi2CompletedIntegratorStep(c, 1, &mut enter_event_mode, &mut terminate),
                OK
            );
        }
        assert_eq!((enter_event_mode, terminate), (0, 0), "at t = {t}");
    };
    one_step(&mut t, &mut x, &mut y);
    let n = allocations_in(|| {
        for _ in 0..steps {
            one_step(&mut t, &mut x, &mut y);
        }
    });
    free(c);
    (n, y)
}

#[test]
fn mass_spring_damper_model_exchange_allocates_nothing() {
    let (n, y) = model_exchange::<MassSpringDamper>(&["z", "v", "a"], 5000);
    assert_eq!(n, 0, "allocations in 5000 ModelExchange steps");
    assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
}

#[test]
fn cart_pendulum_model_exchange_allocates_nothing() {
    let (n, y) = model_exchange::<CartPendulum>(&["z", "beta", "E"], 5000);
    assert_eq!(n, 0, "allocations in 5000 ModelExchange steps");
    assert!(
        (y[1] - 0.5).abs() > 1e-4 && y[1].is_finite(),
        "beta = {}",
        y[1]
    );
}
