"""The benchmark suite: our runner side by side with fmpy and ecos, and the in-process limit.

Run through `bench/run` (which sets up .venv-bench and the release build); directly:
    .venv-bench/bin/python bench/bench.py [--quick] [--reps N] [--only W1,W3,RT,...] [--keep DIR]

Every work is done by every tool on the same FMU files (bench/run's snapshot of target/fmus), with
the same start values, communication step, stop time and recorded outputs. Each (work, tool) runs
in a child process, N times; the table shows the median wall time, the steps per second, the ratio
tool/runner (above 1: our runner is faster), the accuracy where it applies, and the peak resident
memory of the child (GNU time's %M). Timings are ratios from one run on a shared machine: no absolute
time is a target and none goes into a test.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
# BENCH_PROFILE=debug only to try the scripts out: figures of a debug build mean nothing.
PROFILE = os.environ.get("BENCH_PROFILE", "release")
# bench/run's private copy of the binaries and FMUs it just built (see there); without it, the
# build folders themselves.
SNAPSHOT = os.environ.get("BENCH_SNAPSHOT")
BIN = Path(SNAPSHOT) if SNAPSHOT else TARGET / PROFILE
FMUS = Path(SNAPSHOT) / "fmus" if SNAPSHOT else TARGET / "fmus"
RUNNER = BIN / "runner"
LIMIT = BIN / "bench-limit"
PEERS = ROOT / "bench" / "peers.py"
PY = sys.executable

# The outputs of each FMU (MODELS.md, "The FMUs and their variables"): all of them are recorded.
OUTPUTS = {
    "MassSpringDamper": ["z", "v", "a"],
    "CartPendulum": ["z", "z_dot", "beta", "beta_dot", "E"],
    "StateFeedback": ["f"],
}
# Start values shared by every tool. The cart-pendulum swings from 0.5 rad for work 1 and 2; for
# work 3 it starts near upright (beta = pi - 0.1) and the state feedback (its default gains,
# beta_ref = pi) balances it while it moves the cart to z_ref = 0.5 m.
CP_SWING = {"beta": 0.5}
CP_UPRIGHT = {"beta": math.pi - 0.1}
SF_START = {"z_ref": 0.5}
CP_SF_CONNECTIONS = [
    ("plant.z", "controller.z"),
    ("plant.z_dot", "controller.z_dot"),
    ("plant.beta", "controller.beta"),
    ("plant.beta_dot", "controller.beta_dot"),
    ("controller.f", "plant.f"),
]


def fmu(model):
    return str(FMUS / f"{model}.fmu")


# ---------------------------------------------------------------------------------------------
# Running one child and measuring it


class ChildFailed(RuntimeError):
    pass


TIMEOUT = 400.0  # seconds per child; a slower run is reported as timed out


GNU_TIME = "/usr/bin/time"


def run_child(argv, workdir, timeout=None):
    """Runs argv, returns (wall seconds, peak RSS in MiB, stdout). A child still running after
    `timeout` seconds is killed. Peak RSS: GNU time's %M of the command. (wait4's ru_maxrss of a
    child forked from this Python process would count the parent's pages it inherited before
    exec: a floor of ~30 MiB.)"""
    timeout = TIMEOUT if timeout is None else timeout
    out_path = Path(workdir) / "child.out"
    err_path = Path(workdir) / "child.err"
    rss_path = Path(workdir) / "child.rss"
    rss_path.unlink(missing_ok=True)
    wrap = [GNU_TIME, "-f", "%M", "-o", str(rss_path)] if os.access(GNU_TIME, os.X_OK) else []
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(wrap + [str(a) for a in argv], stdout=out, stderr=err, cwd=ROOT)
        killer = threading.Timer(timeout, p.kill)
        killer.start()
        try:
            _, status, rusage = os.wait4(p.pid, 0)
        finally:
            killer.cancel()
        wall = time.perf_counter() - t0
        if wall >= timeout:
            p.returncode = -9
            raise ChildFailed(f"timed out after {timeout:.0f} s: `{' '.join(map(str, argv))}`")
        p.returncode = os.waitstatus_to_exitcode(status)
    stdout = out_path.read_text(errors="replace")
    if p.returncode != 0:
        stderr = err_path.read_text(errors="replace")
        raise ChildFailed(f"`{' '.join(map(str, argv))}` exited {p.returncode}:\n{stderr[-3000:]}")
    rss_kib = rusage.ru_maxrss
    if wrap:
        try:
            rss_kib = int(rss_path.read_text().split()[-1])
        except (OSError, ValueError, IndexError):
            pass
    return wall, rss_kib / 1024.0, stdout


class Row:
    def __init__(self, work, tool, steps, note=""):
        self.work, self.tool, self.steps, self.note = work, tool, steps, note
        self.times, self.rss = [], []
        self.accuracy = None  # max |beta - beta_ref| [rad]
        self.error = None
        self.extra = {}
        self.final = None  # recorded outputs at the stop time, in OUTPUTS order

    @property
    def median(self):
        return statistics.median(self.times) if self.times else float("nan")


def measure(row, reps, make_argv, workdir, internal_time=False, final_csv=None, names=None):
    """Runs make_argv(i) reps times into row. internal_time: take the time the child reports
    (`t_work` of peers.py) instead of the process wall time. The outputs at the stop time come
    from the child's JSON report ("final"), or from the runner's CSV final_csv (columns names)."""
    for i in range(reps):
        if not run_once(row, make_argv(i), workdir, internal_time, final_csv, names):
            return row
    report_row(row)
    return row


def measure_side_by_side(runs, reps, workdir, internal_time=False):
    """The rows of `runs` ((row, make_argv) pairs) whose ratio is a target, measured in turn:
    repetition i of each row before repetition i + 1 of any. Measured one row after the other,
    the row that comes later paid for the ones before it (on these VMs a run on both cores is
    slower for a while after others kept both cores busy; BENCHMARKS.md, 2026-12-23); in
    turn, every row sees the same machine."""
    failed = set()
    for i in range(reps):
        for k, (row, make_argv) in enumerate(runs):
            if k not in failed and not run_once(row, make_argv(i), workdir, internal_time):
                failed.add(k)
    rows = []
    for k, (row, _) in enumerate(runs):
        if k not in failed:
            report_row(row)
        rows.append(row)
    return rows


def run_once(row, argv, workdir, internal_time=False, final_csv=None, names=None):
    """One run of argv into row; False (row.error set) if it failed."""
    try:
        wall, rss, stdout = run_child(argv, workdir)
    except ChildFailed as e:
        row.error = str(e)
        print(f"  !! {row.work} / {row.tool}: {e}", file=sys.stderr)
        return False
    report = None
    if stdout.strip().startswith("{"):
        report = json.loads(stdout.strip().splitlines()[-1])
        row.final = report.get("final")
    if final_csv is not None:
        row.final = csv_final(final_csv, names)
    if internal_time:
        wall = report["t_work"]
        if report["steps"] != row.steps:
            row.error = f"did {report['steps']} steps, expected {row.steps}"
            print(f"  !! {row.work} / {row.tool}: {row.error}", file=sys.stderr)
            return False
    row.times.append(wall)
    row.rss.append(rss)
    return True


def report_row(row):
    print(f"  {row.work:<34} {row.tool:<30} median {row.median:9.4f} s  "
          f"(runs: {', '.join(f'{t:.3f}' for t in row.times)})", flush=True)


def peer(row, reps, workdir, spec, name):
    spec_path = Path(workdir) / f"{name}.json"
    spec_path.write_text(json.dumps(spec))
    return measure(row, reps, lambda i: [PY, PEERS, spec_path], workdir, internal_time=True)


def instance(name, model, start=None):
    return {"name": name, "fmu": fmu(model), "start": dict(start or {})}


def records(name, model):
    return [[name, v] for v in OUTPUTS[model]]


# ---------------------------------------------------------------------------------------------
# The runner's inputs: command lines and scenario files


def runner_simulate(model, interface, stop, step, out=None, start=None, solver=None, tol=None):
    argv = [RUNNER, "simulate", fmu(model), "--interface", interface,
            "--stop-time", repr(stop), "--step", repr(step)]
    if solver:
        argv += ["--solver", solver]
    if tol is not None:
        argv += ["--tolerance", repr(tol)]
    for k, v in (start or {}).items():
        argv += ["--start", f"{k}={v!r}"]
    if out is not None:
        kind = "--rrd" if str(out).endswith(".rrd") else "--csv"
        argv += [kind, out]
    return argv


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    return repr(float(v))


def scenario_toml(instances, connections, stop, step, rrd=None, csv=None):
    """A scenario file for `runner run` (format of runner/src/system/scenario.rs): every instance
    as CoSimulation, Jacobi master (as the fmpy loop and ecos), every output recorded when a
    recording file is given, none otherwise."""
    lines = ["# generated by bench/bench.py", "start_time = 0.0",
             f"stop_time = {toml_value(stop)}", f"step = {toml_value(step)}", 'master = "jacobi"',
             "connections = [" + ", ".join(json.dumps(f"{a} -> {b}") for a, b in connections) + "]",
             ""]
    if rrd is not None or csv is not None:
        lines.append("[output]")
        if rrd is not None:
            lines.append(f"rrd = {json.dumps(str(rrd))}")
        if csv is not None:
            lines.append(f"csv = {json.dumps(str(csv))}")
        lines.append("")
    for inst in instances:
        lines += ["[[instance]]", f"name = {json.dumps(inst['name'])}",
                  f"fmu = {json.dumps(inst['fmu'])}", 'interface = "cs"']
        if inst.get("start"):
            lines.append("start = { " + ", ".join(
                f"{k} = {toml_value(v)}" for k, v in inst["start"].items()) + " }")
        lines.append("")
    return "\n".join(lines)


def runner_run(scenario_path):
    return [RUNNER, "run", scenario_path]


def cascade(n, model="MassSpringDamper"):
    """N mass-spring-damper instances, each driven by the one before it (m<i>.z -> m<i+1>.f);
    m1 feels its default force step f = 1 N."""
    instances = [instance(f"m{i}", model) for i in range(1, n + 1)]
    connections = [(f"m{i}.z", f"m{i + 1}.f") for i in range(1, n)]
    return instances, connections


# ---------------------------------------------------------------------------------------------
# Accuracy (work 2)


def read_runner_csv(path, column):
    """Time and one column of the runner's CSV (header row with variable names)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    names = [h.strip().strip('"') for h in header]
    # Columns may be named "beta" or "plant.beta"; take the first that ends with the name.
    idx = next(i for i, h in enumerate(names) if h == column or h.endswith("." + column))
    tidx = next(i for i, h in enumerate(names) if h in ("time", "t", "sim_time"))
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=(tidx, idx), ndmin=2)
    return data[:, 0], data[:, 1]


