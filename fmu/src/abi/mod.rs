//! The FMI 2.0 C interface: every `fmi2*` function of ModelExchange and CoSimulation, exported
//! with its exact C name and signature (FMI 2.0 sections 2.1, 3.2, 4.2).
//!
//! Each function (1) turns the `fmi2Component` back into its instance (NULL gives fmi2Error),
//! (2) checks the state machine ([`state`]: a call in the wrong state is fmi2Error with a
//! message naming function and state), (3) checks the pointer arguments (NULL with a non-zero
//! length is fmi2Error), then (4) calls the safe [`instance::Component`] method. The whole body
//! runs under `catch_unwind`: a panic becomes fmi2Fatal with a logged message and the instance
//! enters the Fatal state (only fmi2FreeInstance is allowed after it). Nothing unwinds into C.
//!
//! Refused calls (wrong state, NULL arguments, unknown value references, values refused by
//! fmi2SetReal or by the parameter check) change nothing and leave the instance in its state,
//! so the environment can correct the call. A failed computation (integrator failure) moves the
//! instance to the Error state.
#![allow(non_snake_case, non_upper_case_globals)]

pub mod component;
pub mod instance;
pub mod logger;
pub mod snapshot;
pub mod state;
/// The C types, declared once for the exporter and the importer.
pub use fmi2_sys as types;

