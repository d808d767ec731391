//! The FMI 2.0 C interface: every `fmi2*` function of ModelExchange and CoSimulation, exported
//! with its exact C name and signature (FMI 2.0 sections 2.1, 3.2, 4.2): the common functions
//! here, the FMU state functions in `fmu_state.rs`, ModelExchange's in `model_exchange.rs`,
//! CoSimulation's in `co_simulation.rs`.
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
pub mod memory;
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

/// Early return with fmi2Error naming `$name` when the pointer argument `$ptr` is NULL (one
/// value written through it, or a pointer that must be given).
macro_rules! nonnull_arg {
    ($comp:expr, $fname:expr, $name:literal, $ptr:expr) => {
        if $ptr.is_null() {
            return $comp
                .common()
                .error($fname, concat!("argument ", $name, " is NULL"));
        }
    };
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

// The exported functions by part of the standard: those common to both interfaces below, the
// others in their own files (declared after the argument macros above, which they use).
mod co_simulation;
mod fmu_state;
mod model_exchange;
pub use co_simulation::*;
pub use fmu_state::*;
pub use model_exchange::*;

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
