"""One run of the sweep work (W6), in its own process: bench/bench.py's work6 calls
`python bench/sweep.py SPEC.json` and reads one JSON line {"t_work": s, "steps": n, ...}.

The work: N samples of scenarios/cart_pendulum.toml (StateFeedback balancing CartPendulum, 15 s)
over a grid of the four StateFeedback gains around their defaults, the final cart position and
pendulum angle of each sample kept. `t_work` is the sweep alone: FMUs opened, every sample run,
the results collected; interpreter start-up, imports and the Dask cluster's start are left out.

  tool  "ours"        fmi_runner.sweep(workers=W)                    (the scenario as written: ME)
        "ours_cs"     the same with both instances CoSimulation at the scenario's step
        "ours_dask"   fmi_runner.dask.sweep on a LocalCluster of W worker processes, 1 thread
        "alone"       fmi_runner.run of one sample less the same run stopped after one step:
                      the stepping of a sample by itself
        "fmpy_loop"   FMPy's parameter-variation way: one instance of each FMU per process,
                      reset between samples, a Python loop of fmi2DoStep (CoSimulation, Jacobi,
                      the scenario's step); W = 2: the samples split over 2 processes (dask.bag)
"""
import itertools
import json
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "cart_pendulum.toml"
GAINS = {  # around StateFeedback's defaults (an LQR design), counts 5 x 5 x 5 x 8 = 1000
    "controller.K_z": (-4.5, -2.0, 5),
    "controller.K_z_dot": (-6.0, -3.5, 5),
    "controller.K_beta": (35.0, 50.0, 5),
    "controller.K_beta_dot": (8.0, 13.0, 8),
}


def grid(n):
    axes = [[lo + (hi - lo) * k / (count - 1) for k in range(count)]
            for lo, hi, count in GAINS.values()]
    rows = list(itertools.product(*axes))[:n]
    return {name: [row[j] for row in rows] for j, name in enumerate(GAINS)}


def scenario(fmus, interface=None):
    data = tomllib.loads(SCENARIO.read_text())
    data.pop("output", None)
    data.pop("animation", None)
    for inst in data["instance"]:
        inst["fmu"] = str(Path(fmus) / Path(inst["fmu"]).name)
        if interface:
            inst["interface"] = interface
    return data


def steps_of(data):
    return round((data["stop_time"] - data.get("start_time", 0.0)) / data["step"])


def ours(spec, data, samples):
    import fmi_runner
    import pyarrow  # noqa: F401  (the table's; imported before t0 like every tool's imports)
    import numpy.ma  # noqa: F401  (which pyarrow.array imports on its first call)
    t0 = time.perf_counter()
    table = fmi_runner.sweep(data, samples, ["plant.z", "plant.beta"], workers=spec["workers"])
    t_work = time.perf_counter() - t0
    return t_work, table


def ours_dask(spec, data, samples):
    import fmi_runner.dask
    import pyarrow  # noqa: F401  (the table is made here, on the client)
    import numpy.ma  # noqa: F401  (which pyarrow.array imports on its first call)
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=spec["workers"], threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        # Workers up and what a chunk imports imported (the package, its native module, numpy),
        # as every tool's imports are left out of t_work.
        client.run(lambda: [__import__(m) for m in ("fmi_runner", "fmi_runner._native", "numpy")])
        t0 = time.perf_counter()
        table = fmi_runner.dask.sweep(client, data, samples, ["plant.z", "plant.beta"])
        t_work = time.perf_counter() - t0
    return t_work, table


def report_table(t_work, table, per_sample_steps):
    status = table.column("status").to_pylist()
    ok = sum(s == "ok" for s in status)
    return {"t_work": t_work, "steps": ok * per_sample_steps,
            "samples": len(status), "not_ok": len(status) - ok,
            "mean_z": sum(table.column("plant.z").to_pylist()) / len(status)}


def alone(spec, data, samples):
    """The stepping of one sample run by itself: fmi_runner.run of the whole sample less the
    same run stopped after its first step (FMU opening, instantiation and set-up are in both),
    medians of interleaved repetitions (FMU extraction cached)."""
    import statistics
    import fmi_runner
    first = {name: values[0] for name, values in samples.items()}
    short = dict(data, stop_time=data.get("start_time", 0.0) + data["step"])
    fmi_runner.run(data, parameters=first)  # extraction into the cache
    whole, setup = [], []
    for _ in range(spec["reps"]):
        for runs, scenario in ((whole, data), (setup, short)):
            t0 = time.perf_counter()
            fmi_runner.run(scenario, parameters=first)
            runs.append(time.perf_counter() - t0)
    return max(statistics.median(whole) - statistics.median(setup), 1e-9)


