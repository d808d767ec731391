//! Helpers of the tests that call `libfmu.so` through raw FFI as an FMI master would: the
//! library found beside the test executable, a test logger, instances with their logs, and
//! short wrappers of the fmi2* calls.
//!
//! Test logger: stable Rust cannot define a C-variadic function, so the logger given to the FMU
//! is a plain 6-argument `extern "C"` function. This is sound here because the FMU always calls
//! the logger with the format "%s" and exactly one `const char*` variadic argument, and on x86_64
//! System V a variadic argument of pointer type is passed exactly like a sixth fixed argument
//! (in %r9). The tests document and rely on that ABI assumption (linux64 only).
#![allow(non_snake_case, clippy::missing_safety_doc, dead_code, unused_imports)]

pub use fmu::abi::{Status, types};
pub use fmu::model::Model;
pub use fmu::models::{CartPendulum, MassSpringDamper, RateGyroscope};
pub use libloading::Library;
pub use std::ffi::{CStr, CString, c_char, c_int, c_void};
pub use std::path::PathBuf;
pub use std::ptr::{null, null_mut};
pub use std::sync::{Mutex, OnceLock};

pub type Component = *mut c_void;
pub type State = *mut c_void;

// The C values, from the one declaration of the FMI 2.0 types (fmi2-sys).
pub const OK: c_int = Status::Ok as c_int;
pub const WARNING: c_int = Status::Warning as c_int;
pub const DISCARD: c_int = Status::Discard as c_int;
pub const ERROR: c_int = Status::Error as c_int;
pub const FATAL: c_int = Status::Fatal as c_int;
pub const ME: c_int = types::fmi2ModelExchange;
pub const CS: c_int = types::fmi2CoSimulation;
pub const LAST_SUCCESSFUL_TIME: c_int = types::fmi2LastSuccessfulTime;
pub const TERMINATED: c_int = types::fmi2Terminated;

pub type Logger = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const c_char,
);

#[repr(C)]
pub struct Callbacks {
    pub logger: Option<Logger>,
    pub allocate: *const c_void,
    pub free: *const c_void,
    pub step_finished: *const c_void,
    pub environment: *mut c_void,
}

pub type EventInfo = types::fmi2EventInfo;

/// One message received by the logger.
#[derive(Debug, Clone)]
pub struct Message {
    pub instance: String,
    pub status: c_int,
    pub category: String,
    pub text: String,
    /// Must be "%s": the message travels as the one variadic argument.
    pub format: String,
}

/// Collects the messages of one test (the component environment points at it).
#[derive(Default)]
pub struct Log(pub Mutex<Vec<Message>>);

impl Log {
    pub fn take(&self) -> Vec<Message> {
        let messages = std::mem::take(&mut *self.0.lock().unwrap());
        // Checked here, not in the logger: a panic must not unwind out of an extern "C" fn.
        assert!(messages.iter().all(|m| m.format == "%s"), "{messages:?}");
        messages
    }
    pub fn any(&self, status: c_int, parts: &[&str]) -> bool {
        assert!(self.0.lock().unwrap().iter().all(|m| m.format == "%s"));
        self.0
            .lock()
            .unwrap()
            .iter()
            .any(|m| m.status == status && parts.iter().all(|p| m.text.contains(p)))
    }
}

