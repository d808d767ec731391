"""fmi_runner.sweep: a grid of the four StateFeedback gains over the balancing cart-pendulum.

A sweep's row is the run of that sample alone (its instances reset, not new, yet the numbers are
bit for bit those of a fresh run), whatever the number of worker threads; a failing sample is a
row, not the end of the sweep; what cannot be run is refused before any run, naming it.
"""
import copy
import math
import subprocess
import sys
import textwrap
import tomllib

import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")
pa = pytest.importorskip("pyarrow")

# PyLag.fmu built by PythonFMU (x(t) = u + (x0 - u) e^(-t/T)), the fixture of the CLI tests.
from test_third_party import pylag_fmu  # noqa: E402,F401

OUTPUTS = ["plant.z", "plant.beta", "controller.f"]


@pytest.fixture(scope="module")
def cart_pendulum(root, fmu_path):
    """scenarios/cart_pendulum.toml as a dict, 2 s, no output files."""
    fmu_path("CartPendulum"), fmu_path("StateFeedback")
    path = root / "scenarios" / "cart_pendulum.toml"
    scenario = tomllib.loads(path.read_text())
    for instance in scenario["instance"]:
        instance["fmu"] = str((path.parent / instance["fmu"]).resolve())
    scenario["stop_time"] = 2.0
    scenario["input"][0]["time"] = 0.5
    del scenario["output"]
    return scenario


def gain_grid(n_beta, n_z):
    """A grid of the gains around StateFeedback's defaults (the LQR design)."""
    samples = {"controller.K_z": [], "controller.K_z_dot": [], "controller.K_beta": [],
               "controller.K_beta_dot": []}
    for i in range(n_beta):
        for j in range(n_z):
            samples["controller.K_beta"].append(35.0 + 2.0 * i)
            samples["controller.K_beta_dot"].append(9.0 + 0.5 * i)
            samples["controller.K_z"].append(-2.0 - 0.25 * j)
            samples["controller.K_z_dot"].append(-4.0 - 0.2 * j)
    return samples


def test_a_sweep_of_100_samples_equals_100_single_runs(cart_pendulum):
    samples = gain_grid(10, 10)
    table = fmi_runner.sweep(cart_pendulum, samples, OUTPUTS, workers=2)
    assert isinstance(table, pa.Table)
    assert table.num_rows == 100
    assert table.column_names == ["sample", *samples, "status", "message", "t_end", *OUTPUTS]
    assert table.column("sample").to_pylist() == list(range(100))
    rows = table.to_pylist()
    for k, row in enumerate(rows):
        parameters = {name: values[k] for name, values in samples.items()}
        assert {n: row[n] for n in samples} == parameters
        assert row["status"] == "ok" and row["message"] == "" and row["t_end"] == 2.0
        alone = fmi_runner.run(cart_pendulum, parameters=parameters)[-1]
        for name in OUTPUTS:
            assert row[name] == alone[name], (k, name, row[name], alone[name])
    # The gains matter (the test would not see a sweep that ignores its samples).
    assert len({row["plant.z"] for row in rows}) == 100


def test_one_and_two_workers_give_identical_tables(cart_pendulum):
    samples = gain_grid(4, 5)
    one = fmi_runner.sweep(cart_pendulum, samples, OUTPUTS, workers=1)
    two = fmi_runner.sweep(cart_pendulum, samples, OUTPUTS, workers=2)
    default = fmi_runner.sweep(cart_pendulum, samples, OUTPUTS)
    assert one.equals(two) and one.equals(default)


def test_a_list_of_dicts_is_the_same_sweep(cart_pendulum):
    columns = gain_grid(2, 3)
    records = [{name: values[k] for name, values in columns.items()} for k in range(6)]
    a = fmi_runner.sweep(cart_pendulum, columns, OUTPUTS, workers=2)
    b = fmi_runner.sweep(cart_pendulum, records, OUTPUTS, workers=2)
    c = fmi_runner.sweep(cart_pendulum, {n: np.array(v) for n, v in columns.items()}, OUTPUTS)
    assert a.equals(b) and a.equals(c)


def test_a_failing_sample_is_a_row_and_the_sweep_goes_on(cart_pendulum):
    masses = [1.0, 0.8, -1.0, 1.2, 0.9]
    table = fmi_runner.sweep(cart_pendulum, {"plant.M": masses}, OUTPUTS, workers=2)
    rows = table.to_pylist()
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "ok", "ok"]
    bad = rows[2]
    assert "plant" in bad["message"] and "fmi2" in bad["message"], bad["message"]
    assert all(math.isnan(bad[name]) for name in OUTPUTS)
    good = fmi_runner.sweep(cart_pendulum, {"plant.M": masses[:2] + masses[3:]}, OUTPUTS)
    for row, expected in zip(rows[:2] + rows[3:], good.to_pylist()):
        assert {n: row[n] for n in OUTPUTS} == {n: expected[n] for n in OUTPUTS}


