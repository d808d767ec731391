//! Watching a run live: pacing against the wall clock, and streaming to a Rerun viewer beside
//! the file.
//!
//! - [`Pacer`] / [`Paced`]: each sample at simulated time t waits for the wall-clock instant
//!   t0_wall + (t - t0) / factor. The instants are absolute (never a sleep per step), so the
//!   small overshoot of each sleep never accumulates: a long run does not drift. When the
//!   simulation cannot keep up it says so once and carries on as fast as it can, catching up
//!   if it can. [`crate::system::run`] wraps the observers in [`Paced`] when the run settings
//!   ask for real time; the masters know nothing of it.
//! - [`Viewer`] / `LiveSink` (feature `rerun`): the recording's messages go to a viewer over
//!   gRPC on a thread of their own. The file never waits for the viewer and never fails because
//!   of it: a viewer that is not there, stalls or goes away is a warning on stderr.

use std::time::{Duration, Instant};

use super::{Observer, RecordError, Signal};

/// How far behind the wall clock [s] a paced run may fall before it says it cannot keep up.
pub const BEHIND_WARNING_S: f64 = 0.1;

/// What pacing achieved over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacingReport {
    /// The factor asked for (simulated seconds per wall-clock second).
    pub factor: f64,
    /// Simulated time over wall-clock time from the first sample to the last.
    pub achieved: f64,
    /// The largest lag [s of wall clock] of a sample behind its instant.
    pub max_lag_s: f64,
    /// The lag of the last sample [s].
    pub final_lag_s: f64,
    /// Where the run first fell more than [`BEHIND_WARNING_S`] behind: (t [s], lag [s]).
    pub fell_behind: Option<(f64, f64)>,
}

/// Paces samples against the wall clock (see the module documentation).
#[derive(Debug, Clone)]
pub struct Pacer {
    factor: f64,
    /// The first sample's simulated and wall-clock time.
    origin: Option<(f64, Instant)>,
    last: Option<(f64, Instant)>,
    max_lag_s: f64,
    final_lag_s: f64,
    fell_behind: Option<(f64, f64)>,
    /// Print the "cannot keep up" warning on stderr (off in tests and benchmarks that read the
    /// report instead).
    warn: bool,
}

impl Pacer {
    /// `factor` simulated seconds per wall-clock second (1: real time); positive and finite.
    pub fn new(factor: f64) -> Result<Pacer, String> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(format!(
                "real_time must be a positive factor (1 = real time), got {factor}"
            ));
        }
        Ok(Pacer {
            factor,
            origin: None,
            last: None,
            max_lag_s: 0.0,
            final_lag_s: 0.0,
            fell_behind: None,
            warn: true,
        })
    }

    /// Without the warning on stderr (the report still says it).
    pub fn quiet(mut self) -> Pacer {
        self.warn = false;
        self
    }

    /// Waits until the wall-clock instant of simulated time `t` (the first call starts the
    /// clock). A sample already late returns at once.
    pub fn pace(&mut self, t: f64) {
        let Some((t0, wall0)) = self.origin else {
            let now = Instant::now();
            self.origin = Some((t, now));
            self.last = Some((t, now));
            return;
        };
        let due_s = ((t - t0) / self.factor).max(0.0);
        let due = wall0 + Duration::from_secs_f64(due_s);
        let now = Instant::now();
        // One clock read per sample when the run is behind (an unreachable factor costs that).
        let released = if due > now {
            std::thread::sleep(due - now);
            Instant::now()
        } else {
            now
        };
        let lag_s = released.saturating_duration_since(due).as_secs_f64();
        self.max_lag_s = self.max_lag_s.max(lag_s);
        self.final_lag_s = lag_s;
        self.last = Some((t, released));
        if lag_s > BEHIND_WARNING_S && self.fell_behind.is_none() {
            self.fell_behind = Some((t, lag_s));
            if self.warn {
                let achieved = self.report().achieved;
                eprintln!(
                    "warning: real time x{}: the simulation cannot keep up: at t = {t} s it is \
                     {lag_s:.3} s behind the wall clock (achieved x{achieved:.3} so far); it \
                     goes on as fast as it can",
                    self.factor
                );
            }
        }
    }

    pub fn report(&self) -> PacingReport {
        let achieved = match (self.origin, self.last) {
            (Some((t0, wall0)), Some((t, wall))) => {
                let wall_s = wall.duration_since(wall0).as_secs_f64();
                if wall_s > 0.0 {
                    (t - t0) / wall_s
                } else {
                    f64::INFINITY
                }
            }
            _ => f64::NAN,
        };
        PacingReport {
            factor: self.factor,
            achieved,
            max_lag_s: self.max_lag_s,
            final_lag_s: self.final_lag_s,
            fell_behind: self.fell_behind,
        }
    }
}

