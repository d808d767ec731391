//! The `runner` command line: `info`, `simulate` (one FMU), `run` (a scenario file), and the
//! subcommands in [`cli`].
#![deny(unsafe_code)]

mod cli;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow};
use clap::{Args, Parser, Subcommand, ValueEnum};

use runner::importer::{Fmu, Interface};
use runner::record::{ColumnNames, CsvRecorder, Fanout, Observer, RecordingIdentity};
use runner::system::{self, InputData, RunOutcome, RunSettings, Scenario, SimulateOptions, Value};

const TERMINATION_NOTE: &str = "\
When a model itself ends the simulation (terminateSimulation from ModelExchange, or fmi2Discard \
with fmi2Terminated from fmi2DoStep, e.g. because it left its validity region), the run stops \
there cleanly: every sample up to that time is written, the model's message is printed as a \
warning, and the exit status is 0 (the model says where it ended and why). Any FMU error \
(fmi2Error, fmi2Fatal, a discarded step the model did not end with and that could not be \
retried smaller, see min_step) stops the run with a \
non-zero exit status and a one-line `error: ...`, after every sample before the failure has \
been written.";

#[derive(Parser)]
#[command(
    name = "runner",
    version,
    about = "Load FMI 2.0 FMUs, connect them, simulate, record to Rerun (.rrd) and CSV",
    after_help = TERMINATION_NOTE
)]
struct Cli {
    /// Forward the FMUs' informational log messages to stderr, print run statistics.
    #[arg(long, short, global = true)]
    verbose: bool,
    /// How the chunks of a .rrd recording are stored: lz4 (as Rerun's own SDK writes them,
    /// compressed on a background thread) or none (40% larger files, less CPU time). Both open
    /// in the viewer and in rerun-sdk.
    #[arg(long, global = true, value_enum, default_value_t = RrdCompression::Lz4)]
    rrd_compression: RrdCompression,
    /// Extract every .fmu into a private temporary folder, not into the cache of extracted FMUs
    /// (by default in $XDG_CACHE_HOME/fmi-runner/fmus or ~/.cache/fmi-runner/fmus; the
    /// environment variable RUNNER_FMU_CACHE names another folder, or `off`). The cache is keyed
    /// by the archive's content and saves the extraction when an FMU runs again; use this
    /// option for an FMU that writes into its own resources folder.
    #[arg(long, global = true)]
    no_fmu_cache: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum RrdCompression {
    None,
    Lz4,
}

#[derive(Subcommand)]
enum Command {
    /// Describe an FMU: model, interfaces, default experiment, variables.
    Info {
        /// The .fmu file.
        fmu: PathBuf,
    },
    /// Simulate one FMU (defaults from its DefaultExperiment).
    #[command(after_help = TERMINATION_NOTE, allow_negative_numbers = true)]
    Simulate(SimulateArgs),
    /// Run a scenario file (TOML): instances, connections, inputs, recording.
    #[command(after_help = TERMINATION_NOTE)]
    Run(RunArgs),
    /// Put recordings of several runs into one file: each run its own recording of one
    /// application, and one recording that overlays them in the same views.
    Compare(cli::compare::CompareArgs),
    /// Linearise an FMU or a scenario at an operating point: A, B, C, D, poles, ranks.
    #[command(allow_negative_numbers = true)]
    Linearize(cli::linear::LinearizeArgs),
    /// LQR gains K (u = -K x) on the linearisation, and the closed-loop poles.
    #[command(allow_negative_numbers = true)]
    Lqr(cli::linear::LqrArgs),
    /// Write a system (scenario TOML, or SSP) as a standard SSP 1.0 archive.
    ExportSsp(cli::ssp::ExportArgs),
    /// Run a scenario for many samples of its parameters (CSV, grid, random) on several
    /// threads; the final values into a Parquet table.
    Sweep(cli::sweep::SweepArgs),
}

#[derive(Args)]
struct SimulateArgs {
    /// The .fmu file.
    fmu: PathBuf,
    /// The interface: me (model-exchange) or cs (co-simulation); default: ME if provided.
    #[arg(long)]
    interface: Option<Interface>,
    /// Start time [s] (default: DefaultExperiment startTime, else 0).
    #[arg(long)]
    start_time: Option<f64>,
    /// Stop time [s] (default: DefaultExperiment stopTime, else start + 1).
    #[arg(long)]
    stop_time: Option<f64>,
    /// Output interval and communication / fixed step [s] (default: DefaultExperiment
    /// stepSize, else (stop - start) / 500).
    #[arg(long)]
    step: Option<f64>,
    /// ModelExchange solver: euler, rk4 or dopri5 (adaptive).
    #[arg(long, default_value = "dopri5")]
    solver: String,
    /// Relative tolerance of dopri5 (default: DefaultExperiment tolerance, else 1e-6).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Largest step of dopri5 [s] (default: the larger of the output interval and
    /// (stop - start) / 50).
    #[arg(long)]
    max_step: Option<f64>,
    /// CoSimulation: retry a step the FMU refuses (fmi2Discard) halved, down to this step [s],
    /// from its saved FMU state (needs canGetAndSetFMUstate).
    #[arg(long)]
    min_step: Option<f64>,
    /// A parameter or start value, `name=value` (repeatable).
    #[arg(long = "start", value_name = "NAME=VALUE")]
    start_values: Vec<String>,
    /// Inputs from a CSV file in fmpy's layout: a time column, then one column per input
    /// variable (by name); linear interpolation, a repeated time is a jump.
    #[arg(long)]
    input_file: Option<PathBuf>,
    /// Variables to record (patterns with `*`, repeatable); default: all outputs.
    #[arg(long = "record", value_name = "PATTERN")]
    record: Vec<String>,
    /// Write the result as CSV in fmpy's layout ("time", then one column per variable).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write a Rerun recording.
    #[arg(long)]
    rrd: Option<PathBuf>,
    #[command(flatten)]
    isolation: cli::isolation::IsolationArgs,
    #[command(flatten)]
    live: cli::live::LiveArgs,
    #[command(flatten)]
    events: EventSamples,
}

#[derive(Args)]
struct EventSamples {
    /// ModelExchange: no extra samples just before and after each event (by default there
    /// are, as fmpy's record_events).
    #[arg(long)]
    no_event_samples: bool,
}

#[derive(Args)]
struct RunArgs {
    /// The scenario file (TOML; paths inside are relative to it), or an SSP (.ssp, .ssd).
    scenario: PathBuf,
    /// Write the Rerun recording here (instead of the scenario's output.rrd).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// Write CSV here (instead of the scenario's output.csv), columns "instance.variable".
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Set a parameter or start value, `instance.variable=value` (repeatable): what differs
    /// from the scenario as written, and the recording's name (`controller.k_beta = 42.5`).
    #[arg(long = "set", value_name = "INSTANCE.VARIABLE=VALUE")]
    set: Vec<String>,
    /// Compare parameter sets: one run per --compare (`inst.var=value`, several joined by
    /// commas; with one --compare, the scenario as written is the other run), each its own
    /// recording named by its set, all in the --output file with an overlay of them (as
    /// `runner compare` writes it). No CSV is written.
    #[arg(long = "compare", value_name = "INSTANCE.VARIABLE=VALUE[,...]")]
    compare: Vec<String>,
    #[command(flatten)]
    live: cli::live::LiveArgs,
    #[command(flatten)]
    isolation: cli::isolation::IsolationArgs,
    #[command(flatten)]
    events: EventSamples,
}

fn main() -> ExitCode {
    // The hidden host mode: one isolated FMU instance served to a runner (runner/src/host/).
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some(runner::host::HOST_MODE) {
        return ExitCode::from(runner::host::serve(&args[2..]) as u8);
    }
    // Never a panic trace: an internal failure is reported as one error line like the others.
    std::panic::set_hook(Box::new(|_| {}));
    let outcome = std::panic::catch_unwind(|| {
        let cli = Cli::parse();
        runner::importer::set_verbose(cli.verbose);
        runner::importer::set_extraction_cache(fmu_cache(cli.no_fmu_cache));
        match cli.command {
            Command::Info { fmu } => info(&fmu),
            Command::Simulate(args) => simulate(args, cli.verbose, cli.rrd_compression),
            Command::Run(args) => run_scenario(args, cli.verbose, cli.rrd_compression),
            Command::Compare(args) => {
                cli::compare::write(&args.inputs, &args.output, compression(cli.rrd_compression))
            }
            Command::Linearize(args) => cli::linear::linearize(args),
            Command::Lqr(args) => cli::linear::lqr(args),
            Command::ExportSsp(args) => cli::ssp::export(args, cli.verbose),
            Command::Sweep(args) => cli::sweep::sweep(args),
        }
    });
    let result = match outcome {
        Ok(result) => result,
        Err(payload) => {
            let what = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into());
            Err(anyhow!("internal error (a bug in the runner): {what}"))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // Said where it happened, with what was kept.
        Err(e) if e.is::<Interrupted>() => ExitCode::from(130),
        Err(e) => {
            let line = error_line(&e);
            let _ = writeln!(std::io::stderr(), "error: {line}");
            ExitCode::FAILURE
        }
    }
}

/// Ctrl-C: the first asks the run (or sweep) to stop after its next sample, its recordings and
/// results written as far as it got; a second one ends the process at once.
pub(crate) fn interrupt() -> &'static system::Cancel {
    static FLAG: std::sync::OnceLock<system::Cancel> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let cancel = system::Cancel::new();
        let flag = cancel.flag();
        // The exit first: it looks at the flag before the second handler sets it. If neither
        // can be installed, Ctrl-C keeps its default (the process ends).
        let sigint = signal_hook::consts::SIGINT;
        let _ = signal_hook::flag::register_conditional_shutdown(sigint, 130, flag.clone())
            .and_then(|_| signal_hook::flag::register(sigint, flag));
        cancel
    })
}

