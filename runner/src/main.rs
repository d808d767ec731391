//! The `runner` command line: `info`, `simulate` (one FMU), `run` (a scenario file), and the
//! subcommands in [`cli`].

mod cli;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow};
use clap::{Args, Parser, Subcommand, ValueEnum};

use runner::importer::{Fmu, Interface};
use runner::record::{ColumnNames, CsvRecorder, Fanout, Observer};
use runner::system::scenario::{InputSpec, InstanceSpec, OutputFiles, SignalSpec};
use runner::system::{self, RunOutcome, RunSettings, Scenario, Value};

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
    /// Linearise an FMU or a scenario at an operating point: A, B, C, D, poles, ranks.
    #[command(allow_negative_numbers = true)]
    Linearize(cli::linear::LinearizeArgs),
    /// LQR gains K (u = -K x) on the linearisation, and the closed-loop poles.
    #[command(allow_negative_numbers = true)]
    Lqr(cli::linear::LqrArgs),
    /// Write a system (scenario TOML, or SSP) as a standard SSP 1.0 archive.
    ExportSsp(cli::ssp::ExportArgs),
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
            Command::Linearize(args) => cli::linear::linearize(args),
            Command::Lqr(args) => cli::linear::lqr(args),
            Command::ExportSsp(args) => cli::ssp::export(args, cli.verbose),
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
        Err(e) => {
            let line = error_line(&e);
            let _ = writeln!(std::io::stderr(), "error: {line}");
            ExitCode::FAILURE
        }
    }
}

fn info(path: &Path) -> Result<()> {
    let fmu = Fmu::open(path)?;
    print!("{}", runner::importer::describe(&fmu));
    Ok(())
}

fn simulate(args: SimulateArgs, verbose: bool, compression: RrdCompression) -> Result<()> {
    let instance = args
        .fmu
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty() && !s.contains('.'))
        .unwrap_or("model")
        .to_string();
    let mut start = std::collections::BTreeMap::new();
    for text in &args.start_values {
        let (name, value) = text
            .split_once('=')
            .ok_or_else(|| anyhow!("--start '{text}': expected name=value"))?;
        start.insert(name.trim().to_string(), Value::parse_cli(value));
    }
    let mut inputs = Vec::new();
    if let Some(file) = &args.input_file {
        let table = system::inputs::CsvTable::read(file)?;
        for name in table.names.iter().skip(1) {
            inputs.push(InputSpec {
                to: format!("{instance}.{name}"),
                signal: SignalSpec::Table {
                    file: file.clone(),
                    column: Some(name.clone()),
                },
            });
        }
    }
    let scenario = Scenario {
        source: Some(args.fmu.clone()),
        start_time: args.start_time,
        stop_time: args.stop_time,
        step: args.step,
        solver: Some(args.solver.clone()),
        tolerance: args.tolerance,
        max_step: args.max_step,
        min_step: args.min_step,
        master: None,
        isolate: None,
        call_timeout: None,
        parallel: None,
        jobs: None,
        connections: Vec::new(),
        record: if args.record.is_empty() {
            None
        } else {
            Some(
                args.record
                    .iter()
                    .map(|p| format!("{instance}.{p}"))
                    .collect(),
            )
        },
        output: OutputFiles::default(),
        instances: vec![InstanceSpec {
            name: instance.clone(),
            fmu: args.fmu.clone(),
            interface: args.interface.map(|i| match i {
                Interface::ModelExchange => "me".to_string(),
                Interface::CoSimulation => "cs".to_string(),
            }),
            parameters: Default::default(),
            start,
            isolate: None,
        }],
        inputs,
        animations: Vec::new(),
        connection_maps: Default::default(),
    };
    let mut resolved = system::resolve(&scenario, args.interface)?;
    let mut settings = RunSettings::from_scenario(&scenario, &resolved)?;
    settings.event_samples = !args.events.no_event_samples;
    args.isolation.apply(&mut settings)?;
    let mut observers = Fanout::new(Vec::new());
    if let Some(path) = &args.csv {
        create_parent(path)?;
        let csv = CsvRecorder::create_with(path, ColumnNames::Variable)?;
        observers.push(Box::new(csv));
    }
    if let Some(path) = &args.rrd {
        observers.push(rerun_recorder(path, &instance, Vec::new(), compression)?);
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
    let scenario = &loaded.scenario;
    let mut resolved = system::resolve(scenario, None)?;
    let mut settings = RunSettings::from_scenario(scenario, &resolved)?;
    settings.event_samples = !args.events.no_event_samples;
    args.isolation.apply(&mut settings)?;
    let rrd = args.output.or_else(|| scenario.output.rrd.clone());
    let csv = args.csv.or_else(|| scenario.output.csv.clone());
    let mut observers = Fanout::new(Vec::new());
    if let Some(path) = &csv {
        create_parent(path)?;
        observers.push(Box::new(CsvRecorder::create(path)?));
    }
    if let Some(path) = &rrd {
        create_parent(path)?;
        let app = args
            .scenario
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("runner")
            .to_string();
        observers.push(rerun_recorder(
            path,
            &app,
            resolved.animations.clone(),
            compression,
        )?);
    }
    if observers.is_empty() {
        eprintln!(
            "warning: {}: no output file (output.rrd / output.csv, or --output / --csv): the \
             run is not recorded",
            args.scenario.display()
        );
    }
    if observers.is_empty() {
        // Nobody listens: read no values at the output points.
        resolved.signals.clear();
        resolved.recorded.clear();
    }
    execute(&resolved, &settings, &mut observers, verbose)?;
    report_written([csv.as_deref(), rrd.as_deref()]);
    Ok(())
}

/// The cache of extracted FMUs: RUNNER_FMU_CACHE (a folder, or off), else the user's cache.
fn fmu_cache(disabled: bool) -> Option<PathBuf> {
    if disabled {
        return None;
    }
    match std::env::var_os("RUNNER_FMU_CACHE") {
        Some(v) if v.is_empty() || v == "off" || v == "0" => None,
        Some(v) => Some(PathBuf::from(v)),
        None => runner::importer::default_cache_dir(),
    }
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

#[cfg(feature = "rerun")]
fn rerun_recorder(
    path: &Path,
    application_id: &str,
    animations: Vec<runner::record::Animation>,
    compression: RrdCompression,
) -> Result<Box<dyn Observer>> {
    use runner::record::Compression;
    let compression = match compression {
        RrdCompression::None => Compression::None,
        RrdCompression::Lz4 => Compression::Lz4,
    };
    Ok(Box::new(runner::record::RerunRecorder::create(
        path,
        application_id,
        animations,
        compression,
    )?))
}

#[cfg(not(feature = "rerun"))]
fn rerun_recorder(
    path: &Path,
    _application_id: &str,
    _animations: Vec<runner::record::Animation>,
    _compression: RrdCompression,
) -> Result<Box<dyn Observer>> {
    anyhow::bail!(
        "{}: this runner was built without the `rerun` feature and cannot write recordings",
        path.display()
    )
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
    let result = system::run(resolved, settings, observer, &mut progress);
    bar.finish_and_clear();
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
    Ok(())
}
