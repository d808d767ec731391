"""fmi_runner.dask.sweep on a real distributed.LocalCluster (2 worker processes, 1 thread each).

The workers get the scenario and its FMUs as bytes (they run from a folder of their own, never
from the paths of the client), and the table is the local sweep's, bit for bit. A worker killed
while it runs a chunk costs that chunk a second run, not the sweep.
"""
import os
import signal
import threading
import time
import tomllib

import pytest

fmi_runner = pytest.importorskip("fmi_runner")
distributed = pytest.importorskip("distributed")
import fmi_runner.dask  # noqa: E402

from test_isolation import crash_fmu  # noqa: E402,F401 (a fixture)

OUTPUTS = ["plant.z", "plant.beta", "controller.f"]


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def scenario_file(root, fmu_path, tmp_path_factory):
    """scenarios/cart_pendulum.toml, 3 s, copied with its FMUs into a folder of its own (the
    relative paths of a real project), no output files."""
    folder = tmp_path_factory.mktemp("project")
    (folder / "fmus").mkdir()
    text = (root / "scenarios" / "cart_pendulum.toml").read_text()
    for model in ["CartPendulum", "StateFeedback"]:
        (folder / "fmus" / f"{model}.fmu").write_bytes(open(fmu_path(model), "rb").read())
        text = text.replace(f"../target/fmus/{model}.fmu", f"fmus/{model}.fmu")
    text = text.replace("stop_time = 15.0", "stop_time = 3.0")
    data = tomllib.loads(text)
    assert data["stop_time"] == 3.0 and data["instance"][0]["fmu"] == "fmus/CartPendulum.fmu"
    lines = [l for l in text.splitlines() if not l.startswith(("rrd =", "csv =", "[output]"))]
    path = folder / "scenario.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def grid(n):
    return {"controller.K_beta": [35.0 + 0.5 * k for k in range(n)],
            "plant.M": [1.0 + 0.01 * (k % 7) for k in range(n)]}


def test_the_cluster_gives_the_local_table(client, scenario_file):
    samples = grid(24)
    local = fmi_runner.sweep(scenario_file, samples, OUTPUTS, workers=1)
    spread = fmi_runner.dask.sweep(client, scenario_file, samples, OUTPUTS, chunk_size=5)
    assert spread.equals(local), (spread.slice(0, 2).to_pylist(), local.slice(0, 2).to_pylist())
    assert spread.column("status").to_pylist() == ["ok"] * 24
    # The chunks ran on both workers, from their own copies of the files.
    where = client.run(
        lambda: sorted(os.listdir(next(iter(fmi_runner.dask._MATERIALISED.values())))))
    assert len(where) == 2
    for files in where.values():
        assert files == ["0_CartPendulum.fmu", "1_StateFeedback.fmu"], files


def test_a_dict_scenario_and_the_default_chunks(client, scenario_file):
    data = tomllib.loads(scenario_file.read_text())
    for instance in data["instance"]:
        instance["fmu"] = str(scenario_file.parent / instance["fmu"])
    records = [{"plant.M": 1.0 + 0.1 * k} for k in range(7)]
    local = fmi_runner.sweep(data, records, OUTPUTS)
    assert fmi_runner.dask.sweep(client, data, records, OUTPUTS).equals(local)


