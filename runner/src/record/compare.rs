//! Runs compared: several recordings in one `.rrd` file that the viewer opens in one step
//! (`runner compare A.rrd B.rrd --output both.rrd`).
//!
//! The file holds:
//! - every run as its own recording, all under the first run's application id, each named by
//!   its own recording name (what differs, see [`super::RecordingIdentity`]), or by its file's
//!   stem when the names do not tell the runs apart; with the first run's layout, which the
//!   recordings of one application share in the viewer;
//! - one more recording, of the application `<app> compared`, that overlays the runs: each
//!   run's signals under `/<run name>/...` (spaces and signs as `_`), the same views as a run's layout with every run's
//!   curve in them (a colour each, the legend saying which run), and the animations of all runs
//!   in one 2D view. Rerun 0.36 draws a view from one recording only, so an overlay needs the
//!   runs in one recording: the data is in the file twice.

use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rerun::blueprint::{ContainerLike, Spatial2DView, TimeSeriesView};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, ChunkId, LogMsg, RowId};
use rerun::sink::{LogSink, SinkFlushError};
use rerun::{
    ApplicationId, Color, EntityPath, Points2D, RecordingInfo, Scalars, SeriesLines, StoreId,
    StoreKind, TimePoint,
};

use super::rrd::entity;
use super::rrd_blueprint::{animation_title, layout, send_layout, series_views};
use super::rrd_sink::{Compression, RrdFileSink};
use super::{RecordError, RecordingIdentity, Signal};

/// What `compare` wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Compared {
    /// The application of the runs' recordings.
    pub application_id: String,
    /// The application of the overlay recording.
    pub overlay_application_id: String,
    /// The runs' recording names, in the order given.
    pub runs: Vec<String>,
}

/// One colour per curve of a view (Tableau 10): run r of signal j in a view gets
/// `PALETTE[(j * runs + r) % 10]`, so the runs of one signal sit next to each other.
const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// What the first pass finds in one input.
struct RunInfo {
    path: PathBuf,
    recording: StoreId,
    name: Option<String>,
    /// Scalar signals, in the order they appear, with their series names (`z [m]`).
    series: Vec<(EntityPath, String)>,
    /// Roots of the animations (`/<instance>/animation`).
    animations: Vec<EntityPath>,
}

fn failed(path: &Path, message: impl std::fmt::Display) -> RecordError {
    RecordError::Recording {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// The messages of an `.rrd` file, in order.
fn messages(path: &Path) -> Result<impl Iterator<Item = Result<LogMsg, RecordError>>, RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let decoder = DecoderApp::decode_eager(BufReader::new(file)).map_err(|e| failed(path, e))?;
    let path = path.to_path_buf();
    Ok(decoder.map(move |m| m.map_err(|e| failed(&path, e))))
}

fn chunk_of(path: &Path, msg: &LogMsg) -> Result<Option<Chunk>, RecordError> {
    match msg {
        LogMsg::ArrowMsg(_, arrow) => Chunk::from_arrow_msg(arrow)
            .map(Some)
            .map_err(|e| failed(path, e)),
        _ => Ok(None),
    }
}

fn has_component(chunk: &Chunk, descriptor: &rerun::ComponentDescriptor) -> bool {
    chunk
        .component_descriptors()
        .any(|d| d.component == descriptor.component)
}

fn first_string(chunk: &Chunk, descriptor: &rerun::ComponentDescriptor) -> Option<String> {
    chunk
        .iter_slices::<String>(descriptor.component)
        .flat_map(|strings| strings.into_iter())
        .map(|s| s.as_str().to_string())
        .next()
}

fn is_animation(path: &EntityPath) -> Option<EntityPath> {
    let parts: Vec<_> = path.iter().take(2).collect();
    (parts.len() == 2 && parts[1].unescaped_str() == "animation")
        .then(|| EntityPath::new(parts.into_iter().cloned().collect()))
}

/// The first pass: the recording, its name, its signals and animations.
fn scan(path: &Path) -> Result<RunInfo, RecordError> {
    let mut recordings: Vec<StoreId> = Vec::new();
    let mut name = None;
    let mut series: Vec<EntityPath> = Vec::new();
    let mut labels: HashMap<EntityPath, String> = HashMap::new();
    let mut animations = Vec::new();
    for msg in messages(path)? {
        let msg = msg?;
        if !msg.store_id().is_recording() {
            continue;
        }
        if !recordings.contains(msg.store_id()) {
            recordings.push(msg.store_id().clone());
        }
        let Some(chunk) = chunk_of(path, &msg)? else {
            continue;
        };
        let at = chunk.entity_path();
        if at == &EntityPath::properties() {
            if let Some(n) = first_string(&chunk, &RecordingInfo::descriptor_name()) {
                name = Some(n);
            }
        } else if let Some(root) = is_animation(at) {
            if !animations.contains(&root) {
                animations.push(root);
            }
        } else if chunk.is_static() {
            if let Some(label) = first_string(&chunk, &SeriesLines::descriptor_names()) {
                labels.insert(at.clone(), label);
            }
        } else if has_component(&chunk, &Scalars::descriptor_scalars()) && !series.contains(at) {
            series.push(at.clone());
        }
    }
    let recording = match recordings.len() {
        1 => recordings.remove(0),
        0 => return Err(failed(path, "holds no recording")),
        n => {
            return Err(failed(
                path,
                format!("holds {n} recordings; compare takes one run per file"),
            ));
        }
    };
    let series = series
        .into_iter()
        .map(|e| {
            let label = labels.get(&e).cloned().unwrap_or_else(|| {
                e.iter()
                    .last()
                    .map_or_else(String::new, |p| p.unescaped_str().to_string())
            });
            (e, label)
        })
        .collect();
    Ok(RunInfo {
        path: path.to_path_buf(),
        recording,
        name,
        series,
        animations,
    })
}

/// Names that tell the runs apart: the recording names, else the file stems, else numbered.
fn run_names(runs: &[RunInfo]) -> Vec<String> {
    let stem = |r: &RunInfo| {
        r.path
            .file_stem()
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned())
    };
    let names: Vec<Option<String>> = runs.iter().map(|r| r.name.clone()).collect();
    let distinct = names.iter().all(Option::is_some)
        && (0..names.len()).all(|i| !names[..i].contains(&names[i]));
    let mut chosen: Vec<String> = if distinct {
        names.into_iter().flatten().collect()
    } else {
        runs.iter().map(stem).collect()
    };
    for i in 0..chosen.len() {
        let mut k = 2;
        let base = chosen[i].clone();
        while chosen[..i].contains(&chosen[i]) {
            chosen[i] = format!("{base} ({k})");
            k += 1;
        }
    }
    chosen
}

