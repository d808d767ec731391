//! Rerun recordings (`.rrd`): every signal on the entity `/<instance>/<variable>`, on the
//! `sim_time` timeline, sent in columns; an embedded blueprint; animations as 2D geometry.
//!
//! The timeline: Rerun 0.36 offers sequence (integer), duration and timestamp timelines. Sim
//! time is seconds elapsed in the experiment, not a date and not a step count, so `sim_time` is a
//! duration timeline (`TimeColumn::new_duration_secs`): the viewer shows it in seconds, keeps a
//! 1 ns resolution, and its i64 nanoseconds cover +-292 years (negative start times included).
//! Samples are buffered per signal and sent every [`BLOCK_ROWS`] rows with `send_columns`
//! (never one `log` per sample); the stream's `log_time` is off.

use std::path::{Path, PathBuf};

use rerun::{
    ApplicationId, EntityPath, EntityPathPart, RecordingStream, Scalars, SeriesLines, TimeColumn,
};

use rerun::log::{Chunk, ChunkComponents, ChunkId, RowId};

use super::animation::{CartPendulumGeometry, CartTrack, log_cart_static, send_cart_frames};
use super::live::{self, RerunOptions, Viewer};
use super::rrd_blueprint::{blueprint, send_layout};
use super::rrd_sink::{Compression, RrdFileSink, SinkFailure};
use super::{Animation, Observer, RecordError, RecordingIdentity, Signal, check_sample};
use std::sync::mpsc::{Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

/// The timeline of simulation time (a duration timeline, seconds).
pub const TIMELINE: &str = "sim_time";
/// Rows buffered per signal before they are sent as one chunk.
pub const BLOCK_ROWS: usize = 4096;
/// Animation frames per second of simulation time (samples in between are not drawn).
pub const ANIMATION_FPS: f64 = 60.0;

/// Wall-clock time between two blocking flushes during a run: what reaches the file even if the
/// process dies, and when a write error (a full disk) surfaces before `finish`.
const FLUSH_INTERVAL: std::time::Duration = std::time::Duration::from_secs(1);

/// Blocks between two waits for the file writer (see `ChunkWriter::run`).
const FLUSH_BLOCKS: usize = 8;

/// Largest |t| [s] a duration timeline holds (i64 nanoseconds), with a margin.
const MAX_ABS_TIME: f64 = 9.0e9;

/// Records a run to a Rerun `.rrd` file.
///
/// All Rerun work happens on a thread of its own (`rrd_chunks`), started by `create`: making the
/// recording stream, the static data and the layout (while the FMUs load and initialise), then
/// building the chunks (row ids, Arrow arrays, animation frames) of each block of
/// [`BLOCK_ROWS`] samples and handing them to the file writer
/// ([`super::rrd_sink::RrdFileSink`], another thread). The simulation thread only appends each
/// sample to the current block, so recording overlaps with the stepping.
pub struct RerunRecorder {
    path: PathBuf,
    animations: Vec<Animation>,
    /// The line to the chunk thread (closed by `finish`).
    to_chunks: Option<SyncSender<Command>>,
    /// Emptied blocks coming back for reuse (no allocation per block).
    spare: Receiver<Block>,
    chunks: Option<JoinHandle<Result<(), RecordError>>>,
    run: Option<Run>,
    finished: bool,
    /// The file writer's first error (also one that happens while the file is closed).
    failure: SinkFailure,
    /// Streaming to a viewer: when the last block was handed over (blocks then go every
    /// [`LIVE_BLOCK_INTERVAL`] of wall-clock time, not only when full).
    live: Option<Instant>,
}

/// Wall-clock time between two blocks sent while a viewer watches: its latency.
const LIVE_BLOCK_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// Messages to the chunk thread: the signals once, then full blocks.
enum Command {
    Start {
        signals: Vec<Signal>,
        carts: Vec<CartTrack>,
    },
    Block(Block),
}

/// Blocks on their way to the chunk thread at most (then `sample` waits: back-pressure).
const BLOCKS_IN_FLIGHT: usize = 2;

/// Rows of every signal, sent as one chunk per signal.
struct Block {
    times: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

impl Block {
    fn new(signals: usize) -> Block {
        Block {
            times: Vec::with_capacity(BLOCK_ROWS),
            // Not `vec![Vec::with_capacity(..); n]`: cloning a Vec does not keep its capacity.
            columns: (0..signals)
                .map(|_| Vec::with_capacity(BLOCK_ROWS))
                .collect(),
        }
    }

    fn clear(&mut self) {
        self.times.clear();
        self.columns.iter_mut().for_each(Vec::clear);
    }
}

/// What `start` set up on the simulation thread: the number of signals and the block being
/// filled.
struct Run {
    signals: usize,
    block: Block,
}

impl RerunRecorder {
    /// Sends a command to the chunk thread; if that thread has stopped, its result says why.
    fn send(&mut self, command: Command) -> Result<(), RecordError> {
        let sent = self.to_chunks.as_ref().map(|tx| tx.send(command).is_ok());
        if sent == Some(true) {
            return Ok(());
        }
        self.to_chunks = None;
        match self.join() {
            Err(e) => Err(e),
            Ok(()) => Err(self.error("the recording thread stopped")),
        }
    }

    /// Sends the filled block to the chunk thread and starts a new one.
    fn hand_over(&mut self) -> Result<(), RecordError> {
        let Some(run) = self.run.as_mut() else {
            return Ok(());
        };
        let fresh = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| Block::new(run.signals));
        let full = std::mem::replace(&mut run.block, fresh);
        self.send(Command::Block(full))
    }

    fn join(&mut self) -> Result<(), RecordError> {
        match self.chunks.take().map(JoinHandle::join) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(e),
            Some(Err(_)) => Err(self.error("internal error: the recording thread panicked")),
        }
    }
}