def csv_final(path, names):
    """The last row of the runner's CSV, the columns `names` (plain or "instance.variable")."""
    with open(path) as f:
        header = [h.strip().strip('"') for h in f.readline().strip().split(",")]
        last = None
        for line in f:
            if line.strip():
                last = line
    values = dict(zip(header, (float(x) for x in last.split(","))))
    return [values[n] for n in names]


def agreement(rows, work, reference_tool):
    """Notes on each row of `work` how far its final outputs lie from the reference tool's."""
    ref = find(rows, work, reference_tool)
    if ref is None or ref.final is None:
        return
    for r in rows:
        if r.work == work and r is not ref and r.final is not None:
            dev = max(abs(a - b) for a, b in zip(r.final, ref.final))
            r.note = (r.note + "; " if r.note else "") + f"final outputs within {dev:.0e} of {reference_tool}"


def max_error(t, y, t_ref, y_ref):
    """Max |y - y_ref| over the reference grid (y interpolated linearly onto it; both are sampled
    on the same 1e-3 s output grid, so the interpolation only realigns rounding of times)."""
    lo, hi = max(t[0], t_ref[0]), min(t[-1], t_ref[-1])
    mask = (t_ref >= lo) & (t_ref <= hi)
    return float(np.max(np.abs(np.interp(t_ref[mask], t, y) - y_ref[mask])))


# ---------------------------------------------------------------------------------------------
# The works


