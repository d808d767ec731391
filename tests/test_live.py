"""Watching a run live: real-time pacing, streaming to a Rerun viewer, runs compared.

The live viewer is played by the real `rerun` binary of rerun-sdk 0.36.3 (the recorder's
version) started as `rerun --save FILE --port N`: it listens where a viewer does and appends
every message it receives to FILE, which rerun-sdk reads back. Pacing is measured by the
achieved factor the runner reports, against the target loosely (the precise figures are the
bench's).
"""
import os
import pathlib
import re
import signal
import socket
import stat
import subprocess
import sys
import time

import numpy as np
import pytest
from rerun.experimental import RrdReader

from rrd_reader import columns, scalar_series

# The listener's files have no footer (it never finishes them): rerun-sdk reads them all the same.
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")

SIGNALS = ["/plant/z", "/plant/z_dot", "/plant/beta", "/plant/beta_dot", "/plant/E",
           "/controller/f"]


def rerun_binary():
    """The viewer binary itself (the `rerun` on PATH is a Python wrapper that forks it)."""
    import rerun_cli
    return pathlib.Path(rerun_cli.__file__).parent / "rerun"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(port):
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


class Listener:
    """`rerun --save FILE --port N`: a viewer's gRPC endpoint that keeps what it gets."""

    def __init__(self, path):
        self.path = path
        self.port = free_port()
        env = dict(os.environ, RERUN_ANALYTICS="0", RUST_LOG="error")
        self.proc = subprocess.Popen(
            [str(rerun_binary()), "--save", str(path), "--port", str(self.port)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        deadline = time.monotonic() + 30
        while not listening(self.port):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                pytest.fail("the rerun listener did not start")
            time.sleep(0.05)

    @property
    def address(self):
        return f"127.0.0.1:{self.port}"

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def listener(tmp_path):
    ear = Listener(tmp_path / "received.rrd")
    yield ear
    ear.stop()


def scenario(root):
    return root / "scenarios" / "cart_pendulum.toml"


def achieved_factor(stderr):
    found = re.search(r"real time: x(\S+) achieved of x(\S+) asked \(largest lag \S+ ms, "
                      r"\S+ ms at the end\)", stderr)
    assert found, stderr
    return float(found.group(1)), float(found.group(2))


def series(path, entity):
    t, v = scalar_series(path, entity)
    return t, v


def wait_for_rows(path, entity, rows, timeout=20.0):
    """The listener writes as messages arrive: wait until `entity` has `rows` samples."""
    deadline = time.monotonic() + timeout
    got = 0
    while time.monotonic() < deadline:
        if path.is_file() and path.stat().st_size > 0:
            try:
                got = len(scalar_series(path, entity)[0])
            except Exception:  # a message half written: read again
                got = 0
            if got >= rows:
                return got
        time.sleep(0.2)
    return got


def test_pacing_at_factor_10_takes_a_tenth_of_the_time(run_runner, fmu_path, tmp_path):
    fmu = fmu_path("MassSpringDamper")
    started = time.monotonic()
    proc = run_runner("simulate", fmu, "--stop-time", 2, "--step", 1e-3, "--real-time", 10,
                      "--csv", tmp_path / "paced.csv")
    wall = time.monotonic() - started
    assert proc.returncode == 0, proc.stderr
    achieved, asked = achieved_factor(proc.stderr)
    assert asked == 10
    # Never faster than asked (the instants are absolute), and not far slower on a loaded
    # 2-core machine.
    assert 6.0 < achieved <= 10.0 * 1.001, proc.stderr
    assert wall >= 0.2 * 0.999, wall
    assert "cannot keep up" not in proc.stderr
    rows = (tmp_path / "paced.csv").read_text().splitlines()
    assert len(rows) == 1 + 2001

    # Without the option: no pacing, nothing said about it.
    proc = run_runner("simulate", fmu, "--stop-time", 2, "--step", 1e-3,
                      "--csv", tmp_path / "free.csv")
    assert proc.returncode == 0, proc.stderr
    assert "real time" not in proc.stderr
    assert (tmp_path / "free.csv").read_text() == (tmp_path / "paced.csv").read_text()


def test_a_scenario_asks_for_real_time_and_the_command_line_overrides_it(
        run_runner, fmu_path, tmp_path):
    path = tmp_path / "paced.toml"
    path.write_text(f'stop_time = 1.0\nstep = 0.01\nreal_time = 4\n'
                    f'[[instance]]\nname = "msd"\nfmu = "{fmu_path("MassSpringDamper")}"\n'
                    f'[output]\ncsv = "out.csv"\n')
    proc = run_runner("run", path)
    assert proc.returncode == 0, proc.stderr
    achieved, asked = achieved_factor(proc.stderr)
    assert asked == 4 and 2.5 < achieved <= 4.004, proc.stderr
    proc = run_runner("run", path, "--real-time", 20)
    assert achieved_factor(proc.stderr)[1] == 20
    path.write_text(path.read_text().replace("real_time = 4", "real_time = -1"))
    proc = run_runner("run", path)
    assert proc.returncode != 0 and "real_time must be a positive factor" in proc.stderr


def test_a_run_that_cannot_keep_up_says_so_once(run_runner, fmu_path, tmp_path):
    proc = run_runner("simulate", fmu_path("MassSpringDamper"), "--stop-time", 100, "--step",
                      1e-3, "--real-time", 1e7, "--csv", tmp_path / "fast.csv")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("cannot keep up") == 1, proc.stderr
    assert re.search(r"at t = \S+ s it is \S+ s behind the wall clock \(achieved x\S+ so far\)",
                     proc.stderr), proc.stderr
    achieved, _ = achieved_factor(proc.stderr)
    assert achieved < 1e7


def test_streaming_to_a_viewer_delivers_every_sample_of_the_file(
        run_runner, root, tmp_path, listener):
    rrd = tmp_path / "run.rrd"
    proc = run_runner("run", scenario(root), "--output", rrd, "--csv", tmp_path / "run.csv",
                      "--connect", listener.address, "--real-time", 20)
    assert proc.returncode == 0, proc.stderr
    # (A loaded machine may not keep up with x20: that warning is not the viewer's.)
    assert "Rerun viewer" not in proc.stderr, proc.stderr
    rows = len(series(rrd, "/plant/z")[0])
    assert rows == len((tmp_path / "run.csv").read_text().splitlines()) - 1
    assert wait_for_rows(listener.path, "/controller/f", rows) == rows
    listener.stop()
    for entity in SIGNALS:
        t_file, v_file = series(rrd, entity)
        t_live, v_live = series(listener.path, entity)
        np.testing.assert_array_equal(t_live, t_file, err_msg=entity)
        np.testing.assert_array_equal(v_live, v_file, err_msg=entity)
    # The layout went to the viewer too.
    assert RrdReader(listener.path).blueprints(), "no blueprint was streamed"


def test_an_absent_viewer_is_a_warning_and_the_file_is_complete(run_runner, root, tmp_path):
    rrd = tmp_path / "run.rrd"
    port = free_port()  # nobody listens there
    started = time.monotonic()
    proc = run_runner("run", scenario(root), "--output", rrd, "--csv", tmp_path / "run.csv",
                      "--connect", f"127.0.0.1:{port}")
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - started < 60
    assert f"no Rerun viewer listens at rerun+http://127.0.0.1:{port}/proxy" in proc.stderr
    t, _ = series(rrd, "/plant/z")
    assert len(t) == len((tmp_path / "run.csv").read_text().splitlines()) - 1
    assert t[-1] == pytest.approx(15.0)
    # A bad address is the user's error, not an absent viewer.
    proc = run_runner("run", scenario(root), "--output", rrd, "--csv", tmp_path / "x.csv",
                      "--connect", "ftp://nowhere")
    assert proc.returncode != 0 and "viewer address 'ftp://nowhere'" in proc.stderr


def test_a_viewer_killed_mid_run_leaves_exit_0_and_a_complete_file(
        run_runner, root, tmp_path, listener):
    rrd = tmp_path / "run.rrd"
    csv_path = tmp_path / "run.csv"
    # 15 s at x6: 2.5 s of wall clock; the viewer dies after about 1 s of it.
    killer = subprocess.Popen([sys.executable, "-c",
                               f"import os, signal, time; time.sleep(1.5); "
                               f"os.kill({listener.proc.pid}, signal.SIGKILL)"])
    proc = run_runner("run", scenario(root), "--output", rrd, "--csv", csv_path,
                      "--connect", listener.address, "--real-time", 6)
    killer.wait()
    assert proc.returncode == 0, proc.stderr
    assert "went away" in proc.stderr, proc.stderr
    assert "error" not in proc.stderr.lower().replace("unknown error", ""), proc.stderr
    csv_rows = csv_path.read_text().splitlines()[1:]
    for entity in SIGNALS:
        t, _ = series(rrd, entity)
        assert len(t) == len(csv_rows), entity
        assert t[-1] == pytest.approx(15.0)
    # The file has its footer: the rerun CLI verifies it.
    verify = subprocess.run([str(rerun_binary()), "rrd", "verify", str(rrd)],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    # The viewer got the start of the run only.
    received = len(series(listener.path, "/plant/z")[0])
    assert 0 < received < len(csv_rows)


def test_spawn_starts_the_viewer_and_streams_to_it(run_runner, fmu_path, tmp_path):
    """`--spawn` runs `rerun` from PATH; here a stand-in that starts the listener instead of a
    window, on the port the runner asks for."""
    saved = tmp_path / "spawned.rrd"
    pid_file = tmp_path / "viewer.pid"
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    fake.write_text(f"""#!/bin/sh
[ "$1" = "--version" ] && exec "{rerun_binary()}" --version
for a in "$@"; do case $a in --port=*) port=${{a#--port=}};; esac; done
echo $$ > "{pid_file}"
RERUN_ANALYTICS=0 RUST_LOG=error exec "{rerun_binary()}" --save "{saved}" --port "$port" >/dev/null 2>&1
""")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    port = free_port()
    env = {"PATH": f"{fake.parent}{os.pathsep}{os.environ['PATH']}"}
    try:
        proc = run_runner("simulate", fmu_path("MassSpringDamper"), "--stop-time", 1,
                          "--step", 0.01, "--rrd", tmp_path / "file.rrd", "--spawn",
                          "--connect", f"127.0.0.1:{port}", env=env)
        assert proc.returncode == 0, proc.stderr
        assert "Rerun viewer" not in proc.stderr, proc.stderr
        rows = len(series(tmp_path / "file.rrd", "/MassSpringDamper/z")[0])
        assert rows == 101
        assert wait_for_rows(saved, "/MassSpringDamper/z", rows) == rows
    finally:
        if pid_file.is_file():
            try:
                os.kill(int(pid_file.read_text()), signal.SIGTERM)
            except ProcessLookupError:
                pass
    # No rerun on PATH at all: a warning, and the file all the same.
    proc = run_runner("simulate", fmu_path("MassSpringDamper"), "--stop-time", 1,
                      "--step", 0.01, "--rrd", tmp_path / "alone.rrd", "--spawn",
                      "--connect", f"127.0.0.1:{free_port()}",
                      env={"PATH": str(tmp_path / "empty")})
    assert proc.returncode == 0, proc.stderr
    assert "cannot start the Rerun viewer" in proc.stderr, proc.stderr
    assert len(series(tmp_path / "alone.rrd", "/MassSpringDamper/z")[0]) == 101


def recording_name(path, store):
    for chunk in RrdReader(path).stream(store=store):
        if chunk.entity_path == "/__properties":
            cols = columns(chunk)
            if "RecordingInfo:name" in cols:
                return cols["RecordingInfo:name"][0][0]
    return None


def store_series(path, store, entity):
    rows = []
    for chunk in RrdReader(path).stream(store=store):
        if chunk.entity_path == entity and not chunk.is_static:
            cols = columns(chunk)
            rows += zip(cols["sim_time"], cols["Scalars:scalars"])
    rows.sort()
    return np.array([r[0] for r in rows]) * 1e-9, np.array([r[1][0] for r in rows])


def test_compare_writes_two_recordings_of_one_application(run_runner, root, tmp_path):
    runs = {"42.5": tmp_path / "a.rrd", "80": tmp_path / "b.rrd"}
    for k_beta, rrd in runs.items():
        proc = run_runner("run", scenario(root), "--output", rrd, "--csv", tmp_path / "x.csv",
                          "--set", f"controller.K_beta={k_beta}")
        assert proc.returncode == 0, proc.stderr
    both = tmp_path / "both.rrd"
    proc = run_runner("compare", runs["42.5"], runs["80"], "--output", both)
    assert proc.returncode == 0, proc.stderr

    stores = RrdReader(both).recordings()
    runs_of_app = [s for s in stores if s.application_id == "cart_pendulum"]
    assert len(runs_of_app) == 2, stores
    assert len({s.recording_id for s in runs_of_app}) == 2
    names = [recording_name(both, s) for s in runs_of_app]
    assert sorted(names) == ["controller.K_beta = 42.5", "controller.K_beta = 80"]
    for store, name in zip(runs_of_app, names):
        source = runs[name.split(" = ")[1]]
        t, z = store_series(both, store, "/plant/z")
        t_in, z_in = scalar_series(source, "/plant/z")
        np.testing.assert_array_equal(t, t_in)
        np.testing.assert_array_equal(z, z_in)
    # The runs differ (the gains do something), and the overlay holds both under their names.
    overlay = [s for s in stores if s.application_id == "cart_pendulum compared"]
    assert len(overlay) == 1
    for root, source in [("controller.K_beta_42.5", runs["42.5"]),
                         ("controller.K_beta_80", runs["80"])]:
        t, z = store_series(both, overlay[0], f"/{root}/plant/z")
        t_in, z_in = scalar_series(source, "/plant/z")
        np.testing.assert_array_equal(t, t_in)
        np.testing.assert_array_equal(z, z_in)
    z_a = store_series(both, runs_of_app[0], "/plant/z")[1]
    z_b = store_series(both, runs_of_app[1], "/plant/z")[1]
    assert np.max(np.abs(z_a - z_b)) > 0.01
    assert RrdReader(both).blueprints()


def test_compare_refuses_to_overwrite_an_input_and_needs_two(run_runner, root, tmp_path):
    rrd = tmp_path / "a.rrd"
    assert run_runner("run", scenario(root), "--output", rrd,
                      "--csv", tmp_path / "a.csv").returncode == 0
    proc = run_runner("compare", rrd, rrd, "--output", rrd)
    assert proc.returncode != 0 and "would overwrite the input" in proc.stderr
    proc = run_runner("compare", rrd, tmp_path / "missing.rrd", "--output", tmp_path / "o.rrd")
    assert proc.returncode != 0 and "missing.rrd" in proc.stderr
    # The same run twice: two recordings all the same, told apart by their names.
    proc = run_runner("compare", rrd, rrd, "--output", tmp_path / "twice.rrd")
    assert proc.returncode == 0, proc.stderr
    stores = [s for s in RrdReader(tmp_path / "twice.rrd").recordings()
              if s.application_id == "cart_pendulum"]
    assert len({s.recording_id for s in stores}) == 2
    assert sorted(recording_name(tmp_path / "twice.rrd", s) for s in stores) == ["a", "a (2)"]


def test_run_compare_runs_each_parameter_set_into_one_file(run_runner, root, tmp_path):
    both = tmp_path / "sets.rrd"
    proc = run_runner("run", scenario(root), "--output", both,
                      "--compare", "controller.K_beta=80,controller.K_z=-2")
    assert proc.returncode == 0, proc.stderr
    stores = [s for s in RrdReader(both).recordings() if s.application_id == "cart_pendulum"]
    names = sorted(recording_name(both, s) for s in stores)
    # One set: the scenario as written is the other run.
    assert names == ["cart_pendulum", "controller.K_beta = 80, controller.K_z = -2"]
    assert [p.name for p in tmp_path.iterdir()] == ["sets.rrd"]  # the runs' own files are gone
    proc = run_runner("run", scenario(root), "--output", both, "--compare", "controller.nope=1")
    assert proc.returncode != 0 and "no variable 'nope'" in proc.stderr
