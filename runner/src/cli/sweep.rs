//! `runner sweep`: one scenario run for many samples of its parameters, the final values into
//! a Parquet table (see [`runner::study`]).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;

use runner::study::{self, GridAxis, RandomRange, SampleStatus, Samples, Shard, SweepOptions};
use runner::system::Scenario;

#[derive(Args)]
#[command(after_help = "\
The samples come from exactly one of --samples, --grid (repeatable: the Cartesian product, \
the first axis varying slowest) or --random (repeatable, with --count and --seed). Every \
sample's names and values are checked before the first run. A sample that fails (an FMU \
error, a bad value, the model leaving its validity region) is a row with its status \
(ok / terminated / error) and message, and the sweep goes on; the exit status is 0 once the \
table is written.

Columns: sample, each swept parameter, status, message, t_end, then the final value of each \
output. --shard I/N (0 <= I < N) runs the I-th of N contiguous slices, with the samples' \
global indices, so the N Parquet files of a job array concatenate into the whole table.")]
pub struct SweepArgs {
    /// The scenario file (paths inside are relative to it).
    scenario: PathBuf,
    /// Samples from a CSV file: a header of instance.variable names, one row per sample.
    #[arg(long, value_name = "CSV")]
    samples: Option<PathBuf>,
    /// A grid axis NAME=START:STOP:COUNT (COUNT values, both ends included; repeatable).
    #[arg(
        long,
        value_name = "NAME=START:STOP:COUNT",
        allow_negative_numbers = true
    )]
    grid: Vec<GridAxis>,
    /// A uniformly drawn variable NAME=LOW:HIGH (repeatable; with --count and --seed).
    #[arg(long, value_name = "NAME=LOW:HIGH", allow_negative_numbers = true)]
    random: Vec<RandomRange>,
    /// The number of random samples.
    #[arg(long, requires = "random")]
    count: Option<usize>,
    /// The seed of the random samples (the same seed gives the same samples everywhere).
    #[arg(long, requires = "random", default_value_t = 0)]
    seed: u64,
    /// The result table (Parquet).
    #[arg(long, short)]
    output: PathBuf,
    /// Outputs whose final values go into the table (instance.variable, `*` patterns,
    /// repeatable); default: what the scenario records.
    #[arg(long = "record", value_name = "PATTERN")]
    record: Vec<String>,
    /// Worker threads (default: every core).
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Run the I-th of N slices of the samples (0-based), e.g. 3/8.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Write each sample's Rerun recording into this folder (sample_<k>.rrd).
    #[arg(long, value_name = "DIR")]
    rrd_dir: Option<PathBuf>,
    /// Run every FMU instance in a host process of its own (as `simulate --isolate`): a sample
    /// whose FMU crashes, exits or hangs past --call-timeout is an error row, the sweep goes on.
    #[arg(long)]
    isolate: bool,
    /// With --isolate (or `isolate` in the scenario): a call into an FMU that does not return
    /// within SECONDS fails its sample (default: the scenario's call_timeout, else no limit).
    #[arg(long, value_name = "SECONDS")]
    call_timeout: Option<f64>,
}

pub fn sweep(args: SweepArgs) -> Result<()> {
    let scenario = Scenario::from_file(&args.scenario)?;
    let samples = match (&args.samples, args.grid.is_empty(), args.random.is_empty()) {
        (Some(csv), true, true) => Samples::from_csv(csv)?,
        (None, false, true) => Samples::grid(&args.grid)?,
        (None, true, false) => {
            let Some(count) = args.count else {
                bail!("--random needs --count N (the number of samples)");
            };
            Samples::random(&args.random, count, args.seed)?
        }
        (None, true, true) => bail!("no samples: give --samples CSV, --grid or --random"),
        _ => bail!("give the samples one way only: --samples, --grid or --random"),
    };
    if args.jobs == Some(0) {
        bail!("--jobs must be at least 1");
    }
    let done = Arc::new(AtomicUsize::new(0));
    let options = SweepOptions {
        workers: args.jobs,
        rrd_dir: args.rrd_dir.clone(),
        cancel: Some(crate::interrupt().clone()),
        shard: args.shard,
        done: Some(done.clone()),
        isolate: args.isolate,
        call_timeout: args.call_timeout,
    };
    crate::create_parent(&args.output)?;
    let total = match args.shard {
        Some(shard) => samples.shard_range(shard).len(),
        None => samples.len(),
    };
    let result = with_progress(total, &done, || {
        study::sweep(&scenario, &samples, &args.record, &options)
    });
    if let Err(study::StudyError::Cancelled(table)) = result {
        // What was finished is kept: the rows so far, the unfinished samples left out (a
        // --samples CSV or --shard of the rest runs them later).
        table.write_parquet(&args.output)?;
        eprintln!(
            "interrupted: {} of {total} samples written to {} (those stopped midway with \
             status cancelled)",
            table.rows.len(),
            args.output.display()
        );
        return Err(crate::Interrupted.into());
    }
    let table = result.with_context(|| format!("sweeping {}", args.scenario.display()))?;
    table.write_parquet(&args.output)?;
    let count = |s: SampleStatus| table.rows.iter().filter(|r| r.status == s).count();
    eprintln!(
        "{} samples: {} ok, {} terminated, {} error",
        table.rows.len(),
        count(SampleStatus::Ok),
        count(SampleStatus::Terminated),
        count(SampleStatus::Error)
    );
    if let Some(first) = table.rows.iter().find(|r| r.status == SampleStatus::Error) {
        eprintln!(
            "warning: sample {} failed (the first of {}): {}",
            first.sample,
            count(SampleStatus::Error),
            first.message
        );
    }
    eprintln!("wrote {}", args.output.display());
    if let Some(dir) = &args.rrd_dir {
        eprintln!("wrote the recordings into {}", dir.display());
    }
    Ok(())
}

/// Runs `work` with a bar of the finished samples on a terminal (redrawn 10 times a second).
fn with_progress<T>(total: usize, done: &AtomicUsize, work: impl FnOnce() -> T) -> T {
    if !std::io::stderr().is_terminal() {
        return work();
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} samples, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let finished = AtomicBool::new(false);
    let result = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::Acquire) {
                bar.set_position(done.load(Ordering::Relaxed) as u64);
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        });
        let result = work();
        finished.store(true, Ordering::Release);
        result
    });
    bar.finish_and_clear();
    result
}