/// The run or sweep was stopped by Ctrl-C (exit status 130, as a shell reports SIGINT).
#[derive(Debug, thiserror::Error)]
#[error("interrupted")]
pub(crate) struct Interrupted;

fn info(path: &Path) -> Result<()> {
    let fmu = Fmu::open(path)?;
    print!("{}", runner::importer::describe(&fmu));
    Ok(())
}

fn simulate(args: SimulateArgs, verbose: bool, compression: RrdCompression) -> Result<()> {
    let mut start = std::collections::BTreeMap::new();
    for text in &args.start_values {
        let (name, value) = text
            .split_once('=')
            .ok_or_else(|| anyhow!("--start '{text}': expected name=value"))?;
        start.insert(name.trim().to_string(), Value::parse_cli(value));
    }
    let identity = RecordingIdentity::for_file(&args.fmu).with_changes(&start);
    let opts = SimulateOptions {
        interface: args.interface,
        start_time: args.start_time,
        stop_time: args.stop_time,
        step: args.step,
        solver: Some(args.solver.clone()),
        tolerance: args.tolerance,
        max_step: args.max_step,
        min_step: args.min_step,
        start_values: start,
        input: args.input_file.clone().map(InputData::File),
        record: args.record.clone(),
        instance: None,
    };
    let scenario = system::simulate_scenario(&args.fmu, &opts)?;
    let mut resolved = system::resolve(&scenario, args.interface)?;
    let mut settings = RunSettings::from_scenario(&scenario, &resolved)?;
    settings.real_time = args.live.real_time.or(settings.real_time);
    settings
        .check()
        .map_err(|m| anyhow!("{}: {m}", args.fmu.display()))?;
    settings.event_samples = !args.events.no_event_samples;
    args.isolation.apply(&mut settings)?;
    let mut observers = Fanout::new(Vec::new());
    if let Some(path) = &args.csv {
        create_parent(path)?;
        let csv = CsvRecorder::create_with(path, ColumnNames::Variable)?;
        observers.push(Box::new(csv));
    }
    if let Some(recorder) = rerun_recorder(
        args.rrd.as_deref(),
        &args.live,
        identity,
        Vec::new(),
        compression,
    )? {
        observers.push(recorder);
    }
    if observers.is_empty() {
        // Nobody listens: read no values at the output points.
        resolved.signals.clear();
        resolved.recorded.clear();
    }
    execute(&resolved, &settings, &mut observers, verbose)?;
    report_written([args.csv.as_deref(), args.rrd.as_deref()]);
    Ok(())
}