/// The chunk thread: the recording stream, the static data and the layout, then the blocks.
fn chunk_thread(
    app: ApplicationId,
    identity: &RecordingIdentity,
    sinks: Vec<Box<dyn rerun::sink::LogSink>>,
    path: PathBuf,
    commands: Receiver<Command>,
    spare: SyncSender<Block>,
) -> Result<(), RecordError> {
    let error = |e: &dyn std::fmt::Display| RecordError::Recording {
        path: path.clone(),
        message: e.to_string(),
    };
    let rec = identity
        .builder(app)
        .set_sinks(sinks)
        .map_err(|e| error(&e))?;
    rec.set_log_time_enabled(false);
    let (signals, carts) = match commands.recv() {
        Ok(Command::Start { signals, carts }) => (signals, carts),
        Ok(Command::Block(_)) => return Err(error(&"internal error: samples before start")),
        // Finished without a run: an empty recording.
        Err(_) => return rec.flush_blocking().map_err(|e| error(&e)),
    };
    let entities: Vec<EntityPath> = signals
        .iter()
        .map(|s| entity(&[&s.instance, &s.variable]))
        .collect();
    for (signal, entity_path) in signals.iter().zip(&entities) {
        rec.log_static(
            entity_path.clone(),
            &SeriesLines::new().with_names([signal.label()]),
        )
        .map_err(|e| error(&e))?;
    }
    for cart in &carts {
        log_cart_static(&rec, cart).map_err(|e| error(&e))?;
    }
    send_layout(&rec, blueprint(&signals, &carts)).map_err(|e| error(&e))?;
    let writer = ChunkWriter {
        rec,
        path: path.clone(),
        entities,
        carts,
        last_flush: std::time::Instant::now(),
        row_ids: Vec::with_capacity(BLOCK_ROWS),
    };
    writer.run(commands, spare)
}

/// The chunk thread: builds and sends the chunks of each block, flushes now and then.
struct ChunkWriter {
    rec: RecordingStream,
    path: PathBuf,
    entities: Vec<EntityPath>,
    carts: Vec<CartTrack>,
    last_flush: std::time::Instant,
    /// Row ids of the chunks, in order (one per sample and signal).
    row_ids: Vec<RowId>,
}