# ---------------------------------------------------------------------------------------------
# The fmpy way


class FmpyLoop:
    """The closed loop by hand with fmpy's FMU2Slave, instances reused: reset, set the gains and
    start values, initialise, then per communication step exchange (Jacobi) and step both."""

    def __init__(self, data):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.h = data["step"]
        self.stop = data["stop_time"]
        self.units = {}
        for inst in data["instance"]:
            md = read_model_description(inst["fmu"])
            vr = {v.name: v.valueReference for v in md.modelVariables}
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(inst["fmu"]),
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=inst["name"])
            fmu.instantiate()
            start = dict(inst.get("start", {}), **inst.get("parameters", {}))
            self.units[inst["name"]] = (fmu, vr, start)
        self.links = []
        for text in data["connections"]:
            a, b = [s.strip() for s in text.split("->")]
            (ua, va), (ub, vb) = a.split(".", 1), b.split(".", 1)
            self.links.append((ua, self.units[ua][1][va], ub, self.units[ub][1][vb]))
        self.z_ref = data["input"][0]
        self.fresh = True

    def run(self, gains):
        import math as _m
        for name, (fmu, vr, start) in self.units.items():
            if not self.fresh:
                fmu.reset()
            values = dict(start)
            values.update({k.split(".", 1)[1]: v for k, v in gains.items()
                           if k.split(".", 1)[0] == name})
            fmu.setupExperiment(startTime=0.0, stopTime=self.stop)
            fmu.setReal([vr[k] for k in values], [float(v) for v in values.values()])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        self.fresh = False
        ctrl, ctrl_vr, _ = self.units["controller"]
        z_ref = ctrl_vr["z_ref"]
        n = round(self.stop / self.h)
        t = 0.0
        for k in range(n):
            values = [(self.units[ub][0], vb, self.units[ua][0].getReal([va])[0])
                      for ua, va, ub, vb in self.links]
            for fmu, vb, v in values:
                fmu.setReal([vb], [v])
            step = self.z_ref
            ctrl.setReal([z_ref], [step["after"] if t >= step["time"] else step["before"]])
            for fmu, _, _ in self.units.values():
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=self.h)
            t = (k + 1) * self.h
        plant, plant_vr, _ = self.units["plant"]
        z, beta = plant.getReal([plant_vr["z"], plant_vr["beta"]])
        for fmu, _, _ in self.units.values():
            fmu.terminate()
        assert _m.isfinite(z)
        return z, beta


def fmpy_partition(rows, data):
    loop = FmpyLoop(data)
    return [loop.run(gains) for gains in rows]


def fmpy_way(spec, data, samples):
    names = list(samples)
    rows = [dict(zip(names, values)) for values in zip(*samples.values())]
    t0 = time.perf_counter()
    if spec["workers"] == 1:
        results = fmpy_partition(rows, data)
    else:
        import dask.bag as db
        bag = db.from_sequence(rows, npartitions=spec["workers"])
        # chunksize=1: dask's process pool otherwise sends up to 6 tasks per submission to one
        # process, and both partitions ran one after the other in a single worker.
        results = bag.map_partitions(fmpy_partition, data).compute(
            scheduler="processes", num_workers=spec["workers"], chunksize=1)
    t_work = time.perf_counter() - t0
    return {"t_work": t_work, "steps": len(results) * steps_of(data), "samples": len(results),
            "not_ok": 0, "mean_z": sum(z for z, _ in results) / len(results)}


def main():
    spec = json.loads(Path(sys.argv[1]).read_text())
    tool = spec["tool"]
    cs = tool in ("ours_cs", "fmpy_loop")
    data = scenario(spec["fmus"], "cs" if cs else None)
    samples = grid(spec["samples"])
    if tool == "alone":
        per_run = alone(spec, data, samples)
        out = {"t_work": per_run, "steps": steps_of(data)}
    elif tool == "fmpy_loop":
        out = fmpy_way(spec, data, samples)
    elif tool == "ours_dask":
        out = report_table(*ours_dask(spec, data, samples), steps_of(data))
    else:
        out = report_table(*ours(spec, data, samples), steps_of(data))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