/// Tells the user where the results went (stderr, so stdout stays clean for scripts).
fn report_written<'a>(paths: impl IntoIterator<Item = Option<&'a Path>>) {
    for path in paths.into_iter().flatten() {
        eprintln!("wrote {}", normalized(path).display());
    }
}

/// `path` with `.` and `folder/..` removed lexically (`scenarios/../out/x.csv` is `out/x.csv`);
/// a leading `..` stays.
fn normalized(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for part in path.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            other => out.push(other),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

fn run_scenario(args: RunArgs, verbose: bool, compression: RrdCompression) -> Result<()> {
    let loaded = cli::ssp::load_system(&args.scenario, verbose)?;
    // (`loaded` keeps an SSP's extracted FMUs for the run.)
    let mut scenario = loaded.scenario.clone();
    let changes = set_values(&mut scenario, args.set.iter().map(String::as_str), "--set")?;
    if !args.compare.is_empty() {
        return compare_sets(&args, &scenario, &changes, verbose, compression);
    }
    let rrd = args.output.clone().or_else(|| scenario.output.rrd.clone());
    let csv = args.csv.clone().or_else(|| scenario.output.csv.clone());
    let identity = RecordingIdentity::for_file(&args.scenario).with_changes(changes);
    run_once(
        &args,
        &scenario,
        identity,
        rrd.as_deref(),
        csv.as_deref(),
        verbose,
        compression,
    )?;
    report_written([csv.as_deref(), rrd.as_deref()]);
    Ok(())
}

/// Applies `instance.variable=value` assignments to the scenario; returns them as set.
fn set_values<'a>(
    scenario: &mut Scenario,
    assignments: impl IntoIterator<Item = &'a str>,
    option: &str,
) -> Result<Vec<(String, Value)>> {
    let mut changes = Vec::new();
    for text in assignments {
        let (name, value) = text
            .split_once('=')
            .ok_or_else(|| anyhow!("{option} '{text}': expected instance.variable=value"))?;
        let value = Value::parse_cli(value);
        scenario.set_value(name.trim(), value.clone())?;
        changes.push((name.trim().to_string(), value));
    }
    Ok(changes)
}