/// One chunk of `values` on the entity, at the times of `time`. Built directly rather than with
/// `RecordingStream::send_columns`, which sorts every chunk's rows by time (most of its cost)
/// for data like ours that is already in time order, and whose row ids are consecutive ones
/// generated here (a chunk with sorted row ids and sorted times is what the viewer expects).
fn scalar_chunk(
    entity: &EntityPath,
    time: &TimeColumn,
    values: &[f64],
    row_ids: &mut Vec<RowId>,
) -> Result<Chunk, rerun::log::ChunkError> {
    let components: ChunkComponents = Scalars::new(values.iter().copied())
        .columns_of_unit_batches()?
        .collect();
    row_ids.clear();
    row_ids
        .extend(std::iter::successors(Some(RowId::new()), |id| Some(id.next())).take(values.len()));
    let timelines = std::iter::once((*time.timeline().name(), time.clone())).collect();
    Chunk::from_native_row_ids(
        ChunkId::new(),
        entity.clone(),
        Some(true),
        row_ids,
        timelines,
        components,
    )
}

impl ChunkWriter {
    fn error(&self, message: impl std::fmt::Display) -> RecordError {
        RecordError::Recording {
            path: self.path.clone(),
            message: message.to_string(),
        }
    }

    fn run(
        mut self,
        commands: Receiver<Command>,
        spare: SyncSender<Block>,
    ) -> Result<(), RecordError> {
        let mut blocks_since_flush = 0;
        for command in commands {
            let Command::Block(mut block) = command else {
                return Err(self.error("internal error: start sent twice"));
            };
            self.write_block(&block)?;
            block.clear();
            // Full means the simulation has enough spare blocks: this one is dropped.
            let _ = spare.try_send(block);
            blocks_since_flush += 1;
            // Waiting for the writer now and then bounds what Rerun's channels hold when the
            // writer falls behind (their queue to the sink has no byte limit): memory stays flat
            // in the run's length. The wait costs no wall time while the simulation has blocks
            // in flight; the writer is the bottleneck then anyway.
            if blocks_since_flush >= FLUSH_BLOCKS || self.last_flush.elapsed() >= FLUSH_INTERVAL {
                blocks_since_flush = 0;
                self.rec.flush_blocking().map_err(|e| self.error(e))?;
                self.last_flush = std::time::Instant::now();
            }
        }
        // The simulation has finished: the final pose of each animation, then everything to
        // the writer. Dropping `self.rec`, the last handle, closes the file.
        for cart in &mut self.carts {
            cart.draw_pending();
        }
        self.send_frames()?;
        self.rec.flush_blocking().map_err(|e| self.error(e))
    }

    /// One chunk per signal (its rows on the `sim_time` timeline), and the animation frames.
    fn write_block(&mut self, block: &Block) -> Result<(), RecordError> {
        if block.times.is_empty() {
            return Ok(());
        }
        let time = TimeColumn::new_duration_secs(TIMELINE, block.times.iter().copied());
        for (entity, column) in self.entities.iter().zip(&block.columns) {
            let chunk = scalar_chunk(entity, &time, column, &mut self.row_ids)
                .map_err(|e| self.error(e))?;
            self.rec.send_chunk(chunk);
        }
        for cart in &mut self.carts {
            let (z, beta) = (&block.columns[cart.z], &block.columns[cart.beta]);
            for (i, &t) in block.times.iter().enumerate() {
                cart.observe(t, z[i], beta[i]);
            }
        }
        self.send_frames()
    }

    /// Sends the buffered frames of every animation.
    fn send_frames(&mut self) -> Result<(), RecordError> {
        for cart in &mut self.carts {
            send_cart_frames(&self.rec, cart).map_err(|e| RecordError::Recording {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(())
    }
}

pub(super) fn entity(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| EntityPathPart::new(*p)).collect())
}

impl RerunRecorder {
    /// Opens the file now (so that a path that cannot be written fails before the run), with
    /// `application_id` as the recording's application. The animations are checked here and
    /// resolved against the signals in `start`.
    pub fn create(
        path: &Path,
        application_id: &str,
        animations: Vec<Animation>,
        compression: Compression,
    ) -> Result<Self, RecordError> {
        Self::open(RerunOptions {
            animations,
            compression,
            ..RerunOptions::file(path, RecordingIdentity::new(application_id))
        })
    }

