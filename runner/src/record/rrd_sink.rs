//! The `.rrd` file writer behind [`super::RerunRecorder`]: a Rerun [`LogSink`] that encodes the
//! recording's messages on a writer thread, with the chunk compression chosen by the caller.
//!
//! Why not Rerun's own `FileSink`: in rerun 0.36 it always LZ4-compresses every chunk, and
//! compressing is the largest single cost of recording. LZ4 runs on the writer thread, so with a
//! core to spare it costs no wall time and makes the file markedly smaller (the figures are in
//! BENCHMARKS.md, "Figures behind design choices"): it is the default. [`Compression::None`]
//! is for a machine without a core to spare. The file format is the same either way (the stream header says
//! which), and every reader of `.rrd` files (the viewer, `rerun rrd`, rerun-sdk) reads both.
//!
//! Errors: the first failure to write (a full disk, say) is kept and returned by every later
//! [`LogSink::flush_blocking`], so the recorder's periodic flush reports it during the run; a
//! failure while writing the footer at the end is available from [`SinkFailure::take`].

use std::io::BufWriter;
use std::path::Path;
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::log::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};

/// How the chunks of a recording are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Chunks as they are: the least CPU time.
    None,
    /// Each chunk LZ4-compressed (what Rerun's own file sink writes): smaller files.
    #[default]
    Lz4,
}

/// Messages queued for the writer thread at most (then `send` blocks: back-pressure). A message
/// is mostly one chunk of up to 4096 rows (~100 KiB): a long run whose writer falls behind (LZ4
/// on a busy machine) holds at most a few MiB here, so memory stays flat in the run's length.
const QUEUE: usize = 16;

/// Bytes buffered between the encoder and the file.
const WRITE_BUFFER: usize = 1 << 20;

enum Command {
    Write(Box<LogMsg>),
    Flush(std::sync::mpsc::Sender<Result<(), String>>),
}

/// The first error of the writer thread, shared with whoever wants to report it.
#[derive(Clone, Default)]
pub struct SinkFailure(Arc<Mutex<Option<String>>>);

impl SinkFailure {
    fn set(&self, message: String) {
        let mut slot = self
            .0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        slot.get_or_insert(message);
    }

    fn get(&self) -> Option<String> {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
    }

    /// The first write error, if any (and forgets it).
    pub fn take(&self) -> Option<String> {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .take()
    }
}

/// Streams a recording to one `.rrd` file. Dropping it (Rerun drops its sink when the last
/// handle of the recording stream goes) writes the footer and waits for the file to be complete.
pub struct RrdFileSink {
    tx: Mutex<Option<SyncSender<Command>>>,
    writer: Option<JoinHandle<()>>,
    failure: SinkFailure,
}

impl RrdFileSink {
    /// Creates (truncates) the file now, so that a path that cannot be written fails before a run.
    pub fn create(path: &Path, compression: Compression) -> std::io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let options = match compression {
            Compression::None => EncodingOptions::PROTOBUF_UNCOMPRESSED,
            Compression::Lz4 => EncodingOptions::PROTOBUF_COMPRESSED,
        };
        let version = rerun::build_info().version;
        let encoder = Encoder::new_eager(
            version,
            options,
            BufWriter::with_capacity(WRITE_BUFFER, file),
        )
        .map_err(std::io::Error::other)?;
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let failure = SinkFailure::default();
        let writer = std::thread::Builder::new()
            .name("rrd_writer".into())
            .spawn({
                let failure = failure.clone();
                move || write_messages(encoder, rx, failure)
            })?;
        Ok(RrdFileSink {
            tx: Mutex::new(Some(tx)),
            writer: Some(writer),
            failure,
        })
    }

    /// A handle on the writer's first error, which stays valid after the sink is gone.
    pub fn failure(&self) -> SinkFailure {
        self.failure.clone()
    }

    fn sender(&self) -> Option<SyncSender<Command>> {
        self.tx
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
    }
}

/// The writer thread: encodes messages in order until the sink is dropped, then the footer.
fn write_messages(
    mut encoder: Encoder<BufWriter<std::fs::File>>,
    rx: Receiver<Command>,
    failure: SinkFailure,
) {
    // The recorder puts the path in front of the message.
    let describe = |e: &dyn std::fmt::Display| e.to_string();
    let mut failed = false;
    for command in rx {
        match command {
            // After a failure nothing more is written (the file would be inconsistent); the
            // messages are still taken off the queue so that the simulation is never blocked.
            Command::Write(_) if failed => {}
            Command::Write(message) => {
                if let Err(e) = encoder.append(&message) {
                    failure.set(describe(&e));
                    failed = true;
                }
            }
            Command::Flush(done) => {
                if !failed && let Err(e) = encoder.flush_blocking() {
                    failure.set(describe(&e));
                    failed = true;
                }
                let _ = done.send(failure.get().map_or(Ok(()), Err));
            }
        }
    }
    if !failed {
        // The footer (an index of the chunks), then everything buffered, to the file.
        if let Err(e) = encoder.finish().and_then(|()| encoder.flush_blocking()) {
            failure.set(describe(&e));
        }
    }
}

impl LogSink for RrdFileSink {
    fn send(&self, msg: LogMsg) {
        if let Some(tx) = self.sender() {
            // A closed channel means the writer is gone (it only ends when the sink drops).
            let _ = tx.send(Command::Write(Box::new(msg)));
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        let Some(tx) = self.sender() else {
            return Err(SinkFlushError::failed("the .rrd writer is closed"));
        };
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        tx.send(Command::Flush(done_tx))
            .map_err(|_| SinkFlushError::failed("the .rrd writer stopped"))?;
        match done_rx.recv_timeout(timeout) {
            Ok(result) => result.map_err(SinkFlushError::failed),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Err(SinkFlushError::Timeout),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                Err(SinkFlushError::failed("the .rrd writer stopped"))
            }
        }
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        // Like any file: the footer is written when the sink is dropped.
        true
    }
}

impl Drop for RrdFileSink {
    fn drop(&mut self) {
        // Closing the channel ends the writer's loop; joining waits for the footer.
        self.tx
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .take();
        if let Some(writer) = self.writer.take()
            && writer.join().is_err()
        {
            self.failure.set("the .rrd writer thread panicked".into());
        }
    }
}