def work1(cfg, wd, rows):
    stop, h = cfg.stop, cfg.step
    steps = int(round(stop / h))
    for model, start in (("MassSpringDamper", {}), ("CartPendulum", CP_SWING)):
        work = f"W1 CS {model}"
        rrd = Path(wd) / "w1.rrd"
        csv = Path(wd) / "w1.csv"
        rows.append(measure(Row(work, "runner (rrd)", steps), cfg.reps,
                            lambda i: runner_simulate(model, "cs", stop, h, rrd, start), wd))
        rows.append(measure(Row(work, "runner (csv)", steps), cfg.reps,
                            lambda i: runner_simulate(model, "cs", stop, h, csv, start), wd,
                            final_csv=csv, names=OUTPUTS[model]))
        rows.append(measure(Row(work, "runner (rrd), FMU extracted every run", steps), cfg.reps,
                            lambda i: runner_simulate(model, "cs", stop, h, rrd, start)
                            + ["--no-fmu-cache"], wd))
        rows.append(measure(Row(work, "runner (no recording)", steps), cfg.reps,
                            lambda i: runner_simulate(model, "cs", stop, h, None, start), wd))
        limit_args = [f"{k}={v!r}" for k, v in start.items()]
        rows.append(measure(Row(work, "limit: in-process Rust", steps), cfg.reps,
                            lambda i: [LIMIT, "cs", model, repr(stop), repr(h)] + limit_args, wd))
        # The limit feeding the runner's own .rrd recorder with the same samples: what the
        # runner adds over it is the FMU layer (FFI, value references, the wrapper's checks).
        rows.append(measure(Row(work, "limit + the runner's .rrd recorder", steps), cfg.reps,
                            lambda i: [LIMIT, "--rrd", str(Path(wd) / "w1_limit.rrd"), "cs", model,
                                       repr(stop), repr(h)] + limit_args, wd))
        spec = {"instances": [instance("m", model, start)], "connections": [],
                "record": records("m", model), "stop": stop, "step": h}
        rows.append(peer(Row(work, "fmpy simulate_fmu CS", steps), cfg.peer_reps, wd,
                         dict(spec, tool="fmpy_cs"), "w1_fmpy_cs"))
        rows.append(peer(Row(work, "fmpy FMU2Slave loop", steps), cfg.peer_reps, wd,
                         dict(spec, tool="fmpy_loop"), "w1_fmpy_loop"))
        rows.append(peer(Row(work, "ecos (csv)", steps), cfg.peer_reps, wd,
                         dict(spec, tool="ecos", csv=str(Path(wd) / "ecos.csv")), "w1_ecos"))
        agreement(rows, work, "fmpy simulate_fmu CS")


def work2(cfg, wd, rows):
    stop, h = cfg.stop, cfg.step
    steps = int(round(stop / h))
    model = "CartPendulum"
    spec = {"instances": [instance("m", model, CP_SWING)], "connections": [],
            "record": [["m", "beta"]], "stop": stop, "step": h}
    # The reference: fmpy's CVode at rtol 1e-12, checked against our runner at 1e-12.
    ref_npy = Path(wd) / "ref.npy"
    ref = peer(Row("W2 reference", "fmpy CVode rtol 1e-12", steps), 1, wd,
               dict(spec, tool="fmpy_me", rtol=1e-12, save=str(ref_npy)), "w2_ref")
    if ref.error:
        return
    ref_table = np.load(ref_npy)
    t_ref, beta_ref = ref_table[:, 0], ref_table[:, 1]
    ref_csv = Path(wd) / "ref_runner.csv"
    try:
        run_child(runner_simulate(model, "me", stop, h, ref_csv, CP_SWING, "dopri5", 1e-12), wd)
        t, beta = read_runner_csv(ref_csv, "beta")
        ref.accuracy = max_error(t, beta, t_ref, beta_ref)
        ref.note = "accuracy: runner at 1e-12 against it"
    except (ChildFailed, StopIteration, ValueError) as e:
        ref.note = f"runner at 1e-12 failed: {str(e)[:200]}"
    rows.append(ref)
    for rtol in cfg.tolerances:
        work = f"W2 ME CartPendulum rtol {rtol:g}"
        rrd = Path(wd) / "w2.rrd"
        csv = Path(wd) / "w2.csv"
        # Timed with the Rerun recording (our runner's own, as in work 1) and with CSV; the
        # accuracy comes from the CSV (the same solution is in both).
        rr = measure(Row(work, "runner dopri5 (rrd)", steps), cfg.reps,
                     lambda i: runner_simulate(model, "me", stop, h, rrd, CP_SWING, "dopri5", rtol), wd)
        r = measure(Row(work, "runner dopri5 (csv)", steps), cfg.reps,
                    lambda i: runner_simulate(model, "me", stop, h, csv, CP_SWING, "dopri5", rtol), wd)
        if not r.error:
            try:
                t, beta = read_runner_csv(csv, "beta")
                r.accuracy = rr.accuracy = max_error(t, beta, t_ref, beta_ref)
                rr.note = "same solution as the csv row"
            except (StopIteration, ValueError) as e:
                r.note = f"cannot read beta from the runner's CSV: {e}"
        rows.extend([rr, r])
        npy = Path(wd) / "w2_fmpy.npy"
        f = peer(Row(work, "fmpy simulate_fmu ME CVode", steps), cfg.peer_reps, wd,
                 dict(spec, tool="fmpy_me", rtol=rtol, save=str(npy)), "w2_fmpy")
        if not f.error:
            table = np.load(npy)
            f.accuracy = max_error(table[:, 0], table[:, 1], t_ref, beta_ref)
        rows.append(f)


def work3(cfg, wd, rows):
    stop, h = cfg.stop, cfg.step
    steps = int(round(stop / h))
    work = "W3 CS StateFeedback+CartPendulum"
    instances = [instance("controller", "StateFeedback", SF_START),
                 instance("plant", "CartPendulum", CP_UPRIGHT)]
    scen = Path(wd) / "w3.toml"
    scen.write_text(scenario_toml(instances, CP_SF_CONNECTIONS, stop, h, rrd=Path(wd) / "w3.rrd"))
    rows.append(measure(Row(work, "runner (rrd)", steps), cfg.reps, lambda i: runner_run(scen), wd))
    rows.append(measure(Row(work, "limit: in-process Rust", steps), cfg.reps,
                        lambda i: [LIMIT, "cs-feedback", repr(stop), repr(h)] +
                        [f"{inst['name']}.{k}={v!r}" for inst in instances for k, v in inst["start"].items()],
                        wd))
    spec = {"instances": instances, "connections": CP_SF_CONNECTIONS,
            "record": records("plant", "CartPendulum") + records("controller", "StateFeedback"),
            "stop": stop, "step": h}
    rows.append(peer(Row(work, "fmpy FMU2Slave loop (Jacobi)", steps), cfg.peer_reps, wd,
                     dict(spec, tool="fmpy_loop"), "w3_fmpy"))
    rows.append(peer(Row(work, "ecos (csv)", steps), cfg.peer_reps, wd,
                     dict(spec, tool="ecos", csv=str(Path(wd) / "ecos.csv")), "w3_ecos"))
    # The runner's outputs, from one more run (not timed) that writes CSV.
    check = Path(wd) / "w3_check.toml"
    check_csv = Path(wd) / "w3_check.csv"
    check.write_text(scenario_toml(instances, CP_SF_CONNECTIONS, stop, h, csv=check_csv))
    try:
        run_child(runner_run(check), wd)
        names = [f"{i}.{v}" for i, v in spec["record"]]
        rows[-4].final = csv_final(check_csv, names)
    except (ChildFailed, KeyError, OSError) as e:
        rows[-4].note = f"no CSV to check the outputs: {str(e)[:120]}"
    agreement(rows, work, "fmpy FMU2Slave loop (Jacobi)")