    /// Opens the file and connects to the viewer now, as `options` say: a file that cannot be
    /// written fails here, a viewer that is not there is a warning (see [`super::live`]).
    pub fn open(options: RerunOptions) -> Result<Self, RecordError> {
        // What errors name: the file, else the viewer's address.
        let path = match (&options.file, &options.viewer) {
            (Some(file), _) => file.clone(),
            (None, Some(Viewer::Connect(address))) => PathBuf::from(address),
            (None, _) => PathBuf::from("the live viewer"),
        };
        for animation in &options.animations {
            animation.validate()?;
        }
        let app =
            ApplicationId::try_new(options.identity.application_id.as_str()).map_err(|_| {
                RecordError::Config(format!(
                    "{}: the application id must not be empty",
                    path.display()
                ))
            })?;
        let mut sinks: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
        let mut failure = SinkFailure::default();
        if let Some(file) = &options.file {
            let sink =
                RrdFileSink::create(file, options.compression).map_err(|e| RecordError::Io {
                    path: file.clone(),
                    source: e,
                })?;
            failure = sink.failure();
            sinks.push(Box::new(sink));
        }
        let live = match &options.viewer {
            Some(viewer) => live::connect(viewer)?,
            None => None,
        };
        let streaming = live.is_some();
        if let Some(live) = live {
            sinks.push(Box::new(live));
        }
        let (to_chunks, commands) = std::sync::mpsc::sync_channel(BLOCKS_IN_FLIGHT);
        let (spare_tx, spare) = std::sync::mpsc::sync_channel(BLOCKS_IN_FLIGHT + 1);
        let identity = options.identity.clone();
        let chunks = std::thread::Builder::new()
            .name("rrd_chunks".into())
            .spawn({
                let path = path.clone();
                move || chunk_thread(app, &identity, sinks, path, commands, spare_tx)
            })
            .map_err(|e| RecordError::Io {
                path: path.clone(),
                source: e,
            })?;
        Ok(RerunRecorder {
            path,
            animations: options.animations,
            to_chunks: Some(to_chunks),
            spare,
            chunks: Some(chunks),
            run: None,
            finished: false,
            failure,
            live: streaming.then(Instant::now),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn error(&self, message: impl std::fmt::Display) -> RecordError {
        RecordError::Recording {
            path: self.path.clone(),
            message: message.to_string(),
        }
    }
}

impl Observer for RerunRecorder {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        if self.run.is_some() {
            return Err(RecordError::Config(format!(
                "{}: start called twice",
                self.path.display()
            )));
        }
        if self.finished {
            return Err(self.error("the recording is already finished"));
        }
        let mut carts = Vec::with_capacity(self.animations.len());
        for animation in &self.animations {
            match animation {
                Animation::CartPendulum {
                    instance,
                    z,
                    beta,
                    rod_length,
                } => carts.push(CartTrack::new(
                    entity(&[instance, "animation"]),
                    animation.find_signal(signals, z)?,
                    animation.find_signal(signals, beta)?,
                    CartPendulumGeometry::new(*rod_length),
                )),
            }
        }
        self.send(Command::Start {
            signals: signals.to_vec(),
            carts,
        })?;
        self.run = Some(Run {
            signals: signals.len(),
            block: Block::new(signals.len()),
        });
        Ok(())
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        if self.finished {
            return Err(RecordError::Config(format!(
                "{}: the recording is already finished",
                self.path.display()
            )));
        }
        let Some(run) = self.run.as_mut() else {
            return Err(RecordError::Config(format!(
                "{}: sample before start",
                self.path.display()
            )));
        };
        check_sample(&self.path, run.signals, t, values)?;
        if t.abs() > MAX_ABS_TIME {
            return Err(RecordError::Config(format!(
                "{}: sample time t = {t} s is beyond the range of the {TIMELINE} timeline \
                 (+-{MAX_ABS_TIME:e} s)",
                self.path.display()
            )));
        }
        run.block.times.push(t);
        for (column, &v) in run.block.columns.iter_mut().zip(values) {
            column.push(v);
        }
        let due = match self.live {
            Some(handed_over) => handed_over.elapsed() >= LIVE_BLOCK_INTERVAL,
            None => false,
        };
        if run.block.times.len() >= BLOCK_ROWS || due {
            self.hand_over()?;
            if self.live.is_some() {
                self.live = Some(Instant::now());
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        // What is left of the last block, then the line is closed: the chunk thread sends the
        // final animation poses and ends, and with it the stream, whose sink writes the footer.
        let sent = match self.run.as_mut() {
            Some(run) if !run.block.times.is_empty() => {
                let last = std::mem::replace(&mut run.block, Block::new(0));
                self.send(Command::Block(last))
            }
            _ => Ok(()),
        };
        self.to_chunks = None;
        let joined = self.join();
        let written = match self.failure.take() {
            Some(message) => Err(self.error(message)),
            None => Ok(()),
        };
        joined.and(sent).and(written)
    }
}

impl Drop for RerunRecorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::rrd_blueprint::{MAX_SERIES_VIEWS, series_views};

    fn signals() -> Vec<Signal> {
        [("plant", "z", Some("m")), ("plant", "beta", Some("rad"))]
            .iter()
            .map(|(i, v, u)| Signal {
                instance: i.to_string(),
                variable: v.to_string(),
                unit: u.map(str::to_string),
                description: None,
            })
            .collect()
    }

    fn cart(beta: &str, rod_length: f64) -> Animation {
        Animation::CartPendulum {
            instance: "plant".into(),
            z: "z".into(),
            beta: beta.into(),
            rod_length,
        }
    }

    fn sig(instance: &str, variable: &str, unit: Option<&str>) -> Signal {
        Signal {
            instance: instance.into(),
            variable: variable.into(),
            unit: unit.map(str::to_string),
            description: None,
        }
    }

    #[test]
    fn one_series_view_per_instance_and_unit() {
        let signals = [
            sig("plant", "z", Some("m")),
            sig("plant", "beta", Some("rad")),
            sig("plant", "z_ref", Some("m")),
            sig("ctrl", "f", Some("N")),
            sig("ctrl", "f_sat", Some("N")),
            sig("plant", "n", None),
            sig("odd", "der(x)", Some("")),
        ];
        let views = series_views(&signals);
        let summary: Vec<(String, Vec<String>)> = views
            .iter()
            .map(|v| (v.name.clone(), v.contents.clone()))
            .collect();
        assert_eq!(
            summary,
            [
                ("plant [m]", vec!["+ /plant/z", "+ /plant/z_ref"]),
                ("plant [rad]", vec!["+ /plant/beta"]),
                ("ctrl", vec!["+ /ctrl/f", "+ /ctrl/f_sat"]),
                ("plant", vec!["+ /plant/n"]),
                ("odd", vec![r"+ /odd/der\(x\)"]),
            ]
            .map(|(n, c)| (n.to_string(), c.iter().map(|s| s.to_string()).collect()))
        );
        assert_eq!(views[0].origin, entity(&["plant"]));
    }

    #[test]
    fn many_units_fall_back_to_one_view_per_instance() {
        let units: Vec<String> = (0..=MAX_SERIES_VIEWS).map(|k| format!("u{k}")).collect();
        let signals: Vec<Signal> = units
            .iter()
            .enumerate()
            .map(|(k, u)| {
                sig(
                    if k % 2 == 0 { "a" } else { "b" },
                    &format!("x{k}"),
                    Some(u),
                )
            })
            .collect();
        let views = series_views(&signals);
        assert_eq!(views.len(), 2);
        assert_eq!(views[1].name, "b");
        assert!(
            views[1]
                .contents
                .contains(&"- $origin/animation/**".to_string())
        );
    }

    #[test]
    fn unwritable_path_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing/dir/out.rrd");
        let e = RerunRecorder::create(&path, "test", vec![], Compression::None)
            .err()
            .unwrap();
        assert!(e.to_string().contains("missing/dir/out.rrd"), "{e}");
    }

    #[test]
    fn bad_animations_are_rejected_with_the_culprit_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.rrd");
        let e = RerunRecorder::create(&path, "test", vec![cart("beta", -0.5)], Compression::None)
            .err()
            .unwrap();
        assert!(e.to_string().contains("rod_length"), "{e}");

        let mut rec =
            RerunRecorder::create(&path, "test", vec![cart("theta", 0.5)], Compression::None)
                .unwrap();
        let e = rec.start(&signals()).unwrap_err().to_string();
        assert!(e.contains("'plant.theta'"), "{e}");
        rec.finish().unwrap();
    }

    #[test]
    fn samples_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.rrd");
        let mut rec =
            RerunRecorder::create(&path, "test", vec![cart("beta", 0.5)], Compression::None)
                .unwrap();
        assert!(
            rec.sample(0.0, &[0.0, 0.0])
                .unwrap_err()
                .to_string()
                .contains("before start")
        );
        rec.start(&signals()).unwrap();
        assert!(rec.start(&signals()).is_err());
        let e = rec.sample(0.0, &[1.0]).unwrap_err().to_string();
        assert!(e.contains("1 values for 2 signals"), "{e}");
        let e = rec.sample(1e12, &[1.0, 2.0]).unwrap_err().to_string();
        assert!(e.contains("beyond the range"), "{e}");
        rec.sample(0.0, &[0.0, 0.0]).unwrap();
        rec.finish().unwrap();
        rec.finish().unwrap(); // harmless
        assert!(rec.sample(0.1, &[0.0, 0.0]).is_err());
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }

