"""One benchmark run of one peer tool (fmpy or ecos), in its own process.

Called by bench/bench.py as `python bench/peers.py SPEC.json`; prints one JSON line on stdout:
{"t_work": seconds, "steps": communication steps done}. `t_work` runs from just before the first
FMU is opened (unzipped, loaded) to just after the last one is freed: interpreter start-up and
`import fmpy` are left out, which favours the peers (our runner's time is its whole process).

The spec names the work exactly, so that every tool does the same thing:
  tool         "fmpy_cs" | "fmpy_me" | "fmpy_loop" | "ecos"
  instances    [{"name": "plant", "fmu": "target/fmus/CartPendulum.fmu", "start": {"beta": 0.5}}]
  connections  [["controller.f", "plant.f"], ...]   (source output -> sink input)
  record       [["plant", "z"], ...]   outputs read after every communication step
  stop, step   stop time [s] and communication step [s]
  rtol         relative tolerance (fmpy_me only)
  save         optional .npy path: the recorded outputs, one row per communication point
               (column 0 is time); used for the accuracy comparison
  csv          ecos only: where its CSV writer records the outputs (None: no recording)
Also reported: "final", the recorded outputs at the stop time (to check that the tools agree).
"""
import json
import sys
import time

import numpy as np


def fmpy_single(spec, fmi_type):
    from fmpy import simulate_fmu

    (inst,) = spec["instances"]
    names = [var for _, var in spec["record"]]
    kwargs = dict(
        fmi_type=fmi_type,
        start_time=0.0,
        stop_time=spec["stop"],
        output_interval=spec["step"],
        start_values=inst.get("start", {}),
        output=names,
    )
    if fmi_type == "ModelExchange":
        kwargs.update(solver="CVode", relative_tolerance=spec["rtol"])
    else:
        kwargs.update(step_size=spec["step"])
    t0 = time.perf_counter()
    result = simulate_fmu(inst["fmu"], **kwargs)
    t_work = time.perf_counter() - t0
    table = np.column_stack([result["time"]] + [result[n] for n in names])
    # fmpy samples the start point too; the steps are the intervals between samples.
    return t_work, len(result) - 1, table


def fmpy_loop(spec):
    """FMU2Slave by hand: instantiate, set inputs from connected outputs, doStep every instance
    (Jacobi: all inputs come from the previous communication point), getReal of every recorded
    output after each step, into a preallocated array."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    stop, h = spec["stop"], spec["step"]
    n = int(round(stop / h))
    t0 = time.perf_counter()
    slaves, vrs, unzipped = {}, {}, []
    for inst in spec["instances"]:
        md = read_model_description(inst["fmu"])
        unzipdir = extract(inst["fmu"])
        unzipped.append(unzipdir)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=inst["name"])
        s.instantiate()
        start = inst.get("start", {})
        if start:
            s.setReal([vr[k] for k in start], list(start.values()))
        s.setupExperiment(startTime=0.0, stopTime=stop)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves[inst["name"]], vrs[inst["name"]] = s, vr

    # Connections grouped per (source instance -> sink instance) so that each step does one
    # getReal and one setReal per pair, as a careful user would.
    groups = {}
    for src, dst in spec["connections"]:
        si, sv = src.split(".", 1)
        di, dv = dst.split(".", 1)
        g = groups.setdefault((si, di), ([], []))
        g[0].append(vrs[si][sv])
        g[1].append(vrs[di][dv])
    groups = [(slaves[si], slaves[di], s_vr, d_vr) for (si, di), (s_vr, d_vr) in groups.items()]
    rec = {}
    for name, var in spec["record"]:
        rec.setdefault(name, []).append(vrs[name][var])
    rec = [(slaves[name], r) for name, r in rec.items()]
    order = list(slaves.values())
    width = sum(len(r) for _, r in rec)
    table = np.empty((n + 1, 1 + width))
    table[0, 0] = 0.0
    col = 1
    for s, r in rec:
        table[0, col:col + len(r)] = s.getReal(r)
        col += len(r)

    for i in range(n):
        t = i * h
        for src, dst, s_vr, d_vr in groups:
            dst.setReal(d_vr, src.getReal(s_vr))
        for s in order:
            s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        row = table[i + 1]
        row[0] = (i + 1) * h
        col = 1
        for s, r in rec:
            row[col:col + len(r)] = s.getReal(r)
            col += len(r)

    for s in order:
        s.terminate()
        s.freeInstance()
    t_work = time.perf_counter() - t0
    import shutil
    for d in unzipped:
        shutil.rmtree(d, ignore_errors=True)
    return t_work, n, table


def ecos_run(spec):
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    stop, h = spec["stop"], spec["step"]
    n = int(round(stop / h))
    t0 = time.perf_counter()
    ss = EcosSimulationStructure()
    params = {}
    for inst in spec["instances"]:
        ss.add_model(inst["name"], inst["fmu"])
        for k, v in inst.get("start", {}).items():
            params[f"{inst['name']}::{k}"] = float(v)
    for src, dst in spec["connections"]:
        ss.make_real_connection(src.replace(".", "::", 1), dst.replace(".", "::", 1))
    if params and not ss.add_parameter_set("start", params):
        raise RuntimeError(EcosLib.get_last_error())
    sim = EcosSimulation(structure=ss, step_size=h)
    if spec.get("csv"):
        sim.add_csv_writer(spec["csv"], identifiers=[f"{i}::{v}" for i, v in spec["record"]])
    if not sim.init(parameter_set="start" if params else None):
        raise RuntimeError(EcosLib.get_last_error())
    sim.step(n)
    t_end = sim.get_time()
    sim.terminate()
    sim.free()
    ss.free()
    t_work = time.perf_counter() - t0
    if abs(t_end - stop) > 0.5 * h:
        raise RuntimeError(f"ecos stopped at t = {t_end}, not {stop}")
    return t_work, n, None


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    tool = spec["tool"]
    if tool == "fmpy_cs":
        t_work, steps, table = fmpy_single(spec, "CoSimulation")
    elif tool == "fmpy_me":
        t_work, steps, table = fmpy_single(spec, "ModelExchange")
    elif tool == "fmpy_loop":
        t_work, steps, table = fmpy_loop(spec)
    elif tool == "ecos":
        t_work, steps, table = ecos_run(spec)
    else:
        raise SystemExit(f"unknown tool {tool!r} in {sys.argv[1]}")
    if spec.get("save") and table is not None:
        np.save(spec["save"], table)
    report = {"t_work": t_work, "steps": steps}
    if table is not None:
        report["final"] = [float(x) for x in table[-1, 1:]]
    elif spec.get("csv") and spec["record"]:
        report["final"] = ecos_final(spec["csv"], spec["record"])
    print(json.dumps(report))


def ecos_final(path, record):
    """The last row of ecos' CSV ("iterations, time, inst::var[REAL], ..."), in record order."""
    with open(path) as f:
        header = [h.strip().split("[")[0] for h in f.readline().split(",")]
        last = None
        for line in f:
            if line.strip():
                last = line
    values = dict(zip(header, (float(x) for x in last.split(","))))
    return [values[f"{i}::{v}"] for i, v in record]


if __name__ == "__main__":
    main()