def work4(cfg, wd, rows):
    """Time per step against N. Start-up (unzip, dlopen, instantiate: per instance) grows with N
    too, so each N runs twice, for one step and for `steps` steps; the time per step is the
    difference over the steps between (median of each). The number of steps shrinks with N
    (cfg.cascade maps N to a stop time) to keep the run within the budget."""
    h = cfg.step
    for n, stop in cfg.cascade:
        steps = int(round(stop / h))
        instances, connections = cascade(n)
        reps = cfg.reps if n <= 10 else (cfg.peer_reps if n <= 100 else 1)
        one = Path(wd) / f"w4_{n}_one.toml"
        one.write_text(scenario_toml(instances, connections, h, h))
        s = measure(Row(f"W4 cascade N={n}", "runner start-up (1 step)", 1), reps,
                    lambda i: runner_run(one), wd)
        scen = Path(wd) / f"w4_{n}.toml"
        scen.write_text(scenario_toml(instances, connections, stop, h))
        r = measure(Row(f"W4 cascade N={n}", f"runner {steps} steps, no recording", steps), reps,
                    lambda i: runner_run(scen), wd)
        r.extra["n"] = n
        if r.times and s.times:
            per_step = (r.median - s.median) / (steps - 1)
            r.extra["per_step"] = per_step
            r.note = f"{per_step * 1e6:,.1f} us per step, {per_step / n * 1e6:.2f} us per instance-step"
            s.note = f"{s.median / n * 1e3:.1f} ms per instance"
        rows.extend([s, r])
        if n <= cfg.ecos_cascade_max:
            spec = {"instances": instances, "connections": connections, "record": [],
                    "stop": stop, "step": h, "tool": "ecos"}
            e = peer(Row(f"W4 cascade N={n}", f"ecos {steps} steps, no recording", steps),
                     cfg.peer_reps, wd, spec, f"w4_ecos_{n}")
            rows.append(e)
    # Peak memory against simulation length, recording on.
    for stop in cfg.memory_stops:
        steps = int(round(stop / h))
        instances, connections = cascade(1)
        scen = Path(wd) / "w4_mem.toml"
        rrd = Path(wd) / "w4_mem.rrd"
        scen.write_text(scenario_toml(instances, connections, stop, h, rrd=rrd))
        r = measure(Row(f"W4 memory {steps:.0e} steps", "runner (rrd)", steps), 1,
                    lambda i: runner_run(scen), wd)
        if rrd.exists():
            r.extra["rrd_mib"] = rrd.stat().st_size / 2**20
            r.note = f"rrd file {r.extra['rrd_mib']:.0f} MiB"
            rrd.unlink()
        rows.append(r)


def work5(cfg, wd, rows):
    stop, h = cfg.stop, cfg.step
    steps = int(round(stop / h))
    model = "MassSpringDamper"
    work = f"W5 recording, CS {model}"
    rrd = Path(wd) / "w5.rrd"
    rows.append(measure(Row(work, "runner recording off", steps), cfg.reps,
                        lambda i: runner_simulate(model, "cs", stop, h), wd))
    rows.append(measure(Row(work, "runner rrd on", steps), cfg.reps,
                        lambda i: runner_simulate(model, "cs", stop, h, rrd), wd))
    work = "W5 recording, CS StateFeedback+CartPendulum"
    instances = [instance("controller", "StateFeedback", SF_START),
                 instance("plant", "CartPendulum", CP_UPRIGHT)]
    off, on = Path(wd) / "w5_off.toml", Path(wd) / "w5_on.toml"
    off.write_text(scenario_toml(instances, CP_SF_CONNECTIONS, stop, h))
    on.write_text(scenario_toml(instances, CP_SF_CONNECTIONS, stop, h, rrd=rrd))
    rows.append(measure(Row(work, "runner recording off", steps), cfg.reps,
                        lambda i: runner_run(off), wd))
    rows.append(measure(Row(work, "runner rrd on", steps), cfg.reps,
                        lambda i: runner_run(on), wd))


def work_linear(cfg, wd, rows):
    """Control design on a 100-state system: the cascade of 50 mass-spring-dampers (m<i>.z ->
    m<i+1>.f, every output recorded: 150 outputs) linearised with the connections closed, its
    one input the force on m1. Rows: `runner linearize` by directional derivatives and by
    finite differences, `runner lqr` on the scenario (linearise + Riccati) and on the saved
    linear model (the Riccati equation alone, 200x200 Hamiltonian); the differences say what
    dominates."""
    n = cfg.linear_masses
    instances, connections = cascade(n)
    scen = Path(wd) / f"wl_{n}.toml"
    scen.write_text(scenario_toml(instances, connections, 1.0, 1e-3)
                    + '\n[[input]]\nto = "m1.f"\nkind = "constant"\nvalue = 0.0\n')
    saved = Path(wd) / f"wl_{n}.json"
    q = ",".join(["1.0"] * (2 * n))
    work = f"WL control design, {2 * n} states"
    run_child([RUNNER, "linearize", scen], wd)  # extracts the FMU into the cache: not timed
    dd = measure(Row(work, "runner linearize (directional derivatives)", 1), cfg.reps,
                 lambda i: [RUNNER, "linearize", scen, "--json", saved], wd)
    fd = measure(Row(work, "runner linearize --finite-differences", 1), cfg.reps,
                 lambda i: [RUNNER, "linearize", scen, "--finite-differences"], wd)
    both = measure(Row(work, "runner lqr on the scenario", 1), cfg.reps,
                   lambda i: [RUNNER, "lqr", scen, "--q", q, "--r", "1"], wd)
    care = measure(Row(work, "runner lqr on the saved model (Riccati only)", 1), cfg.reps,
                   lambda i: [RUNNER, "lqr", saved, "--q", q, "--r", "1"], wd)
    rows.extend([dd, fd, both, care])
    if dd.times and care.times:
        # Both are whole processes (start-up, report); what differs is the work named.
        both.note = (f"Riccati alone {care.median:.3f} s, linearisation alone {dd.median:.3f} s: "
                     f"{'the Riccati equation' if care.median > dd.median else 'the linearisation'}"
                     f" dominates")
    if dd.times and fd.times:
        fd.note = f"{fd.median / dd.median:.2f}x the directional derivatives"


