//! The Rust side of the FMU logger: a bounded per-instance message buffer fed by the C shim
//! (`csrc/logger.c`), and forwarding to the runner's log on stderr.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::{LogMessage, Status};

/// How many messages an instance keeps; older ones are dropped first.
pub(crate) const MESSAGE_CAPACITY: usize = 64;

static VERBOSE: AtomicBool = AtomicBool::new(false);

/// Forward the FMUs' informational messages (status fmi2OK) to stderr too. Warnings and errors
/// are always forwarded.
pub fn set_verbose(on: bool) {
    VERBOSE.store(on, Ordering::Relaxed);
}

/// Whether informational FMU messages are forwarded to stderr.
pub fn verbose() -> bool {
    VERBOSE.load(Ordering::Relaxed)
}

type Sink = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// What the component environment points at. `#[repr(C)]` with the sink first: the C shim reads
/// that one field (see `runner_log_env` in logger.c) and passes the pointer back to it.
/// On cache lines of its own: read at every call of its instance, perhaps on another core
/// than the instances allocated next to it (master/crew.rs, `Padded`).
#[repr(C, align(128))]
pub(crate) struct LogEnv {
    sink: Sink,
    /// Messages received so far (monotonic), to find the ones logged during one call.
    count: AtomicU64,
    buffer: Mutex<VecDeque<(u64, LogMessage)>>,
}

impl LogEnv {
    pub(crate) fn new() -> Box<LogEnv> {
        Box::new(LogEnv {
            sink: log_sink,
            count: AtomicU64::new(0),
            buffer: Mutex::new(VecDeque::with_capacity(MESSAGE_CAPACITY)),
        })
    }

    /// The number of messages received so far; pass it to [`LogEnv::messages_since`].
    #[inline]
    pub(crate) fn mark(&self) -> u64 {
        self.count.load(Ordering::Acquire)
    }

    /// The texts of the messages received since `mark` (those still in the buffer).
    pub(crate) fn messages_since(&self, mark: u64) -> Vec<String> {
        let buffer = self.buffer.lock().unwrap_or_else(|p| p.into_inner());
        buffer
            .iter()
            .filter(|(seq, _)| *seq >= mark)
            .map(|(_, m)| format_for_error(m))
            .collect()
    }

    /// Prints the held messages (see [`forward`]) received since `mark`: for a call that
    /// succeeded although the FMU logged an error, so that nothing it said is lost.
    #[inline]
    pub(crate) fn release_held(&self, mark: u64) {
        if self.mark() != mark {
            self.print_held_since(mark);
        }
    }

    #[cold]
    fn print_held_since(&self, mark: u64) {
        let buffer = self.buffer.lock().unwrap_or_else(|p| p.into_inner());
        for (_, m) in buffer.iter().filter(|(seq, m)| *seq >= mark && held(m)) {
            eprintln!("{m}");
        }
    }

    /// A copy of the buffered messages, oldest first.
    pub(crate) fn messages(&self) -> Vec<LogMessage> {
        let buffer = self.buffer.lock().unwrap_or_else(|p| p.into_inner());
        buffer.iter().map(|(_, m)| m.clone()).collect()
    }

    /// Forgets the buffered messages (after fmi2Reset: the instance starts over as if new).
    pub(crate) fn clear(&self) {
        self.buffer
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clear();
    }

    /// Record a message that did not come from the FMU (e.g. a rejected call), in the same buffer.
    pub(crate) fn push(&self, message: LogMessage) {
        forward(&message);
        let mut buffer = self.buffer.lock().unwrap_or_else(|p| p.into_inner());
        let seq = self.count.load(Ordering::Acquire);
        if buffer.len() == MESSAGE_CAPACITY {
            buffer.pop_front();
        }
        buffer.push_back((seq, message));
        self.count.store(seq + 1, Ordering::Release);
    }
}

fn format_for_error(m: &LogMessage) -> String {
    if m.category.is_empty() {
        m.message.clone()
    } else {
        format!("{} ({})", m.message, m.category)
    }
}

/// Print a message on the runner's log as it arrives: `[instance] status category: message`.
/// Warnings always; informational messages when verbose. Discard, error and fatal messages are
/// held: the failing call's error carries them (one report, not the message twice), and
/// [`LogEnv::release_held`] prints them if the call they came with did not fail.
fn forward(m: &LogMessage) {
    if printed_when_logged(m) {
        eprintln!("{m}");
    }
}

/// Whether the message was printed when it arrived (see [`forward`]): a master that reports an
/// FMU's messages itself (why a run ended, say) leaves these out, so that each is read once.
pub fn printed_when_logged(m: &LogMessage) -> bool {
    match m.status {
        Status::Warning => true,
        Status::Ok | Status::Pending | Status::Discard | Status::Error | Status::Fatal => verbose(),
    }
}

/// Whether [`forward`] held the message back (see [`LogEnv::release_held`]): one that reports a
/// failure and was not printed when logged.
fn held(m: &LogMessage) -> bool {
    matches!(m.status, Status::Discard | Status::Error | Status::Fatal) && !printed_when_logged(m)
}

/// Text of a C string from the FMU, tolerating NULL and invalid UTF-8.
///
/// # Safety
/// `p` is NULL or points at a NUL-terminated string valid for the duration of the call.
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: non-NULL, and the caller guarantees NUL termination and validity.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C shim with the formatted message. Never unwinds into C.
unsafe extern "C" fn log_sink(
    env: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the shim passes the FMU's strings (NUL-terminated, valid during the callback
        // per FMI 2.0 section 2.1.5) and its own formatted buffer, alive until the sink returns.
        let message = unsafe {
            LogMessage {
                instance: text(instance_name),
                status: Status::from_raw(status),
                category: text(category),
                message: text(message),
            }
        };
        if env.is_null() {
            forward(&message);
            return;
        }
        // SAFETY: the only non-NULL environment this sink is reachable through is the `LogEnv`
        // boxed in an `Instance`, which outlives the FMU instance (it is freed after
        // fmi2FreeInstance returns); it is only accessed through `&` with interior mutability.
        let env = unsafe { &*(env as *const LogEnv) };
        env.push(message);
    }));
}