    #[test]
    fn frames_are_decimated_and_the_last_pose_is_kept() {
        let mut cart = CartTrack::new(
            entity(&["plant", "animation"]),
            0,
            1,
            CartPendulumGeometry::new(0.5),
        );
        // 1 kHz for 0.1 s: 100 samples, ~6 frames at 60 fps plus the final one.
        let mut frame_times = Vec::new();
        for k in 0..=100 {
            let t = k as f64 * 1e-3;
            cart.observe(t, t, 1.0);
            if cart.pending.is_none() {
                frame_times.push(t);
            }
        }
        assert_eq!(
            cart.frames.iter().map(|f| f.0).collect::<Vec<_>>(),
            frame_times
        );
        for pair in frame_times.windows(2) {
            assert!(pair[1] - pair[0] >= 1.0 / ANIMATION_FPS - 1e-12);
            assert!(pair[1] - pair[0] < 1.0 / ANIMATION_FPS + 1e-3 + 1e-12);
        }
        assert_eq!(cart.pending.map(|p| p.0), Some(0.1));
        cart.draw_pending();
        assert_eq!(cart.frames.last().map(|f| f.0), Some(0.1));
        assert_eq!(cart.z_range, Some((0.0, 0.1)));
        // A non-finite pose is never drawn.
        cart.observe(0.2, f64::NAN, 1.0);
        cart.draw_pending();
        assert_eq!(cart.frames.last().map(|f| f.0), Some(0.1));
    }