def work_rt(cfg, wd, rows):
    """Real-time pacing (issue 12): the drift of `--real-time 1` against the wall clock over a
    long run (the runner's own report: each sample's lag behind t0_wall + (t - t0), the largest
    and the last), cross-checked by the process wall time against an unpaced run of the same
    work; and the overhead of `--real-time` with a factor it cannot reach (must be ~0)."""
    import re
    model, h = "MassSpringDamper", cfg.step
    stop = cfg.rt_stop
    steps = int(round(stop / h))
    work = f"RT pacing x1, CS {model} {stop:g} s"
    free = measure(Row(work, "runner unpaced", steps), 1,
                   lambda i: runner_simulate(model, "cs", stop, h), wd)
    rows.append(free)
    row = Row(work, "runner --real-time 1", steps)
    try:
        wall, rss, _ = run_child(runner_simulate(model, "cs", stop, h) + ["--real-time", "1"], wd,
                                 timeout=stop * 2 + 60)
        said = (Path(wd) / "child.err").read_text(errors="replace")
        found = re.search(r"real time: x(\S+) achieved of x\S+ asked \(largest lag (\S+) ms, "
                          r"(\S+) ms at the end\)", said)
        if not found:
            raise ChildFailed(f"no pacing report in its output: {said[-500:]}")
        achieved, max_lag_ms, end_lag_ms = map(float, found.groups())
        max_lag, end_lag = max_lag_ms * 1e-3, end_lag_ms * 1e-3
        row.times.append(wall)
        row.rss.append(rss)
        row.extra.update(achieved=achieved, max_lag=max_lag, end_lag=end_lag)
        row.extra["excess"] = wall - stop
        row.note = (f"achieved x{achieved:.4f}; lag of a sample behind its instant: max "
                    f"{max_lag * 1e3:.2f} ms, at the end {end_lag * 1e3:.2f} ms; process wall - "
                    f"{stop:g} s = {(wall - stop) * 1e3:.0f} ms (start-up, shutdown)")
        print(f"  {work:<34} {row.tool:<30} {row.note}", flush=True)
    except ChildFailed as e:
        row.error = str(e)
        print(f"  !! {work} / {row.tool}: {e}", file=sys.stderr)
    rows.append(row)

    stop = cfg.stop
    steps = int(round(stop / h))
    work = f"RT overhead, CS {model} {stop:g} s"
    rows.append(measure(Row(work, "runner", steps), cfg.reps,
                        lambda i: runner_simulate(model, "cs", stop, h), wd))
    rows.append(measure(Row(work, "runner --real-time 1e9 (unreachable)", steps), cfg.reps,
                        lambda i: runner_simulate(model, "cs", stop, h) + ["--real-time", "1e9"],
                        wd))
def work7(cfg, wd, rows):
    """The adaptive CoSimulation master on two masses joined by a stiff spring, split across two
    SpringMass FMUs (tests/cfmu, built here with cc): its error against the closed form, and the
    fixed step (Gauss-Seidel) with 5x as many communication steps (rejected ones counted), which
    must be no more accurate for the 5x target to be met. A check run, not a timing."""
    sys.path.insert(0, str(ROOT / "tests" / "cfmu"))
    from build import build_fmu
    from two_mass import STOP, max_error, scenario, steps_of
    fmu_file = build_fmu("SpringMass", wd)
    work = "W7 adaptive CS, stiff two-mass"
    results = {}
    for tool, master, step, tol in (("runner adaptive (rtol 1e-3)", "adaptive", 1e-4, 1e-3),
                                    ("runner gauss-seidel, 5x the steps", "gauss-seidel", None, None)):
        if step is None:
            step = STOP / (5 * results["adaptive"][0])
        out = Path(wd) / f"w7_{master}.csv"
        path = Path(wd) / f"w7_{master}.toml"
        path.write_text(scenario(fmu_file, out, master, step, tolerance=tol, max_step=0.5))
        proc = subprocess.run([RUNNER, "-v", "run", path], capture_output=True, text=True)
        row = Row(work, tool, 0)
        if proc.returncode != 0:
            row.error = proc.stderr.strip().splitlines()[-1]
            rows.append(row)
            return
        n, rejected = steps_of(proc.stderr)
        err = max_error(out)
        results[master] = (n + rejected, err)
        row.steps = n + rejected
        row.note = f"{n} steps + {rejected} rejected, largest z error {err:.2e} m"
        row.extra = {"steps": n + rejected, "error": err}
        rows.append(measure(row, 1, lambda i: [RUNNER, "run", path], wd))


# ---------------------------------------------------------------------------------------------
# Table and targets


MACHINE_TWO_AT_ONCE = "two runs of --jobs 1 at once (the machine)"


