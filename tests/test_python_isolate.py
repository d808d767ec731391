"""`isolate=` and `call_timeout=` of fmi_runner: every FMU instance in a host process of its own.

The host is this interpreter running fmi_runner._host (a Python user has no runner binary). The
crash C FMU of runner/csrc/testfmu/crash (built by test_isolation's fixture) outputs y = t and,
from t = fault_at, segfaults, aborts, exits or hangs as its parameter `mode` says. Isolated, each
becomes an FmuError naming the instance, the function, the time and the cause, with the samples
before it in `result`, and pytest's own process lives on (the next call works). The crash is
never run without isolation here: it would take pytest down with it. Isolated results equal the
in-process ones bit for bit, on our FMUs (CS and ME), on a system, and on a PythonFMU export.
"""
import subprocess
import sys
import time

import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")
pa = pytest.importorskip("pyarrow")

from test_isolation import crash_fmu  # noqa: E402,F401 (a fixture)
from test_python_sweep import cart_pendulum  # noqa: E402,F401 (a fixture)
from test_third_party import pylag_fmu  # noqa: E402,F401 (a fixture)

CAUSES = [
    (1, None, "SIGSEGV"),
    (2, None, "SIGABRT"),
    (3, None, "the host process exited with status 3"),
    (4, 1.0, "no return within 1 s"),
]


@pytest.mark.parametrize("mode, timeout, cause", CAUSES,
                         ids=["segfault", "abort", "exit", "hang"])
