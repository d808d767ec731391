//! The runner's side of a hosted instance: starting the host process and making calls.
//!
//! Calls that only set something (values, time, states) and return nothing but their status are
//! not sent at once: they are queued and go with the next call that returns something, in one
//! round trip (the gets and sets of one communication step, a derivative evaluation's time,
//! states and derivatives). An error of a queued call is reported by the call that sent it,
//! naming the queued call's function. A host that dies or overruns the call timeout turns into
//! an [`FmiError`] with `crashed` set, naming the function it was executing. A CoSimulation
//! instance that nothing feeds steps ahead, a chunk of steps per round trip ([`super::plan`]).

use std::collections::VecDeque;
use std::ffi::OsString;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use super::plan::{self, Planned};
use super::shm::{self, Direction, Region};
use super::wire::{Put, Reader, function_name, op};
use crate::importer::{FmiError, Fmu, Interface, LogMessage, RealRef, Status};

/// How long the runner spins for an answer before it sleeps (an FMU call usually takes a few
/// microseconds; sleeping and being woken costs tens).
const SPIN: Duration = Duration::from_micros(100);
/// How often a sleeping runner checks that the host is alive.
const POLL: Duration = Duration::from_millis(10);
/// Queued calls are sent when their arguments reach this size.
const FLUSH_BYTES: usize = 1 << 20;
/// How long an instance being dropped may take to terminate and free before its host is killed.
const FREE_GRACE: Duration = Duration::from_secs(5);

/// How isolated instances are run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostOptions {
    /// A call that does not return within this time ends the host (killed) and fails; default
    /// off (wait as long as the host lives).
    pub call_timeout: Option<Duration>,
}

/// The program started as the host and the arguments it takes before `__host`.
static PROGRAM: Mutex<Option<(PathBuf, Vec<OsString>)>> = Mutex::new(None);

/// The program to start as the host: the runner binary (it has the hidden `__host` mode). By
/// default the environment variable RUNNER_HOST_PROGRAM, else this process's executable when it
/// is the runner, else a `runner` next to it or one folder up (a test binary in target/*/deps).
/// A library user that is not the runner sets it here (or with [`set_program_with_args`]).
pub fn set_program(path: PathBuf) {
    set_program_with_args(path, Vec::new());
}

/// The host is `path ARGS... __host FD FOLDER ...`: a program that serves hosts after leading
/// arguments of its own, such as the Python interpreter (`python -c ...`, see the Python
/// package's `fmi_runner._host`), which calls [`crate::host::serve`] with what follows `__host`.
/// RUNNER_HOST_PROGRAM, when set, still wins (with no leading arguments).
pub fn set_program_with_args(path: PathBuf, args: Vec<OsString>) {
    *PROGRAM.lock().unwrap_or_else(|p| p.into_inner()) = Some((path, args));
}

fn program() -> Result<(PathBuf, Vec<OsString>), String> {
    if let Some(p) = std::env::var_os("RUNNER_HOST_PROGRAM") {
        return Ok((PathBuf::from(p), Vec::new()));
    }
    if let Some(p) = PROGRAM.lock().unwrap_or_else(|p| p.into_inner()).clone() {
        return Ok(p);
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the runner binary: {e}"))?;
    if exe.file_stem().is_some_and(|s| s == "runner") {
        return Ok((exe, Vec::new()));
    }
    let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    for candidate in [dir.join("runner"), dir.join("..").join("runner")] {
        if candidate.is_file() {
            return Ok((candidate, Vec::new()));
        }
    }
    Err(format!(
        "cannot find the runner binary to host the instance (this program is {}): set \
         RUNNER_HOST_PROGRAM to it",
        exe.display()
    ))
}

/// One FMU instance living in its own host process.
pub struct HostedInstance {
    pub(super) name: String,
    pub(super) interface: Interface,
    child: Child,
    pub(super) region: Region,
    /// The last answer's sequence number.
    seen: u32,
    /// The calls not sent yet (`u32` count, then the calls) and their operation codes.
    batch: Vec<u8>,
    pub(super) ops: Vec<u8>,
    /// The operation codes of the batch in flight (sent, answer not read).
    pub(super) in_flight: Vec<u8>,
    pub(super) response: Vec<u8>,
    call_timeout: Option<Duration>,
    /// Set once the host is gone: every later call fails with this.
    pub(super) crashed: Option<FmiError>,
    /// The steps the master planned, and how far they are (see [`super::plan`]).
    pub(super) plan: Option<Planned>,
    /// The error the call being queued gets when it sends (it left the plan where it may not).
    pub(super) refused: Option<FmiError>,
    /// A step started ([`Self::start_do_step`]) and answered by the plan.
    pub(super) planned_result: Option<Result<crate::importer::StepResult, FmiError>>,
    /// Read-ahead: the fmi2GetReal reads made since the last fmi2DoStep (their value
    /// references, in order); the next step reads them again in its own round trip ...
    reads: Vec<Vec<u32>>,
    /// ... and here are their values, consumed in order by identical reads while no other
    /// call is made (any other call drops them: the values could have changed).
    ahead: Vec<(Vec<u32>, Vec<f64>)>,
    ahead_next: usize,
    /// The reads sent with the step in flight.
    ahead_sent: Vec<Vec<u32>>,
    /// The FMU's recent log messages (as many as in process), sent by the host after each batch.
    messages: VecDeque<LogMessage>,
    /// What the host said when it had instantiated (the in-process instance's answers).
    can_get_and_set_state: bool,
    has_directional_derivative: bool,
}

/// Reads remembered for the read-ahead, at most.
const READS_AHEAD: usize = 8;

impl std::fmt::Debug for HostedInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HostedInstance")
            .field("name", &self.name)
            .field("interface", &self.interface)
            .field("pid", &self.child.id())
            .finish_non_exhaustive()
    }
}

