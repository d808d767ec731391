"""`runner simulate --isolate`: an FMU that crashes costs only its own host process.

The C FMU of runner/csrc/testfmu/crash (built here with the system C compiler) outputs y = t
and, from t = 1 s, segfaults, aborts, exits or hangs. The runner must exit with status 1 and one
error line naming the instance, the function, the time and the cause, and leave a CSV and an
.rrd (read back with rerun-sdk) holding every sample up to t = 1 s. A PythonFMU export (libpython
preloaded, inherited by the host) gives the same numbers isolated as in process.
"""
import csv
import os
import pathlib
import subprocess
import zipfile

import numpy as np
import pytest

from rrd_reader import scalar_series
from test_third_party import pylag_fmu, python_env, run  # noqa: F401 (a fixture)

ROOT = pathlib.Path(__file__).resolve().parent.parent
CRASH = ROOT / "runner" / "csrc" / "testfmu" / "crash"


@pytest.fixture(scope="module")
def crash_fmu(tmp_path_factory):
    work = tmp_path_factory.mktemp("crash")
    library = work / "Crash.so"
    cc = os.environ.get("CC", "cc")
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-o", str(library), str(CRASH / "crash.c")],
                   check=True, timeout=120)
    fmu = work / "Crash.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(CRASH / "modelDescription.xml", "modelDescription.xml")
        z.write(library, "binaries/linux64/Crash.so")
    return fmu


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in row] for row in rows[1:]])


@pytest.mark.parametrize("mode, extra, cause", [
    (1, [], "SIGSEGV"),
    (2, [], "SIGABRT"),
    (3, [], "the host process exited with status 3"),
    (4, ["--call-timeout", "1"], "no return within 1 s"),
], ids=["segfault", "abort", "exit", "hang"])
def test_a_crash_is_one_error_line_and_every_sample_before_it_is_kept(
        run_runner, crash_fmu, tmp_path, mode, extra, cause):
    out_csv, out_rrd = tmp_path / "out.csv", tmp_path / "out.rrd"
    result = run_runner("simulate", crash_fmu, "--isolate", "--start", f"mode={mode}",
                        "--csv", out_csv, "--rrd", out_rrd, *extra, timeout=120)
    assert result.returncode == 1, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    assert f"instance 'Crash' crashed in fmi2DoStep at t = 1 s: {cause}" in errors[0]
    # The FMU's own warning just before the fault reached the runner's log, tagged.
    assert "[Crash] warning logStatusWarning: failing on purpose at t = 1 s" in result.stderr

    expected = np.arange(11) * 0.1
    header, data = read_csv(out_csv)
    assert header == ["time", "y"]
    np.testing.assert_allclose(data[:, 0], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data[:, 1], expected, rtol=0, atol=1e-12)
    t, y = scalar_series(str(out_rrd), "/Crash/y")
    np.testing.assert_allclose(t, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)


def test_a_pythonfmu_export_gives_the_same_numbers_isolated(runner_bin, pylag_fmu, tmp_path):  # noqa: F811
    outputs = []
    for flags in ([], ["--isolate"]):
        out = tmp_path / f"out{len(flags)}.csv"
        result = run(runner_bin, "simulate", pylag_fmu, "--stop-time", "2", "--step", "0.05",
                     "--start", "u=2", "--csv", out, *flags, env=python_env())
        assert result.returncode == 0, result.stderr
        outputs.append(out.read_text())
    assert len(outputs[0].splitlines()) == 42
    assert outputs[0] == outputs[1]