    #[test]
    fn a_recording_written_in_blocks_reads_back_complete() {
        // More rows than one block, with a rest: every sample must reach the file, and the
        // file must end with its footer (rerun reads it back).
        let dir = tempfile::tempdir().unwrap();
        for compression in [Compression::None, Compression::Lz4] {
            let path = dir.path().join(format!("{compression:?}.rrd"));
            let mut rec =
                RerunRecorder::create(&path, "test", vec![cart("beta", 0.5)], compression).unwrap();
            rec.start(&signals()).unwrap();
            let rows = 2 * BLOCK_ROWS + 17;
            for k in 0..rows {
                let t = k as f64 * 1e-3;
                rec.sample(t, &[t.sin(), t]).unwrap();
            }
            rec.finish().unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let decoded = rerun::external::re_log_encoding::Decoder::decode_eager(&bytes[..])
                .expect("an .rrd stream");
            let mut scalar_rows = 0;
            for msg in decoded {
                if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg.expect("a message") {
                    let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
                    if chunk.entity_path() == &entity(&["plant", "z"]) && !chunk.is_static() {
                        scalar_rows += chunk.num_rows();
                    }
                }
            }
            assert_eq!(scalar_rows, rows, "{compression:?}");
        }
    }

    #[test]
    fn a_full_disk_is_reported_with_the_file_named() {
        // /dev/full accepts the open and fails every write with ENOSPC.
        let path = Path::new("/dev/full");
        if !path.exists() {
            return;
        }
        let mut rec = RerunRecorder::create(path, "test", vec![], Compression::None).unwrap();
        rec.start(&signals()).unwrap();
        let mut failed_during_run = None;
        for k in 0..(4 * BLOCK_ROWS) {
            if let Err(e) = rec.sample(k as f64 * 1e-3, &[0.0, 1.0]) {
                failed_during_run = Some(e);
                break;
            }
        }
        // The error surfaces during the run (a periodic flush) or at the latest at `finish`.
        let e = match failed_during_run {
            Some(e) => {
                let _ = rec.finish();
                e
            }
            None => rec.finish().unwrap_err(),
        };
        let text = e.to_string();
        assert!(text.contains("/dev/full"), "{text}");
        assert!(text.to_lowercase().contains("space"), "{text}");
    }
}