/// The entity path part of each run in the overlay: its name with what entity paths would
/// escape replaced (`controller.K_beta = 42.5` -> `controller.K_beta_42.5`), kept distinct.
fn root_parts(names: &[String]) -> Vec<String> {
    let mut parts: Vec<String> = Vec::new();
    for name in names {
        let mut part = String::new();
        for c in name.chars() {
            if c.is_ascii_alphanumeric() || "_-.".contains(c) {
                part.push(c);
            } else if !part.ends_with('_') {
                part.push('_');
            }
        }
        let base = part.trim_matches('_').to_string();
        let mut part = if base.is_empty() {
            "run".to_string()
        } else {
            base.clone()
        };
        let mut k = 2;
        while parts.contains(&part) {
            part = format!("{base}_{k}");
            k += 1;
        }
        parts.push(part);
    }
    parts
}

/// The output file, shared by the copies of the runs and the overlay's recording stream.
#[derive(Clone)]
struct Shared(Arc<RrdFileSink>);

impl LogSink for Shared {
    fn send(&self, msg: LogMsg) {
        self.0.send(msg);
    }
    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush_blocking(timeout)
    }
    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

/// Writes `inputs` (one run each) into `output`: each run its own recording of one
/// application, and a recording overlaying them (see the module documentation).
pub fn compare(
    inputs: &[PathBuf],
    output: &Path,
    compression: Compression,
) -> Result<Compared, RecordError> {
    if inputs.len() < 2 {
        return Err(RecordError::Config(format!(
            "{}: compare needs at least two recordings, got {}",
            output.display(),
            inputs.len()
        )));
    }
    if let Some(same) = inputs.iter().find(|i| same_file(i, output)) {
        return Err(RecordError::Config(format!(
            "{}: the output would overwrite the input {}",
            output.display(),
            same.display()
        )));
    }
    let runs = inputs
        .iter()
        .map(|p| scan(p))
        .collect::<Result<Vec<_>, _>>()?;
    let names = run_names(&runs);
    let app = runs[0].recording.application_id().clone();
    for run in &runs[1..] {
        if run.recording.application_id() != &app {
            eprintln!(
                "warning: {} is a recording of '{}', {} of '{}': compared as '{}'",
                runs[0].path.display(),
                app,
                run.path.display(),
                run.recording.application_id(),
                app
            );
        }
    }
    let overlay_app = format!("{app} compared");
    let sink = RrdFileSink::create(output, compression).map_err(|e| RecordError::Io {
        path: output.to_path_buf(),
        source: e,
    })?;
    let failure = sink.failure();
    let shared = Shared(Arc::new(sink));

    let mut recording_ids: Vec<String> = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        let mut id = run.recording.recording_id().as_str().to_string();
        if recording_ids.contains(&id) {
            id = format!("{id}-{}", r + 1);
        }
        recording_ids.push(id.clone());
        let store = StoreId::new(StoreKind::Recording, app.clone(), id);
        for msg in messages(&run.path)? {
            let mut msg = msg?;
            if msg.store_id().is_recording() {
                if let Some(chunk) = chunk_of(&run.path, &msg)?
                    && chunk.entity_path() == &EntityPath::properties()
                {
                    continue; // the name is written anew below
                }
                msg.set_store_id(store.clone());
                shared.send(msg);
            } else if r == 0 {
                // The first run's layout, for the application's recordings.
                let id = msg.store_id().clone().with_application_id(app.clone());
                msg.set_store_id(id);
                shared.send(msg);
            }
        }
        let name = Chunk::builder(EntityPath::properties())
            .with_archetype(
                RowId::new(),
                TimePoint::default(),
                &RecordingInfo::update_fields().with_name(names[r].as_str()),
            )
            .build()
            .and_then(|c| c.to_arrow_msg())
            .map_err(|e| failed(output, e))?;
        shared.send(LogMsg::ArrowMsg(store, name));
    }
    // The overlay last: the viewer shows the recording that arrives last.
    let overlay = Overlay::start(&overlay_app, &names, &runs, shared.clone(), output)?;
    for (r, run) in runs.iter().enumerate() {
        for msg in messages(&run.path)? {
            let msg = msg?;
            if msg.store_id().is_recording()
                && let Some(chunk) = chunk_of(&run.path, &msg)?
                && chunk.entity_path() != &EntityPath::properties()
            {
                overlay.forward(r, run, &chunk)?;
            }
        }
    }
    overlay.finish()?;
    // The last handle closes the file (its footer).
    drop(shared);
    if let Some(message) = failure.take() {
        return Err(failed(output, message));
    }
    Ok(Compared {
        application_id: app.to_string(),
        overlay_application_id: overlay_app,
        runs: names,
    })
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The overlay recording: every run under `/<run name>/...`.
struct Overlay {
    rec: rerun::RecordingStream,
    /// The entity of each run's root.
    roots: Vec<EntityPath>,
    /// The animations' roots within a run.
    animations: Vec<EntityPath>,
    output: PathBuf,
}