pub unsafe extern "C" fn test_logger(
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

pub fn library() -> &'static Library {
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
pub fn sym<T: Copy>(name: &str) -> T {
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
pub(crate) use fmi;

pub fn vr<M: Model>(name: &str) -> u32 {
    M::INFO
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// An instance plus the log its messages go to.
pub struct Fmu {
    pub c: Component,
    pub log: Box<Log>,
    pub _callbacks: Box<Callbacks>,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if !self.c.is_null() {
            fmi!(fmi2FreeInstance(self.c) as fn(Component) -> ());
        }
    }
}

pub fn instantiate_raw(name: &str, kind: c_int, guid: &str, logging_on: bool) -> Fmu {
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

pub fn instantiate<M: Model>(name: &str, kind: c_int) -> Fmu {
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
    pub fn setup(&self, tolerance: f64, start: f64, stop: Option<f64>) -> c_int {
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
    pub fn enter_init(&self) -> c_int {
        fmi!(fmi2EnterInitializationMode(self.c) as fn(Component) -> c_int)
    }
    pub fn exit_init(&self) -> c_int {
        fmi!(fmi2ExitInitializationMode(self.c) as fn(Component) -> c_int)
    }
    pub fn init(&self) {
        assert_eq!(self.setup(1e-8, 0.0, None), OK);
        assert_eq!(self.enter_init(), OK);
        assert_eq!(self.exit_init(), OK, "{:?}", self.log.take());
    }
    pub fn set(&self, vrs: &[u32], values: &[f64]) -> c_int {
        assert_eq!(vrs.len(), values.len());
        fmi!(
            fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
                as fn(Component, *const u32, usize, *const f64) -> c_int
        )
    }
    pub fn get(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = fmi!(
            fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                as fn(Component, *const u32, usize, *mut f64) -> c_int
        );
        assert_eq!(s, OK, "fmi2GetReal: {:?}", self.log.take());
        out
    }
    pub fn get_status(&self, vrs: &[u32], out: &mut [f64]) -> c_int {
        fmi!(
            fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                as fn(Component, *const u32, usize, *mut f64) -> c_int
        )
    }
    pub fn do_step(&self, t: f64, h: f64) -> c_int {
        fmi!(fmi2DoStep(self.c, t, h, 1) as fn(Component, f64, f64, c_int) -> c_int)
    }
    pub fn terminate(&self) -> c_int {
        fmi!(fmi2Terminate(self.c) as fn(Component) -> c_int)
    }
    pub fn reset(&self) -> c_int {
        fmi!(fmi2Reset(self.c) as fn(Component) -> c_int)
    }
    pub fn set_time(&self, t: f64) -> c_int {
        fmi!(fmi2SetTime(self.c, t) as fn(Component, f64) -> c_int)
    }
    pub fn set_states(&self, x: &[f64]) -> c_int {
        fmi!(fmi2SetContinuousStates(self.c, x.as_ptr(), x.len())
            as fn(Component, *const f64, usize) -> c_int)
    }
    pub fn get_states(&self, n: usize) -> Vec<f64> {
        let mut x = vec![0.0; n];
        let s = fmi!(fmi2GetContinuousStates(self.c, x.as_mut_ptr(), n)
            as fn(Component, *mut f64, usize) -> c_int);
        assert_eq!(s, OK);
        x
    }
    pub fn derivatives(&self, n: usize) -> (c_int, Vec<f64>) {
        let mut dx = vec![0.0; n];
        let s = fmi!(fmi2GetDerivatives(self.c, dx.as_mut_ptr(), n)
            as fn(Component, *mut f64, usize) -> c_int);
        (s, dx)
    }
    pub fn enter_continuous_time_mode(&self) -> c_int {
        fmi!(fmi2EnterContinuousTimeMode(self.c) as fn(Component) -> c_int)
    }
    pub fn new_discrete_states(&self) -> (c_int, EventInfo) {
        let mut info = EventInfo::default();
        let s = fmi!(
            fmi2NewDiscreteStates(self.c, &mut info) as fn(Component, *mut EventInfo) -> c_int
        );
        (s, info)
    }
    pub fn real_status(&self, kind: c_int) -> (c_int, f64) {
        let mut x = f64::NAN;
        let s = fmi!(
            fmi2GetRealStatus(self.c, kind, &mut x) as fn(Component, c_int, *mut f64) -> c_int
        );
        (s, x)
    }
    pub fn boolean_status(&self, kind: c_int) -> (c_int, c_int) {
        let mut x = -1;
        let s =
            fmi!(fmi2GetBooleanStatus(self.c, kind, &mut x)
                as fn(Component, c_int, *mut c_int) -> c_int);
        (s, x)
    }
    pub fn get_state(&self) -> State {
        let mut s: State = null_mut();
        assert_eq!(
            fmi!(fmi2GetFMUstate(self.c, &mut s) as fn(Component, *mut State) -> c_int),
            OK
        );
        assert!(!s.is_null());
        s
    }
    pub fn set_state(&self, s: State) -> c_int {
        fmi!(fmi2SetFMUstate(self.c, s) as fn(Component, State) -> c_int)
    }
    pub fn free_state(&self, mut s: State) {
        assert_eq!(
            fmi!(fmi2FreeFMUstate(self.c, &mut s) as fn(Component, *mut State) -> c_int),
            OK
        );
        assert!(s.is_null());
    }
    pub fn serialize(&self, s: State) -> Vec<u8> {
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
    pub fn deserialize(&self, bytes: &[u8]) -> (c_int, State) {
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
    pub fn directional(&self, unknown: &[u32], known: &[u32], dv: &[f64]) -> Vec<f64> {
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
    pub fn logged(&self, status: c_int, parts: &[&str]) -> bool {
        self.log.any(status, parts)
    }
}

/// Linear mass-spring-damper (beta = 0) under a constant force F from rest: the closed form of
/// the underdamped step response.
pub fn msd_step_response(t: f64, m: f64, k: f64, alpha: f64, force: f64) -> f64 {
    let wn = (k / m).sqrt();
    let zeta = alpha / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    force / k
        * (1.0
            - (-zeta * wn * t).exp()
                * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
}