/// One run of the scenario, recorded as `identity` to `rrd` (and the viewer) and `csv`.
fn run_once(
    args: &RunArgs,
    scenario: &Scenario,
    identity: RecordingIdentity,
    rrd: Option<&Path>,
    csv: Option<&Path>,
    verbose: bool,
    compression: RrdCompression,
) -> Result<()> {
    let mut resolved = system::resolve(scenario, None)?;
    let mut settings = RunSettings::from_scenario(scenario, &resolved)?;
    settings.real_time = args.live.real_time.or(settings.real_time);
    settings
        .check()
        .map_err(|m| anyhow!("{}: {m}", args.scenario.display()))?;
    settings.event_samples = !args.events.no_event_samples;
    args.isolation.apply(&mut settings)?;
    let mut observers = Fanout::new(Vec::new());
    if let Some(path) = csv {
        create_parent(path)?;
        observers.push(Box::new(CsvRecorder::create(path)?));
    }
    if let Some(path) = rrd {
        create_parent(path)?;
    }
    if let Some(recorder) = rerun_recorder(
        rrd,
        &args.live,
        identity,
        resolved.animations.clone(),
        compression,
    )? {
        observers.push(recorder);
    }
    if observers.is_empty() {
        eprintln!(
            "warning: {}: no output file (output.rrd / output.csv, or --output / --csv): the \
             run is not recorded",
            args.scenario.display()
        );
        // Nobody listens: read no values at the output points.
        resolved.signals.clear();
        resolved.recorded.clear();
    }
    execute(&resolved, &settings, &mut observers, verbose)
}