/// An observer whose samples are paced by a [`Pacer`] before they reach it.
pub struct Paced<'a> {
    pub pacer: Pacer,
    inner: &'a mut dyn Observer,
}

impl<'a> Paced<'a> {
    pub fn new(pacer: Pacer, inner: &'a mut dyn Observer) -> Self {
        Paced { pacer, inner }
    }
}

impl Observer for Paced<'_> {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        self.inner.start(signals)
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.pacer.pace(t);
        self.inner.sample(t, values)
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        self.inner.finish()
    }
}

#[cfg(feature = "rerun")]
pub(crate) use viewer::connect;
#[cfg(feature = "rerun")]
pub use viewer::{RerunOptions, Viewer};

#[cfg(feature = "rerun")]
mod viewer {
    use std::net::{TcpStream, ToSocketAddrs};
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
    use std::sync::{Arc, Mutex};
    use std::time::{Duration, Instant};

    use rerun::external::re_uri::ProxyUri;
    use rerun::log::LogMsg;
    use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

    use super::super::{Animation, Compression, RecordError, RecordingIdentity};

    /// A live viewer to stream a recording to.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub enum Viewer {
        /// A running viewer (or `rerun --serve-grpc`): `rerun+http://HOST:PORT/proxy` or
        /// `HOST:PORT`; [`Viewer::DEFAULT_ADDRESS`] is where Rerun's own SDK connects.
        Connect(String),
        /// Start `rerun` from PATH listening on `port` (or use the viewer already listening
        /// there), then stream to it.
        Spawn { port: u16 },
    }

    impl Viewer {
        /// Rerun's default: `rerun+http://127.0.0.1:9876/proxy`.
        pub const DEFAULT_ADDRESS: &'static str = rerun::DEFAULT_CONNECT_URL;
        /// Rerun's default port, where `rerun` listens.
        pub const DEFAULT_PORT: u16 = rerun::DEFAULT_SERVER_PORT;

        /// The gRPC address, checked: a full `rerun+http(s)://HOST:PORT/proxy` URL, or
        /// `HOST:PORT` (a URL without the `/proxy` path gets it).
        pub fn url(address: &str) -> Result<ProxyUri, RecordError> {
            let a = address.trim();
            let mut url = if a.contains("://") {
                a.to_string()
            } else {
                format!("rerun+http://{a}")
            };
            if !url.ends_with("/proxy") {
                url = format!("{}/proxy", url.trim_end_matches('/'));
            }
            url.parse::<ProxyUri>().map_err(|e| {
                RecordError::Config(format!(
                    "viewer address '{address}': {e} (expected HOST:PORT or \
                     rerun+http://HOST:PORT/proxy)"
                ))
            })
        }
    }

    /// Where a Rerun recording goes and who it is: a file, a live viewer, or both.
    #[derive(Debug, Clone)]
    pub struct RerunOptions {
        pub identity: RecordingIdentity,
        /// The `.rrd` file: complete whatever happens to the viewer.
        pub file: Option<PathBuf>,
        /// A viewer to stream to; one that is absent or goes away is a warning, never an error.
        pub viewer: Option<Viewer>,
        pub animations: Vec<Animation>,
        pub compression: Compression,
    }

    impl RerunOptions {
        /// A file only, as [`super::super::RerunRecorder::create`] writes it.
        pub fn file(path: impl Into<PathBuf>, identity: RecordingIdentity) -> Self {
            RerunOptions {
                identity,
                file: Some(path.into()),
                viewer: None,
                animations: Vec::new(),
                compression: Compression::default(),
            }
        }
    }

    /// How long a spawned viewer may take to listen on its port.
    const SPAWN_WAIT: Duration = Duration::from_secs(10);
    /// The TCP check of a viewer's address before streaming to it.
    const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);
    /// Messages waiting for the viewer thread at most (a message is mostly one chunk).
    const QUEUE: usize = 256;
    /// How long `send` waits for room in the queue before it drops a message (once; later
    /// messages are dropped at once while the queue is full).
    const SEND_PATIENCE: Duration = Duration::from_millis(500);
    /// At the end, how long the viewer may take to receive what is queued for it.
    const FINAL_FLUSH: Duration = Duration::from_secs(5);

    /// Connects to the viewer now: the address is checked (an error), then the viewer's presence
    /// (a warning and no live view when it is not there).
    pub(crate) fn connect(viewer: &Viewer) -> Result<Option<LiveSink>, RecordError> {
        let url = match viewer {
            Viewer::Connect(address) => Viewer::url(address)?,
            Viewer::Spawn { port } => match spawn(*port) {
                Ok(url) => url,
                Err(message) => {
                    eprintln!(
                        "warning: cannot start the Rerun viewer: {message}; recording without the live view"
                    );
                    return Ok(None);
                }
            },
        };
        // A gRPC sink with nobody listening holds everything in memory and, once about 100
        // chunks are queued, blocks its sender and every flush forever: look before streaming.
        if !listening(&url, CONNECT_TIMEOUT) {
            eprintln!(
                "warning: no Rerun viewer listens at {url} (start one with `rerun`, or use \
                 --spawn); recording without the live view"
            );
            return Ok(None);
        }
        Ok(Some(LiveSink::start(url)))
    }

    fn listening(url: &ProxyUri, timeout: Duration) -> bool {
        let address = format!("{}:{}", url.origin.format_host(), url.origin.port);
        address.to_socket_addrs().is_ok_and(|mut addresses| {
            addresses.any(|a| TcpStream::connect_timeout(&a, timeout).is_ok())
        })
    }

    /// Starts `rerun` on `port` (unless something listens there already) and waits for it to
    /// listen.
    fn spawn(port: u16) -> Result<ProxyUri, String> {
        let options = rerun::SpawnOptions {
            port,
            ..Default::default()
        };
        let info = rerun::spawn(&options).map_err(|e| e.to_string())?;
        let url = Viewer::url(&format!("127.0.0.1:{}", info.port)).map_err(|e| e.to_string())?;
        let started = Instant::now();
        while started.elapsed() < SPAWN_WAIT {
            if listening(&url, CONNECT_TIMEOUT) {
                return Ok(url);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        Err(format!(
            "the viewer did not listen at {url} within {} s",
            SPAWN_WAIT.as_secs()
        ))
    }

    /// What the viewer thread and the sender share.
    struct Shared {
        /// Messages dropped because the viewer did not keep up.
        dropped: AtomicU64,
        /// The queue was found full: drop at once from now on while it is.
        impatient: AtomicBool,
    }

    /// Streams to a viewer through a thread of its own: `send` never blocks the recording for
    /// long (the queue is bounded, a full one drops), `flush_blocking` never waits for the
    /// viewer (the file's flushes stay the file's), and what goes wrong is one warning.
    pub(crate) struct LiveSink {
        tx: Mutex<Option<SyncSender<LogMsg>>>,
        shared: Arc<Shared>,
        /// Signals the end of the viewer thread (which is never joined: it may be stuck in a
        /// viewer that stalls, and must not hold up the end of the run).
        done: Mutex<Option<Receiver<()>>>,
        url: ProxyUri,
    }

    impl LiveSink {
        fn start(url: ProxyUri) -> LiveSink {
            let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
            let (done_tx, done) = std::sync::mpsc::channel();
            let shared = Arc::new(Shared {
                dropped: AtomicU64::new(0),
                impatient: AtomicBool::new(false),
            });
            let grpc = GrpcSink::new(url.clone());
            let spawned = std::thread::Builder::new()
                .name("rrd_viewer".into())
                .spawn({
                    let url = url.clone();
                    move || {
                        stream(grpc, rx, &url);
                        let _ = done_tx.send(());
                    }
                });
            let (tx, done) = match spawned {
                Ok(_) => (Some(tx), Some(done)),
                Err(e) => {
                    eprintln!("warning: cannot stream to the viewer at {url}: {e}");
                    (None, None)
                }
            };
            LiveSink {
                tx: Mutex::new(tx),
                shared,
                done: Mutex::new(done),
                url,
            }
        }

        fn sender(&self) -> Option<SyncSender<LogMsg>> {
            self.tx
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .clone()
        }
    }

    /// The viewer thread: sends each message until the recording ends or the viewer goes away,
    /// then gives the viewer [`FINAL_FLUSH`] to take the rest.
    fn stream(grpc: GrpcSink, rx: Receiver<LogMsg>, url: &ProxyUri) {
        let mut gone = false;
        for msg in rx {
            if gone {
                continue; // drained, so that the recording never waits
            }
            if let GrpcSinkConnectionState::Disconnected(why) = grpc.status() {
                gone = true;
                eprintln!(
                    "warning: the Rerun viewer at {url} went away{}: the live view stops here; \
                     the file recording is unaffected",
                    why.err().map_or_else(String::new, |e| format!(" ({e})"))
                );
                continue;
            }
            grpc.send(msg);
        }
        if gone {
            return;
        }
        match grpc.flush_blocking(FINAL_FLUSH) {
            Ok(()) => drop(grpc),
            Err(e) => {
                let why = match e {
                    SinkFlushError::Timeout => format!(
                        "it took more than {} s to receive the rest",
                        FINAL_FLUSH.as_secs()
                    ),
                    e => e.to_string(),
                };
                eprintln!(
                    "warning: the Rerun viewer at {url} did not get the whole recording: {why}; \
                     the file recording is unaffected"
                );
                // Dropping a gRPC sink with messages it cannot deliver waits forever.
                std::mem::forget(grpc);
            }
        }
    }

    impl LogSink for LiveSink {
        fn send(&self, msg: LogMsg) {
            let Some(tx) = self.sender() else { return };
            let mut msg = msg;
            let started = Instant::now();
            loop {
                match tx.try_send(msg) {
                    Ok(()) => {
                        self.shared.impatient.store(false, Ordering::Relaxed);
                        return;
                    }
                    Err(TrySendError::Disconnected(_)) => return,
                    Err(TrySendError::Full(m)) => {
                        if self.shared.impatient.load(Ordering::Relaxed)
                            || started.elapsed() >= SEND_PATIENCE
                        {
                            self.shared.impatient.store(true, Ordering::Relaxed);
                            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                            return;
                        }
                        msg = m;
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
            }
        }

        fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
            // The viewer is never waited for during a run: its failures are warnings.
            Ok(())
        }
    }

    impl Drop for LiveSink {
        fn drop(&mut self) {
            // Closing the queue ends the viewer thread's loop; it then flushes to the viewer.
            self.tx
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .take();
            let done = self
                .done
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .take();
            if let Some(done) = done
                && done
                    .recv_timeout(FINAL_FLUSH + Duration::from_secs(1))
                    .is_err()
            {
                eprintln!(
                    "warning: the Rerun viewer at {} does not take the recording's last messages; \
                     leaving it (the file recording is unaffected)",
                    self.url
                );
            }
            let dropped = self.shared.dropped.load(Ordering::Relaxed);
            if dropped > 0 {
                eprintln!(
                    "warning: the Rerun viewer at {} did not keep up: {dropped} messages were not \
                     streamed to it (the file recording has everything)",
                    self.url
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacing_follows_the_wall_clock_without_drift() {
        // 0.25 s simulated at factor 5 in 1 ms steps: 50 ms of wall clock.
        let mut pacer = Pacer::new(5.0).unwrap().quiet();
        let started = Instant::now();
        for k in 0..=250 {
            pacer.pace(k as f64 * 1e-3);
        }
        let wall_s = started.elapsed().as_secs_f64();
        let report = pacer.report();
        assert!(wall_s >= 0.05, "{wall_s} s");
        assert!(wall_s < 0.5, "{wall_s} s");
        assert!(report.achieved <= 5.0 * 1.0001, "{report:?}");
        assert_eq!(report.factor, 5.0);
    }

    #[test]
    fn a_run_that_cannot_keep_up_says_so_and_goes_on() {
        let mut pacer = Pacer::new(1.0).unwrap().quiet();
        pacer.pace(0.0);
        std::thread::sleep(Duration::from_millis(150));
        pacer.pace(0.001);
        let report = pacer.report();
        let (t, lag) = report.fell_behind.expect("fell behind");
        assert_eq!(t, 0.001);
        assert!(lag > BEHIND_WARNING_S, "{report:?}");
        assert!(report.achieved < 0.1, "{report:?}");
        // Later instants are still measured from the start: no waiting until it has caught up.
        let before = Instant::now();
        pacer.pace(0.1);
        assert!(before.elapsed() < Duration::from_millis(50));
    }

    #[test]
    fn bad_factors_are_rejected() {
        for f in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(Pacer::new(f).unwrap_err().contains("real_time"));
        }
    }

    #[cfg(feature = "rerun")]
    #[test]
    fn viewer_addresses() {
        assert_eq!(
            Viewer::url("127.0.0.1:9877").unwrap().to_string(),
            "rerun+http://127.0.0.1:9877/proxy"
        );
        assert_eq!(
            Viewer::url(Viewer::DEFAULT_ADDRESS).unwrap().to_string(),
            "rerun+http://127.0.0.1:9876/proxy"
        );
        assert_eq!(
            Viewer::url("rerun+http://localhost:1234")
                .unwrap()
                .to_string(),
            "rerun+http://localhost:1234/proxy"
        );
        let e = Viewer::url("ftp://x").unwrap_err().to_string();
        assert!(e.contains("'ftp://x'"), "{e}");
    }
}
