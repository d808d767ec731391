//! `runner linearize` and `runner lqr`: the linear model of an FMU or a scenario at an operating
//! point, its poles, and LQR gains (runner::linear does the work; this prints it).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use nalgebra::{Complex, DMatrix};

use runner::linear::{self, Linearization, Options};
use runner::system::Value;

/// Where to linearise (shared by both subcommands).
#[derive(Args)]
pub struct PointArgs {
    /// A parameter or start value of the operating point, `name=value` (`instance.name=value`
    /// for a scenario; an input driven by a scenario's [[input]] takes the signal's value).
    #[arg(long = "start", visible_alias = "at", value_name = "NAME=VALUE")]
    start: Vec<String>,
    /// The time of the operating point [s] (default: the experiment's start time).
    #[arg(long)]
    time: Option<f64>,
    /// Trim the states to a steady state der(x) = 0 for the given inputs first (Newton).
    #[arg(long)]
    steady_state: bool,
    /// Central finite differences even where the FMUs provide directional derivatives.
    #[arg(long)]
    finite_differences: bool,
}

#[derive(Args)]
pub struct LinearizeArgs {
    /// The .fmu (or an extracted FMU folder), or a scenario file (.toml).
    model: PathBuf,
    #[command(flatten)]
    point: PointArgs,
    /// Also write the linear model as JSON (states, inputs, outputs, A, B, C, D, eigenvalues,
    /// method).
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
pub struct LqrArgs {
    /// The .fmu, a scenario (.toml), or a linear model written by `runner linearize --json`.
    model: PathBuf,
    #[command(flatten)]
    point: PointArgs,
    /// The state weights, the diagonal of Q (one per state, >= 0), e.g. `--q 10,1,100,1`.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_negative_numbers = true
    )]
    q: Vec<f64>,
    /// The input weights, the diagonal of R (one per input, > 0).
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_negative_numbers = true
    )]
    r: Vec<f64>,
    /// Names of the gain parameters, `instance.name`, one per entry of K (row by row), to print
    /// a `parameters = { ... }` line to paste into a scenario.
    #[arg(long, value_delimiter = ',')]
    gains: Vec<String>,
    /// Also write K, the closed-loop poles and the linear model as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn options(point: &PointArgs) -> Result<Options> {
    let mut start = Vec::new();
    for text in &point.start {
        let (name, value) = text
            .split_once('=')
            .ok_or_else(|| anyhow!("--start '{text}': expected name=value"))?;
        start.push((name.trim().to_string(), Value::parse_cli(value)));
    }
    Ok(Options {
        start,
        time: point.time,
        steady_state: point.steady_state,
        finite_differences: point.finite_differences,
    })
}

fn linearise(model: &Path, point: &PointArgs) -> Result<Linearization> {
    linear::linearize(model, &options(point)?)
        .with_context(|| format!("cannot linearise {}", model.display()))
}

/// With --verbose: where the time went (stderr).
fn timing(what: &str, since: std::time::Instant) {
    if runner::importer::verbose() {
        eprintln!("{what}: {:.3} s", since.elapsed().as_secs_f64());
    }
}

pub fn linearize(args: LinearizeArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let lin = linearise(&args.model, &args.point)?;
    timing("load, initialise and linearise", started);
    let started = std::time::Instant::now();
    print!("{}", report(&args.model, &lin));
    timing("analysis (poles, ranks) and report", started);
    if let Some(path) = &args.json {
        write_json(path, serde_json::Value::Object(lin.to_json()))?;
    }
    Ok(())
}

pub fn lqr(args: LqrArgs) -> Result<()> {
    let lin = if args.model.extension().is_some_and(|e| e == "json") {
        let text = std::fs::read_to_string(&args.model)
            .with_context(|| format!("cannot read {}", args.model.display()))?;
        Linearization::from_json(&text)
            .map_err(|m| anyhow!("{}: not a linear model: {m}", args.model.display()))?
    } else {
        linearise(&args.model, &args.point)?
    };
    let started = std::time::Instant::now();
    let design = lin
        .lqr(&args.q, &args.r)
        .with_context(|| format!("no LQR design for {}", args.model.display()))?;
    timing("LQR (Riccati equation)", started);
    let (m, n) = design.k.shape();
    if !args.gains.is_empty() && args.gains.len() != m * n {
        bail!(
            "--gains names {} parameters, K has {m}x{n} = {} entries (row by row: inputs {}; \
             states {})",
            args.gains.len(),
            m * n,
            lin.inputs.join(", "),
            lin.states.join(", ")
        );
    }
    let mut out = report(&args.model, &lin);
    let _ = writeln!(
        out,
        "LQR: Q = diag({}), R = diag({})",
        list(&args.q),
        list(&args.r)
    );
    out.push_str(&matrix("K", &design.k, &lin.inputs));
    let _ = writeln!(out, "closed-loop poles (A - B K):");
    out.push_str(&poles(&design.poles));
    if !args.gains.is_empty() {
        out.push_str(&parameter_lines(&args.gains, &design.k)?);
    }
    print!("{out}");
    if let Some(path) = &args.json {
        let mut json = lin.to_json();
        json.insert("K".into(), linear::rows(&design.k));
        json.insert("poles".into(), linear::complex_list(&design.poles));
        write_json(path, serde_json::Value::Object(json))?;
    }
    Ok(())
}

