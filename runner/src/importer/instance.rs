//! The safe API over one FMU instance (`fmi2Component`) loaded in this process.
//!
//! Every call checks the returned status (FMI 2.0 section 2.1.3): fmi2OK passes, fmi2Warning is
//! logged and accepted, fmi2Discard is a value where the standard gives it a meaning
//! ([`InProcess::do_step`]) and an error elsewhere, fmi2Error and fmi2Fatal become [`FmiError`]
//! carrying the messages the FMU logged during the call. The hot-loop calls (get/set Real, the
//! derivatives, do_step) do not allocate unless they fail.

use std::ffi::{CStr, CString, c_void};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use super::ffi::*;
use super::library::{CsFns, Library, MeFns};
use super::logger::LogEnv;
use crate::LINE_PAIR;
mod fmu_state;
mod model_exchange;

use super::{
    BooleanRef, FmiError, Fmu, IntegerRef, Interface, LogMessage, RealRef, Status, StepResult,
    StringRef,
};

/// Where an instance is in the FMI 2.0 state machine (sections 3.2.3 and 4.2.4), as far as the
/// runner needs it: to know what `Drop` may call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Instantiated,
    InitializationMode,
    /// After fmi2ExitInitializationMode: event / continuous-time mode (ME), stepping (CS).
    Initialized,
    Terminated,
    /// An fmi2Error was returned: only fmi2Reset or fmi2FreeInstance make sense now.
    Error,
}

/// One live FMU instance. Frees itself on drop (after fmi2Terminate when it was initialised) and
/// keeps its library loaded while it lives.
pub struct InProcess {
    name: String,
    interface: Interface,
    component: fmi2Component,
    state: State,
    /// Number of continuous states and event indicators from modelDescription.xml, checked
    /// against the slices the caller passes.
    number_of_states: usize,
    number_of_event_indicators: usize,
    // The FMU may use these until fmi2FreeInstance returns (section 2.1.5: the callback struct
    // and the component environment must stay valid for the instance's lifetime), so they are
    // boxed (stable addresses) and freed only after `Drop::drop` has freed the instance.
    _callbacks: Box<fmi2CallbackFunctions>,
    log: Box<LogEnv>,
    _c_name: CString,
    /// The FMU state saved by [`Instance::save_state`] (NULL when none), freed before the
    /// instance.
    saved: fmi2FMUstate,
    /// canGetAndSetFMUstate of the interface in use.
    state_capability: bool,
    library: Arc<Library>,
}

impl std::fmt::Debug for InProcess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InProcess")
            .field("name", &self.name)
            .field("interface", &self.interface)
            .field("state", &self.state)
            .field("library", &self.library.path)
            .finish_non_exhaustive()
    }
}

// SAFETY: an FMI 2.0 instance may be used from any thread as long as its functions are not
// called concurrently (section 2.1.5: "the FMU functions of one instance don't need to be
// thread safe"); every call goes through `&mut self`, so calls are never concurrent. The log
// buffer is behind a Mutex, and the library's shared state is atomic.
unsafe impl Send for InProcess {}

/// The value references of a slice of typed references (`#[repr(transparent)]` wrappers of u32)
/// as the `const fmi2ValueReference*` the FMU expects.
macro_rules! vr_ptr {
    ($vrs:expr) => {
        $vrs.as_ptr() as *const fmi2ValueReference
    };
}