impl HostedInstance {
    /// Starts a host process for an instance of `fmu` and instantiates it there.
    pub fn start(
        fmu: &Fmu,
        name: &str,
        interface: Interface,
        logging: bool,
        options: &HostOptions,
    ) -> Result<HostedInstance, FmiError> {
        let refuse = |message: String| FmiError {
            instance: name.to_owned(),
            function: "fmi2Instantiate",
            status: Status::Error,
            messages: vec![message],
            crashed: false,
        };
        let (program, leading) = program().map_err(refuse)?;
        let region = Region::create()
            .map_err(|e| refuse(format!("cannot create the shared memory of the host: {e}")))?;
        let mut command = Command::new(&program);
        command
            .args(&leading)
            .arg(super::HOST_MODE)
            .arg(region.fd().to_string())
            .arg(fmu.directory())
            .arg(match interface {
                Interface::ModelExchange => "me",
                Interface::CoSimulation => "cs",
            })
            .arg(name)
            .arg(if logging { "1" } else { "0" })
            .arg(if crate::importer::verbose() { "1" } else { "0" })
            .stdin(Stdio::null());
        // What the FMU prints goes where its log messages go: stdout stays the runner's.
        if let Ok(stderr) = std::os::fd::AsFd::as_fd(&std::io::stderr()).try_clone_to_owned() {
            command.stdout(Stdio::from(stderr));
        }
        let child = shm::spawn_with_fd(&mut command, region.fd())
            .map_err(|e| refuse(format!("cannot start the host {}: {e}", program.display())))?;
        let mut hosted = HostedInstance {
            name: name.to_owned(),
            interface,
            child,
            region,
            seen: 0,
            batch: Vec::with_capacity(1 << 12),
            ops: Vec::new(),
            in_flight: vec![],
            response: Vec::with_capacity(1 << 12),
            call_timeout: options.call_timeout,
            crashed: None,
            plan: None,
            refused: None,
            planned_result: None,
            reads: Vec::new(),
            ahead: Vec::new(),
            ahead_next: 0,
            ahead_sent: Vec::new(),
            can_get_and_set_state: false,
            has_directional_derivative: false,
            messages: VecDeque::new(),
        };
        hosted.batch.put_u32(0);
        // The host answers once it has instantiated (or failed to).
        hosted.in_flight.push(u8::MAX);
        let at = hosted.receive()?;
        let mut r = Reader::new(&hosted.response[at..]);
        match (r.bool(), r.bool()) {
            (Ok(state), Ok(derivative)) => {
                hosted.can_get_and_set_state = state;
                hosted.has_directional_derivative = derivative;
            }
            _ => return Err(refuse("the host's first answer is malformed".to_owned())),
        }
        Ok(hosted)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The FMU's recent messages (at most the last 64), oldest first.
    pub fn last_messages(&self) -> Vec<LogMessage> {
        self.messages.iter().cloned().collect()
    }

    /// Moves the log messages at the end of an answer into `messages`, leaving the answers.
    fn take_messages(&mut self) {
        let n = self.response.len();
        if n < 4 {
            return;
        }
        let mut r = Reader::new(&self.response[n - 4..]);
        let at = r.u32().unwrap_or(0) as usize;
        if at > n - 4 {
            return;
        }
        if let Ok(new) = Reader::new(&self.response[at..n - 4]).messages() {
            self.remember(new);
        }
        self.response.truncate(at);
    }

    /// Adds the FMU's new messages to its recent ones.
    pub(super) fn remember(&mut self, new: Vec<LogMessage>) {
        for m in new {
            if self.messages.len() == crate::importer::MESSAGE_CAPACITY {
                self.messages.pop_front();
            }
            self.messages.push_back(m);
        }
    }

    /// Whether the FMU can get and set its state (the host's instance said so).
    pub fn can_get_and_set_state(&self) -> bool {
        self.can_get_and_set_state
    }

    /// Whether the FMU's library exports fmi2GetDirectionalDerivative.
    pub fn has_directional_derivative(&self) -> bool {
        self.has_directional_derivative
    }

    pub(crate) fn response_bytes(&self) -> &[u8] {
        &self.response
    }

    pub(crate) fn response_mut(&mut self) -> &mut Vec<u8> {
        &mut self.response
    }

    pub fn interface(&self) -> Interface {
        self.interface
    }

    /// Queues a call: its operation code now, its arguments appended by the caller to the
    /// returned buffer.
    pub(crate) fn push(&mut self, code: u8) -> &mut Vec<u8> {
        self.off_plan(code);
        self.ahead.clear();
        self.ahead_next = 0;
        self.ops.push(code);
        self.batch.put_u8(code);
        &mut self.batch
    }

    /// After [`push`](Self::push) of a call that returns nothing but its status: leave it
    /// queued (sent with the next call that returns something).
    pub(crate) fn queued(&mut self) -> Result<(), FmiError> {
        if let Some(e) = &self.crashed {
            return Err(e.clone());
        }
        if let Some(e) = self.refused.take() {
            self.ops.clear();
            self.batch.truncate(4);
            return Err(e);
        }
        if self.batch.len() >= FLUSH_BYTES {
            self.call()?;
        }
        Ok(())
    }

    /// Sends the queued calls and waits for the answers; the reader is positioned at the last
    /// call's results.
    pub(crate) fn call(&mut self) -> Result<Reader<'_>, FmiError> {
        self.send()?;
        let at = self.receive()?;
        Ok(Reader::new(&self.response[at..]))
    }