/// `parameters = { K_z = ..., ... }` per instance named in `--gains`, in the given order.
fn parameter_lines(gains: &[String], k: &DMatrix<f64>) -> Result<String> {
    let values: Vec<f64> = k.transpose().iter().copied().collect(); // row by row
    let mut instances: Vec<(&str, Vec<String>)> = Vec::new();
    for (name, value) in gains.iter().zip(values) {
        let (instance, parameter) = runner::system::scenario::split_qualified(name)
            .ok_or_else(|| anyhow!("--gains {name}: expected instance.parameter"))?;
        let entry = format!("{parameter} = {value:?}");
        match instances.iter_mut().find(|(i, _)| *i == instance) {
            Some((_, list)) => list.push(entry),
            None => instances.push((instance, vec![entry])),
        }
    }
    let mut out = String::new();
    for (instance, entries) in instances {
        let _ = writeln!(out, "# [[instance]] name = \"{instance}\"");
        let _ = writeln!(out, "parameters = {{ {} }}", entries.join(", "));
    }
    Ok(out)
}

fn write_json(path: &Path, value: serde_json::Value) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create the folder {}", parent.display()))?;
    }
    let text = serde_json::to_string_pretty(&value)?;
    std::fs::write(path, text + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn list(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A number in at most 7 significant digits, fixed or scientific, whichever reads better.
fn number(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-3..1e6).contains(&v.abs()) {
        let text = format!("{v:.6}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.6e}")
    }
}

fn matrix(name: &str, m: &DMatrix<f64>, row_names: &[String]) -> String {
    let mut out = format!("{name} =");
    if m.nrows() == 0 || m.ncols() == 0 {
        let _ = writeln!(out, " [] ({}x{})", m.nrows(), m.ncols());
        return out;
    }
    out.push('\n');
    let width = row_names.iter().map(|r| r.len()).max().unwrap_or(0);
    for (i, row) in m.row_iter().enumerate() {
        let cells: Vec<String> = row.iter().map(|v| format!("{:>13}", number(*v))).collect();
        let label = row_names.get(i).map_or("", String::as_str);
        let _ = writeln!(out, "  {label:<width$} [{} ]", cells.join(""));
    }
    out
}

fn poles(poles: &[Complex<f64>]) -> String {
    let mut out = String::new();
    for p in poles {
        let _ = writeln!(out, "  {:>12.6} {:+.6}j", p.re, p.im);
    }
    out
}

/// The text report: operating point, matrices, poles, stability, ranks.
fn report(model: &Path, lin: &Linearization) -> String {
    let mut out = String::new();
    let n = lin.states.len();
    let _ = writeln!(
        out,
        "{} at t = {} s, by {}",
        model.display(),
        lin.time,
        lin.method.name()
    );
    let point = |names: &[String], values: &[f64]| -> String {
        names
            .iter()
            .zip(values)
            .map(|(n, v)| format!("{n} = {}", number(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(out, "states ({n}): {}", point(&lin.states, &lin.x0));
    let _ = writeln!(
        out,
        "inputs ({}): {}",
        lin.inputs.len(),
        point(&lin.inputs, &lin.u0)
    );
    let _ = writeln!(
        out,
        "outputs ({}): {}",
        lin.outputs.len(),
        lin.outputs.join(", ")
    );
    let ders: Vec<String> = lin.states.iter().map(|s| format!("der({s})")).collect();
    out.push_str(&matrix("A", &lin.a, &ders));
    out.push_str(&matrix("B", &lin.b, &ders));
    out.push_str(&matrix("C", &lin.c, &lin.outputs));
    out.push_str(&matrix("D", &lin.d, &lin.outputs));
    let eigenvalues = lin.eigenvalues();
    let _ = writeln!(out, "poles (eigenvalues of A):");
    out.push_str(&poles(&eigenvalues));
    let unstable = eigenvalues.iter().filter(|p| p.re >= 0.0).count();
    if unstable == 0 {
        let _ = writeln!(out, "stable: yes (every pole has Re < 0)");
    } else {
        let _ = writeln!(out, "stable: no ({unstable} of {n} poles with Re >= 0)");
    }
    let _ = writeln!(
        out,
        "controllable: rank {} of {n}",
        lin.controllability_rank()
    );
    let _ = writeln!(out, "observable: rank {} of {n}", lin.observability_rank());
    out
}
