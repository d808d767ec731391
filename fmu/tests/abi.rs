//! The exported C interface of `libfmu.so`, called through raw FFI exactly as an FMI master
//! (fmpy, the runner) would: state machine, NULL arguments, parameter checks, GUID check, FMU
//! state, directional derivatives, validity termination, logger.
//!
//! The library is `target/<profile>/libfmu.so`, found from this test executable
//! (`target/<profile>/deps/abi-xxxx`).
//!
//! Test logger: stable Rust cannot define a C-variadic function, so the logger given to the FMU
//! is a plain 6-argument `extern "C"` function. This is sound here because the FMU always calls
//! the logger with the format "%s" and exactly one `const char*` variadic argument, and on x86_64
//! System V a variadic argument of pointer type is passed exactly like a sixth fixed argument
//! (in %r9). The test documents and relies on that ABI assumption (linux64 only).
#![allow(non_snake_case, clippy::missing_safety_doc)]

use fmu::model::Model;
use fmu::models::{CartPendulum, MassSpringDamper, RateGyroscope};
use libloading::Library;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::PathBuf;
use std::ptr::{null, null_mut};
use std::sync::{Mutex, OnceLock};

type Component = *mut c_void;
type State = *mut c_void;

const OK: c_int = 0;
const WARNING: c_int = 1;
const DISCARD: c_int = 2;
const ERROR: c_int = 3;
const FATAL: c_int = 4;
const ME: c_int = 0;
const CS: c_int = 1;
const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED: c_int = 3;

type Logger = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const c_char,
);

#[repr(C)]
struct Callbacks {
    logger: Option<Logger>,
    allocate: *const c_void,
    free: *const c_void,
    step_finished: *const c_void,
    environment: *mut c_void,
}

#[repr(C)]
#[derive(Default, Debug)]
struct EventInfo {
    new_discrete_states_needed: c_int,
    terminate_simulation: c_int,
    nominals_changed: c_int,
    values_changed: c_int,
    next_event_time_defined: c_int,
    next_event_time: f64,
}

/// One message received by the logger.
#[derive(Debug, Clone)]
struct Message {
    instance: String,
    status: c_int,
    category: String,
    text: String,
    /// Must be "%s": the message travels as the one variadic argument.
    format: String,
}

/// Collects the messages of one test (the component environment points at it).
#[derive(Default)]
struct Log(Mutex<Vec<Message>>);

impl Log {
    fn take(&self) -> Vec<Message> {
        let messages = std::mem::take(&mut *self.0.lock().unwrap());
        // Checked here, not in the logger: a panic must not unwind out of an extern "C" fn.
        assert!(messages.iter().all(|m| m.format == "%s"), "{messages:?}");
        messages
    }
    fn any(&self, status: c_int, parts: &[&str]) -> bool {
        assert!(self.0.lock().unwrap().iter().all(|m| m.format == "%s"));
        self.0
            .lock()
            .unwrap()
            .iter()
            .any(|m| m.status == status && parts.iter().all(|p| m.text.contains(p)))
    }
}

unsafe extern "C" fn test_logger(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    argument: *const c_char,
) {
    // SAFETY: the FMU passes valid C strings (instance, category, format "%s", one argument) and
    // `env` is the &Log of the test that instantiated it; see the module comment for the ABI.
    unsafe {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        let log = &*(env as *const Log);
        log.0.lock().unwrap().push(Message {
            instance: text(instance),
            status,
            category: text(category),
            text: text(argument),
            format: text(format),
        });
    }
}

fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| {
        // target/<profile>/deps/abi-xxxx: cargo always writes the cdylib next to this test as
        // deps/libfmu.so, and copies it up to target/<profile>/libfmu.so only when the library
        // itself is built as a root target; the newer of the two is the current one.
        let exe = std::env::current_exe().unwrap();
        let deps: PathBuf = exe.parent().unwrap().to_path_buf();
        let candidates = [
            deps.join("libfmu.so"),
            deps.parent().unwrap().join("libfmu.so"),
        ];
        let path = candidates
            .iter()
            .filter_map(|p| Some((std::fs::metadata(p).ok()?.modified().ok()?, p.clone())))
            .max_by_key(|(m, _)| *m)
            .map(|(_, p)| p)
            .unwrap_or_else(|| panic!("libfmu.so is missing: {candidates:?}"));
        // SAFETY: loading our own library; its initialisers are Rust statics only.
        unsafe { Library::new(&path) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()))
    })
}