def work_isolation(cfg, wd, rows):
    """Issue 11: work 1 with every instance in a host process of its own (`--isolate`: one
    shared-memory round trip per step) against in process, and the W4 cascade at N = 100 with
    the Jacobi master on 1 and 2 threads (`--jobs`)."""
    stop, h = cfg.stop, cfg.step
    steps = int(round(stop / h))
    model = "MassSpringDamper"
    work = f"W1 isolated CS {model}"
    rrd = Path(wd) / "w1_iso.rrd"
    rows += measure_side_by_side([
        (Row(work, "runner in process (rrd)", steps),
         lambda i: runner_simulate(model, "cs", stop, h, rrd)),
        (Row(work, "runner --isolate (rrd)", steps),
         lambda i: runner_simulate(model, "cs", stop, h, rrd) + ["--isolate"])], cfg.reps, wd)
    n, stop_n = 100, cfg.cascade_jobs_stop
    steps_n = int(round(stop_n / h))
    instances, connections = cascade(n)
    scen = Path(wd) / f"w4_jacobi_{n}.toml"
    scen.write_text(scenario_toml(instances, connections, stop_n, h))
    work = f"W4 cascade N={n} Jacobi"
    # The machine's own ceiling at the time: the serial run twice at once, one per core, so
    # that the ratio --jobs 1 / --jobs 2 is read against 2 x t(--jobs 1) / t(two at once) (on
    # these VMs --jobs 2 has spells of running slower where two serial runs do not:
    # BENCHMARKS.md, 2026-12-23).
    both = ('"$0" run "$1" --jobs 1 & a=$!; "$0" run "$1" --jobs 1 & b=$!; '
            'wait $a && wait $b')
    rows += measure_side_by_side([
        (Row(work, f"runner --jobs {jobs}", steps_n),
         lambda i, jobs=jobs: runner_run(scen) + ["--jobs", str(jobs)]) for jobs in (1, 2)] + [
        (Row(work, MACHINE_TWO_AT_ONCE, 2 * steps_n),
         lambda i: ["sh", "-c", both, RUNNER, scen])], cfg.reps, wd)


def work6(cfg, wd, rows):
    """W6 sweep: samples of scenarios/cart_pendulum.toml (15 s each) over a grid of the four
    StateFeedback gains (bench/sweep.py runs each tool in its own process and times the sweep
    alone). Ours: fmi_runner.sweep with 1 and 2 worker threads (the scenario as written, ME; and
    both instances CS as the fmpy way steps them), fmi_runner.dask.sweep on a LocalCluster of 2
    worker processes; one sample run alone; the fmpy way of FMPy's parameter-variation example
    (one instance of each FMU per process, reset between samples) in a loop and over 2 processes
    with dask.bag."""
    n = cfg.sweep_samples
    per_sample = 1500  # 15 s at the scenario's step of 0.01 s
    work = f"W6 sweep, {n} cart-pendulum samples"
    tools = [("fmi_runner.sweep, 1 worker", "ours", 1), ("fmi_runner.sweep, 2 workers", "ours", 2),
             ("fmi_runner.sweep CS, 1 worker", "ours_cs", 1),
             ("fmi_runner.sweep CS, 2 workers", "ours_cs", 2),
             ("fmi_runner.dask.sweep, 2-worker LocalCluster", "ours_dask", 2),
             ("fmi_runner.run of one sample alone, stepping only", "alone", 1),
             ("fmpy loop, instances reused", "fmpy_loop", 1),
             ("fmpy loop, 2 processes (dask.bag)", "fmpy_loop", 2)]
    ours, fmpy = [], []  # ours measured in turn (their ratios to each other are targets)
    for label, tool, workers in tools:
        steps = per_sample if tool == "alone" else n * per_sample
        spec = {"tool": tool, "workers": workers, "samples": n, "fmus": str(FMUS), "reps": 10}
        spec_path = Path(wd) / f"w6_{tool}_{workers}.json"
        spec_path.write_text(json.dumps(spec))
        argv = (lambda i, spec_path=spec_path: [PY, ROOT / "bench" / "sweep.py", spec_path])
        (fmpy if tool == "fmpy_loop" else ours).append((Row(work, label, steps), argv))
    rows += measure_side_by_side(ours, cfg.reps, wd, internal_time=True)
    for row, argv in fmpy:
        rows.append(measure(row, cfg.peer_reps, argv, wd, internal_time=True))


def sweep_targets(rows):
    """W6's targets, as ratios of one run (see the issue: per core, per sample, scaling, Dask)."""
    work = next((r.work for r in rows if r.work.startswith("W6 sweep")), None)
    if work is None:
        return []
    t = {r.tool: r.median for r in rows if r.work == work and r.times}
    n = int(work.split()[2])
    out = []

    def add(text, a, b, ok):
        if a in t and b in t:
            v = t[a] / t[b]
            out.append((text, f"{v:.2f}x", "met" if ok(v) else "NOT met"))
        else:
            out.append((text, "not measured", "n/a"))
    add("W6: >= 40x the fmpy way per core (1 worker CS vs fmpy's loop)",
        "fmpy loop, instances reused", "fmi_runner.sweep CS, 1 worker", lambda v: v >= 40)
    add("W6: >= 40x the fmpy way per core (2 workers CS vs fmpy's 2-process dask.bag)",
        "fmpy loop, 2 processes (dask.bag)", "fmi_runner.sweep CS, 2 workers", lambda v: v >= 40)
    add("W6: >= 1.8x from 1 to 2 workers (ME)", "fmi_runner.sweep, 1 worker",
        "fmi_runner.sweep, 2 workers", lambda v: v >= 1.8)
    add("W6: >= 1.8x from 1 to 2 workers (CS)", "fmi_runner.sweep CS, 1 worker",
        "fmi_runner.sweep CS, 2 workers", lambda v: v >= 1.8)
    add("W6: Dask within 1.2x of the local sweep (2 workers)",
        "fmi_runner.dask.sweep, 2-worker LocalCluster", "fmi_runner.sweep, 2 workers",
        lambda v: v <= 1.2)
    alone = "fmi_runner.run of one sample alone, stepping only"
    if "fmi_runner.sweep, 1 worker" in t and alone in t:
        v = t["fmi_runner.sweep, 1 worker"] / n / t[alone]
        out.append(("W6: a sample costs <= 1.3x the stepping of the same run alone", f"{v:.2f}x",
                    "met" if v <= 1.3 else "NOT met"))
    return out


def baseline(rows, work):
    """The runner row each work's ratios are taken against."""
    for r in rows:
        if r.work == work and r.tool.startswith("runner") and r.times and "start-up" not in r.tool:
            return r
    return None


def fmt_time(s):
    return "n/a" if not math.isfinite(s) else (f"{s:.3f}" if s >= 0.01 else f"{s:.4f}")