impl Fmu {
    /// Create an instance of the given interface (`fmi2Instantiate`, section 2.1.5), with the
    /// GUID from modelDescription.xml and the extracted `resources` folder as a file:// URI.
    ///
    /// `logging_on` is fmi2Instantiate's `loggingOn` (the FMU's debug logging). It is also on
    /// whenever [`set_verbose`](super::set_verbose) is: verbose output is there to show the
    /// FMU's messages, and some FMUs (PythonFMU exports) log nothing at all without it.
    pub(crate) fn instantiate_in_process(
        &self,
        instance_name: &str,
        interface: Interface,
        logging_on: bool,
    ) -> Result<InProcess, FmiError> {
        let refuse = |message: String| FmiError {
            instance: instance_name.to_owned(),
            function: "fmi2Instantiate",
            status: Status::Error,
            messages: vec![message],
            crashed: false,
        };
        let library = self.library(interface).cloned().ok_or_else(|| {
            refuse(format!(
                "{} does not provide the {interface} interface (no <{interface}> element in its modelDescription.xml)",
                self.path.display()
            ))
        })?;
        if library.fatal.load(Ordering::Acquire) {
            return Err(refuse(
                "an instance of this FMU returned fmi2Fatal before; no further calls are allowed (FMI 2.0 section 2.1.3)".to_owned(),
            ));
        }
        let md = &self.model_description;
        let only_once = match interface {
            Interface::ModelExchange => md
                .model_exchange
                .as_ref()
                .is_some_and(|me| me.can_be_instantiated_only_once_per_process),
            Interface::CoSimulation => md
                .co_simulation
                .as_ref()
                .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process),
        };
        if only_once && library.live_instances.load(Ordering::Acquire) > 0 {
            return Err(refuse(format!(
                "{} declares canBeInstantiatedOnlyOncePerProcess=\"true\" and an instance is already alive",
                self.path.display()
            )));
        }
        let c_name = CString::new(instance_name)
            .map_err(|_| refuse("the instance name contains a NUL character".to_owned()))?;
        let guid = CString::new(md.guid.as_str())
            .map_err(|_| refuse("the GUID contains a NUL character".to_owned()))?;
        let resources = CString::new(file_uri(&self.files.root().join("resources")))
            .map_err(|_| refuse("the resource path contains a NUL character".to_owned()))?;

        let log = LogEnv::new();
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(runner_fmi2_logger as fmi2CallbackLogger),
            allocateMemory: Some(calloc_callback),
            freeMemory: Some(free_callback),
            stepFinished: None,
            componentEnvironment: &*log as *const LogEnv as *mut c_void,
        });
        let fmi_type = match interface {
            Interface::ModelExchange => fmi2ModelExchange,
            Interface::CoSimulation => fmi2CoSimulation,
        };
        let mark = log.mark();
        // SAFETY: the strings are NUL-terminated and outlive the call (the name lives in the
        // Instance); `callbacks` and the environment it points at are boxed and stay alive until
        // after fmi2FreeInstance; the function was resolved with its header type.
        let component = unsafe {
            (library.common.instantiate)(
                c_name.as_ptr(),
                fmi_type,
                guid.as_ptr(),
                resources.as_ptr(),
                &*callbacks,
                fmi2False,
                if logging_on || super::verbose() {
                    fmi2True
                } else {
                    fmi2False
                },
            )
        };
        if component.is_null() {
            let mut messages = log.messages_since(mark);
            if messages.is_empty() {
                messages.push("fmi2Instantiate returned NULL without logging a reason".to_owned());
            }
            return Err(FmiError {
                instance: instance_name.to_owned(),
                function: "fmi2Instantiate",
                status: Status::Error,
                messages,
                crashed: false,
            });
        }
        library.live_instances.fetch_add(1, Ordering::AcqRel);
        Ok(InProcess {
            name: instance_name.to_owned(),
            interface,
            component,
            state: State::Instantiated,
            number_of_states: md.model_structure.derivatives.len(),
            number_of_event_indicators: md.number_of_event_indicators as usize,
            _callbacks: callbacks,
            log,
            _c_name: c_name,
            saved: std::ptr::null_mut(),
            state_capability: match interface {
                Interface::ModelExchange => md
                    .model_exchange
                    .as_ref()
                    .is_some_and(|me| me.can_get_and_set_fmu_state),
                Interface::CoSimulation => md
                    .co_simulation
                    .as_ref()
                    .is_some_and(|cs| cs.can_get_and_set_fmu_state),
            },
            library,
        })
    }
}

/// The runner's refusal of a call whose buffer does not have the length the call needs (shared
/// with the hosted instance, which checks before sending).
#[inline]
pub(crate) fn check_len(
    instance: &str,
    function: &'static str,
    what: &str,
    got: usize,
    expected: usize,
) -> Result<(), FmiError> {
    if got == expected {
        Ok(())
    } else {
        Err(wrong_len(instance, function, what, got, expected))
    }
}