use instance::{Common, Component};
use logger::{Category, Logger};
use snapshot::Snapshot;
use state::{Function, Interface, State};
use std::ffi::{CStr, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use types::*;

pub use fmi2_sys::Status;

/// What an `fmi2Component` points at.
struct Handle {
    magic: u64,
    component: Box<dyn Component>,
}

/// What an `fmi2FMUstate` points at.
struct StateBox {
    magic: u64,
    snapshot: Snapshot,
}

const HANDLE_MAGIC: u64 = 0x4649_4d32_494e_5354; // "FIM2INST"
const STATE_MAGIC: u64 = 0x4649_4d32_5354_4154; // "FIM2STAT"

/// The instance behind `c`, if `c` is one of ours.
///
/// # Safety
/// `c` must be NULL or a pointer returned by [`fmi2Instantiate`] and not yet freed (the FMI
/// contract); the returned reference must not outlive the call that received `c`.
unsafe fn handle<'a>(c: fmi2Component) -> Option<&'a mut Handle> {
    if c.is_null() {
        return None;
    }
    // SAFETY: per the contract above, a non-NULL `c` came from Box::into_raw(Box<Handle>) in
    // fmi2Instantiate and the environment does not call into the same instance concurrently
    // (FMI 2.0 section 2.1.4), so this is the only live reference.
    let h = unsafe { &mut *(c as *mut Handle) };
    (h.magic == HANDLE_MAGIC).then_some(h)
}

/// A slice from a C array argument; `None` if the pointer is NULL while `n > 0`.
///
/// # Safety
/// A non-NULL `ptr` must point at `n` valid elements for the duration of the call.
unsafe fn in_slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-NULL and, per the FMI contract, pointing at `n` elements.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// A mutable slice from a C output array argument; `None` if NULL while `n > 0`.
///
/// # Safety
/// A non-NULL `ptr` must point at `n` writable elements for the duration of the call, not
/// aliased by any other argument.
unsafe fn out_slice<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-NULL and, per the FMI contract, pointing at `n` writable elements.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

/// Runs `body` on the instance behind `c` after the state-machine check, under catch_unwind.
fn call(
    c: fmi2Component,
    function: &Function,
    body: impl FnOnce(&mut dyn Component) -> Status,
) -> Status {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` is what the environment received from fmi2Instantiate (FMI contract).
        let Some(h) = (unsafe { handle(c) }) else {
            return Status::Error; // NULL or foreign component: there is no logger to tell
        };
        let component = h.component.as_mut();
        let common = component.common();
        if let Err(message) = function.check(common.interface, common.state) {
            return common.error(function.name, &message);
        }
        body(component)
    }));
    match result {
        Ok(status) => status,
        Err(payload) => {
            let text = panic_text(payload.as_ref());
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: as above; the reference taken inside the closure has ended.
                if let Some(h) = unsafe { handle(c) } {
                    let common = h.component.common_mut();
                    common.state = State::Fatal;
                    common.log(
                        Status::Fatal,
                        function.name,
                        &format!("internal error (panic): {text}"),
                    );
                }
            }));
            Status::Fatal
        }
    }
}

/// Early return with fmi2Error when a pointer argument is NULL (with a non-zero length).
macro_rules! arg {
    ($comp:expr, $fname:expr, $name:literal, $opt:expr, $n:expr) => {
        match $opt {
            Some(s) => s,
            None => {
                return $comp.common().error(
                    $fname,
                    &format!("argument {} is NULL (length {})", $name, $n),
                )
            }
        }
    };
}

/// A C array argument `$ptr` of length `$n` as a slice, or an early fmi2Error naming `$name`
/// when it is NULL with `$n > 0`. The one place the pointer-to-slice argument is made.
macro_rules! in_arg {
    ($comp:expr, $fname:expr, $name:literal, $ptr:expr, $n:expr) => {{
        // SAFETY: the FMI contract (section 2.1): a pointer argument is NULL or points at `$n`
        // elements valid for this call; NULL with `$n > 0` is refused by `arg!` right below.
        let slice = unsafe { in_slice($ptr, $n) };
        arg!($comp, $fname, $name, slice, $n)
    }};
}

/// [`in_arg!`] for an output array: a mutable slice.
macro_rules! out_arg {
    ($comp:expr, $fname:expr, $name:literal, $ptr:expr, $n:expr) => {{
        // SAFETY: the FMI contract (section 2.1): an output argument is NULL or points at `$n`
        // writable elements valid for this call, aliased by no other argument; NULL with
        // `$n > 0` is refused by `arg!` right below.
        let slice = unsafe { out_slice($ptr, $n) };
        arg!($comp, $fname, $name, slice, $n)
    }};
}

/// A C string argument, `None` if NULL.
///
/// # Safety
/// A non-NULL `s` must be a NUL-terminated string valid for the call.
unsafe fn c_str<'a>(s: fmi2String) -> Option<&'a str> {
    if s.is_null() {
        return None;
    }
    // SAFETY: non-NULL and NUL-terminated per the FMI contract.
    Some(
        unsafe { CStr::from_ptr(s) }
            .to_str()
            .unwrap_or("<not UTF-8>"),
    )
}

// ---------------------------------------------------------------------------------------------
// Common functions (section 2.1)

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> fmi2String {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> fmi2String {
    c"2.0".as_ptr()
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> c_int {
    let f = &state::SET_DEBUG_LOGGING;
    call(c, f, |comp| {
        let list = in_arg!(comp, f.name, "categories", categories, nCategories);
        let mut names = Vec::with_capacity(list.len());
        for (i, &p) in list.iter().enumerate() {
            // SAFETY: each entry is NULL or a NUL-terminated string (FMI contract).
            match unsafe { c_str(p) } {
                Some(s) => names.push(s),
                None => {
                    return comp
                        .common()
                        .error(f.name, &format!("categories[{i}] is NULL"));
                }
            }
        }
        match comp
            .common_mut()
            .logger
            .set_debug_logging(loggingOn != fmi2False, &names)
        {
            Ok(()) => Status::Ok,
            Err(e) => comp.common().error(f.name, &e),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: c_int,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(AssertUnwindSafe(|| {
        const FN: &str = "fmi2Instantiate";
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL, and per the FMI contract a valid fmi2CallbackFunctions.
        let functions = unsafe { &*functions };
        // SAFETY: NULL or a NUL-terminated string (FMI contract).
        let name = unsafe { c_str(instanceName) }.unwrap_or("");
        let logger = Logger::new(
            functions.logger,
            functions.componentEnvironment,
            if name.is_empty() { "?" } else { name },
            loggingOn != fmi2False,
        );
        let fail = |message: String| {
            logger.log(
                Status::Error,
                Category::StatusError,
                &format!("{FN}: {message}"),
            );
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return fail("instanceName is NULL or empty".into());
        }
        let interface = match fmuType {
            fmi2ModelExchange => Interface::ModelExchange,
            fmi2CoSimulation => Interface::CoSimulation,
            other => {
                return fail(format!(
                    "fmuType = {other} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"
                ));
            }
        };
        // SAFETY: NULL or a NUL-terminated string (FMI contract).
        let Some(guid) = (unsafe { c_str(fmuGUID) }) else {
            return fail("fmuGUID is NULL".into());
        };
        // Section 2.1.5: the GUID must match the one of the modelDescription.xml.
        let entry = match crate::describe::find_by_guid(guid) {
            Ok(entry) => entry,
            Err(e) => return fail(e),
        };
        let common = Common {
            interface,
            state: State::Instantiated,
            logger,
        };
        let component = (entry.instantiate)(common, entry.guid);
        component.common().log(
            Status::Ok,
            FN,
            &format!(
                "{} instantiated for {}",
                component.model_identifier(),
                interface.name()
            ),
        );
        let h = Box::new(Handle {
            magic: HANDLE_MAGIC,
            component,
        });
        Box::into_raw(h) as fmi2Component
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` must be NULL or an instance from fmi2Instantiate, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let mut allowed = false;
    call(c, &state::FREE_INSTANCE, |_| {
        allowed = true;
        Status::Ok
    });
    if allowed {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: `c` came from Box::into_raw in fmi2Instantiate (checked by `call`, which
            // found our magic); the environment does not use it after this call.
            let mut h = unsafe { Box::from_raw(c as *mut Handle) };
            h.magic = 0;
            drop(h);
        }));
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> c_int {
    call(c, &state::SETUP_EXPERIMENT, |comp| {
        comp.setup_experiment(
            (toleranceDefined != fmi2False).then_some(tolerance),
            startTime,
            (stopTimeDefined != fmi2False).then_some(stopTime),
        )
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> c_int {
    call(c, &state::ENTER_INITIALIZATION_MODE, |comp| {
        comp.enter_initialization_mode()
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> c_int {
    call(c, &state::EXIT_INITIALIZATION_MODE, |comp| {
        comp.exit_initialization_mode()
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: fmi2Component) -> c_int {
    call(c, &state::TERMINATE, |comp| comp.terminate()) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: fmi2Component) -> c_int {
    call(c, &state::RESET, |comp| comp.reset()) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_REAL;
    call(c, f, |comp| {
        let vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let value = out_arg!(comp, f.name, "value", value, nvr);
        comp.get_real(vr, value)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> c_int {
    let f = &state::SET_REAL;
    call(c, f, |comp| {
        let vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let value = in_arg!(comp, f.name, "value", value, nvr);
        comp.set_real(vr, value)
    }) as c_int
}

/// Get/Set of Integer, Boolean, String: our models declare none, so any value reference is
/// unknown; the pointers are still checked.
fn no_variables<T>(
    c: fmi2Component,
    f: &Function,
    type_name: &str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
) -> Status {
    call(c, f, |comp| {
        let vr = in_arg!(comp, f.name, "vr", vr, nvr);
        if nvr > 0 && value.is_null() {
            return comp
                .common()
                .error(f.name, &format!("argument value is NULL (length {nvr})"));
        }
        comp.no_variables_of_type(f.name, type_name, vr)
    })
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> c_int {
    no_variables(
        c,
        &state::GET_INTEGER,
        "Integer",
        vr,
        nvr,
        value as *const fmi2Integer,
    ) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> c_int {
    no_variables(c, &state::SET_INTEGER, "Integer", vr, nvr, value) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> c_int {
    no_variables(
        c,
        &state::GET_BOOLEAN,
        "Boolean",
        vr,
        nvr,
        value as *const fmi2Boolean,
    ) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> c_int {
    no_variables(c, &state::SET_BOOLEAN, "Boolean", vr, nvr, value) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> c_int {
    no_variables(
        c,
        &state::GET_STRING,
        "String",
        vr,
        nvr,
        value as *const fmi2String,
    ) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> c_int {
    no_variables(c, &state::SET_STRING, "String", vr, nvr, value) as c_int
}

// ---------------------------------------------------------------------------------------------
// FMU state (section 2.1.8)

/// The snapshot behind an `fmi2FMUstate`, if it is one of ours.
///
/// # Safety
/// `s` must be NULL or a pointer created by fmi2GetFMUstate / fmi2DeSerializeFMUstate and not
/// yet freed.
unsafe fn state_box<'a>(s: fmi2FMUstate) -> Option<&'a mut StateBox> {
    if s.is_null() {
        return None;
    }
    // SAFETY: per the contract above it came from Box::into_raw(Box<StateBox>).
    let b = unsafe { &mut *(s as *mut StateBox) };
    (b.magic == STATE_MAGIC).then_some(b)
}

/// Stores `snapshot` in `*out`, reusing the state already there (section 2.1.8).
///
/// # Safety
/// `out` must be non-NULL and valid for reads and writes; `*out` NULL or one of our states.
unsafe fn store_state(out: *mut fmi2FMUstate, snapshot: Snapshot) -> Result<(), &'static str> {
    // SAFETY: `out` is non-NULL and valid (caller).
    let current = unsafe { *out };
    if current.is_null() {
        let b = Box::new(StateBox {
            magic: STATE_MAGIC,
            snapshot,
        });
        // SAFETY: as above.
        unsafe { *out = Box::into_raw(b) as fmi2FMUstate };
        return Ok(());
    }
    // SAFETY: `*out` is non-NULL and, per the FMI contract, a state of this FMU.
    match unsafe { state_box(current) } {
        Some(b) => {
            b.snapshot = snapshot;
            Ok(())
        }
        None => Err("*FMUstate is neither NULL nor an FMU state of this FMU"),
    }
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> c_int {
    let f = &state::GET_FMU_STATE;
    call(c, f, |comp| {
        if FMUstate.is_null() {
            return comp.common().error(f.name, "argument FMUstate is NULL");
        }
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        match unsafe { store_state(FMUstate, comp.snapshot()) } {
            Ok(()) => Status::Ok,
            Err(e) => comp.common().error(f.name, e),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> c_int {
    let f = &state::SET_FMU_STATE;
    call(c, f, |comp| {
        // SAFETY: NULL or a state from fmi2GetFMUstate / fmi2DeSerializeFMUstate (FMI contract).
        match unsafe { state_box(FMUstate) } {
            Some(b) => comp.restore(&b.snapshot),
            None => comp
                .common()
                .error(f.name, "FMUstate is NULL or not an FMU state of this FMU"),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> c_int {
    let f = &state::FREE_FMU_STATE;
    call(c, f, |comp| {
        if FMUstate.is_null() {
            return comp.common().error(f.name, "argument FMUstate is NULL");
        }
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        let s = unsafe { *FMUstate };
        if s.is_null() {
            return Status::Ok; // nothing to free
        }
        // SAFETY: a state of ours or foreign (then refused by the magic check).
        let Some(b) = (unsafe { state_box(s) }) else {
            return comp
                .common()
                .error(f.name, "*FMUstate is not an FMU state of this FMU");
        };
        b.magic = 0;
        // SAFETY: `s` came from Box::into_raw(Box<StateBox>) (magic checked) and is freed once:
        // the environment's pointer is set to NULL right after.
        drop(unsafe { Box::from_raw(s as *mut StateBox) });
        // SAFETY: FMUstate is valid for writes (FMI contract).
        unsafe { *FMUstate = std::ptr::null_mut() };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> c_int {
    let f = &state::SERIALIZED_FMU_STATE_SIZE;
    call(c, f, |comp| {
        // SAFETY: NULL or a state of this FMU (FMI contract).
        let Some(b) = (unsafe { state_box(FMUstate) }) else {
            return comp
                .common()
                .error(f.name, "FMUstate is NULL or not an FMU state of this FMU");
        };
        if size.is_null() {
            return comp.common().error(f.name, "argument size is NULL");
        }
        let n = comp.serialize(&b.snapshot).len();
        // SAFETY: non-NULL, valid for writes (FMI contract).
        unsafe { *size = n };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> c_int {
    let f = &state::SERIALIZE_FMU_STATE;
    call(c, f, |comp| {
        // SAFETY: NULL or a state of this FMU (FMI contract).
        let Some(b) = (unsafe { state_box(FMUstate) }) else {
            return comp
                .common()
                .error(f.name, "FMUstate is NULL or not an FMU state of this FMU");
        };
        let bytes = comp.serialize(&b.snapshot);
        if size < bytes.len() {
            return comp.common().error(
                f.name,
                &format!(
                    "size = {size} is smaller than fmi2SerializedFMUstateSize = {}",
                    bytes.len()
                ),
            );
        }
        let out = out_arg!(
            comp,
            f.name,
            "serializedState",
            serializedState as *mut u8,
            size
        );
        out[..bytes.len()].copy_from_slice(&bytes);
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> c_int {
    let f = &state::DESERIALIZE_FMU_STATE;
    call(c, f, |comp| {
        let bytes = in_arg!(
            comp,
            f.name,
            "serializedState",
            serializedState as *const u8,
            size
        );
        if FMUstate.is_null() {
            return comp.common().error(f.name, "argument FMUstate is NULL");
        }
        let snapshot = match comp.deserialize(bytes) {
            Ok(s) => s,
            Err(e) => return comp.common().error(f.name, &e),
        };
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        match unsafe { store_state(FMUstate, snapshot) } {
            Ok(()) => Status::Ok,
            Err(e) => comp.common().error(f.name, e),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_DIRECTIONAL_DERIVATIVE;
    call(c, f, |comp| {
        let unknown = in_arg!(comp, f.name, "vUnknown_ref", vUnknown_ref, nUnknown);
        let known = in_arg!(comp, f.name, "vKnown_ref", vKnown_ref, nKnown);
        let dv_known = in_arg!(comp, f.name, "dvKnown", dvKnown, nKnown);
        let dv_unknown = out_arg!(comp, f.name, "dvUnknown", dvUnknown, nUnknown);
        comp.directional_derivative(unknown, known, dv_known, dv_unknown)
    }) as c_int
}

// ---------------------------------------------------------------------------------------------
// ModelExchange (section 3.2)

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> c_int {
    call(c, &state::ENTER_EVENT_MODE, |comp| comp.enter_event_mode()) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    fmi2eventInfo: *mut fmi2EventInfo,
) -> c_int {
    let f = &state::NEW_DISCRETE_STATES;
    call(c, f, |comp| {
        if fmi2eventInfo.is_null() {
            return comp.common().error(f.name, "argument eventInfo is NULL");
        }
        let (status, update) = comp.new_discrete_states();
        let info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2False,
            terminateSimulation: if update.terminate_simulation {
                fmi2True
            } else {
                fmi2False
            },
            nominalsOfContinuousStatesChanged: fmi2False,
            valuesOfContinuousStatesChanged: fmi2False,
            nextEventTimeDefined: fmi2False,
            nextEventTime: 0.0,
        };
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { fmi2eventInfo.write(info) };
        status
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> c_int {
    call(c, &state::ENTER_CONTINUOUS_TIME_MODE, |comp| {
        comp.enter_continuous_time_mode()
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> c_int {
    let f = &state::COMPLETED_INTEGRATOR_STEP;
    call(c, f, |comp| {
        if enterEventMode.is_null() || terminateSimulation.is_null() {
            return comp.common().error(
                f.name,
                "argument enterEventMode or terminateSimulation is NULL",
            );
        }
        let (status, done) = comp.completed_integrator_step();
        // SAFETY: both non-NULL and valid for writes (FMI contract).
        unsafe {
            *enterEventMode = done.enter_event_mode as fmi2Boolean;
            *terminateSimulation = done.terminate_simulation as fmi2Boolean;
        }
        status
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> c_int {
    call(c, &state::SET_TIME, |comp| comp.set_time(time)) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::SET_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = in_arg!(comp, f.name, "x", x, nx);
        comp.set_continuous_states(x)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_DERIVATIVES;
    call(c, f, |comp| {
        let dx = out_arg!(comp, f.name, "derivatives", derivatives, nx);
        comp.get_derivatives(dx)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    eventIndicators: *mut fmi2Real,
    ni: usize,
) -> c_int {
    let f = &state::GET_EVENT_INDICATORS;
    call(c, f, |comp| {
        let z = out_arg!(comp, f.name, "eventIndicators", eventIndicators, ni);
        comp.get_event_indicators(z)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = out_arg!(comp, f.name, "x", x, nx);
        comp.get_continuous_states(x)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_NOMINALS_OF_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = out_arg!(comp, f.name, "x_nominal", x_nominal, nx);
        comp.get_nominals(x)
    }) as c_int
}

// ---------------------------------------------------------------------------------------------
// CoSimulation (section 4.2)

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> c_int {
    let f = &state::SET_REAL_INPUT_DERIVATIVES;
    call(c, f, |comp| {
        let _vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let _order = in_arg!(comp, f.name, "order", order, nvr);
        let _value = in_arg!(comp, f.name, "value", value, nvr);
        if nvr == 0 {
            return Status::Ok;
        }
        // Section 4.3.1: canInterpolateInputs = false; inputs are held constant over a step.
        comp.common().error(
            f.name,
            "input derivatives are not supported (canInterpolateInputs=\"false\")",
        )
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_REAL_OUTPUT_DERIVATIVES;
    call(c, f, |comp| {
        let _vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let _order = in_arg!(comp, f.name, "order", order, nvr);
        let _value = out_arg!(comp, f.name, "value", value, nvr);
        if nvr == 0 {
            return Status::Ok;
        }
        comp.common().error(
            f.name,
            "output derivatives are not provided (maxOutputDerivativeOrder=\"0\")",
        )
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> c_int {
    call(c, &state::DO_STEP, |comp| {
        comp.do_step(currentCommunicationPoint, communicationStepSize)
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: fmi2Component) -> c_int {
    // fmi2DoStep is synchronous here, never fmi2Pending, so the state mask always refuses this.
    call(c, &state::CANCEL_STEP, |comp| {
        comp.common_mut().state = State::StepCanceled;
        Status::Ok
    }) as c_int
}

fn status_kind_name(kind: c_int) -> String {
    match kind {
        fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2Terminated => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

/// A status query this FMU has no value for: fmi2Discard (section 4.2.3).
fn no_status(comp: &mut dyn Component, f: &Function, kind: c_int) -> Status {
    comp.common().log(
        Status::Discard,
        f.name,
        &format!(
            "{} is not available from {} (fmi2DoStep never returns fmi2Pending)",
            status_kind_name(kind),
            f.name
        ),
    );
    Status::Discard
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: c_int, value: *mut c_int) -> c_int {
    let f = &state::GET_STATUS;
    call(c, f, |comp| {
        if value.is_null() {
            return comp.common().error(f.name, "argument value is NULL");
        }
        no_status(comp, f, s)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_REAL_STATUS;
    call(c, f, |comp| {
        if value.is_null() {
            return comp.common().error(f.name, "argument value is NULL");
        }
        if s != fmi2LastSuccessfulTime {
            return no_status(comp, f, s);
        }
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { *value = comp.last_successful_time() };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Integer,
) -> c_int {
    let f = &state::GET_INTEGER_STATUS;
    call(c, f, |comp| {
        if value.is_null() {
            return comp.common().error(f.name, "argument value is NULL");
        }
        no_status(comp, f, s)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> c_int {
    let f = &state::GET_BOOLEAN_STATUS;
    call(c, f, |comp| {
        if value.is_null() {
            return comp.common().error(f.name, "argument value is NULL");
        }
        if s != fmi2Terminated {
            return no_status(comp, f, s);
        }
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { *value = comp.terminated() as fmi2Boolean };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2String,
) -> c_int {
    let f = &state::GET_STRING_STATUS;
    call(c, f, |comp| {
        if value.is_null() {
            return comp.common().error(f.name, "argument value is NULL");
        }
        no_status(comp, f, s)
    }) as c_int
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::MassSpringDamper;
    use std::sync::Mutex;

    static FATALS: Mutex<Vec<String>> = Mutex::new(Vec::new());

    /// Records fatal messages; non-variadic receiver, see fmu/tests/abi.rs for the ABI note.
    unsafe extern "C" fn record(
        _env: *mut c_void,
        _name: fmi2String,
        status: c_int,
        _category: fmi2String,
        _format: fmi2String,
        message: fmi2String,
    ) {
        if status == Status::Fatal as c_int {
            // SAFETY: the FMU passes a valid C string as the "%s" argument.
            let text = unsafe { CStr::from_ptr(message) }
                .to_string_lossy()
                .into_owned();
            FATALS.lock().unwrap().push(text);
        }
    }

    use std::ffi::c_void;

    #[test]
    fn a_panic_becomes_fatal_and_only_free_instance_remains() {
        let receiver: unsafe extern "C" fn(
            *mut c_void,
            fmi2String,
            c_int,
            fmi2String,
            fmi2String,
            fmi2String,
        ) = record;
        let callbacks = fmi2CallbackFunctions {
            // SAFETY: same pointer size; the FMU calls it with exactly six arguments of these
            // types (format "%s" plus one char*), see the ABI note in fmu/tests/abi.rs.
            logger: Some(unsafe {
                std::mem::transmute::<
                    unsafe extern "C" fn(
                        *mut c_void,
                        fmi2String,
                        c_int,
                        fmi2String,
                        fmi2String,
                        fmi2String,
                    ),
                    fmi2CallbackLogger,
                >(receiver)
            }),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let guid = crate::describe::guid::<MassSpringDamper>();
        let guid = std::ffi::CString::new(guid).unwrap();
        // SAFETY: valid strings and callbacks that outlive the instance.
        let c = unsafe {
            fmi2Instantiate(
                c"p".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &callbacks,
                0,
                0,
            )
        };
        assert!(!c.is_null());
        let status = call(c, &state::SET_REAL, |_| panic!("deliberate test panic"));
        assert_eq!(status, Status::Fatal);
        assert!(
            FATALS
                .lock()
                .unwrap()
                .iter()
                .any(|m| m.contains("deliberate test panic"))
        );
        assert_eq!(fmi2EnterInitializationMode(c), Status::Error as c_int);
        assert_eq!(fmi2Reset(c), Status::Error as c_int);
        // SAFETY: `c` is our live instance, not used afterwards.
        unsafe { fmi2FreeInstance(c) };
    }
}