/// `run --compare SET ...`: one run per parameter set (with one set, the scenario as written is
/// the other run), each its own recording, all in one file (see `runner compare`).
fn compare_sets(
    args: &RunArgs,
    scenario: &Scenario,
    changes: &[(String, Value)],
    verbose: bool,
    compression_option: RrdCompression,
) -> Result<()> {
    let output = args
        .output
        .clone()
        .or_else(|| scenario.output.rrd.clone())
        .ok_or_else(|| {
            anyhow!(
                "{}: --compare writes a recording: give --output or the scenario's output.rrd",
                args.scenario.display()
            )
        })?;
    create_parent(&output)?;
    let folder = output.parent().filter(|p| !p.as_os_str().is_empty());
    let runs_dir = tempfile::tempdir_in(folder.unwrap_or(Path::new(".")))
        .context("cannot create a folder for the compared runs")?;
    let mut sets: Vec<Option<&str>> = args.compare.iter().map(|s| Some(s.as_str())).collect();
    if sets.len() == 1 {
        sets.insert(0, None);
    }
    let mut files = Vec::new();
    for (k, set) in sets.iter().enumerate() {
        let mut run = scenario.clone();
        let mut run_changes = changes.to_vec();
        if let Some(set) = set {
            run_changes.extend(set_values(&mut run, set.split(','), "--compare")?);
        }
        let identity = RecordingIdentity::for_file(&args.scenario).with_changes(run_changes);
        eprintln!(
            "run {} of {}: {}",
            k + 1,
            sets.len(),
            identity.recording_name
        );
        let file = runs_dir.path().join(format!("run{}.rrd", k + 1));
        run_once(
            args,
            &run,
            identity,
            Some(&file),
            None,
            verbose,
            compression_option,
        )?;
        files.push(file);
    }
    cli::compare::write(&files, &output, compression(compression_option))
}

/// The cache of extracted FMUs: RUNNER_FMU_CACHE (a folder, or off), else the user's cache.
fn fmu_cache(disabled: bool) -> Option<PathBuf> {
    if disabled {
        return None;
    }
    runner::importer::cache_dir_from_env()
}

/// The error and its causes on one line, `outer: inner: ...`, leaving out a cause whose text its
/// parent already quotes (many messages include their source, `cannot write X: <io error>`).
fn error_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

fn create_parent(path: &Path) -> Result<()> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create the folder {}", parent.display()))?;
    }
    Ok(())
}

/// The Rerun recorder of a run: to the file, the live viewer, both, or (neither asked) none.
#[cfg(feature = "rerun")]
fn rerun_recorder(
    file: Option<&Path>,
    live: &cli::live::LiveArgs,
    identity: RecordingIdentity,
    animations: Vec<runner::record::Animation>,
    compression_option: RrdCompression,
) -> Result<Option<Box<dyn Observer>>> {
    use runner::record::{RerunOptions, RerunRecorder};
    let viewer = live.viewer()?;
    if file.is_none() && viewer.is_none() {
        return Ok(None);
    }
    Ok(Some(Box::new(RerunRecorder::open(RerunOptions {
        identity,
        file: file.map(Path::to_path_buf),
        viewer,
        animations,
        compression: compression(compression_option),
    })?)))
}

#[cfg(feature = "rerun")]
fn compression(option: RrdCompression) -> runner::record::Compression {
    use runner::record::Compression;
    match option {
        RrdCompression::None => Compression::None,
        RrdCompression::Lz4 => Compression::Lz4,
    }
}