def table(rows):
    head = ["work", "tool", "median wall [s]", "steps/s", "ratio tool/runner", "max |beta err| [rad]",
            "peak RSS [MiB]", "runs", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        base = baseline(rows, r.work)
        if r.error:
            cells = [r.work, r.tool, "failed", "", "", "", "", "0", r.error.splitlines()[0][:120]]
        else:
            ratio = r.median / base.median if base else float("nan")
            startup = "start-up" in r.tool
            if startup:
                ratio = float("nan")
            cells = [r.work, r.tool, fmt_time(r.median), "" if startup else f"{r.steps / r.median:,.0f}",
                     f"{ratio:.2f}" if math.isfinite(ratio) else "",
                     f"{r.accuracy:.2e}" if r.accuracy is not None else "",
                     f"{max(r.rss):.0f}", str(len(r.times)), r.note]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def find(rows, work, tool):
    for r in rows:
        if r.work == work and r.tool == tool and r.times:
            return r
    return None


def targets(rows, cfg):
    """Each target of the issue: (statement, measured, met)."""
    out = []

    def ratio(work, a, b):
        ra, rb = find(rows, work, a), find(rows, work, b)
        return (ra.median / rb.median) if ra and rb else None

    def add(text, value, ok, fmt="{:.2f}x"):
        out.append((text, "not measured" if value is None else fmt.format(value),
                    "n/a" if value is None else ("met" if ok(value) else "NOT met")))

    for model in ("MassSpringDamper", "CartPendulum"):
        w = f"W1 CS {model}"
        for tool in ("fmpy simulate_fmu CS", "fmpy FMU2Slave loop"):
            add(f"{w}: runner >= 50x faster than {tool}", ratio(w, tool, "runner (rrd)"), lambda v: v >= 50)
        add(f"{w}: runner >= 2x faster than ecos", ratio(w, "ecos (csv)", "runner (rrd)"), lambda v: v >= 2)
        add(f"{w}: runner (rrd) within 1.3x of the in-process limit recording the same .rrd",
            ratio(w, "runner (rrd)", "limit + the runner's .rrd recorder"), lambda v: v <= 1.3)
        add(f"{w}: runner (rrd) within 1.3x of the in-process limit keeping its outputs in memory",
            ratio(w, "runner (rrd)", "limit: in-process Rust"), lambda v: v <= 1.3)
        add(f"{w}: runner without recording within 1.3x of the in-process limit",
            ratio(w, "runner (no recording)", "limit: in-process Rust"), lambda v: v <= 1.3)
    w = "W3 CS StateFeedback+CartPendulum"
    add(f"{w}: runner >= 50x faster than fmpy", ratio(w, "fmpy FMU2Slave loop (Jacobi)", "runner (rrd)"),
        lambda v: v >= 50)
    add(f"{w}: runner >= 2x faster than ecos", ratio(w, "ecos (csv)", "runner (rrd)"), lambda v: v >= 2)
    for rtol in cfg.tolerances:
        w = f"W2 ME CartPendulum rtol {rtol:g}"
        ru, fm = find(rows, w, "runner dopri5 (rrd)"), find(rows, w, "fmpy simulate_fmu ME CVode")
        v = fm.median / ru.median if ru and fm else None
        acc_ok = bool(ru and fm and ru.accuracy is not None and fm.accuracy is not None
                      and ru.accuracy <= fm.accuracy)
        acc = (f" (runner error {ru.accuracy:.1e} vs CVode {fm.accuracy:.1e} rad)"
               if ru and fm and ru.accuracy is not None and fm.accuracy is not None else "")
        add(f"{w}: runner >= 10x faster than fmpy CVode at equal or better accuracy{acc}", v,
            lambda v: v >= 10 and acc_ok)
    # Linearity of the cascade: the time per step per instance (start-up subtracted) should not
    # grow with N; the reference is the smallest N >= 10 (N = 1 is mostly fixed cost).
    cas = sorted((r.extra["n"], r.extra["per_step"] / r.extra["n"]) for r in rows
                 if r.work.startswith("W4 cascade") and "per_step" in r.extra)
    ref = [c for c in cas if c[0] >= 10] or cas
    if len(ref) >= 2:
        n0, per0 = ref[0]
        growth = max(per / per0 for _, per in ref)
        add("W4: time per step linear in N (per instance-step: "
            + ", ".join(f"N={n}: {per * 1e6:.2f} us" for n, per in cas)
            + f"; largest growth over N={n0})", growth, lambda v: v <= 1.5,
            fmt="{:.2f}x per instance-step")
    failed = [r for r in rows if r.work.startswith("W4 cascade") and r.tool.startswith("runner") and r.error]
    for r in failed:
        out.append((f"{r.work}: {r.tool}", r.error.splitlines()[0][:100], "NOT met"))
    mem = [r for r in rows if r.work.startswith("W4 memory") and r.times]
    if len(mem) == 2:
        add(f"W4: peak memory flat in length ({mem[0].steps:.0e} -> {mem[1].steps:.0e} steps: "
            f"{max(mem[0].rss):.0f} -> {max(mem[1].rss):.0f} MiB)", max(mem[1].rss) / max(mem[0].rss),
            lambda v: v <= 1.5)
    ad, fx = (find(rows, "W7 adaptive CS, stiff two-mass", t) for t in
              ("runner adaptive (rtol 1e-3)", "runner gauss-seidel, 5x the steps"))
    if ad and fx:
        add(f"W7: adaptive as accurate with >= 5x fewer communication steps (adaptive "
            f"{ad.extra['error']:.1e} m in {ad.extra['steps']} steps, fixed "
            f"{fx.extra['error']:.1e} m in {fx.extra['steps']})",
            fx.extra["error"] / ad.extra["error"], lambda v: v >= 1.0,
            fmt="fixed error {:.2f}x the adaptive's at 5x the steps")
    w = "W1 isolated CS MassSpringDamper"
    add(f"{w}: --isolate within 2x of in process",
        ratio(w, "runner --isolate (rrd)", "runner in process (rrd)"), lambda v: v <= 2)
    w = "W4 cascade N=100 Jacobi"
    add(f"{w}: 2 threads >= 1.7x faster than 1", ratio(w, "runner --jobs 1", "runner --jobs 2"),
        lambda v: v >= 1.7)
    two = ratio(w, "runner --jobs 1", MACHINE_TWO_AT_ONCE)
    out.append((f"{w}: the machine's ceiling, 2 x t(--jobs 1) / t(two --jobs 1 at once)",
                "not measured" if two is None else f"{2 * two:.2f}x", "(for reading the line above)"))
    for w in ("W5 recording, CS MassSpringDamper", "W5 recording, CS StateFeedback+CartPendulum"):
        add(f"{w}: rrd on costs <= 1.3x off", ratio(w, "runner rrd on", "runner recording off"),
            lambda v: v <= 1.3)
    paced = [r for r in rows if r.work.startswith("RT pacing") and "max_lag" in r.extra]
    for r in paced:
        # Drift is lag that accumulates: the last sample's. A single late sample (the machine
        # busy elsewhere) shows in the largest lag, which the note gives.
        add(f"{r.work}: no drift (lag of the last sample behind its instant <= 20 ms; largest "
            f"{r.extra['max_lag'] * 1e3:.2f} ms)", r.extra["end_lag"] * 1e3, lambda v: v <= 20,
            fmt="{:.2f} ms")
    over = [r.work for r in rows if r.work.startswith("RT overhead")]
    if over:
        add(f"{over[0]}: --real-time at an unreachable factor costs ~0 (<= 1.05x)",
            ratio(over[0], "runner --real-time 1e9 (unreachable)", "runner"), lambda v: v <= 1.05)
    return out


def check_fmus_are_this_build():
    """Each FMU's shared library must be the one this profile built (target/<profile>/libfmu.so):
    a debug FMU or a stale one would make every figure meaningless."""
    import hashlib
    import zipfile
    lib = BIN / "libfmu.so"
    want = hashlib.sha256(lib.read_bytes()).hexdigest() if lib.is_file() else None
    for model in OUTPUTS:
        with zipfile.ZipFile(fmu(model)) as z:
            got = hashlib.sha256(z.read(f"binaries/linux64/{model}.so")).hexdigest()
        if got != want:
            sys.exit(f"{fmu(model)}: its binaries/linux64/{model}.so is not {lib} (a debug or stale "
                     f"FMU): run bench/run, which packages the {PROFILE} FMUs")


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = "unknown"
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                mem = f"{int(line.split()[1]) / 2**20:.1f} GiB"
                break
    except OSError:
        pass
    return (f"{os.cpu_count()} cores ({cpu}), {mem} memory, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, load average at start {os.getloadavg()[0]:.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke run: 1e4 steps, one repetition")
    ap.add_argument("--reps", type=int, help="repetitions of our runner and the limit (default 5)")
    ap.add_argument("--peer-reps", type=int, help="repetitions of fmpy and ecos (default 3)")
    ap.add_argument("--only", help="comma-separated works to run, e.g. W1,W3 (ISO: isolation "
                    "and parallel Jacobi)")
    ap.add_argument("--keep", help="keep the scenario files and outputs in this folder")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results.md"), help="markdown table written here")
    cfg = ap.parse_args()
    cfg.step = 1e-3
    if cfg.quick:
        cfg.stop = 10.0
        cfg.reps, cfg.peer_reps = cfg.reps or 1, cfg.peer_reps or 1
        cfg.cascade, cfg.memory_stops = [(1, 10.0), (10, 10.0), (100, 1.0)], [10.0, 100.0]
        cfg.ecos_cascade_max = 10
        cfg.cascade_jobs_stop = 1.0
        cfg.rt_stop = 5.0
        cfg.linear_masses = 10
    else:
        cfg.stop = 100.0
        cfg.reps, cfg.peer_reps = cfg.reps or 5, cfg.peer_reps or 3
        cfg.cascade = [(1, 100.0), (10, 100.0), (100, 10.0), (1000, 1.0)]
        cfg.memory_stops = [100.0, 10000.0]
        cfg.ecos_cascade_max = 10
        cfg.cascade_jobs_stop = 10.0
        cfg.rt_stop = 60.0
        cfg.linear_masses = 50
    cfg.tolerances = [1e-6, 1e-8]
    cfg.sweep_samples = 50 if cfg.quick else 1000
    only = set(cfg.only.split(",")) if cfg.only else {"W1", "W2", "W3", "W4", "W5", "W6", "W7",
                                                      "WL", "RT", "ISO"}

    for path in (RUNNER, LIMIT):
        if not path.is_file():
            sys.exit(f"{path} is missing: run bench/run (it builds the release binaries)")
    for model in OUTPUTS:
        if not Path(fmu(model)).is_file():
            sys.exit(f"{fmu(model)} is missing: run bench/run (it packages the release FMUs)")
    check_fmus_are_this_build()

    started = time.time()
    info = machine()
    print(f"machine: {info}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="fmi-bench-") as tmp:
        wd = cfg.keep or tmp
        Path(wd).mkdir(parents=True, exist_ok=True)
        # The runner's cache of extracted FMUs, private to this run: the first repetition of a
        # work extracts, the others (and the median) find the FMU extracted, as a user's second
        # run does. W1 also times the runner with --no-fmu-cache.
        os.environ["RUNNER_FMU_CACHE"] = str(Path(wd) / "fmu-cache")
        for name, fn in (("W1", work1), ("W2", work2), ("W3", work3), ("W4", work4), ("W5", work5),
                         ("W6", work6), ("W7", work7), ("WL", work_linear), ("RT", work_rt),
                         ("ISO", work_isolation)):
            if name in only:
                print(f"== {name}", flush=True)
                fn(cfg, wd, rows)
    elapsed = time.time() - started

    md = table(rows)
    tg = targets(rows, cfg) + sweep_targets(rows)
    tg_md = "\n".join(["| target | measured | verdict |", "|---|---|---|"] +
                      [f"| {t} | {v} | {ok} |" for t, v, ok in tg])
    command = "bench/run" + (" " + " ".join(sys.argv[1:]) if sys.argv[1:] else "")
    report = (f"# Benchmark results\n\nCommand: `{command}`  \n"
              f"Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(started))}, "
              f"whole run {elapsed / 60:.1f} min  \nMachine: {info}\n\n"
              f"Ratios are tool time / runner time of the same work (above 1: our runner is faster); "
              f"fmpy and ecos times exclude interpreter start-up and imports, our runner's and the "
              f"limit's are whole-process wall times.\n\n{md}\n\n## Targets\n\n{tg_md}\n")
    print()
    print(md)
    print()
    print(tg_md)
    Path(cfg.out).write_text(report)
    print(f"\nwritten to {cfg.out} ({elapsed / 60:.1f} min)")


if __name__ == "__main__":
    main()