def test_isolated_on_the_cluster_a_crash_is_an_error_row(client, crash_fmu):  # noqa: F811
    """isolate= reaches the workers: each hosts its instances in processes of its own (its
    interpreter running fmi_runner._host), so a segfaulting sample costs only its row."""
    scenario = {"stop_time": 2.0, "step": 0.1,
                "instance": [{"name": "crash", "fmu": str(crash_fmu), "start": {"mode": 1}}]}
    samples = {"crash.fault_at": [5.0, 0.5, 6.0, 1.5, 7.0, 8.0]}
    local = fmi_runner.sweep(scenario, samples, ["crash.y"], workers=1, isolate=True)
    spread = fmi_runner.dask.sweep(client, scenario, samples, ["crash.y"], chunk_size=2,
                                   isolate=True, call_timeout=30.0)
    assert spread.column("status").to_pylist() == ["ok", "error", "ok", "error", "ok", "ok"]
    # The same table (the failed rows' NaN outputs compared as NaN: they never equal themselves).
    assert spread.schema == local.schema
    for name in spread.column_names:
        a, b = ([None if v != v else v for v in t.column(name).to_pylist()]
                for t in (spread, local))
        assert a == b, (name, a, b)
    assert "crashed in fmi2DoStep at t = 0.5 s: SIGSEGV" in spread.column("message")[1].as_py()
    # Both workers are still alive and serve the next sweep.
    assert len(client.run(os.getpid)) == 2
    with pytest.raises(fmi_runner.ScenarioError, match="call_timeout"):
        fmi_runner.dask.sweep(client, scenario, samples, isolate=True, call_timeout=-1.0)


def test_bad_samples_are_refused_on_the_client(client, scenario_file):
    with pytest.raises(fmi_runner.SamplesError, match="plant.nope"):
        fmi_runner.dask.sweep(client, scenario_file, {"plant.nope": [1.0]}, OUTPUTS)
    with pytest.raises(fmi_runner.SamplesError, match="unequal lengths"):
        fmi_runner.dask.sweep(client, scenario_file, {"plant.M": [1.0], "plant.D": []},
                              OUTPUTS)
    with pytest.raises(ValueError, match="chunk_size"):
        fmi_runner.dask.sweep(client, scenario_file, {"plant.M": [1.0]}, OUTPUTS,
                              chunk_size=0)
    with pytest.raises(fmi_runner.ScenarioError, match="nope.toml"):
        fmi_runner.dask.sweep(client, scenario_file.parent / "nope.toml", {"plant.M": [1.0]})


def processing_counts(client):
    """How often each task went to `processing` on the scheduler (2: it ran twice)."""
    def count(dask_scheduler):
        counts = {}
        for entry in dask_scheduler.transition_log:
            key, finish = entry[0], entry[2]
            if finish == "processing" and "run_chunk" in str(key):
                counts[str(key)] = counts.get(str(key), 0) + 1
        return counts
    return client.run_on_scheduler(count)


def test_a_worker_killed_mid_sweep_costs_a_retry_of_its_chunk(client, scenario_file):
    samples = grid(40)
    local = fmi_runner.sweep(scenario_file, samples, OUTPUTS, workers=2)
    before = processing_counts(client)
    pids = client.run(os.getpid)
    result = {}

    def spread():
        result["table"] = fmi_runner.dask.sweep(client, scenario_file, samples, OUTPUTS,
                                                chunk_size=4)
    thread = threading.Thread(target=spread)
    thread.start()
    # Kill a worker while it runs a chunk, after some chunks are done.
    victim = None
    deadline = time.monotonic() + 120
    while victim is None and time.monotonic() < deadline:
        counts = processing_counts(client)
        started = sum(counts.get(k, 0) - before.get(k, 0) for k in counts)
        busy = {w: keys for w, keys in client.processing().items() if keys}
        if started >= 3 and busy:
            victim = next(iter(busy))
        else:
            time.sleep(0.02)
    assert victim is not None, "the sweep never got going"
    held = {str(k) for k in client.processing()[victim]}  # running and queued on it
    os.kill(pids[victim], signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive()
    assert result["table"].equals(local)
    counts = processing_counts(client)
    new = {k: counts[k] - before.get(k, 0) for k in counts if counts[k] > before.get(k, 0)}
    assert len(new) == 10, new
    again = {k for k, c in new.items() if c > 1}
    # The chunks the dead worker held ran again (one of them at least was running), nothing else
    # (one assigned to it in the instant between the look and the kill aside).
    assert again and len(again - held) <= 1, (again, held, new)
