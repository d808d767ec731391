//! The messages of the channel: a request is a batch of calls, the response their answers.
//!
//! Request: `u32 count`, then per call `u8 op` and its arguments. Response: per call executed,
//! `u8 0` and its results, or `u8 1` and the error (the host stops at the first error); then the
//! log messages the FMU sent during the batch, and the `u32` offset of those messages. Numbers
//! are little-endian; a slice is its `u32` length, then its elements; a string is its bytes.
//! The runner and the host are the same binary, so the two sides always agree on the layout.
//!
//! Planned steps (`op::STEPS`, alone in its request: the plan, the first step's index and time,
//! the number of steps, the reads) are answered per step: the step's answer, each read's, then
//! the step's log messages (see `host::plan` and `host::child`); the trailer has no messages.

use crate::importer::{FmiError, LogMessage, Status, StepResult};

/// The calls, by operation code; the names are the FMI functions they make.
pub(crate) mod op {
    pub const SETUP_EXPERIMENT: u8 = 0;
    pub const ENTER_INITIALIZATION_MODE: u8 = 1;
    pub const EXIT_INITIALIZATION_MODE: u8 = 2;
    pub const TERMINATE: u8 = 3;
    pub const RESET: u8 = 4;
    pub const SET_DEBUG_LOGGING: u8 = 5;
    pub const GET_REAL: u8 = 6;
    pub const SET_REAL: u8 = 7;
    pub const GET_INTEGER: u8 = 8;
    pub const SET_INTEGER: u8 = 9;
    pub const GET_BOOLEAN: u8 = 10;
    pub const SET_BOOLEAN: u8 = 11;
    pub const GET_STRING: u8 = 12;
    pub const SET_STRING: u8 = 13;
    pub const ENTER_EVENT_MODE: u8 = 14;
    pub const NEW_DISCRETE_STATES: u8 = 15;
    pub const ENTER_CONTINUOUS_TIME_MODE: u8 = 16;
    pub const COMPLETED_INTEGRATOR_STEP: u8 = 17;
    pub const SET_TIME: u8 = 18;
    pub const SET_CONTINUOUS_STATES: u8 = 19;
    pub const GET_CONTINUOUS_STATES: u8 = 20;
    pub const GET_DERIVATIVES: u8 = 21;
    pub const GET_EVENT_INDICATORS: u8 = 22;
    pub const GET_NOMINALS: u8 = 23;
    pub const DO_STEP: u8 = 24;
    /// fmi2Terminate if needed, fmi2FreeInstance, and the host exits.
    pub const FREE: u8 = 25;
    pub const SAVE_STATE: u8 = 26;
    pub const RESTORE_STATE: u8 = 27;
    pub const GET_DIRECTIONAL_DERIVATIVE: u8 = 28;
    /// Planned steps, each followed by the planned reads (see `host::plan`).
    pub const STEPS: u8 = 29;

    /// The calls that return nothing but their status, queued by the runner until a call that
    /// returns something (see `host::client`).
    pub fn is_queued(code: u8) -> bool {
        matches!(
            code,
            SET_REAL | SET_INTEGER | SET_BOOLEAN | SET_STRING | SET_TIME | SET_CONTINUOUS_STATES
        )
    }
}

const NAMES: [&str; 30] = [
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2SetDebugLogging",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2GetInteger",
    "fmi2SetInteger",
    "fmi2GetBoolean",
    "fmi2SetBoolean",
    "fmi2GetString",
    "fmi2SetString",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2DoStep",
    "fmi2FreeInstance",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2DoStep",
];

/// The FMI function an operation makes ("fmi2DoStep").
pub(crate) fn function_name(op: u8) -> &'static str {
    NAMES.get(op as usize).copied().unwrap_or("an unknown call")
}