def test_a_sample_the_model_ends_is_terminated(root):
    msd = str(root / "target" / "fmus" / "MassSpringDamper.fmu")
    scenario = {"stop_time": 20.0, "step": 0.01,
                "instance": [{"name": "m", "fmu": msd, "interface": "cs",
                              "start": {"k": 0.0}}]}
    table = fmi_runner.sweep(scenario, {"m.f": [0.0, 100.0]}, ["m.z"], workers=1)
    ok, ended = table.to_pylist()
    assert ok["status"] == "ok" and ok["t_end"] == 20.0
    assert ended["status"] == "terminated" and ended["t_end"] < 20.0
    assert "ended the simulation" in ended["message"]
    assert math.isfinite(ended["m.z"])


def test_a_swept_start_value_that_is_an_output_keeps_both(cart_pendulum):
    table = fmi_runner.sweep(cart_pendulum, {"plant.beta": [3.0, 3.1]}, ["plant.beta"])
    assert table.column_names[-1] == "plant.beta (final)"
    assert table.column("plant.beta").to_pylist() == [3.0, 3.1]
    assert all(abs(b - math.pi) < 0.1 for b in table.column("plant.beta (final)").to_pylist())


def test_each_samples_recording_is_written(cart_pendulum, tmp_path):
    table = fmi_runner.sweep(cart_pendulum, {"plant.M": [1.0, 1.1, 1.2]}, OUTPUTS,
                             rrd_dir=tmp_path / "rrd")
    files = sorted(p.name for p in (tmp_path / "rrd").iterdir())
    assert files == ["sample_0.rrd", "sample_1.rrd", "sample_2.rrd"], files
    assert all((tmp_path / "rrd" / f).stat().st_size > 1000 for f in files)
    assert table.column("status").to_pylist() == ["ok"] * 3


BAD = [
    # (samples, outputs, exception, words in the message)
    ({"plant.M": [1.0, 2.0], "plant.D": [0.1]}, OUTPUTS, fmi_runner.SamplesError,
     ["unequal lengths", "plant.D"]),
    ({"plant.nope": [1.0]}, OUTPUTS, fmi_runner.SamplesError, ["plant", "nope"]),
    ({"ghost.M": [1.0]}, OUTPUTS, fmi_runner.SamplesError, ["ghost"]),
    ({"plant.M": []}, OUTPUTS, fmi_runner.SamplesError, ["empty"]),
    ({}, OUTPUTS, fmi_runner.SamplesError, ["no variable"]),
    ([], OUTPUTS, fmi_runner.SamplesError, ["no variable"]),
    ({"plant.M": [1.0, "heavy", 2.0]}, OUTPUTS, fmi_runner.SamplesError,
     ["sample 1", "plant.M", "heavy"]),
    ([{"plant.M": 1.0}, {"plant.D": 1.0}], OUTPUTS, fmi_runner.SamplesError,
     ["sample 1", "plant.M"]),
    ({"plant.M": 1.0}, OUTPUTS, TypeError, ["samples", "sequence"]),
    ({"plant.M": [[1.0]]}, OUTPUTS, TypeError, ["samples"]),
    (42, OUTPUTS, TypeError, ["samples"]),
    ({"plant.M": [1.0]}, ["plant.nope"], fmi_runner.ScenarioError, ["plant.nope"]),
    ({"plant.M": [1.0]}, [3], TypeError, ["outputs"]),
]


@pytest.mark.parametrize("samples, outputs, exception, words", BAD)
def test_bad_samples_are_refused_before_any_run(cart_pendulum, samples, outputs, exception,
                                                words):
    with pytest.raises(exception) as info:
        fmi_runner.sweep(cart_pendulum, samples, outputs)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_bad_workers_and_scenarios(cart_pendulum):
    with pytest.raises(ValueError, match="workers"):
        fmi_runner.sweep(cart_pendulum, {"plant.M": [1.0]}, OUTPUTS, workers=0)
    broken = copy.deepcopy(cart_pendulum)
    broken["instance"][0]["fmu"] = "/no/such.fmu"
    with pytest.raises(fmi_runner.LoadError, match="/no/such.fmu"):
        fmi_runner.sweep(broken, {"plant.M": [1.0]}, OUTPUTS)


# ---- a PythonFMU export on worker threads --------------------------------------------------

def pylag_scenario(fmu):
    return {"stop_time": 2.0, "step": 0.05,
            "instance": [{"name": "lag", "fmu": str(fmu), "start": {"x0": 1.0}}]}


PYLAG_SAMPLES = {"lag.T": [0.2 + 0.1 * k for k in range(12)],
                 "lag.u": [2.0 - 0.25 * (k % 5) for k in range(12)]}


