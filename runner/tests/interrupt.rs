//! Ctrl-C in the CLI: the first SIGINT stops a run (or a sweep) after its next sample with every
//! result so far written, exit status 130; an isolated run's hosts are not killed by it.

mod common;
use common::*;

use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

fn runner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_runner"))
}

/// Waits until `path` has at least `bytes` bytes (the run is under way), then sends SIGINT to
/// the runner, or to its whole process group (as a terminal's Ctrl-C does) with `group`.
fn interrupt_when_written(child: &mut Child, path: &Path, bytes: u64, group: bool) {
    let start = Instant::now();
    while fs::metadata(path).map(|m| m.len()).unwrap_or(0) < bytes {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the runner ended before it was interrupted"
        );
        assert!(start.elapsed() < Duration::from_secs(60), "nothing written");
        std::thread::sleep(Duration::from_millis(20));
    }
    sigint(child.id() as i32 * if group { -1 } else { 1 });
}

/// SIGINT to the process `pid`, or to the process group `-pid`.
fn sigint(pid: i32) {
    // SAFETY: kill(2) with a pid of our own child (or its group) and a valid signal number; it
    // touches no memory of this process.
    let sent = unsafe { libc::kill(pid, libc::SIGINT) };
    assert_eq!(sent, 0, "kill({pid}, SIGINT)");
}

fn finish(child: Child) -> (Option<i32>, String) {
    let output = child.wait_with_output().unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// The line of `stderr` that starts with `prefix` (the runner's report of the interruption),
/// and the number that follows the prefix.
fn reported<T: std::str::FromStr>(stderr: &str, prefix: &str) -> (String, T) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no interruption reported: {stderr}"));
    let number = line[prefix.len()..].split(' ').next().unwrap();
    let value = number
        .parse()
        .unwrap_or_else(|_| panic!("not a number after '{prefix}': {line}"));
    (line.to_string(), value)
}

/// A run interrupted midway: exit 130, the CSV's every line whole and in order up to the time
/// the runner reports, nothing after it.
fn check_interrupted_run(isolate: bool) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let mut command = runner();
    command
        .args(["simulate"])
        .arg(our_fmu("MassSpringDamper"))
        .args([
            "--interface",
            "cs",
            "--stop-time",
            "1e6",
            "--step",
            "1e-3",
            "--csv",
        ])
        .arg(&csv)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if isolate {
        // Its own process group, which the signal is sent to: the host gets it too.
        use std::os::unix::process::CommandExt;
        command.arg("--isolate").process_group(0);
    }
    let mut child = command.spawn().unwrap();
    interrupt_when_written(&mut child, &csv, 200_000, isolate);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    let (line, t_end) = reported::<f64>(&stderr, "interrupted at t = ");
    assert!(line.contains("every sample up to there"), "{line}");
    assert!(!stderr.contains("error"), "{stderr}");
    let text = fs::read_to_string(&csv).unwrap();
    assert!(text.ends_with('\n'), "the last line is cut");
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(times.len() > 1000, "{} rows", times.len());
    assert!(times.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(
        *times.last().unwrap(),
        t_end,
        "the CSV ends where the run stopped"
    );
}

#[test]
fn ctrl_c_stops_a_run_with_its_csv_complete() {
    check_interrupted_run(false);
}

#[test]
fn ctrl_c_stops_an_isolated_run_and_spares_its_host() {
    // From a terminal SIGINT reaches the whole process group, the host too: it must ignore it
    // and end with the run, not die and be reported as a crash.
    check_interrupted_run(true);
}

#[test]
fn ctrl_c_stops_a_sweep_and_writes_the_rows_so_far() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("msd.toml");
    fs::write(
        &scenario,
        format!(
            "stop_time = 20.0\nstep = 0.001\n[[instance]]\nname = \"m\"\nfmu = {:?}\n\
             interface = \"cs\"\n",
            our_fmu("MassSpringDamper")
        ),
    )
    .unwrap();
    let table = dir.path().join("out.parquet");
    let progress = dir.path().join("rrd");
    let mut child = runner()
        .args(["sweep"])
        .arg(&scenario)
        .args([
            "--grid",
            "m.k=1:100:100000",
            "--record",
            "m.z",
            "--jobs",
            "1",
        ])
        .arg("--output")
        .arg(&table)
        .arg("--rrd-dir")
        .arg(&progress)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A few samples' recordings written: the sweep is under way.
    let start = Instant::now();
    while fs::read_dir(&progress).map(|d| d.count()).unwrap_or(0) < 3 {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended early");
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no sample finished"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    sigint(child.id() as i32);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    let (line, rows) = reported::<usize>(&stderr, "interrupted: ");
    assert!((2..100_000).contains(&rows), "{line}");
    // The table is a readable Parquet file of that many rows (its magic at both ends).
    let bytes = fs::read(&table).unwrap();
    assert!(bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"));
    use parquet::file::reader::FileReader;
    let reader =
        parquet::file::reader::SerializedFileReader::new(fs::File::open(&table).unwrap()).unwrap();
    assert_eq!(reader.metadata().file_metadata().num_rows() as usize, rows);
}