#[cold]
fn wrong_len(
    instance: &str,
    function: &'static str,
    what: &str,
    got: usize,
    expected: usize,
) -> FmiError {
    FmiError {
        instance: instance.to_owned(),
        function,
        status: Status::Error,
        messages: vec![format!("{what}: got {got} values, expected {expected}")],
        crashed: false,
    }
}

/// `allocateMemory`: zero-initialised memory (section 2.1.5) on cache lines of its own, so
/// that what one instance allocates shares no line with another's (instances may step on
/// different cores, master/crew.rs: two cores writing one line take turns owning it). From
/// posix_memalign, so that it is C memory an FMU may also give to free().
unsafe extern "C" fn calloc_callback(count: usize, size: usize) -> *mut c_void {
    let Some(bytes) = count.checked_mul(size) else {
        return std::ptr::null_mut(); // as calloc: too large
    };
    let Some(rounded) = bytes.max(1).checked_next_multiple_of(LINE_PAIR) else {
        return std::ptr::null_mut();
    };
    let mut memory = std::ptr::null_mut();
    // SAFETY: `memory` is a live out-pointer; LINE_PAIR is a power of two and a multiple of the
    // pointer size, as posix_memalign requires.
    if unsafe { posix_memalign(&mut memory, LINE_PAIR, rounded) } != 0 {
        return std::ptr::null_mut(); // the FMU must handle NULL
    }
    // SAFETY: posix_memalign returned `rounded` writable bytes at `memory`.
    unsafe { std::ptr::write_bytes(memory.cast::<u8>(), 0, rounded) };
    memory
}

/// `freeMemory` = free.
unsafe extern "C" fn free_callback(pointer: *mut c_void) {
    // SAFETY: the FMU passes memory it got from allocateMemory (posix_memalign) or NULL.
    unsafe { libc_free(pointer) }
}

unsafe extern "C" {
    fn posix_memalign(memory: *mut *mut c_void, alignment: usize, size: usize) -> i32;
    #[link_name = "free"]
    fn libc_free(pointer: *mut c_void);
}

/// `file:///abs/path` with every byte outside RFC 3986's unreserved set and '/' percent-encoded.
pub(crate) fn file_uri(path: &Path) -> String {
    let text = path.to_string_lossy();
    let mut uri = String::with_capacity(text.len() + 8);
    uri.push_str("file://");
    if !text.starts_with('/') {
        uri.push('/');
    }
    for byte in text.bytes() {
        match byte {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                uri.push(byte as char)
            }
            b'\\' => uri.push('/'),
            other => uri.push_str(&format!("%{other:02X}")),
        }
    }
    uri
}

impl InProcess {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn interface(&self) -> Interface {
        self.interface
    }

    /// The FMU's recent messages (at most the last 64), oldest first.
    pub fn last_messages(&self) -> Vec<LogMessage> {
        self.log.messages()
    }

    /// How many messages the FMU logged so far (the host sends the new ones after each batch).
    pub(crate) fn log_count(&self) -> u64 {
        self.log.mark()
    }

    // ---- status handling ------------------------------------------------------------------

    fn error(&self, function: &'static str, status: Status, messages: Vec<String>) -> FmiError {
        FmiError {
            instance: self.name.clone(),
            function,
            status,
            messages,
            crashed: false,
        }
    }

    /// A call the runner refuses before reaching the FMU (wrong lengths, wrong interface, ...).
    fn refuse(&self, function: &'static str, message: String) -> FmiError {
        self.error(function, Status::Error, vec![message])
    }

    /// Refuse any call once an instance of this library returned fmi2Fatal (section 2.1.3);
    /// the log's mark to pass to [`InProcess::check`] after the call.
    #[inline]
    fn guard(&self, function: &'static str) -> Result<u64, FmiError> {
        if self.library.fatal.load(Ordering::Acquire) {
            return Err(self.after_fatal(function));
        }
        Ok(self.log.mark())
    }