/// The static name of a function the host reported (errors carry `&'static str`).
pub(crate) fn static_name(name: &str) -> &'static str {
    match name {
        "fmi2Instantiate" => "fmi2Instantiate",
        _ => NAMES
            .iter()
            .find(|n| **n == name)
            .copied()
            .unwrap_or("an FMI function"),
    }
}

/// A status crosses as its fmi2Status number.
fn status_code(s: Status) -> u8 {
    s as u8
}

/// Appending values to a message.
pub(crate) trait Put {
    fn put_u8(&mut self, v: u8);
    fn put_u32(&mut self, v: u32);
    fn put_f64(&mut self, v: f64);
    fn put_u64(&mut self, v: u64);
    fn put_bool(&mut self, v: bool) {
        self.put_u8(v as u8);
    }
    fn put_str(&mut self, s: &str);
    fn put_f64s(&mut self, v: &[f64]);
    fn put_u32s(&mut self, v: impl ExactSizeIterator<Item = u32>);
    fn put_i32s(&mut self, v: &[i32]);
    fn put_bools(&mut self, v: &[bool]);
    fn put_strs<S: AsRef<str>>(&mut self, v: &[S]);
    fn put_status(&mut self, s: Status) {
        self.put_u8(status_code(s));
    }
    fn put_messages(&mut self, messages: &[LogMessage]);
    /// An fmi2DoStep's result: `u8 0`, or `u8 1`, the last successful time (flag, number) and
    /// the terminated flag.
    fn put_step(&mut self, step: &StepResult) {
        match *step {
            StepResult::Completed => self.put_u8(0),
            StepResult::Discarded {
                last_successful_time,
                terminated,
            } => {
                self.put_u8(1);
                self.put_bool(last_successful_time.is_some());
                self.put_f64(last_successful_time.unwrap_or(0.0));
                self.put_bool(terminated);
            }
        }
    }
    /// A failed call: `u8 1`, the function, the status and the messages.
    fn put_error(&mut self, e: &FmiError) {
        self.put_u8(1);
        self.put_str(e.function);
        self.put_status(e.status);
        self.put_strs(&e.messages);
    }
}

impl Put for Vec<u8> {
    fn put_u8(&mut self, v: u8) {
        self.push(v);
    }
    fn put_u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_f64(&mut self, v: f64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_str(&mut self, s: &str) {
        self.put_u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn put_f64s(&mut self, v: &[f64]) {
        self.put_u32(v.len() as u32);
        self.reserve(8 * v.len());
        for x in v {
            self.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn put_u32s(&mut self, v: impl ExactSizeIterator<Item = u32>) {
        self.put_u32(v.len() as u32);
        self.reserve(4 * v.len());
        for x in v {
            self.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn put_i32s(&mut self, v: &[i32]) {
        self.put_u32s(v.iter().map(|x| *x as u32));
    }
    fn put_bools(&mut self, v: &[bool]) {
        self.put_u32(v.len() as u32);
        self.extend(v.iter().map(|b| *b as u8));
    }
    fn put_strs<S: AsRef<str>>(&mut self, v: &[S]) {
        self.put_u32(v.len() as u32);
        for s in v {
            self.put_str(s.as_ref());
        }
    }
    fn put_messages(&mut self, messages: &[LogMessage]) {
        self.put_u32(messages.len() as u32);
        for m in messages {
            self.put_str(&m.instance);
            self.put_status(m.status);
            self.put_str(&m.category);
            self.put_str(&m.message);
        }
    }
}

/// A message that does not parse: a bug or a host that died mid-write; reported as such.
#[derive(Debug)]
pub(crate) struct Malformed;

/// Reading values off a message, in the order they were put.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes, at: 0 }
    }

    /// How many bytes were read so far.
    pub(crate) fn position(&self) -> usize {
        self.at
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], Malformed> {
        let end = self.at.checked_add(n).ok_or(Malformed)?;
        let slice = self.bytes.get(self.at..end).ok_or(Malformed)?;
        self.at = end;
        Ok(slice)
    }

    pub(crate) fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take(1)?[0])
    }

    pub(crate) fn u32(&mut self) -> Result<u32, Malformed> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub(crate) fn u64(&mut self) -> Result<u64, Malformed> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }

    /// Whether every byte was read.
    pub(crate) fn is_empty(&self) -> bool {
        self.at >= self.bytes.len()
    }

    /// An fmi2DoStep's result, as [`Put::put_step`] wrote it.
    pub(crate) fn step(&mut self) -> Result<StepResult, Malformed> {
        Ok(match self.u8()? {
            0 => StepResult::Completed,
            _ => {
                let (defined, time) = (self.bool()?, self.f64()?);
                StepResult::Discarded {
                    last_successful_time: defined.then_some(time),
                    terminated: self.bool()?,
                }
            }
        })
    }

    /// A failed call of `instance` after its `u8 1`, as [`Put::put_error`] wrote it.
    pub(crate) fn error(&mut self, instance: &str) -> Result<FmiError, Malformed> {
        let function = self.string()?;
        Ok(FmiError {
            instance: instance.to_owned(),
            function: static_name(&function),
            status: self.status()?,
            messages: self.strings()?,
            crashed: false,
        })
    }

    pub(crate) fn f64(&mut self) -> Result<f64, Malformed> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    pub(crate) fn bool(&mut self) -> Result<bool, Malformed> {
        Ok(self.u8()? != 0)
    }

    pub(crate) fn string(&mut self) -> Result<String, Malformed> {
        let n = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }

    /// A slice of f64 into `out` (replacing its contents).
    pub(crate) fn f64s_into(&mut self, out: &mut Vec<f64>) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        let bytes = self.take(8 * n)?;
        out.clear();
        out.extend(bytes.chunks_exact(8).map(|c| {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            f64::from_le_bytes(a)
        }));
        Ok(())
    }

