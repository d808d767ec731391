//! The C types of the FMI 2.0 headers (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), for the
//! "default" types platform (FMI 2.0 section 2.1.2).

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2Real = f64;
pub type Fmi2Integer = c_int;
/// `fmi2Boolean` is an `int`: `fmi2True` = 1, `fmi2False` = 0.
pub type Fmi2Boolean = c_int;
pub type Fmi2String = *const c_char;
pub type Fmi2Status = c_int;
pub type Fmi2Type = c_int;
pub type Fmi2StatusKind = c_int;

pub const FMI2_TRUE: Fmi2Boolean = 1;
pub const FMI2_FALSE: Fmi2Boolean = 0;

pub const FMI2_MODEL_EXCHANGE: Fmi2Type = 0;
pub const FMI2_CO_SIMULATION: Fmi2Type = 1;

/// `fmi2StatusKind` (section 4.2.3).
pub const FMI2_LAST_SUCCESSFUL_TIME: Fmi2StatusKind = 2;
pub const FMI2_TERMINATED: Fmi2StatusKind = 3;

/// The logger is C-variadic; Rust only ever passes the C shim's address, never calls it.
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2Status,
    Fmi2String,
    Fmi2String,
    ...
);
pub type Fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type Fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
pub type Fmi2StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status);

/// `fmi2CallbackFunctions` (section 2.1.5).
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2CallbackLogger>,
    pub allocate_memory: Option<Fmi2CallbackAllocateMemory>,
    pub free_memory: Option<Fmi2CallbackFreeMemory>,
    pub step_finished: Option<Fmi2StepFinished>,
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `fmi2EventInfo` (section 3.2.2).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy)]
pub struct Fmi2EventInfo {
    pub new_discrete_states_needed: Fmi2Boolean,
    pub terminate_simulation: Fmi2Boolean,
    pub nominals_of_continuous_states_changed: Fmi2Boolean,
    pub values_of_continuous_states_changed: Fmi2Boolean,
    pub next_event_time_defined: Fmi2Boolean,
    pub next_event_time: Fmi2Real,
}

// Function types (fmi2FunctionTypes.h).
pub type GetTypesPlatform = unsafe extern "C" fn() -> *const c_char;
pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
pub type SetDebugLogging =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, usize, *const Fmi2String) -> Fmi2Status;
pub type Instantiate = unsafe extern "C" fn(
    Fmi2String,
    Fmi2Type,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
pub type FreeInstance = unsafe extern "C" fn(Fmi2Component);
pub type SetupExperiment = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    Fmi2Real,
    Fmi2Real,
    Fmi2Boolean,
    Fmi2Real,
) -> Fmi2Status;
pub type ComponentFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
pub type GetReal = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Real,
) -> Fmi2Status;
pub type GetInteger = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Integer,
) -> Fmi2Status;
pub type GetBoolean = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Boolean,
) -> Fmi2Status;
pub type GetString = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2String,
) -> Fmi2Status;
pub type SetReal = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
) -> Fmi2Status;
pub type SetInteger = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
) -> Fmi2Status;
pub type SetBoolean = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Boolean,
) -> Fmi2Status;
pub type SetString = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2String,
) -> Fmi2Status;

// Model Exchange (section 3.2.2).
pub type NewDiscreteStates = unsafe extern "C" fn(Fmi2Component, *mut Fmi2EventInfo) -> Fmi2Status;
pub type CompletedIntegratorStep = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    *mut Fmi2Boolean,
    *mut Fmi2Boolean,
) -> Fmi2Status;
pub type SetTime = unsafe extern "C" fn(Fmi2Component, Fmi2Real) -> Fmi2Status;
pub type SetContinuousStates =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2Real, usize) -> Fmi2Status;
pub type GetRealArray = unsafe extern "C" fn(Fmi2Component, *mut Fmi2Real, usize) -> Fmi2Status;

// Co-Simulation (section 4.2).
pub type DoStep =
    unsafe extern "C" fn(Fmi2Component, Fmi2Real, Fmi2Real, Fmi2Boolean) -> Fmi2Status;
pub type GetRealStatus =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Real) -> Fmi2Status;
pub type GetBooleanStatus =
    unsafe extern "C" fn(Fmi2Component, Fmi2StatusKind, *mut Fmi2Boolean) -> Fmi2Status;
pub type Fmi2FmuState = *mut c_void;
pub type GetFmuState = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;
pub type SetFmuState = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> Fmi2Status;
pub type FreeFmuState = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;

unsafe extern "C" {
    /// The C shim of `csrc/logger.c`: formats the message with `vsnprintf` and hands it to the
    /// sink whose address is the first field of the component environment.
    pub fn runner_fmi2_logger(
        env: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    );
}