    /// Sends the queued calls without waiting: [`receive`](Self::receive) collects the answer.
    /// Used to step many hosted instances at once.
    pub(crate) fn send(&mut self) -> Result<(), FmiError> {
        if let Some(e) = self.crashed.clone().or_else(|| self.refused.take()) {
            self.ops.clear();
            self.batch.truncate(4);
            return Err(e);
        }
        plan::count(|s| s.requests += 1);
        let count = self.ops.len() as u32;
        self.batch[..4].copy_from_slice(&count.to_le_bytes());
        let written = self.region.write(Direction::ToHost, &self.batch);
        self.batch.truncate(4);
        std::mem::swap(&mut self.in_flight, &mut self.ops);
        self.ops.clear();
        if let Err(e) = written {
            let function = function_name(*self.in_flight.last().unwrap_or(&0));
            self.in_flight.clear();
            return Err(FmiError {
                instance: self.name.clone(),
                function,
                status: Status::Error,
                messages: vec![format!(
                    "too many values for one call to a hosted instance: {e}"
                )],
                crashed: false,
            });
        }
        self.region.post(Direction::ToHost);
        Ok(())
    }

    /// Waits for the answer to the batch in flight; the offset of the last call's results in
    /// `self.response`.
    pub(crate) fn receive(&mut self) -> Result<usize, FmiError> {
        if let Err(cause) = self.wait_answer() {
            return Err(self.crash(cause));
        }
        self.region.read(Direction::ToRunner, &mut self.response);
        self.take_messages();
        let ops = std::mem::take(&mut self.in_flight);
        let result = self.parse(&ops);
        self.in_flight = ops;
        self.in_flight.clear();
        result
    }

    /// Waits for the host's answer; Err(cause) when the host died or overran the call timeout
    /// (then killed). The timeout counts from the start of the wait or from the last call the
    /// host published as completed (planned steps, see [`super::plan`]), whichever is later.
    pub(super) fn wait_answer(&mut self) -> Result<(), String> {
        let mut started = Instant::now();
        let mut progress = self.region.progress();
        let mut spin = SPIN;
        loop {
            if let Some(seq) = self.region.wait(Direction::ToRunner, self.seen, spin, POLL) {
                self.seen = seq;
                return Ok(());
            }
            spin = Duration::ZERO;
            if let Ok(Some(status)) = self.child.try_wait() {
                return Err(exit_cause(status));
            }
            if self.region.progress() != progress {
                progress = self.region.progress();
                started = Instant::now();
            }
            if let Some(limit) = self.call_timeout
                && started.elapsed() > limit
            {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return Err(format!(
                    "no return within {} s (the call timeout); the host process was killed",
                    limit.as_secs_f64()
                ));
            }
        }
    }

