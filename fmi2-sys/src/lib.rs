//! The C types of the FMI 2.0 headers `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`
//! (FMI 2.0 sections 2.1.2-2.1.5, 3.2.2, 4.2.3), for the "default" types platform, declared once:
//! the exporter (`fmu::abi`, which implements the `fmi2*` functions) and the importer
//! (`runner::importer`, which calls them) both use these.
//!
//! The names are those of the headers, so that a reader can put the standard beside the code.
//! [`Status`] is the one Rust enum: the exporter returns it (`#[repr(C)]`, the values of
//! `fmi2Status`), the importer receives a raw [`fmi2Status`] and maps it with
//! [`Status::from_raw`] (an FMU may return any `int`).
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]
#![forbid(unsafe_code)]

use std::ffi::{c_char, c_int, c_uint, c_void};
use std::fmt;

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
/// `fmi2Boolean` is an `int`: [`fmi2True`] = 1, [`fmi2False`] = 0.
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;
/// The raw `fmi2Status` as it crosses the C boundary (see [`Status`]).
pub type fmi2Status = c_int;
/// `fmi2Type`: [`fmi2ModelExchange`] or [`fmi2CoSimulation`].
pub type fmi2Type = c_int;
/// `fmi2StatusKind` (section 4.2.3).
pub type fmi2StatusKind = c_int;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

pub const fmi2ModelExchange: fmi2Type = 0;
pub const fmi2CoSimulation: fmi2Type = 1;

pub const fmi2DoStepStatus: fmi2StatusKind = 0;
pub const fmi2PendingStatus: fmi2StatusKind = 1;
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2Terminated: fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: C-variadic. The exporter calls it with the format "%s" and one
/// `const char*` argument; the importer only ever passes the address of a C shim.
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);
pub type fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
pub type fmi2StepFinished = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status);

/// `fmi2CallbackFunctions` (section 2.1.5). Function pointers may be NULL (`None`).
#[repr(C)]
pub struct fmi2CallbackFunctions {
    pub logger: Option<fmi2CallbackLogger>,
    pub allocateMemory: Option<fmi2CallbackAllocateMemory>,
    pub freeMemory: Option<fmi2CallbackFreeMemory>,
    pub stepFinished: Option<fmi2StepFinished>,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// `fmi2EventInfo` (section 3.2.2).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct fmi2EventInfo {
    pub newDiscreteStatesNeeded: fmi2Boolean,
    pub terminateSimulation: fmi2Boolean,
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    pub nextEventTimeDefined: fmi2Boolean,
    pub nextEventTime: fmi2Real,
}

/// `fmi2Status` (section 2.1.3), ordered by severity.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

impl Status {
    /// Maps a raw `fmi2Status`. Values outside the enum are treated as `Fatal`: an FMU that
    /// returns garbage cannot be trusted any further.
    pub fn from_raw(raw: fmi2Status) -> Status {
        match raw {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            4 => Status::Fatal,
            5 => Status::Pending,
            _ => Status::Fatal,
        }
    }

    /// The C enumerator name, as used in messages ("fmi2Error").
    pub fn c_name(self) -> &'static str {
        match self {
            Status::Ok => "fmi2OK",
            Status::Warning => "fmi2Warning",
            Status::Discard => "fmi2Discard",
            Status::Error => "fmi2Error",
            Status::Fatal => "fmi2Fatal",
            Status::Pending => "fmi2Pending",
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Status::Ok => "ok",
            Status::Warning => "warning",
            Status::Discard => "discard",
            Status::Error => "error",
            Status::Fatal => "fatal",
            Status::Pending => "pending",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_status_round_trips_and_garbage_is_fatal() {
        for s in [
            Status::Ok,
            Status::Warning,
            Status::Discard,
            Status::Error,
            Status::Fatal,
            Status::Pending,
        ] {
            assert_eq!(Status::from_raw(s as fmi2Status), s);
        }
        assert_eq!(Status::from_raw(17), Status::Fatal);
        assert_eq!(Status::from_raw(-1), Status::Fatal);
        assert!(Status::Warning < Status::Error);
        assert_eq!(Status::Discard.c_name(), "fmi2Discard");
    }

    #[test]
    fn layouts_match_the_c_headers() {
        // Five pointers; five ints and a double (with the padding the C compiler adds).
        let p = std::mem::size_of::<*const c_void>();
        assert_eq!(std::mem::size_of::<fmi2CallbackFunctions>(), 5 * p);
        assert_eq!(std::mem::size_of::<fmi2EventInfo>(), 32);
        assert_eq!(std::mem::size_of::<Status>(), std::mem::size_of::<c_int>());
    }
}