/// The signal a recorded series stands for: `/<instance>/<variable>`, named `variable [unit]`.
fn signal_of(at: &EntityPath, label: &str) -> Signal {
    let mut parts = at.iter().map(|p| p.unescaped_str().to_string());
    let instance = parts.next().unwrap_or_default();
    let variable = parts.collect::<Vec<_>>().join("/");
    let unit = label
        .strip_suffix(']')
        .and_then(|l| l.rsplit_once(" ["))
        .map(|(_, unit)| unit.to_string());
    Signal {
        instance,
        variable,
        unit,
        description: None,
    }
}

impl Overlay {
    fn start(
        app: &str,
        names: &[String],
        runs: &[RunInfo],
        sink: Shared,
        output: &Path,
    ) -> Result<Overlay, RecordError> {
        let error = |e: &dyn std::fmt::Display| failed(output, e);
        let app_id = ApplicationId::try_new(app).map_err(|_| error(&"empty application id"))?;
        let rec = RecordingIdentity::new(app)
            .with_name(format!("compared: {}", names.join(" | ")))
            .builder(app_id)
            .set_sinks(vec![Box::new(sink) as Box<dyn LogSink>])
            .map_err(|e| error(&e))?;
        rec.set_log_time_enabled(false);
        let roots: Vec<EntityPath> = root_parts(names).iter().map(|n| entity(&[n])).collect();

        // The signals and animations of all runs, in the order they first appear.
        let mut series: Vec<(EntityPath, String)> = Vec::new();
        let mut animations: Vec<EntityPath> = Vec::new();
        for run in runs {
            for s in &run.series {
                if !series.iter().any(|(e, _)| e == &s.0) {
                    series.push(s.clone());
                }
            }
            for a in &run.animations {
                if !animations.contains(a) {
                    animations.push(a.clone());
                }
            }
        }
        let signals: Vec<Signal> = series
            .iter()
            .map(|(e, label)| signal_of(e, label))
            .collect();
        let mut views: Vec<ContainerLike> = Vec::new();
        for view in series_views(&signals) {
            let origin = view.origin.to_string();
            let mut contents = Vec::new();
            for (place, expression) in view.contents.iter().enumerate() {
                let (sign, path) = expression.split_once(' ').unwrap_or(("+", expression));
                let path = path.replace("$origin", &origin);
                // The series names and colours of each run's curve in this view.
                let member = series.iter().find(|(e, _)| e.to_string() == path);
                for (r, root) in roots.iter().enumerate() {
                    contents.push(format!("{sign} {root}{path}"));
                    if let Some((e, label)) = member {
                        let [red, green, blue] = PALETTE[(place * roots.len() + r) % PALETTE.len()];
                        rec.log_static(
                            root.join(e),
                            &SeriesLines::new()
                                .with_names([format!("{label} · {}", names[r])])
                                .with_colors([Color::from_rgb(red, green, blue)]),
                        )
                        .map_err(|e| error(&e))?;
                    }
                }
            }
            views.push(
                TimeSeriesView::new(view.name)
                    .with_origin(EntityPath::root())
                    .with_contents(contents)
                    .into(),
            );
        }
        let animation_views: Vec<ContainerLike> = animations
            .iter()
            .map(|a| {
                Spatial2DView::new(animation_title(a))
                    .with_origin(EntityPath::root())
                    .with_contents(roots.iter().map(|root| format!("+ {root}{a}/**")))
                    .into()
            })
            .collect();
        send_layout(&rec, layout(views, animation_views)).map_err(|e| error(&e))?;
        Ok(Overlay {
            rec,
            roots,
            animations,
            output: output.to_path_buf(),
        })
    }