#[cfg(not(feature = "rerun"))]
fn compression(_option: RrdCompression) {}

#[cfg(not(feature = "rerun"))]
fn rerun_recorder(
    file: Option<&Path>,
    live: &cli::live::LiveArgs,
    _identity: RecordingIdentity,
    _animations: Vec<runner::record::Animation>,
    _compression: RrdCompression,
) -> Result<Option<Box<dyn Observer>>> {
    match file {
        Some(path) => anyhow::bail!(
            "{}: this runner was built without the `rerun` feature and cannot write recordings",
            path.display()
        ),
        None if live.connect.is_some() || live.spawn => anyhow::bail!(
            "this runner was built without the `rerun` feature and cannot stream to a viewer"
        ),
        None => Ok(None),
    }
}

fn execute(
    resolved: &system::Resolved,
    settings: &RunSettings,
    observer: &mut dyn Observer,
    verbose: bool,
) -> Result<()> {
    let (t0, t1) = (settings.start_time, settings.stop_time);
    let bar = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(1000);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    // Called at every sample: one comparison unless the bar moves by a thousandth of the run.
    let per_mille = (t1 - t0) / 1000.0;
    let mut redraw_at = t0 + per_mille;
    let mut progress = |t: f64| {
        if t >= redraw_at || t < t0 {
            let p = (((t - t0) / (t1 - t0)) * 1000.0).clamp(0.0, 1000.0) as u64;
            bar.set_position(p);
            bar.set_message(format!("t = {t:.3} s"));
            redraw_at = t0 + (p + 1) as f64 * per_mille;
        }
    };
    let options = system::RunOptions {
        cancel: Some(interrupt()),
        ..Default::default()
    };
    let result = system::run_with(resolved, settings, observer, &mut progress, options);
    bar.finish_and_clear();
    if let Err(system::RunError::Cancelled { t }) = result {
        eprintln!(
            "interrupted at t = {t} s (of {t1} s): the recordings hold every sample up to there"
        );
        return Err(Interrupted.into());
    }
    let outcome: RunOutcome = result.with_context(|| format!("simulating {}", resolved.origin))?;
    if let Some(end) = &outcome.terminated {
        eprintln!(
            "warning: instance '{}' ended the simulation at t = {} s (of {} s){}",
            end.instance,
            end.t,
            t1,
            {
                // What the FMU said that is not on stderr already (warnings are).
                let unseen: Vec<&str> = end
                    .messages
                    .iter()
                    .filter(|m| !runner::importer::printed_when_logged(m))
                    .map(|m| m.message.as_str())
                    .collect();
                if unseen.is_empty() {
                    String::new()
                } else {
                    format!(": {}", unseen.join("; "))
                }
            }
        );
    }
    if verbose {
        eprintln!(
            "simulated {} from {t0} s to {} s: {} samples{}",
            resolved.origin,
            outcome.t_end,
            outcome.samples,
            match &outcome.solver {
                Some(s) => format!(
                    ", {} steps ({} rejected), {} derivative evaluations, {} state / {} time / {} \
                     step events",
                    s.accepted_steps,
                    s.rejected_steps,
                    s.derivative_evaluations,
                    s.state_events,
                    s.time_events,
                    s.step_events
                ),
                None => format!(
                    ", {} communication steps ({} rejected and taken again)",
                    outcome.communication_steps, outcome.rejected_steps
                ),
            }
        );
    }
    if let Some(pacing) = &outcome.real_time {
        // Always said: the user asked for a speed and is told what it got.
        eprintln!(
            "real time: x{:.4} achieved of x{} asked (largest lag {:.2} ms, {:.2} ms at the end)",
            pacing.achieved,
            pacing.factor,
            pacing.max_lag_s * 1e3,
            pacing.final_lag_s * 1e3
        );
    }
    Ok(())
}