    fn parse(&self, ops: &[u8]) -> Result<usize, FmiError> {
        let malformed = || FmiError {
            instance: self.name.clone(),
            function: function_name(*ops.last().unwrap_or(&0)),
            status: Status::Fatal,
            messages: vec!["the host's answer is malformed (a bug in the runner)".to_owned()],
            crashed: false,
        };
        let mut r = Reader::new(&self.response);
        for k in 0..ops.len() {
            let at = r.position();
            match r.u8().map_err(|_| malformed())? {
                // The first call that is not a queued one is the call made; calls after it
                // are reads ahead (see `finish_read_ahead`).
                0 if k + 1 == ops.len() || !op::is_queued(ops[k]) => return Ok(at + 1),
                // A queued call: it returns nothing.
                0 => {}
                _ => return Err(r.error(&self.name).map_err(|_| malformed())?),
            }
        }
        Err(malformed())
    }

    /// A read of `vrs` answered from the values read ahead with the last step: true when
    /// `out` was filled so. Every read is remembered for the next step's read-ahead.
    pub(crate) fn read_ahead(&mut self, vrs: &[RealRef], out: &mut [f64]) -> bool {
        if self.reads.len() < READS_AHEAD {
            self.reads.push(vrs.iter().map(|v| v.0).collect());
        }
        let same = |ahead: &[u32]| {
            ahead.len() == vrs.len() && ahead.iter().zip(vrs).all(|(a, v)| *a == v.0)
        };
        match self.ahead.get(self.ahead_next) {
            Some((ahead_vrs, values)) if self.ops.is_empty() && same(ahead_vrs) => {
                out.copy_from_slice(values);
                self.ahead_next += 1;
                true
            }
            _ => false,
        }
    }

    /// Queues, after the step just pushed, the reads made since the previous step.
    pub(crate) fn queue_read_ahead(&mut self) {
        let reads = std::mem::take(&mut self.reads);
        for vrs in &reads {
            self.ops.push(op::GET_REAL);
            self.batch.put_u8(op::GET_REAL);
            self.batch.put_u32s(vrs.iter().copied());
        }
        self.ahead_sent = reads;
    }

    /// Takes the values read ahead from the step's answer (after the step's own results);
    /// a read that failed ends them (the read made later fails the same way, in its turn).
    pub(crate) fn finish_read_ahead(&mut self, r: &mut Reader<'_>) {
        self.ahead.clear();
        self.ahead_next = 0;
        for vrs in std::mem::take(&mut self.ahead_sent) {
            let mut values = Vec::with_capacity(vrs.len());
            match r.u8() {
                Ok(0) if r.f64s_into(&mut values).is_ok() && values.len() == vrs.len() => {
                    self.ahead.push((vrs, values))
                }
                _ => break,
            }
        }
    }

    /// The error for a host that is gone, remembered for every later call.
    fn crash(&mut self, cause: String) -> FmiError {
        let index = self.region.current_call() as usize;
        let function = match self.in_flight.get(index).or(self.in_flight.last()) {
            Some(&u8::MAX) | None => "fmi2Instantiate",
            Some(&code) => function_name(code),
        };
        let error = FmiError {
            instance: self.name.clone(),
            function,
            status: Status::Fatal,
            messages: vec![cause],
            crashed: true,
        };
        self.in_flight.clear();
        self.crashed = Some(error.clone());
        error
    }
}

/// Why a host process ended, as the error says it: "SIGSEGV", "the FMU's process exited ...".
fn exit_cause(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.signal(), status.code()) {
        (Some(signal), _) => shm::signal_name(signal),
        (None, Some(code)) => format!("the host process exited with status {code} during the call"),
        (None, None) => format!("the host process ended ({status})"),
    }
}

impl Drop for HostedInstance {
    fn drop(&mut self) {
        if self.crashed.is_none() {
            // fmi2Terminate (when initialised) and fmi2FreeInstance in the host, which then
            // exits; queued calls go first (their errors no longer matter), and planned steps
            // in flight are waited for.
            self.call_timeout = Some(self.call_timeout.map_or(FREE_GRACE, |t| t.min(FREE_GRACE)));
            self.push(op::FREE);
            let _ = self.call();
        }
        if !matches!(self.child.try_wait(), Ok(Some(_))) {
            let deadline = Instant::now() + Duration::from_millis(200);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