    #[cold]
    fn after_fatal(&self, function: &'static str) -> FmiError {
        self.error(
            function,
            Status::Fatal,
            vec!["an instance of this FMU returned fmi2Fatal before; no further calls are allowed (FMI 2.0 section 2.1.3)".to_owned()],
        )
    }

    /// Map a returned status: Ok and Warning pass (the latter is logged), the rest are errors.
    /// `Discard` is returned as `Ok(Status::Discard)` only when `discard_is_value`. The call
    /// that returned fmi2OK and logged nothing is checked inline; everything else (messages to
    /// print, a status to report) in [`InProcess::check_logged`].
    #[inline]
    fn check(
        &mut self,
        function: &'static str,
        mark: u64,
        raw: fmi2Status,
        discard_is_value: bool,
    ) -> Result<Status, FmiError> {
        if raw == Status::Ok as fmi2Status && self.log.mark() == mark {
            return Ok(Status::Ok);
        }
        self.check_logged(function, mark, raw, discard_is_value)
    }

    #[inline(never)]
    fn check_logged(
        &mut self,
        function: &'static str,
        mark: u64,
        raw: fmi2Status,
        discard_is_value: bool,
    ) -> Result<Status, FmiError> {
        let status = Status::from_raw(raw);
        match status {
            Status::Ok => {
                self.log.release_held(mark);
                Ok(status)
            }
            Status::Warning => {
                self.log.release_held(mark);
                if self.log.mark() == mark {
                    // The FMU's own warning text, if any, was already forwarded by the logger.
                    eprintln!(
                        "[{}] warning runner: {function} returned fmi2Warning",
                        self.name
                    );
                }
                Ok(status)
            }
            Status::Discard if discard_is_value => Ok(status),
            Status::Discard | Status::Error | Status::Pending => {
                if status == Status::Error {
                    self.state = State::Error;
                }
                Err(self.error(function, status, self.log.messages_since(mark)))
            }
            Status::Fatal => {
                self.library.fatal.store(true, Ordering::Release);
                Err(self.error(function, status, self.log.messages_since(mark)))
            }
        }
    }

    fn me(&self, function: &'static str) -> Result<&MeFns, FmiError> {
        match (self.interface, self.library.me.as_ref()) {
            (Interface::ModelExchange, Some(me)) => Ok(me),
            _ => Err(self.refuse(
                function,
                format!(
                    "{function} is a ModelExchange function; this is a {} instance",
                    self.interface
                ),
            )),
        }
    }

    fn cs(&self, function: &'static str) -> Result<&CsFns, FmiError> {
        match (self.interface, self.library.cs.as_ref()) {
            (Interface::CoSimulation, Some(cs)) => Ok(cs),
            _ => Err(self.refuse(
                function,
                format!(
                    "{function} is a CoSimulation function; this is a {} instance",
                    self.interface
                ),
            )),
        }
    }

    #[inline]
    fn check_len(
        &self,
        function: &'static str,
        what: &str,
        got: usize,
        expected: usize,
    ) -> Result<(), FmiError> {
        check_len(&self.name, function, what, got, expected)
    }

    fn simple(
        &mut self,
        function: &'static str,
        f: ComponentFn,
        next: State,
    ) -> Result<(), FmiError> {
        let mark = self.guard(function)?;
        // SAFETY: `component` is a live instance of this library; `f` was resolved with the
        // header type `fmi2Status f(fmi2Component)`.
        let raw = unsafe { f(self.component) };
        self.check(function, mark, raw, false)?;
        self.state = next;
        Ok(())
    }

    // ---- common functions (section 2.1) ----------------------------------------------------