/// A function pointer of type `T` named `name` from the library.
fn sym<T: Copy>(name: &str) -> T {
    // SAFETY: each call site names the FMI function with its FMI 2.0 signature.
    unsafe {
        *library()
            .get::<T>(name.as_bytes())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    }
}

macro_rules! fmi {
    ($name:ident ( $($arg:expr),* $(,)? ) as fn($($t:ty),* $(,)?) -> $ret:ty) => {{
        let f: unsafe extern "C" fn($($t),*) -> $ret = sym(stringify!($name));
        // SAFETY: arguments as the FMI 2.0 standard defines them for this function.
        unsafe { f($($arg),*) }
    }};
}

fn vr<M: Model>(name: &str) -> u32 {
    M::INFO
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// An instance plus the log its messages go to.
struct Fmu {
    c: Component,
    log: Box<Log>,
    _callbacks: Box<Callbacks>,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if !self.c.is_null() {
            fmi!(fmi2FreeInstance(self.c) as fn(Component) -> ());
        }
    }
}

fn instantiate_raw(name: &str, kind: c_int, guid: &str, logging_on: bool) -> Fmu {
    let log = Box::new(Log::default());
    let callbacks = Box::new(Callbacks {
        logger: Some(test_logger),
        allocate: null(),
        free: null(),
        step_finished: null(),
        environment: &*log as *const Log as *mut c_void,
    });
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    let c = fmi!(fmi2Instantiate(
        name.as_ptr(),
        kind,
        guid.as_ptr(),
        c"file:///tmp".as_ptr(),
        &*callbacks,
        0,
        logging_on as c_int
    )
        as fn(
            *const c_char,
            c_int,
            *const c_char,
            *const c_char,
            *const Callbacks,
            c_int,
            c_int,
        ) -> Component);
    Fmu {
        c,
        log,
        _callbacks: callbacks,
    }
}

fn instantiate<M: Model>(name: &str, kind: c_int) -> Fmu {
    let f = instantiate_raw(name, kind, fmu::describe::guid::<M>(), true);
    assert!(
        !f.c.is_null(),
        "instantiate {}: {:?}",
        M::INFO.model_identifier,
        f.log.take()
    );
    f
}