def test_a_crash_raises_fmu_error_and_the_interpreter_lives_on(crash_fmu, mode, timeout,
                                                               cause):  # noqa: F811
    started = time.monotonic()
    with pytest.raises(fmi_runner.FmuError) as caught:
        fmi_runner.simulate(crash_fmu, start_values={"mode": mode}, isolate=True,
                            call_timeout=timeout)
    elapsed = time.monotonic() - started
    message = str(caught.value)
    assert f"instance 'Crash' crashed in fmi2DoStep at t = 1 s: {cause}" in message, message
    # Every sample before the fault is kept: t = 0, 0.1, ..., 1 s, y = t.
    before = caught.value.result
    expected = np.arange(11) * 0.1
    np.testing.assert_allclose(before["time"], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(before["y"], expected, rtol=0, atol=1e-12)
    if mode == 4:
        assert elapsed < 10.0, f"the hang took {elapsed:.1f} s to be reported (timeout 1 s)"
    # The next calls work, isolated and in process, with the same numbers.
    isolated = fmi_runner.simulate(crash_fmu, isolate=True)
    in_process = fmi_runner.simulate(crash_fmu)
    assert len(isolated) == 21 and isolated["time"][-1] == pytest.approx(2.0)
    assert np.array_equal(isolated, in_process)


def test_the_scenarios_own_isolate_keeps_working(crash_fmu):  # noqa: F811
    scenario = {"stop_time": 2.0, "step": 0.1, "isolate": True,
                "instance": [{"name": "crash", "fmu": str(crash_fmu),
                              "start": {"mode": 1, "fault_at": 0.5}}]}
    with pytest.raises(fmi_runner.FmuError,
                       match=r"instance 'crash' crashed in fmi2DoStep at t = 0.5 s: SIGSEGV"):
        fmi_runner.run(scenario)
    # Per instance too.
    del scenario["isolate"]
    scenario["instance"][0]["isolate"] = True
    with pytest.raises(fmi_runner.FmuError, match="SIGSEGV") as caught:
        fmi_runner.run(scenario, parameters={"crash.fault_at": 1.5})
    assert caught.value.result["crash.y"][-1] == pytest.approx(1.5)


@pytest.mark.parametrize("model, fmi_type, kwargs", [
    ("MassSpringDamper", "CoSimulation", {}),
    ("MassSpringDamper", "ModelExchange", {}),
    ("CartPendulum", "ModelExchange", {"stop_time": 3.0, "start_values": {"beta": 0.3}}),
    ("CartPendulum", "ModelExchange", {"stop_time": 1.0, "solver": "rk4",
                                       "output_interval": 0.01}),
], ids=["msd-cs", "msd-me-dopri5", "cart-me-dopri5", "cart-me-rk4"])
def test_isolated_results_equal_in_process_bit_for_bit(fmu_path, model, fmi_type, kwargs):
    fmu = fmu_path(model)
    in_process = fmi_runner.simulate(fmu, fmi_type=fmi_type, **kwargs)
    isolated = fmi_runner.simulate(fmu, fmi_type=fmi_type, isolate=True, **kwargs)
    assert isolated.dtype == in_process.dtype
    assert len(isolated) > 10
    assert np.array_equal(isolated, in_process)


def test_a_system_run_isolated_equals_in_process(cart_pendulum):  # noqa: F811
    in_process = fmi_runner.run(cart_pendulum)
    isolated = fmi_runner.run(cart_pendulum, isolate=True, call_timeout=30.0)
    assert "plant.beta" in isolated.dtype.names
    assert np.array_equal(isolated, in_process)


def test_a_pythonfmu_export_gives_the_same_numbers_isolated(pylag_fmu):  # noqa: F811
    """The host is this interpreter: the PythonFMU library finds libpython loaded (no
    LD_PRELOAD, unlike the runner binary as host)."""
    kwargs = dict(stop_time=2.0, output_interval=0.05, start_values={"u": 2.0, "T": 0.5})
    in_process = fmi_runner.simulate(pylag_fmu, **kwargs)
    isolated = fmi_runner.simulate(pylag_fmu, isolate=True, **kwargs)
    assert len(isolated) == 41
    assert np.array_equal(isolated, in_process)
    # In a sweep too: each worker's host keeps its slave between samples.
    scenario = {"stop_time": 2.0, "step": 0.05,
                "instance": [{"name": "lag", "fmu": str(pylag_fmu)}]}
    samples = {"lag.T": [0.2 + 0.1 * k for k in range(6)]}
    in_process = fmi_runner.sweep(scenario, samples, ["lag.x"], workers=2)
    isolated = fmi_runner.sweep(scenario, samples, ["lag.x"], workers=2, isolate=True)
    assert isolated.column("status").to_pylist() == ["ok"] * 6
    assert isolated.equals(in_process)


def crash_sweep_scenario(crash_fmu):  # noqa: F811
    return {"stop_time": 2.0, "step": 0.1,
            "instance": [{"name": "crash", "fmu": str(crash_fmu), "start": {"mode": 1}}]}


def test_a_crashing_sample_is_an_error_row_and_the_sweep_goes_on(crash_fmu):  # noqa: F811
    scenario = crash_sweep_scenario(crash_fmu)
    # fault_at beyond the stop time: no crash; 0.5 and 1.5: a segfault in that sample's run.
    fault_at = [5.0, 0.5, 6.0, 1.5, 7.0, 8.0]
    table = fmi_runner.sweep(scenario, {"crash.fault_at": fault_at}, ["crash.y"], workers=2,
                             isolate=True)
    rows = table.to_pylist()
    assert [r["sample"] for r in rows] == list(range(6))
    assert [r["status"] for r in rows] == ["ok", "error", "ok", "error", "ok", "ok"]
    for row in rows:
        if row["status"] == "error":
            at = f"{row['crash.fault_at']:g}"
            assert f"instance 'crash' crashed in fmi2DoStep at t = {at} s: SIGSEGV" \
                in row["message"], row["message"]
            assert row["t_end"] == pytest.approx(row["crash.fault_at"])
        else:
            assert row["message"] == "" and row["crash.y"] == pytest.approx(2.0)
    # The ok rows are those of the sweep in process (which must not see a crashing sample).
    ok = [k for k, r in enumerate(rows) if r["status"] == "ok"]
    in_process = fmi_runner.sweep(scenario, {"crash.fault_at": [fault_at[k] for k in ok]},
                                  ["crash.y"], workers=1)
    for name in ["crash.fault_at", "status", "message", "t_end", "crash.y"]:
        assert table.column(name).take(ok).to_pylist() == in_process.column(name).to_pylist()


def test_a_sweep_on_our_fmus_isolated_equals_in_process(cart_pendulum):  # noqa: F811
    samples = {"controller.K_beta": [35.0, 40.0, 45.0], "plant.M": [1.0, 1.1, 1.2]}
    outputs = ["plant.z", "plant.beta", "controller.f"]
    in_process = fmi_runner.sweep(cart_pendulum, samples, outputs, workers=2)
    isolated = fmi_runner.sweep(cart_pendulum, samples, outputs, workers=2, isolate=True)
    assert isolated.column("status").to_pylist() == ["ok"] * 3
    assert isolated.equals(in_process)


def test_a_hang_in_a_sweep_fails_its_sample_after_the_call_timeout(crash_fmu):  # noqa: F811
    scenario = crash_sweep_scenario(crash_fmu)
    scenario["instance"][0]["start"]["mode"] = 4
    started = time.monotonic()
    table = fmi_runner.sweep(scenario, {"crash.fault_at": [9.0, 0.5]}, ["crash.y"], workers=1,
                             isolate=True, call_timeout=1.0)
    assert time.monotonic() - started < 15.0
    assert table.column("status").to_pylist() == ["ok", "error"]
    assert "no return within 1 s" in table.column("message")[1].as_py()


def test_runner_sweep_isolate_gives_the_python_sweeps_table(crash_fmu, run_runner,
                                                             tmp_path):  # noqa: F811
    """The same option in the CLI's sweep: `runner sweep --isolate --call-timeout`."""
    import pyarrow.parquet as pq

    scenario = tmp_path / "crash.toml"
    scenario.write_text(f"stop_time = 2.0\nstep = 0.1\n[[instance]]\nname = \"crash\"\n"
                        f"fmu = \"{crash_fmu}\"\nstart = {{ mode = 1 }}\n")
    out = tmp_path / "sweep.parquet"
    result = run_runner("sweep", scenario, "--grid", "crash.fault_at=0.5:4.5:5", "--record",
                        "crash.y", "--output", out, "--jobs", "2", "--isolate",
                        "--call-timeout", "30", timeout=300)
    assert result.returncode == 0, result.stderr
    cli = pq.read_table(out)
    ours = fmi_runner.sweep(scenario, {"crash.fault_at": [0.5, 1.5, 2.5, 3.5, 4.5]},
                            ["crash.y"], workers=2, isolate=True, call_timeout=30.0)
    assert cli.column("status").to_pylist() == ["error", "error", "ok", "ok", "ok"]
    for name in ours.column_names:
        a, b = ([None if v != v else v for v in t.column(name).to_pylist()] for t in (cli, ours))
        assert a == b, (name, a, b)
    bad = run_runner("sweep", scenario, "--grid", "crash.fault_at=5:6:2", "--output", out,
                     "--isolate", "--call-timeout", "0")
    assert bad.returncode != 0 and "call_timeout must be positive" in bad.stderr, bad.stderr


@pytest.mark.parametrize("timeout", [0.0, -1.0, float("nan")])
def test_a_bad_call_timeout_is_refused(fmu_path, cart_pendulum, timeout):  # noqa: F811
    fmu = fmu_path("MassSpringDamper")
    with pytest.raises(fmi_runner.ScenarioError, match="call_timeout"):
        fmi_runner.simulate(fmu, isolate=True, call_timeout=timeout)
    with pytest.raises(fmi_runner.ScenarioError, match="call_timeout"):
        fmi_runner.run(cart_pendulum, isolate=True, call_timeout=timeout)
    with pytest.raises(fmi_runner.ScenarioError, match="call_timeout"):
        fmi_runner.sweep(cart_pendulum, {"plant.M": [1.0]}, isolate=True,
                         call_timeout=timeout)
    with pytest.raises(TypeError, match="call_timeout"):
        fmi_runner.simulate(fmu, isolate=True, call_timeout=[1.0])


def test_the_host_module_started_by_hand_says_what_it_is_for():
    for command in (["-m", "fmi_runner._host"], ["-m", "fmi_runner._host", "__host", "x"]):
        child = subprocess.run([sys.executable, *command], capture_output=True, text=True,
                               timeout=60)
        assert child.returncode == 2, child.stderr
        assert "error:" in child.stderr and "FD FOLDER" in child.stderr, child.stderr
        assert "Traceback" not in child.stderr, child.stderr