def test_a_pythonfmu_export_sweeps_on_two_worker_threads(pylag_fmu):  # noqa: F811
    """The slave calls into this interpreter from the sweep's worker threads (PyGILState on
    threads Python did not start): the rows are the closed form and the single runs."""
    scenario = pylag_scenario(pylag_fmu)
    outputs = ["lag.x", "lag.n_steps"]
    two = fmi_runner.sweep(scenario, PYLAG_SAMPLES, outputs, workers=2)
    one = fmi_runner.sweep(scenario, PYLAG_SAMPLES, outputs, workers=1)
    assert two.equals(one)
    for k, row in enumerate(two.to_pylist()):
        T, u = PYLAG_SAMPLES["lag.T"][k], PYLAG_SAMPLES["lag.u"][k]
        assert row["status"] == "ok", row["message"]
        assert row["lag.x"] == pytest.approx(u + (1.0 - u) * math.exp(-2.0 / T), abs=1e-12)
        assert row["lag.n_steps"] == 40
        alone = fmi_runner.run(scenario, parameters={"lag.T": T, "lag.u": u})[-1]
        assert row["lag.x"] == alone["lag.x"]


def test_interpreters_that_swept_the_pythonfmu_export_on_threads_exit_cleanly(pylag_fmu):  # noqa: F811
    """A single run once aborted the interpreter at its exit ('free(): corrupted unsorted
    chunks', about 1 process in 3) after calling the PythonFMU slave from a helper thread; a
    sweep's workers are such threads. Child interpreters sweep on 2 workers, run once on the
    main thread, and finalise normally."""
    script = textwrap.dedent(f"""
        import fmi_runner
        scenario = {pylag_scenario(pylag_fmu)!r}
        table = fmi_runner.sweep(scenario, {PYLAG_SAMPLES!r}, ["lag.x"], workers=2)
        assert table.column("status").to_pylist() == ["ok"] * {len(PYLAG_SAMPLES["lag.T"])}
        fmi_runner.run(scenario)
        print("swept", table.num_rows)
    """)
    for _ in range(4):
        child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                               timeout=120)
        assert child.returncode == 0, child.stderr
        assert child.stdout.strip() == "swept 12", child.stdout + child.stderr
        for sign in ("free()", "corrupted", "Fatal Python error", "Segmentation"):
            assert sign not in child.stderr, child.stderr


# ---- outputs of Integer and Boolean type -----------------------------------------------------

@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory):
    """tests/cfmu's Probe: Real x (x' = u), Integer n_out = n_in, Boolean b_out = b_in; a CS
    step longer than its h_max is discarded (the sample then fails)."""
    import pathlib
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "cfmu"))
    from build import build_fmu
    return str(build_fmu("Probe", tmp_path_factory.mktemp("probe_sweep")))


def test_integer_and_boolean_outputs_keep_their_types_and_a_failed_sample_is_null(probe_fmu):
    """fmpy's types (Integer int32, Boolean bool) in the table, null where a sample failed;
    the pieces of a Dask sweep concatenate into the same table."""
    scenario = {"stop_time": 1.0, "step": 0.1,
                "instance": [{"name": "probe", "fmu": probe_fmu, "interface": "cs",
                              "start": {"u": 2.0}}]}
    samples = {"probe.n_in": [-7, 3, 5], "probe.b_in": [True, False, True],
               "probe.h_max": [1.0, 1.0, 0.05]}  # the third sample fails: steps of 0.1 s
    outputs = ["probe.n_out", "probe.b_out", "probe.x"]
    table = fmi_runner.sweep(scenario, samples, outputs, workers=2)
    assert table.column("status").to_pylist() == ["ok", "ok", "error"]
    assert table.schema.field("probe.n_out").type == pa.int32()
    assert table.schema.field("probe.b_out").type == pa.bool_()
    assert table.schema.field("probe.x").type == pa.float64()
    assert table.column("probe.n_out").to_pylist() == [-7, 3, None]
    assert table.column("probe.b_out").to_pylist() == [True, False, None]
    x = table.column("probe.x").to_pylist()
    assert x[:2] == [pytest.approx(2.0, abs=1e-12)] * 2 and math.isnan(x[2])
    # Dask's pieces (fmi_runner.dask._concatenate) keep the types and the nulls.
    from fmi_runner import _native, _table
    from fmi_runner.dask import _concatenate
    parts = [_native.sweep(scenario, {k: v[i:i + 1] for k, v in samples.items()}, outputs, 1,
                           None, isolate=False, call_timeout=None) for i in range(3)]
    for i, part in enumerate(parts):
        part["sample"] = part["sample"] + i
    merged = _table(_concatenate(parts))
    assert merged.schema == table.schema
    for name in merged.column_names:  # (NaN == NaN is false: compare the text)
        assert str(merged.column(name).to_pylist()) == str(table.column(name).to_pylist()), name