impl Fmu {
    fn setup(&self, tolerance: f64, start: f64, stop: Option<f64>) -> c_int {
        fmi!(fmi2SetupExperiment(
            self.c,
            1,
            tolerance,
            start,
            stop.is_some() as c_int,
            stop.unwrap_or(0.0)
        )
            as fn(Component, c_int, f64, f64, c_int, f64) -> c_int)
    }
    fn enter_init(&self) -> c_int {
        fmi!(fmi2EnterInitializationMode(self.c) as fn(Component) -> c_int)
    }
    fn exit_init(&self) -> c_int {
        fmi!(fmi2ExitInitializationMode(self.c) as fn(Component) -> c_int)
    }
    fn init(&self) {
        assert_eq!(self.setup(1e-8, 0.0, None), OK);
        assert_eq!(self.enter_init(), OK);
        assert_eq!(self.exit_init(), OK, "{:?}", self.log.take());
    }
    fn set(&self, vrs: &[u32], values: &[f64]) -> c_int {
        assert_eq!(vrs.len(), values.len());
        fmi!(
            fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
                as fn(Component, *const u32, usize, *const f64) -> c_int
        )
    }
    fn get(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = fmi!(
            fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                as fn(Component, *const u32, usize, *mut f64) -> c_int
        );
        assert_eq!(s, OK, "fmi2GetReal: {:?}", self.log.take());
        out
    }
    fn get_status(&self, vrs: &[u32], out: &mut [f64]) -> c_int {
        fmi!(
            fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                as fn(Component, *const u32, usize, *mut f64) -> c_int
        )
    }
    fn do_step(&self, t: f64, h: f64) -> c_int {
        fmi!(fmi2DoStep(self.c, t, h, 1) as fn(Component, f64, f64, c_int) -> c_int)
    }
    fn terminate(&self) -> c_int {
        fmi!(fmi2Terminate(self.c) as fn(Component) -> c_int)
    }
    fn reset(&self) -> c_int {
        fmi!(fmi2Reset(self.c) as fn(Component) -> c_int)
    }
    fn set_time(&self, t: f64) -> c_int {
        fmi!(fmi2SetTime(self.c, t) as fn(Component, f64) -> c_int)
    }
    fn set_states(&self, x: &[f64]) -> c_int {
        fmi!(fmi2SetContinuousStates(self.c, x.as_ptr(), x.len())
            as fn(Component, *const f64, usize) -> c_int)
    }
    fn get_states(&self, n: usize) -> Vec<f64> {
        let mut x = vec![0.0; n];
        let s = fmi!(fmi2GetContinuousStates(self.c, x.as_mut_ptr(), n)
            as fn(Component, *mut f64, usize) -> c_int);
        assert_eq!(s, OK);
        x
    }
    fn derivatives(&self, n: usize) -> (c_int, Vec<f64>) {
        let mut dx = vec![0.0; n];
        let s = fmi!(fmi2GetDerivatives(self.c, dx.as_mut_ptr(), n)
            as fn(Component, *mut f64, usize) -> c_int);
        (s, dx)
    }
    fn enter_continuous_time_mode(&self) -> c_int {
        fmi!(fmi2EnterContinuousTimeMode(self.c) as fn(Component) -> c_int)
    }
    fn new_discrete_states(&self) -> (c_int, EventInfo) {
        let mut info = EventInfo::default();
        let s = fmi!(
            fmi2NewDiscreteStates(self.c, &mut info) as fn(Component, *mut EventInfo) -> c_int
        );
        (s, info)
    }
    fn real_status(&self, kind: c_int) -> (c_int, f64) {
        let mut x = f64::NAN;
        let s = fmi!(
            fmi2GetRealStatus(self.c, kind, &mut x) as fn(Component, c_int, *mut f64) -> c_int
        );
        (s, x)
    }
    fn boolean_status(&self, kind: c_int) -> (c_int, c_int) {
        let mut x = -1;
        let s =
            fmi!(fmi2GetBooleanStatus(self.c, kind, &mut x)
                as fn(Component, c_int, *mut c_int) -> c_int);
        (s, x)
    }
    fn get_state(&self) -> State {
        let mut s: State = null_mut();
        assert_eq!(
            fmi!(fmi2GetFMUstate(self.c, &mut s) as fn(Component, *mut State) -> c_int),
            OK
        );
        assert!(!s.is_null());
        s
    }
    fn set_state(&self, s: State) -> c_int {
        fmi!(fmi2SetFMUstate(self.c, s) as fn(Component, State) -> c_int)
    }
    fn free_state(&self, mut s: State) {
        assert_eq!(
            fmi!(fmi2FreeFMUstate(self.c, &mut s) as fn(Component, *mut State) -> c_int),
            OK
        );
        assert!(s.is_null());
    }
    fn serialize(&self, s: State) -> Vec<u8> {
        let mut size = 0usize;
        assert_eq!(
            fmi!(fmi2SerializedFMUstateSize(self.c, s, &mut size)
                as fn(Component, State, *mut usize) -> c_int),
            OK
        );
        let mut bytes = vec![0u8; size];
        let st = fmi!(
            fmi2SerializeFMUstate(self.c, s, bytes.as_mut_ptr() as *mut c_char, size)
                as fn(Component, State, *mut c_char, usize) -> c_int
        );
        assert_eq!(st, OK);
        bytes
    }
    fn deserialize(&self, bytes: &[u8]) -> (c_int, State) {
        let mut s: State = null_mut();
        let st = fmi!(fmi2DeSerializeFMUstate(
            self.c,
            bytes.as_ptr() as *const c_char,
            bytes.len(),
            &mut s
        )
            as fn(Component, *const c_char, usize, *mut State) -> c_int);
        (st, s)
    }
    fn directional(&self, unknown: &[u32], known: &[u32], dv: &[f64]) -> Vec<f64> {
        let mut out = vec![f64::NAN; unknown.len()];
        let s = fmi!(fmi2GetDirectionalDerivative(
            self.c,
            unknown.as_ptr(),
            unknown.len(),
            known.as_ptr(),
            known.len(),
            dv.as_ptr(),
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
        assert_eq!(s, OK, "{:?}", self.log.take());
        out
    }
    /// The last message with this status contains all `parts`.
    fn logged(&self, status: c_int, parts: &[&str]) -> bool {
        self.log.any(status, parts)
    }
}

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

/// Linear mass-spring-damper (beta = 0) under a constant force F from rest: the closed form of
/// the underdamped step response.
fn msd_step_response(t: f64, m: f64, k: f64, alpha: f64, force: f64) -> f64 {
    let wn = (k / m).sqrt();
    let zeta = alpha / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    force / k
        * (1.0
            - (-zeta * wn * t).exp()
                * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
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
    assert_eq!(info.terminate_simulation, 0);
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
    let s = fmi!(fmi2GetFMUstate(cs.c, null_mut()) as fn(Component, *mut State) -> c_int);
    assert_eq!(s, ERROR);
    let s = fmi!(fmi2SetFMUstate(cs.c, null_mut()) as fn(Component, State) -> c_int);
    assert_eq!(s, ERROR);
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

#[test]
fn fmu_state_restores_a_trajectory_exactly_and_corrupt_blobs_are_refused() {
    type P = CartPendulum;
    let (f, beta, z) = (vr::<P>("f"), vr::<P>("beta"), vr::<P>("z"));
    let x = instantiate::<P>("state", CS);
    assert_eq!(x.set(&[beta], &[0.3]), OK);
    x.init();
    let run = |t0: f64, n: usize| -> Vec<f64> {
        let mut out = vec![];
        let mut t = t0;
        for i in 0..n {
            assert_eq!(x.set(&[f], &[(i as f64 * 0.3).sin()]), OK);
            assert_eq!(x.do_step(t, 0.02), OK);
            t += 0.02;
            out.extend(x.get(&[z, beta]));
        }
        out
    };
    run(0.0, 25);
    let t1 = (0..25).fold(0.0f64, |t, _| t + 0.02);
    let saved = x.get_state();
    let first = run(t1, 40);
    assert_eq!(x.set_state(saved), OK);
    let second = run(t1, 40);
    assert_eq!(
        first, second,
        "the trajectory after fmi2SetFMUstate differs"
    );
    // Serialized and read back, into another instance of the same model.
    let bytes = x.serialize(saved);
    let y = instantiate::<P>("state-copy", CS);
    let (s, restored) = y.deserialize(&bytes);
    assert_eq!(s, OK, "{:?}", y.log.take());
    assert_eq!(y.set_state(restored), OK);
    let mut t = t1;
    let mut third = vec![];
    for i in 0..40 {
        assert_eq!(y.set(&[f], &[(i as f64 * 0.3).sin()]), OK);
        assert_eq!(y.do_step(t, 0.02), OK);
        t += 0.02;
        third.extend(y.get(&[z, beta]));
    }
    assert_eq!(first, third, "the trajectory after deserialization differs");
    // Corrupt, truncated, foreign blobs.
    let mut corrupt = bytes.clone();
    corrupt[0] ^= 0xff;
    assert_eq!(y.deserialize(&corrupt).0, ERROR);
    assert!(y.logged(ERROR, &["fmi2DeSerializeFMUstate", "magic"]));
    assert_eq!(y.deserialize(&bytes[..bytes.len() - 3]).0, ERROR);
    assert!(y.logged(ERROR, &["truncated"]));
    assert_eq!(y.deserialize(&[]).0, ERROR);
    let other = instantiate::<MassSpringDamper>("other", CS);
    assert_eq!(other.deserialize(&bytes).0, ERROR);
    assert!(other.logged(ERROR, &["CartPendulum"]));
    assert_eq!(other.set_state(saved), ERROR);
    assert!(other.logged(ERROR, &["fmi2SetFMUstate", "CartPendulum"]));
    x.free_state(saved);
    y.free_state(restored);
}

#[test]
fn directional_derivatives_equal_central_finite_differences() {
    type P = CartPendulum;
    let states: Vec<u32> = ["z", "z_dot", "beta", "beta_dot"]
        .iter()
        .map(|n| vr::<P>(n))
        .collect();
    let derivatives: Vec<u32> = ["der(z)", "der(z_dot)", "der(beta)", "der(beta_dot)"]
        .iter()
        .map(|n| vr::<P>(n))
        .collect();
    let (f, e) = (vr::<P>("f"), vr::<P>("E"));
    let me = instantiate::<P>("jac", ME);
    me.init();
    assert_eq!(me.enter_continuous_time_mode(), OK);
    let x0 = [0.2, -0.4, 2.1, 0.7];
    let f0 = 1.3;
    assert_eq!(me.set_states(&x0), OK);
    assert_eq!(me.set(&[f], &[f0]), OK);
    assert_eq!(me.get_states(4), x0);
    let mut unknowns = derivatives.clone();
    unknowns.push(e);
    let mut knowns = states.clone();
    knowns.push(f);
    let eval = |x: &[f64], force: f64| -> Vec<f64> {
        assert_eq!(me.set_states(x), OK);
        assert_eq!(me.set(&[f], &[force]), OK);
        me.get(&unknowns)
    };
    for j in 0..knowns.len() {
        let mut seed = vec![0.0; knowns.len()];
        seed[j] = 1.0;
        assert_eq!(me.set_states(&x0), OK);
        assert_eq!(me.set(&[f], &[f0]), OK);
        let exact = me.directional(&unknowns, &knowns, &seed);
        let h = 1e-5;
        let (mut xp, mut xm, mut fp, mut fm) = (x0.to_vec(), x0.to_vec(), f0, f0);
        if j < 4 {
            xp[j] += h;
            xm[j] -= h;
        } else {
            fp += h;
            fm -= h;
        }
        let (plus, minus) = (eval(&xp, fp), eval(&xm, fm));
        for i in 0..unknowns.len() {
            let fd = (plus[i] - minus[i]) / (2.0 * h);
            let tol = 1e-6 * fd.abs().max(1.0);
            assert!(
                (exact[i] - fd).abs() <= tol,
                "d unknown {i} / d known {j}: {} vs {fd}",
                exact[i]
            );
        }
    }
    // A combined direction is the same linear combination of the columns.
    assert_eq!(me.set_states(&x0), OK);
    assert_eq!(me.set(&[f], &[f0]), OK);
    let combo = me.directional(&unknowns, &knowns, &[1.0, 0.0, -2.0, 0.0, 0.5]);
    let c0 = me.directional(&unknowns, &knowns, &[1.0, 0.0, 0.0, 0.0, 0.0]);
    let c2 = me.directional(&unknowns, &knowns, &[0.0, 0.0, 1.0, 0.0, 0.0]);
    let c4 = me.directional(&unknowns, &knowns, &[0.0, 0.0, 0.0, 0.0, 1.0]);
    for i in 0..unknowns.len() {
        let lin = c0[i] - 2.0 * c2[i] + 0.5 * c4[i];
        assert!((combo[i] - lin).abs() <= 1e-12 * lin.abs().max(1.0));
    }
}

#[test]
fn leaving_the_validity_region_ends_the_step_at_the_crossing() {
    type Msd = MassSpringDamper;
    let (f, z, beta, m, k, alpha, z_max) = (
        vr::<Msd>("f"),
        vr::<Msd>("z"),
        vr::<Msd>("beta"),
        vr::<Msd>("M"),
        vr::<Msd>("k"),
        vr::<Msd>("alpha"),
        vr::<Msd>("z_max"),
    );
    let cs = instantiate::<Msd>("leave", CS);
    let force = 15.0; // F/k = 1.5 m > z_max = 1 m
    assert_eq!(cs.set(&[f, beta], &[force, 0.0]), OK);
    cs.init();
    let p = cs.get(&[m, k, alpha, z_max]);
    // The crossing time of the closed form, by bisection.
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(msd_step_response(hi, p[0], p[1], p[2], force) > p[3]);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if msd_step_response(mid, p[0], p[1], p[2], force) > p[3] {
            hi = mid
        } else {
            lo = mid
        }
    }
    let mut t = 0.0;
    let mut status = OK;
    for _ in 0..100 {
        status = cs.do_step(t, 0.1);
        if status != OK {
            break;
        }
        t += 0.1;
    }
    assert_eq!(status, DISCARD, "{:?}", cs.log.take());
    let (s, t_last) = cs.real_status(LAST_SUCCESSFUL_TIME);
    assert_eq!(s, OK);
    assert!(
        (t_last - hi).abs() < 1e-7,
        "stopped at {t_last}, closed-form crossing at {hi}"
    );
    assert_eq!(cs.boolean_status(TERMINATED), (OK, 1));
    let z_now = cs.get(&[z])[0];
    assert!((z_now - p[3]).abs() < 1e-7, "z = {z_now} at the stop");
    assert!(
        cs.logged(DISCARD, &["validity", "z_max"]),
        "{:?}",
        cs.log.take()
    );
    // After the discard, stepping on is refused; terminating is allowed.
    assert_eq!(cs.do_step(t_last, 0.1), ERROR);
    assert_eq!(cs.terminate(), OK);

    // ModelExchange: fmi2NewDiscreteStates asks to terminate once the region is left.
    let me = instantiate::<Msd>("leave-me", ME);
    me.init();
    assert_eq!(me.new_discrete_states().1.terminate_simulation, 0);
    assert_eq!(me.enter_continuous_time_mode(), OK);
    assert_eq!(me.set_states(&[1.2, 0.0]), OK);
    let mut enter = 0;
    let mut term = 0;
    let s = fmi!(fmi2CompletedIntegratorStep(me.c, 1, &mut enter, &mut term)
        as fn(Component, c_int, *mut c_int, *mut c_int) -> c_int);
    assert_eq!((s, enter), (OK, 1));
    assert_eq!(fmi!(fmi2EnterEventMode(me.c) as fn(Component) -> c_int), OK);
    let (s, info) = me.new_discrete_states();
    assert_eq!((s, info.terminate_simulation), (OK, 1));
    assert!(
        me.logged(WARNING, &["fmi2NewDiscreteStates", "z = 1.2"]),
        "{:?}",
        me.log.take()
    );
}

#[test]
fn stop_time_and_step_size_are_checked() {
    type Msd = MassSpringDamper;
    let cs = instantiate::<Msd>("stop", CS);
    assert_eq!(cs.setup(1e-6, 0.0, Some(1.0)), OK);
    assert_eq!(cs.enter_init(), OK);
    assert_eq!(cs.exit_init(), OK);
    assert_eq!(cs.do_step(0.0, -0.1), ERROR);
    assert_eq!(cs.do_step(0.0, 0.0), ERROR);
    assert_eq!(cs.do_step(0.0, 0.6), OK);
    assert_eq!(cs.do_step(0.6, 0.5), ERROR);
    assert!(cs.logged(ERROR, &["stop time"]));
    assert_eq!(cs.do_step(0.6, 0.4), OK);
    assert_eq!(cs.real_status(LAST_SUCCESSFUL_TIME), (OK, 0.6 + 0.4));
    let bad = instantiate::<Msd>("bad-setup", CS);
    assert_eq!(bad.setup(-1.0, 0.0, None), ERROR);
    assert_eq!(bad.setup(1e-6, 2.0, Some(1.0)), ERROR);
}

#[test]
fn the_logger_receives_messages_and_debug_logging_is_honoured() {
    type Msd = MassSpringDamper;
    // A '%' in the instance name and in messages is passed through literally.
    let x = instantiate::<Msd>("100%s%n", CS);
    assert_eq!(x.do_step(0.0, 0.1), ERROR);
    let messages = x.log.take();
    assert!(!messages.is_empty());
    assert!(
        messages
            .iter()
            .all(|m| m.instance == "100%s%n" && m.text.starts_with("[100%s%n]"))
    );
    assert!(messages.iter().any(|m| m.category == "logStatusError"));
    // With debug logging off, informational messages stop; errors still arrive.
    let off = fmi!(fmi2SetDebugLogging(x.c, 0, 0, null())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(off, OK);
    x.init();
    assert_eq!(x.log.take().iter().filter(|m| m.status == OK).count(), 0);
    assert_eq!(x.do_step(5.0, 0.1), ERROR);
    assert!(x.logged(ERROR, &["fmi2DoStep"]));
    // Unknown category names are refused.
    let cats = [c"logNonsense".as_ptr()];
    let s = fmi!(fmi2SetDebugLogging(x.c, 1, 1, cats.as_ptr())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(s, ERROR);
    assert!(x.logged(ERROR, &["logNonsense"]));
    let cats = [c"logEvents".as_ptr(), c"logStatusWarning".as_ptr()];
    let s = fmi!(fmi2SetDebugLogging(x.c, 1, 2, cats.as_ptr())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(s, OK);
    let _ = FATAL;
}

#[test]
fn a_validity_warning_is_logged_once_per_excursion() {
    type G = RateGyroscope;
    let (omega, theta) = (vr::<G>("omega"), vr::<G>("theta"));
    let cs = instantiate::<G>("gyro-warn", CS);
    cs.init();
    let mut t = 0.0;
    let mut max_theta: f64 = 0.0;
    let mut stepping = |rate: f64, n: usize, t: &mut f64| {
        assert_eq!(cs.set(&[omega], &[rate]), OK);
        for _ in 0..n {
            assert_eq!(cs.do_step(*t, 0.01), OK);
            *t += 0.01;
            max_theta = max_theta.max(cs.get(&[theta])[0].abs());
        }
    };
    let warnings = |log: &Log| {
        log.take()
            .iter()
            .filter(|m| m.status == WARNING && m.text.contains("small-angle"))
            .count()
    };
    // theta_ss = I_R Omega omega / k = 0.1 omega (Eq. 2.17): omega = 3 rad/s leaves |theta| <= 0.1.
    stepping(3.0, 300, &mut t);
    assert_eq!(warnings(&cs.log), 1, "one warning for one excursion");
    stepping(0.0, 300, &mut t); // back inside
    stepping(3.0, 300, &mut t); // out again
    assert_eq!(warnings(&cs.log), 1, "a second excursion warns again, once");
    assert!(max_theta > 0.1);
}

#[test]
fn model_exchange_derivatives_indicators_and_nominals() {
    type Msd = MassSpringDamper;
    let me = instantiate::<Msd>("me-values", ME);
    let (f, a) = (vr::<Msd>("f"), vr::<Msd>("a"));
    assert_eq!(me.set(&[f], &[2.0]), OK);
    me.init();
    let mut nominals = [0.0; 2];
    let s = fmi!(
        fmi2GetNominalsOfContinuousStates(me.c, nominals.as_mut_ptr(), 2)
            as fn(Component, *mut f64, usize) -> c_int
    );
    assert_eq!((s, nominals), (OK, [1.0, 1.0]));
    assert_eq!(me.enter_continuous_time_mode(), OK);
    assert_eq!(me.set_time(0.5), OK);
    let (z, v) = (0.3, -0.7);
    assert_eq!(me.set_states(&[z, v]), OK);
    // Eq. 2.6 with the defaults M = 1, k = 10, alpha = 0.5, beta = 0.1.
    let expected = (2.0 - 10.0 * z - 0.5 * v - 0.1 * v * v * v) / 1.0;
    let (s, dx) = me.derivatives(2);
    assert_eq!(s, OK);
    assert_eq!(dx[0], v);
    assert!((dx[1] - expected).abs() < 1e-14, "{} vs {expected}", dx[1]);
    // Outputs are recomputed after a set: the acceleration follows the new input at once.
    assert_eq!(me.set(&[f], &[-1.0]), OK);
    assert!((me.get(&[a])[0] - (expected - 3.0)).abs() < 1e-14);
    // Event indicators z - z_min and z_max - z.
    let mut zi = [0.0; 2];
    let get_z = |zi: &mut [f64; 2]| {
        fmi!(fmi2GetEventIndicators(me.c, zi.as_mut_ptr(), 2)
            as fn(Component, *mut f64, usize) -> c_int)
    };
    assert_eq!(get_z(&mut zi), OK);
    assert_eq!(zi, [z + 1.0, 1.0 - z]);
    assert_eq!(me.set_states(&[1.25, 0.0]), OK);
    assert_eq!(get_z(&mut zi), OK);
    assert!(zi[1] < 0.0);
    // Wrong array lengths are refused.
    let mut short = [0.0; 1];
    let s = fmi!(fmi2GetEventIndicators(me.c, short.as_mut_ptr(), 1)
        as fn(Component, *mut f64, usize) -> c_int);
    assert_eq!(s, ERROR);
    assert!(me.logged(ERROR, &["fmi2GetEventIndicators", "ni = 1"]));
}
