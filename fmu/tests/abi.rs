//! The exported C interface of `libfmu.so`, called through raw FFI exactly as an FMI master
//! (fmpy, the runner) would: every function exported, the CoSimulation step against its closed
//! form, the state machine, NULL arguments, unknown value references, parameter checks, the
//! GUID check. FMU state, derivatives, validity and logging are in abi_behaviour.rs; the
//! helpers (library, logger, instances) in tests/common/.

#![allow(non_snake_case)]

mod common;

use common::*;

const ALL_FUNCTIONS: &[&str] = &[
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

#[test]
fn every_fmi2_function_is_exported() {
    for name in ALL_FUNCTIONS {
        // SAFETY: only the address is looked up, nothing is called.
        let found = unsafe { library().get::<*const c_void>(name.as_bytes()) };
        assert!(found.is_ok(), "{name} is not exported");
    }
    let version = fmi!(fmi2GetVersion() as fn() -> *const c_char);
    // SAFETY: a static C string of the library.
    assert_eq!(unsafe { CStr::from_ptr(version) }.to_str().unwrap(), "2.0");
    let platform = fmi!(fmi2GetTypesPlatform() as fn() -> *const c_char);
    // SAFETY: as above.
    assert_eq!(
        unsafe { CStr::from_ptr(platform) }.to_str().unwrap(),
        "default"
    );
}

#[test]
fn co_simulation_matches_the_closed_form_and_two_instances_are_independent() {
    type Msd = MassSpringDamper;
    let (f, z, beta, m, k, alpha) = (
        vr::<Msd>("f"),
        vr::<Msd>("z"),
        vr::<Msd>("beta"),
        vr::<Msd>("M"),
        vr::<Msd>("k"),
        vr::<Msd>("alpha"),
    );
    let a = instantiate::<Msd>("a", CS);
    let b = instantiate::<Msd>("b", CS);
    assert_eq!(a.set(&[beta, f], &[0.0, 0.5]), OK);
    assert_eq!(b.set(&[beta, f, k], &[0.0, -2.0, 4.0]), OK);
    a.init();
    b.init();
    let p = a.get(&[m, k, alpha]);
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    // Variable communication steps, interleaved calls on the two instances.
    for i in 0..200 {
        let h = if i % 3 == 0 { 0.013 } else { 0.05 };
        assert_eq!(a.do_step(t, h), OK, "{:?}", a.log.take());
        assert_eq!(b.do_step(t, h), OK, "{:?}", b.log.take());
        t += h;
        let za = a.get(&[z])[0];
        worst = worst.max((za - msd_step_response(t, p[0], p[1], p[2], 0.5)).abs());
        let zb = b.get(&[z])[0];
        assert!(
            (zb - msd_step_response(t, 1.0, 4.0, p[2], -2.0)).abs() < 1e-6,
            "b at t = {t}: {zb}"
        );
    }
    assert!(worst < 1e-6, "error against the closed form: {worst:e}");
    assert!(t > 7.0);
}

#[test]
fn calls_out_of_order_are_refused_with_a_message() {
    type Msd = MassSpringDamper;
    let cs = instantiate::<Msd>("cs", CS);
    assert_eq!(cs.do_step(0.0, 0.1), ERROR);
    assert!(
        cs.logged(ERROR, &["fmi2DoStep", "Instantiated"]),
        "{:?}",
        cs.log.take()
    );
    assert_eq!(cs.exit_init(), ERROR);
    assert!(cs.logged(ERROR, &["fmi2ExitInitializationMode", "Instantiated"]));
    cs.init();
    let (s, _) = cs.derivatives(2);
    assert_eq!(s, ERROR);
    assert!(cs.logged(
        ERROR,
        &["fmi2GetDerivatives", "ModelExchange", "CoSimulation"]
    ));
    assert_eq!(cs.set_time(1.0), ERROR);
    assert!(cs.logged(ERROR, &["fmi2SetTime"]));
    assert_eq!(cs.setup(1e-6, 0.0, None), ERROR); // only before initialization
    assert_eq!(cs.do_step(0.0, 0.1), OK);
    // The communication point must be where the FMU is.
    assert_eq!(cs.do_step(0.5, 0.1), ERROR);
    assert!(cs.logged(ERROR, &["currentCommunicationPoint"]));
    assert_eq!(cs.terminate(), OK);
    // After fmi2Terminate: no stepping, no setting, no second terminate; getting is allowed.
    assert_eq!(cs.do_step(0.1, 0.1), ERROR);
    assert!(cs.logged(ERROR, &["fmi2DoStep", "Terminated"]));
    assert_eq!(cs.set(&[vr::<Msd>("f")], &[1.0]), ERROR);
    assert!(cs.logged(ERROR, &["fmi2SetReal", "Terminated"]));
    assert_eq!(cs.terminate(), ERROR);
    assert_eq!(cs.enter_init(), ERROR);
    let z = cs.get(&[vr::<Msd>("z")])[0];
    assert!(z.is_finite());
    // fmi2Reset brings it back to Instantiated, with the start values.
    assert_eq!(cs.reset(), OK);
    cs.init();
    assert_eq!(cs.get(&[vr::<Msd>("z")])[0], 0.0);
    assert_eq!(cs.do_step(0.0, 0.1), OK);

    // ModelExchange: no fmi2DoStep, no fmi2SetContinuousStates outside continuous-time mode.
    let me = instantiate::<Msd>("me", ME);
    me.init();
    assert_eq!(me.do_step(0.0, 0.1), ERROR);
    assert!(me.logged(ERROR, &["fmi2DoStep", "CoSimulation function"]));
    assert_eq!(me.set_states(&[0.1, 0.0]), ERROR);
    assert!(me.logged(ERROR, &["fmi2SetContinuousStates", "EventMode"]));
    assert_eq!(me.enter_continuous_time_mode(), OK);
    assert_eq!(me.set_states(&[0.1, 0.0]), OK);
    assert_eq!(me.set_states(&[0.1]), ERROR); // wrong nx
    assert!(me.logged(ERROR, &["nx = 1"]));
    let (_, info) = me.new_discrete_states();
    assert_eq!(info.terminateSimulation, 0);
    assert!(me.logged(ERROR, &["fmi2NewDiscreteStates", "ContinuousTimeMode"]));
    // Messages name the instance.
    assert!(
        me.log
            .take()
            .iter()
            .all(|m| m.instance == "me" && m.text.contains("[me]"))
    );
}

#[test]
fn null_arguments_give_an_error_not_a_crash() {
    type Msd = MassSpringDamper;
    // NULL instance.
    assert_eq!(
        fmi!(fmi2DoStep(null_mut(), 0.0, 0.1, 0) as fn(Component, f64, f64, c_int) -> c_int),
        ERROR
    );
    assert_eq!(
        fmi!(fmi2EnterInitializationMode(null_mut()) as fn(Component) -> c_int),
        ERROR
    );
    fmi!(fmi2FreeInstance(null_mut()) as fn(Component) -> ());
    // NULL callbacks: no instance.
    let c = fmi!(
        fmi2Instantiate(c"x".as_ptr(), CS, c"{}".as_ptr(), null(), null(), 0, 0)
            as fn(
                *const c_char,
                c_int,
                *const c_char,
                *const c_char,
                *const Callbacks,
                c_int,
                c_int,
            ) -> Component
    );
    assert!(c.is_null());
    let cs = instantiate::<Msd>("nulls", CS);
    cs.init();
    let vrs = [vr::<Msd>("z")];
    let mut out = [0.0];
    // NULL arrays with nvr > 0.
    let s = fmi!(fmi2GetReal(cs.c, null(), 1, out.as_mut_ptr())
        as fn(Component, *const u32, usize, *mut f64) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(ERROR, &["fmi2GetReal", "vr", "NULL"]));
    let s = fmi!(fmi2GetReal(cs.c, vrs.as_ptr(), 1, null_mut())
        as fn(Component, *const u32, usize, *mut f64) -> c_int);
    assert_eq!(s, ERROR);
    let s = fmi!(fmi2SetReal(cs.c, vrs.as_ptr(), 1, null())
        as fn(Component, *const u32, usize, *const f64) -> c_int);
    assert_eq!(s, ERROR);
    // nvr = 0 with NULL pointers is a valid empty call.
    let s = fmi!(fmi2GetReal(cs.c, null(), 0, null_mut())
        as fn(Component, *const u32, usize, *mut f64) -> c_int);
    assert_eq!(s, OK);
    // NULL status out-parameters.
    let s = fmi!(fmi2GetBooleanStatus(cs.c, TERMINATED, null_mut())
        as fn(Component, c_int, *mut c_int) -> c_int);
    assert_eq!(s, ERROR);
    let s = fmi!(fmi2GetRealStatus(cs.c, LAST_SUCCESSFUL_TIME, null_mut())
        as fn(Component, c_int, *mut f64) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(ERROR, &["fmi2GetRealStatus", "argument value is NULL"]));
    let s = fmi!(fmi2GetFMUstate(cs.c, null_mut()) as fn(Component, *mut State) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(ERROR, &["fmi2GetFMUstate", "argument FMUstate is NULL"]));
    let s = fmi!(fmi2SetFMUstate(cs.c, null_mut()) as fn(Component, State) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(
        ERROR,
        &[
            "fmi2SetFMUstate",
            "FMUstate is NULL or not an FMU state of this FMU"
        ]
    ));
    let s = fmi!(fmi2GetDirectionalDerivative(
        cs.c,
        vrs.as_ptr(),
        1,
        vrs.as_ptr(),
        1,
        null(),
        out.as_mut_ptr()
    )
        as fn(
            Component,
            *const u32,
            usize,
            *const u32,
            usize,
            *const f64,
            *mut f64,
        ) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(ERROR, &["dvKnown", "NULL"]));
    let me = instantiate::<Msd>("nulls-me", ME);
    me.init();
    let s = fmi!(fmi2NewDiscreteStates(me.c, null_mut()) as fn(Component, *mut EventInfo) -> c_int);
    assert_eq!(s, ERROR);
    assert!(me.logged(
        ERROR,
        &["fmi2NewDiscreteStates", "argument eventInfo is NULL"]
    ));
    let s = fmi!(fmi2SetDebugLogging(me.c, 1, 2, null())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(s, ERROR);
    // The instance still works after refused calls.
    assert_eq!(cs.do_step(0.0, 0.1), OK);
}

#[test]
fn unknown_value_references_are_refused() {
    type Msd = MassSpringDamper;
    let cs = instantiate::<Msd>("vrs", CS);
    cs.init();
    let mut out = [0.0; 2];
    assert_eq!(cs.get_status(&[0, 999], &mut out), ERROR);
    assert!(cs.logged(ERROR, &["unknown value reference 999"]));
    assert_eq!(cs.set(&[999], &[1.0]), ERROR);
    let vrs = [0u32];
    let ints = [1 as c_int];
    let s = fmi!(fmi2SetInteger(cs.c, vrs.as_ptr(), 1, ints.as_ptr())
        as fn(Component, *const u32, usize, *const c_int) -> c_int);
    assert_eq!(s, ERROR);
    assert!(cs.logged(ERROR, &["fmi2SetInteger", "no Integer variables"]));
    let mut b = [0 as c_int];
    let s = fmi!(fmi2GetBoolean(cs.c, vrs.as_ptr(), 1, b.as_mut_ptr())
        as fn(Component, *const u32, usize, *mut c_int) -> c_int);
    assert_eq!(s, ERROR);
    let s = fmi!(fmi2GetBoolean(cs.c, vrs.as_ptr(), 0, b.as_mut_ptr())
        as fn(Component, *const u32, usize, *mut c_int) -> c_int);
    assert_eq!(s, OK);
}

#[test]
fn bad_parameters_are_refused_naming_variable_and_value() {
    type Msd = MassSpringDamper;
    let (m, z_min, z_max, f, a) = (
        vr::<Msd>("M"),
        vr::<Msd>("z_min"),
        vr::<Msd>("z_max"),
        vr::<Msd>("f"),
        vr::<Msd>("a"),
    );
    // M <= 0: refused when initialization ends.
    let x = instantiate::<Msd>("bad-mass", CS);
    assert_eq!(x.set(&[m], &[0.0]), OK);
    assert_eq!(x.setup(1e-6, 0.0, None), OK);
    assert_eq!(x.enter_init(), OK);
    assert_eq!(x.exit_init(), ERROR);
    assert!(
        x.logged(ERROR, &["fmi2ExitInitializationMode", "M = 0"]),
        "{:?}",
        x.log.take()
    );
    // Corrected in initialization mode, it initializes.
    assert_eq!(x.set(&[m], &[-1.0]), OK);
    assert_eq!(x.exit_init(), ERROR);
    assert!(x.logged(ERROR, &["M = -1"]));
    assert_eq!(x.set(&[m], &[2.0]), OK);
    assert_eq!(x.exit_init(), OK);
    // A fixed parameter cannot change after initialization; an output never.
    assert_eq!(x.set(&[m], &[3.0]), ERROR);
    assert!(x.logged(ERROR, &["fmi2SetReal", "M", "StepComplete"]));
    assert_eq!(x.set(&[a], &[1.0]), ERROR);
    assert!(x.logged(ERROR, &["variable a"]));
    // Inputs can.
    assert_eq!(x.set(&[f], &[2.0]), OK);

    // NaN: refused at fmi2SetReal, naming the variable; nothing changes.
    let y = instantiate::<Msd>("nan", CS);
    assert_eq!(y.set(&[f, m], &[1.0, f64::NAN]), ERROR);
    assert!(y.logged(ERROR, &["fmi2SetReal", "M = NaN"]));
    assert_eq!(y.set(&[m], &[f64::INFINITY]), ERROR);
    y.init(); // the defaults are still in place

    // z_min >= z_max.
    let w = instantiate::<Msd>("range", CS);
    assert_eq!(w.set(&[z_min, z_max], &[0.5, 0.5]), OK);
    assert_eq!(w.enter_init(), OK);
    assert_eq!(w.exit_init(), ERROR);
    assert!(w.logged(ERROR, &["z_min = 0.5"]), "{:?}", w.log.take());
}

#[test]
fn a_wrong_guid_gives_null_and_names_the_guid() {
    let bad = "{00000000-0000-0000-0000-000000000000}";
    let mut x = instantiate_raw("wrong", CS, bad, false);
    assert!(x.c.is_null());
    assert!(
        x.logged(ERROR, &["fmi2Instantiate", bad]),
        "{:?}",
        x.log.take()
    );
    x.c = null_mut();
    let y = instantiate_raw("type", 7, fmu::describe::guid::<MassSpringDamper>(), false);
    assert!(y.c.is_null());
    assert!(y.logged(ERROR, &["fmuType = 7"]));
    // A GUID of another model selects that model (one library, all models).
    let z = instantiate::<RateGyroscope>("gyro", CS);
    z.init();
    assert_eq!(z.get(&[vr::<RateGyroscope>("theta")])[0], 0.0);
}