    /// A slice of f64 written into `out`, which must have its length.
    pub(crate) fn f64s_to(&mut self, out: &mut [f64]) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        if n != out.len() {
            return Err(Malformed);
        }
        for (o, c) in out.iter_mut().zip(self.take(8 * n)?.chunks_exact(8)) {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            *o = f64::from_le_bytes(a);
        }
        Ok(())
    }

    pub(crate) fn u32s_into(&mut self, out: &mut Vec<u32>) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        let bytes = self.take(4 * n)?;
        out.clear();
        out.extend(
            bytes
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
        Ok(())
    }

    pub(crate) fn i32s_to(&mut self, out: &mut [i32]) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        if n != out.len() {
            return Err(Malformed);
        }
        for (o, c) in out.iter_mut().zip(self.take(4 * n)?.chunks_exact(4)) {
            *o = i32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Ok(())
    }

    pub(crate) fn bools_into(&mut self, out: &mut Vec<bool>) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        out.clear();
        out.extend(self.take(n)?.iter().map(|b| *b != 0));
        Ok(())
    }

    pub(crate) fn bools_to(&mut self, out: &mut [bool]) -> Result<(), Malformed> {
        let n = self.u32()? as usize;
        if n != out.len() {
            return Err(Malformed);
        }
        for (o, b) in out.iter_mut().zip(self.take(n)?) {
            *o = *b != 0;
        }
        Ok(())
    }

    pub(crate) fn strings(&mut self) -> Result<Vec<String>, Malformed> {
        let n = self.u32()? as usize;
        (0..n).map(|_| self.string()).collect()
    }

    pub(crate) fn status(&mut self) -> Result<Status, Malformed> {
        Ok(Status::from_raw(self.u8()? as i32))
    }

    pub(crate) fn messages(&mut self) -> Result<Vec<LogMessage>, Malformed> {
        let n = self.u32()? as usize;
        (0..n)
            .map(|_| {
                Ok(LogMessage {
                    instance: self.string()?,
                    status: self.status()?,
                    category: self.string()?,
                    message: self.string()?,
                })
            })
            .collect()
    }
}