    /// `fmi2SetupExperiment`: `tolerance` and `stop` are "defined" when `Some`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2SetupExperiment";
        let mark = self.guard(F)?;
        // SAFETY: live component, header type; plain values only.
        let raw = unsafe {
            (self.library.common.setup_experiment)(
                self.component,
                tolerance.is_some() as fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start,
                stop.is_some() as fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        let f = self.library.common.enter_initialization_mode;
        self.simple("fmi2EnterInitializationMode", f, State::InitializationMode)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        let f = self.library.common.exit_initialization_mode;
        self.simple("fmi2ExitInitializationMode", f, State::Initialized)
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        let f = self.library.common.terminate;
        self.simple("fmi2Terminate", f, State::Terminated)
    }

    /// `fmi2Reset`: back to the state right after fmi2Instantiate (section 2.1.6), so the
    /// instance can run again; the messages of the earlier run are forgotten with it.
    pub fn reset(&mut self) -> Result<(), FmiError> {
        let f = self.library.common.reset;
        self.simple("fmi2Reset", f, State::Instantiated)?;
        self.log.clear();
        Ok(())
    }

    /// `fmi2SetDebugLogging`: turn the FMU's debug logging on or off for the given categories
    /// (all categories when empty).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetDebugLogging";
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| self.refuse(F, "a category name contains a NUL character".to_owned()))?;
        let pointers: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let mark = self.guard(F)?;
        // SAFETY: live component; `pointers` holds `len` valid C strings for the call.
        let raw = unsafe {
            (self.library.common.set_debug_logging)(
                self.component,
                on as fmi2Boolean,
                pointers.len(),
                if pointers.is_empty() {
                    std::ptr::null()
                } else {
                    pointers.as_ptr()
                },
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn get_real(&mut self, vrs: &[RealRef], out: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetReal";
        self.check_len(F, "output buffer", out.len(), vrs.len())?;
        let mark = self.guard(F)?;
        // SAFETY: `vrs` (repr(transparent) u32) and `out` both hold `vrs.len()` elements; the
        // FMU writes at most that many values.
        let raw = unsafe {
            (self.library.common.get_real)(
                self.component,
                vr_ptr!(vrs),
                vrs.len(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn set_real(&mut self, vrs: &[RealRef], values: &[f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetReal";
        self.check_len(F, "values", values.len(), vrs.len())?;
        let mark = self.guard(F)?;
        // SAFETY: both arrays hold `vrs.len()` elements and are only read.
        let raw = unsafe {
            (self.library.common.set_real)(self.component, vr_ptr!(vrs), vrs.len(), values.as_ptr())
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn get_integer(&mut self, vrs: &[IntegerRef], out: &mut [i32]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetInteger";
        self.check_len(F, "output buffer", out.len(), vrs.len())?;
        let mark = self.guard(F)?;
        // SAFETY: fmi2Integer is a C int (i32 on every supported platform); both arrays hold
        // `vrs.len()` elements.
        let raw = unsafe {
            (self.library.common.get_integer)(
                self.component,
                vr_ptr!(vrs),
                vrs.len(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn set_integer(&mut self, vrs: &[IntegerRef], values: &[i32]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetInteger";
        self.check_len(F, "values", values.len(), vrs.len())?;
        let mark = self.guard(F)?;
        // SAFETY: as get_integer; the arrays are only read.
        let raw = unsafe {
            (self.library.common.set_integer)(
                self.component,
                vr_ptr!(vrs),
                vrs.len(),
                values.as_ptr(),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    /// Booleans cross the ABI as C ints; they are converted through a stack buffer, in chunks.
    pub fn get_boolean(&mut self, vrs: &[BooleanRef], out: &mut [bool]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetBoolean";
        self.check_len(F, "output buffer", out.len(), vrs.len())?;
        let mut buffer = [fmi2False; 64];
        for (vr_chunk, out_chunk) in vrs.chunks(64).zip(out.chunks_mut(64)) {
            let mark = self.guard(F)?;
            let n = vr_chunk.len();
            // SAFETY: `vr_chunk` and `buffer[..n]` hold `n` elements each.
            let raw = unsafe {
                (self.library.common.get_boolean)(
                    self.component,
                    vr_ptr!(vr_chunk),
                    n,
                    buffer.as_mut_ptr(),
                )
            };
            self.check(F, mark, raw, false)?;
            for (o, b) in out_chunk.iter_mut().zip(&buffer[..n]) {
                *o = *b != fmi2False;
            }
        }
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[BooleanRef], values: &[bool]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetBoolean";
        self.check_len(F, "values", values.len(), vrs.len())?;
        let mut buffer = [fmi2False; 64];
        for (vr_chunk, value_chunk) in vrs.chunks(64).zip(values.chunks(64)) {
            let n = vr_chunk.len();
            for (b, v) in buffer.iter_mut().zip(value_chunk) {
                *b = if *v { fmi2True } else { fmi2False };
            }
            let mark = self.guard(F)?;
            // SAFETY: `vr_chunk` and `buffer[..n]` hold `n` elements each, only read.
            let raw = unsafe {
                (self.library.common.set_boolean)(
                    self.component,
                    vr_ptr!(vr_chunk),
                    n,
                    buffer.as_ptr(),
                )
            };
            self.check(F, mark, raw, false)?;
        }
        Ok(())
    }

    /// The strings are copied out at once: the FMU's pointers are only valid until its next call
    /// (section 2.1.7).
    pub fn get_string(&mut self, vrs: &[StringRef]) -> Result<Vec<String>, FmiError> {
        const F: &str = "fmi2GetString";
        let mut pointers: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        let mark = self.guard(F)?;
        // SAFETY: `vrs` and `pointers` hold `vrs.len()` elements; the FMU fills the pointers.
        let raw = unsafe {
            (self.library.common.get_string)(
                self.component,
                vr_ptr!(vrs),
                vrs.len(),
                pointers.as_mut_ptr(),
            )
        };
        self.check(F, mark, raw, false)?;
        Ok(pointers
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: non-NULL strings returned by fmi2GetString are NUL-terminated
                    // and valid until the next call into the FMU; copied right here.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    pub fn set_string(&mut self, vrs: &[StringRef], values: &[&str]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetString";
        self.check_len(F, "values", values.len(), vrs.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<Result<_, _>>()
            .map_err(|_| self.refuse(F, "a string value contains a NUL character".to_owned()))?;
        let pointers: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let mark = self.guard(F)?;
        // SAFETY: `pointers` holds `vrs.len()` C strings alive for the call (the FMU copies).
        let raw = unsafe {
            (self.library.common.set_string)(
                self.component,
                vr_ptr!(vrs),
                vrs.len(),
                pointers.as_ptr(),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    /// Whether the library exports `fmi2GetDirectionalDerivative` (an FMU may call it only
    /// when its modelDescription.xml sets providesDirectionalDerivative, section 2.2.1).
    pub fn has_directional_derivative(&self) -> bool {
        self.library.common.get_directional_derivative.is_some()
    }

    /// `fmi2GetDirectionalDerivative` (section 2.1.9): `dv_unknown = J dv_known`, where J is the
    /// partial derivative of the `unknown` variables (derivatives, outputs) by the `known` ones
    /// (states, inputs) at the current point.
    pub fn get_directional_derivative(
        &mut self,
        unknown: &[RealRef],
        known: &[RealRef],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        let f = self
            .library
            .common
            .get_directional_derivative
            .ok_or_else(|| {
                self.refuse(
                    F,
                    "the FMU's library does not export fmi2GetDirectionalDerivative".into(),
                )
            })?;
        self.check_len(F, "seed", dv_known.len(), known.len())?;
        self.check_len(F, "result buffer", dv_unknown.len(), unknown.len())?;
        let mark = self.guard(F)?;
        // SAFETY: live component; `unknown`/`dv_unknown` and `known`/`dv_known` hold the same
        // number of elements (checked above); the FMU only reads the first three arrays and
        // writes `unknown.len()` values into `dv_unknown`.
        let raw = unsafe {
            f(
                self.component,
                vr_ptr!(unknown),
                unknown.len(),
                vr_ptr!(known),
                known.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.check(F, mark, raw, false).map(|_| ())
    }

    // ---- Co-Simulation (section 4.2) -------------------------------------------------------

    /// `fmi2DoStep` from `t` over `h`. fmi2Discard (section 4.2.2) is a value: the slave could
    /// not complete the step; `fmi2GetRealStatus(fmi2LastSuccessfulTime)` and
    /// `fmi2GetBooleanStatus(fmi2Terminated)` say how far it got and whether it terminated.
    pub fn do_step(
        &mut self,
        t: f64,
        h: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepResult, FmiError> {
        const F: &str = "fmi2DoStep";
        let cs = self.cs(F)?;
        let (do_step, get_real_status, get_boolean_status) =
            (cs.do_step, cs.get_real_status, cs.get_boolean_status);
        let mark = self.guard(F)?;
        // SAFETY: live component, plain values.
        let raw = unsafe { do_step(self.component, t, h, no_set_fmu_state_prior as fmi2Boolean) };
        if self.check(F, mark, raw, true)? != Status::Discard {
            return Ok(StepResult::Completed);
        }
        let mut terminated = fmi2False;
        let terminated = match get_boolean_status {
            // SAFETY: the out-pointer points at a live local.
            Some(f) if unsafe { f(self.component, fmi2Terminated, &mut terminated) } <= 1 => {
                terminated != fmi2False
            }
            _ => false,
        };
        let mut time = f64::NAN;
        let last_successful_time = match get_real_status {
            // SAFETY: the out-pointer points at a live local.
            Some(f) if unsafe { f(self.component, fmi2LastSuccessfulTime, &mut time) } <= 1 => {
                Some(time)
            }
            _ => None,
        };
        Ok(StepResult::Discarded {
            last_successful_time,
            terminated,
        })
    }
}

impl Drop for InProcess {
    fn drop(&mut self) {
        // After fmi2Fatal no function may be called for any instance (section 2.1.3): leak it.
        if self.library.fatal.load(Ordering::Acquire) {
            return;
        }
        self.free_saved_state();
        if self.state == State::Initialized {
            // SAFETY: live, initialised component; the result is irrelevant while freeing.
            unsafe { (self.library.common.terminate)(self.component) };
        }
        // SAFETY: the component was returned by fmi2Instantiate of this library and is freed
        // exactly once; the callbacks and log environment it uses are still alive (fields are
        // dropped after this body).
        unsafe { (self.library.common.free_instance)(self.component) };
        self.library.live_instances.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_location_is_a_percent_encoded_file_uri() {
        assert_eq!(
            file_uri(Path::new("/tmp/runner-fmu-x/resources")),
            "file:///tmp/runner-fmu-x/resources"
        );
        assert_eq!(file_uri(Path::new("/tmp/a b/%r")), "file:///tmp/a%20b/%25r");
    }

    #[test]
    #[allow(unsafe_code)]
    fn allocate_memory_gives_zeroed_memory_on_lines_of_its_own_and_null_when_too_large() {
        // SAFETY: the callbacks as an FMU calls them; every pointer is freed once.
        unsafe {
            let counts = [1usize, 3, 24, 100, 129];
            let blocks: Vec<*mut c_void> = counts.iter().map(|&n| calloc_callback(n, 8)).collect();
            let mut spans: Vec<(usize, usize)> = Vec::new();
            for (&p, n) in blocks.iter().zip(counts) {
                assert!(!p.is_null());
                assert_eq!(
                    p as usize % LINE_PAIR,
                    0,
                    "a block starts inside a line pair"
                );
                let bytes = std::slice::from_raw_parts(p.cast::<u8>(), n * 8);
                assert!(bytes.iter().all(|&b| b == 0), "not zero-initialised");
                spans.push((p as usize, p as usize + n * 8));
            }
            spans.sort();
            for pair in spans.windows(2) {
                assert!(
                    pair[0].1.next_multiple_of(LINE_PAIR) <= pair[1].0,
                    "{spans:x?}"
                );
            }
            assert!(calloc_callback(usize::MAX, 2).is_null());
            assert!(calloc_callback(1, usize::MAX - 8).is_null());
            for p in blocks {
                free_callback(p);
            }
            free_callback(std::ptr::null_mut());
        }
        // The log environment, read at every call, sits on line pairs of its own too.
        assert_eq!(std::mem::align_of::<LogEnv>(), LINE_PAIR);
    }
}