    /// One chunk of run `r`, under the run's root. The series names and colours are the
    /// overlay's own (logged in `start`).
    fn forward(&self, r: usize, run: &RunInfo, chunk: &Chunk) -> Result<(), RecordError> {
        let at = chunk.entity_path();
        if chunk.is_static() && run.series.iter().any(|(e, _)| e == at) {
            return Ok(());
        }
        let row_ids: Vec<RowId> = std::iter::successors(Some(RowId::new()), |id| Some(id.next()))
            .take(chunk.num_rows())
            .collect();
        let moved = Chunk::from_native_row_ids(
            ChunkId::new(),
            self.roots[r].join(at),
            Some(true), // fresh row ids, in order
            &row_ids,
            chunk.timelines().clone(),
            chunk.components().clone(),
        )
        .map_err(|e| failed(&self.output, e))?;
        self.rec.send_chunk(moved);
        Ok(())
    }

    /// Each run's pendulum bob in its run's colour, then everything to the file.
    fn finish(self) -> Result<(), RecordError> {
        for (r, root) in self.roots.iter().enumerate().skip(1) {
            let [red, green, blue] = PALETTE[r % PALETTE.len()];
            for animation in &self.animations {
                let bob = root.join(animation).join(&entity(&["bob"]));
                self.rec
                    .log_static(
                        bob,
                        &Points2D::update_fields().with_colors([Color::from_rgb(red, green, blue)]),
                    )
                    .map_err(|e| failed(&self.output, e))?;
            }
        }
        self.rec
            .flush_blocking()
            .map_err(|e| failed(&self.output, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(path: &str, name: Option<&str>) -> RunInfo {
        RunInfo {
            path: PathBuf::from(path),
            recording: StoreId::random(StoreKind::Recording, "app"),
            name: name.map(str::to_string),
            series: Vec::new(),
            animations: Vec::new(),
        }
    }

    #[test]
    fn runs_are_named_by_what_differs_else_by_their_files() {
        let named = [run("x/a.rrd", Some("k = 1")), run("x/b.rrd", Some("k = 2"))];
        assert_eq!(run_names(&named), ["k = 1", "k = 2"]);
        let same = [run("x/a.rrd", Some("app")), run("y/b.rrd", Some("app"))];
        assert_eq!(run_names(&same), ["a", "b"]);
        let twice = [
            run("x/a.rrd", None),
            run("x/a.rrd", None),
            run("y/a.rrd", None),
        ];
        assert_eq!(run_names(&twice), ["a", "a (2)", "a (3)"]);
    }

    #[test]
    fn overlay_roots_are_plain_entity_parts() {
        let names = [
            "controller.K_beta = 42.5",
            "a, b = 1",
            "controller.K_beta_42.5",
            "= ",
        ]
        .map(str::to_string);
        assert_eq!(
            root_parts(&names),
            [
                "controller.K_beta_42.5",
                "a_b_1",
                "controller.K_beta_42.5_2",
                "run"
            ]
        );
    }

    #[test]
    fn signals_come_back_from_series_names() {
        let s = signal_of(&entity(&["plant", "z"]), "z [m]");
        assert_eq!((s.instance.as_str(), s.variable.as_str()), ("plant", "z"));
        assert_eq!(s.unit.as_deref(), Some("m"));
        assert_eq!(signal_of(&entity(&["c", "n"]), "n").unit, None);
    }
}
