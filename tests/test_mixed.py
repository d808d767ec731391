"""Issue 10, sections 3-4: what FMUs exported by other tools showed, and mixed / rejected steps.

The FMUs are small C FMUs built here from tests/cfmu (tests/cfmu/build.py): Probe (x' = u, an
alias of x, discrete inputs echoed to outputs, steps longer than h_max discarded) and SpringMass
(one mass of a two-mass chain). Each behaviour is checked against fmpy or a closed form.
"""
import csv
import math
import pathlib
import sys

import fmpy
import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "cfmu"))
from build import build_fmu  # noqa: E402


@pytest.fixture(scope="module")
def cfmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("cfmu")
    return {
        "Probe": str(build_fmu("Probe", out)),
        "ProbeNoDeserialize": str(build_fmu("Probe", out, name="ProbeNoDeserialize",
                                            omit=["fmi2DeSerializeFMUstate"])),
        "ProbeNoState": str(build_fmu("Probe", out, name="ProbeNoState", can_get_set_state=False)),
        "SpringMass": str(build_fmu("SpringMass", out)),
    }


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def ok(proc):
    assert proc.returncode == 0, proc.stderr
    assert "error" not in proc.stderr, proc.stderr
    return proc


# ---- aliases --------------------------------------------------------------------------------

@pytest.mark.parametrize("interface", ["cs", "me"])
def test_aliases_are_all_recorded(run_runner, cfmus, tmp_path, interface):
    out = tmp_path / "r.csv"
    ok(run_runner("simulate", cfmus["Probe"], "--interface", interface, "--stop-time", "1",
                  "--step", "0.1", "--start", "u=2", "--record", "x", "--record", "x_alias",
                  "--csv", out))
    r = read(out)
    assert list(r) == ["time", "x", "x_alias"]
    np.testing.assert_allclose(r["x"], 2 * r["time"], atol=1e-9)
    np.testing.assert_array_equal(r["x"], r["x_alias"])
    fmi_type = "CoSimulation" if interface == "cs" else "ModelExchange"
    ref = fmpy.simulate_fmu(cfmus["Probe"], fmi_type=fmi_type, stop_time=1, output_interval=0.1,
                            start_values={"u": 2.0}, output=["x", "x_alias"])
    np.testing.assert_allclose(ref["x_alias"][-1], r["x_alias"][-1], atol=1e-9)


# ---- discrete inputs ------------------------------------------------------------------------

TABLE = "time,n_in,b_in\n0,0,0\n0.3,4,1\n0.7,2,0\n1.0,2,0\n"


def held(t):
    """The table's value at t: held from the last row at or before t."""
    t = np.round(t, 9)
    return np.where(t >= 0.7, 2, np.where(t >= 0.3, 4, 0)), np.where((t >= 0.3) & (t < 0.7), 1, 0)


def test_discrete_inputs_are_held_and_change_at_their_row_cs(run_runner, cfmus, tmp_path):
    table = tmp_path / "in.csv"
    table.write_text(TABLE)
    out = tmp_path / "r.csv"
    ok(run_runner("simulate", cfmus["Probe"], "--interface", "cs", "--stop-time", "1",
                  "--step", "0.1", "--input-file", table, "--record", "n_out", "--record", "b_out",
                  "--csv", out))
    r = read(out)
    n, b = held(r["time"])
    # Linear interpolation would give n_out = round(4 t / 0.3) before 0.3 and b_out true from
    # the first sample after 0: held, the values change exactly at 0.3 and 0.7.
    np.testing.assert_array_equal(r["n_out"], n)
    np.testing.assert_array_equal(r["b_out"], b)


def test_discrete_inputs_match_fmpy_model_exchange(run_runner, cfmus, tmp_path):
    table = tmp_path / "in.csv"
    table.write_text(TABLE)
    out = tmp_path / "r.csv"
    ok(run_runner("simulate", cfmus["Probe"], "--interface", "me", "--stop-time", "1",
                  "--step", "0.05", "--input-file", table, "--record", "n_out", "--record",
                  "b_out", "--csv", out))
    r = read(out)
    signals = np.array([(0.0, 0, False), (0.3, 4, True), (0.7, 2, False), (1.0, 2, False)],
                       dtype=[("time", float), ("n_in", np.int32), ("b_in", np.bool_)])
    ref = fmpy.simulate_fmu(cfmus["Probe"], fmi_type="ModelExchange", stop_time=1,
                            output_interval=0.05, input=signals, output=["n_out", "b_out"])
    # fmpy's value at each of our times (the last sample at that time, after any event).
    for t, n, b in zip(r["time"], r["n_out"], r["b_out"]):
        at = np.nonzero(np.abs(ref["time"] - t) < 1e-9)[0]
        assert len(at), f"fmpy has no sample at t = {t}"
        assert (n, b) == (ref["n_out"][at[-1]], float(ref["b_out"][at[-1]])) or \
            (n, b) == (ref["n_out"][at[0]], float(ref["b_out"][at[0]])), t
    # The last sample at each time is the held value.
    last = np.append(np.diff(r["time"]) > 0, True)
    n, b = held(r["time"][last])
    np.testing.assert_array_equal(r["n_out"][last], n)
    np.testing.assert_array_equal(r["b_out"][last], b)


# ---- a function the run never calls is missing ----------------------------------------------

def test_a_missing_unused_function_is_a_warning_naming_it(run_runner, cfmus, tmp_path):
    with pytest.raises(Exception, match="fmi2DeSerializeFMUstate"):
        fmpy.simulate_fmu(cfmus["ProbeNoDeserialize"], fmi_type="CoSimulation", stop_time=1)
    out = tmp_path / "r.csv"
    proc = ok(run_runner("simulate", cfmus["ProbeNoDeserialize"], "--interface", "cs",
                         "--stop-time", "1", "--start", "u=3", "--record", "x", "--csv", out))
    warnings = [line for line in proc.stderr.splitlines() if "fmi2DeSerializeFMUstate" in line]
    assert len(warnings) == 1 and warnings[0].startswith("warning:"), proc.stderr
    assert "ProbeNoDeserialize.fmu" in warnings[0]
    r = read(out)
    np.testing.assert_allclose(r["x"], 3 * r["time"], atol=1e-9)
    # A complete FMU gets no such warning.
    proc = ok(run_runner("simulate", cfmus["Probe"], "--interface", "cs", "--stop-time", "1"))
    assert "does not export" not in proc.stderr


# ---- small things ---------------------------------------------------------------------------

def test_the_error_line_names_the_fmu_once(run_runner, tmp_path):
    bad = tmp_path / "Bad.fmu"
    bad.write_text("not a zip")
    proc = run_runner("simulate", bad)
    assert proc.returncode != 0
    line = [x for x in proc.stderr.splitlines() if x.startswith("error:")][0]
    assert line.count(str(bad)) == 1, line
    assert "not a valid FMU archive" in line


def test_written_paths_are_reported_normalised(run_runner, cfmus, tmp_path):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    scenario = folder / "s.toml"
    scenario.write_text(f'''
        stop_time = 0.1
        [output]
        csv = "../out/s.csv"
        [[instance]]
        name = "p"
        fmu = "{cfmus["Probe"]}"
        interface = "cs"
    ''')
    proc = ok(run_runner("run", scenario))
    assert f"wrote {tmp_path / 'out' / 's.csv'}" in proc.stderr.splitlines(), proc.stderr
    assert ".." not in proc.stderr


# ---- ModelExchange event samples ------------------------------------------------------------

def test_event_samples_match_fmpys_record_events(run_runner, fmu_path, tmp_path):
    """A force step at t = 0.2537 s (off the output grid) on the mass-spring-damper: fmpy
    records just before and just after the event; so does the runner, by default."""
    table = tmp_path / "f.csv"
    table.write_text("time,f\n0,0\n0.2537,0\n0.2537,5\n1,5\n")
    fmu = fmu_path("MassSpringDamper")
    out, plain = tmp_path / "r.csv", tmp_path / "plain.csv"
    common = ["simulate", fmu, "--interface", "me", "--stop-time", "1", "--step", "0.05",
              "--input-file", table, "--record", "a", "--record", "z"]
    ok(run_runner(*common, "--csv", out))
    ok(run_runner(*common, "--no-event-samples", "--csv", plain))
    signals = np.array([(0.0, 0.0), (0.2537, 0.0), (0.2537, 5.0), (1.0, 5.0)],
                       dtype=[("time", float), ("f", float)])
    ref = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", stop_time=1, output_interval=0.05,
                            input=signals, output=["a", "z"])
    r, p = read(out), read(plain)
    np.testing.assert_allclose(r["time"], ref["time"], atol=1e-12)
    at = np.nonzero(np.isclose(r["time"], 0.2537, atol=1e-12))[0]
    assert len(at) == 2
    # Before: no force (a = -k z / M); after: the force's step of 5 N / 1 kg in a.
    np.testing.assert_allclose(r["a"][at[1]] - r["a"][at[0]], 5.0, rtol=1e-6)
    np.testing.assert_allclose(r["a"][at], ref["a"][at], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(r["z"], ref["z"], rtol=1e-3, atol=1e-6)
    # Off: the output grid only.
    np.testing.assert_allclose(p["time"], np.linspace(0, 1, 21), atol=1e-12)


# ---- rejected steps: rollback and retry -----------------------------------------------------

def test_a_refused_step_is_retried_halved_from_the_saved_state(run_runner, cfmus, tmp_path):
    """Probe refuses steps longer than h_max = 0.03 s: from every grid point t0 + n 0.1 the step
    is rolled back, halved to 0.05 and 0.025 s, then grows again; x = u t exactly, samples stay
    on the grid."""
    out = tmp_path / "r.csv"
    proc = ok(run_runner("-v", "simulate", cfmus["Probe"], "--interface", "cs", "--stop-time",
                         "1", "--step", "0.1", "--min-step", "0.001", "--start", "u=2",
                         "--start", "h_max=0.03",
                         "--record", "x", "--record", "steps", "--record", "restored",
                         "--csv", out))
    r = read(out)
    np.testing.assert_allclose(r["time"], np.linspace(0, 1, 11), atol=1e-12)
    np.testing.assert_allclose(r["x"], 2 * r["time"], atol=1e-12)
    # Each 0.1 s: 0.025 + 0.025 + 0.025 + 0.025 accepted (doubling to 0.05 is refused again).
    np.testing.assert_array_equal(r["steps"], 4 * np.arange(11))
    assert r["restored"][-1] > 0
    assert "40 communication steps" in proc.stderr, proc.stderr


@pytest.mark.parametrize("h_max", [1.0, 0.03])
def test_a_jacobi_run_with_rollback_on_two_threads_equals_the_serial_one(
        run_runner, cfmus, fmu_path, tmp_path, h_max):
    """Rollback (min_step) keeps the exchange serial; on two threads the steps run on the pool
    of runner/src/host/parallel.rs from states saved before each step. Probe refusing no step
    (h_max = 1 s): every step on the threads; refusing the 0.1 s steps (h_max = 0.03 s): the
    first step's units are taken back to their saved states and the run goes on halved (the
    adaptive retry, serial). Either way the CSV is the serial run's, byte for byte."""
    msd = fmu_path("MassSpringDamper")
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'''
        stop_time = 1.0
        step = 0.1
        min_step = 0.001
        master = "jacobi"
        connections = ["p.x -> m1.f", "m1.z -> m2.f", "m2.z -> m3.f"]
        [[instance]]
        name = "p"
        fmu = "{cfmus["Probe"]}"
        interface = "cs"
        start = {{ u = 2.0 }}
        parameters = {{ h_max = {h_max} }}
        ''' + "".join(f'''
        [[instance]]
        name = "m{i}"
        fmu = "{msd}"
        interface = "cs"
        ''' for i in (1, 2, 3)))
    out = {}
    for jobs in (1, 2):
        out[jobs] = tmp_path / f"j{jobs}.csv"
        ok(run_runner("run", scenario, "--jobs", jobs, "--csv", out[jobs]))
    assert out[2].read_bytes() == out[1].read_bytes()
    r = read(out[2])
    assert (r["p.restored"][-1] > 0) == (h_max < 0.1), "steps refused and taken again"
    np.testing.assert_allclose(r["p.x"], 2 * r["time"], atol=1e-12)
    assert np.abs(r["m3.z"]).max() > 0


def test_a_refused_step_below_min_step_or_without_fmu_state_is_a_clear_error(
        run_runner, cfmus, tmp_path):
    proc = run_runner("simulate", cfmus["ProbeNoState"], "--interface", "cs", "--stop-time", "1",
                      "--step", "0.1", "--min-step", "0.001", "--start", "h_max=0.03")
    assert proc.returncode != 0
    assert "cannot get and set their FMU state" in proc.stderr and "ProbeNoState" in proc.stderr
    # Without min_step no state is saved and nothing is retried: the error says so.
    proc = run_runner("simulate", cfmus["Probe"], "--interface", "cs", "--stop-time", "1",
                      "--step", "0.1", "--start", "h_max=0.03")
    assert proc.returncode != 0 and "sets no min_step" in proc.stderr, proc.stderr
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'''
        stop_time = 1.0
        step = 0.1
        min_step = 0.05
        [[instance]]
        name = "p"
        fmu = "{cfmus["Probe"]}"
        interface = "cs"
        parameters = {{ h_max = 0.03 }}
    ''')
    proc = run_runner("run", scenario)
    assert proc.returncode != 0
    assert "even at the smallest step (min_step)" in proc.stderr, proc.stderr


def test_adaptive_master_on_the_stiff_two_mass_system(run_runner, cfmus, tmp_path):
    """The adaptive master against the closed form: accurate, and fewer steps than the fixed
    step that reaches the same accuracy (the bench, W7, measures the ratio)."""
    from two_mass import max_error, scenario, steps_of
    adaptive, fixed = tmp_path / "a.csv", tmp_path / "f.csv"
    (tmp_path / "a.toml").write_text(scenario(cfmus["SpringMass"], adaptive, "adaptive", 1e-4,
                                              tolerance=1e-2, max_step=0.5))
    proc = ok(run_runner("-v", "run", tmp_path / "a.toml"))
    steps, rejected = steps_of(proc.stderr)
    err = max_error(adaptive)
    assert err < 0.1 and rejected > 0, (err, steps, rejected)
    # The same number of fixed steps is less accurate.
    (tmp_path / "f.toml").write_text(scenario(cfmus["SpringMass"], fixed, "gauss-seidel",
                                              10.0 / (steps + rejected)))
    ok(run_runner("run", tmp_path / "f.toml"))
    assert max_error(fixed) > 1.5 * err, (max_error(fixed), err, steps, rejected)


# ---- mixed ModelExchange + CoSimulation -----------------------------------------------------

@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_a_cs_controller_drives_an_me_plant(run_runner, root, tmp_path, master):
    """scenarios/mixed_cart_pendulum.toml: the ModelExchange plant integrated between the
    communication points with the CoSimulation controller's force held is the Gauss-Seidel
    co-simulation of the same two FMUs both as CoSimulation (the plant first: no feedthrough),
    or their Jacobi one, and it balances the pendulum and moves the cart to its set point."""
    source = (root / "scenarios" / "mixed_cart_pendulum.toml").read_text()
    source = source.replace('master = "gauss-seidel"', f'master = "{master}"')
    fmus = root / "target" / "fmus"
    text = source.replace('"../target/fmus/', f'"{fmus}/')
    mixed, all_cs = tmp_path / "mixed.csv", tmp_path / "cs.csv"
    (tmp_path / "mixed.toml").write_text(text)
    (tmp_path / "cs.toml").write_text(text.replace('interface = "me"', 'interface = "cs"'))
    ok(run_runner("run", tmp_path / "mixed.toml", "--csv", mixed, "-o", tmp_path / "m.rrd"))
    ok(run_runner("run", tmp_path / "cs.toml", "--csv", all_cs, "-o", tmp_path / "c.rrd"))
    m, c = read(mixed), read(all_cs)
    np.testing.assert_allclose(m["time"], np.linspace(0, 15, 1501), atol=1e-9)
    np.testing.assert_allclose(m["time"], c["time"], atol=1e-12)
    for v in ("plant.z", "plant.beta", "controller.f"):
        np.testing.assert_allclose(m[v], c[v], atol=2e-4, err_msg=v)
    assert abs(m["plant.beta"][-1] - math.pi) < 0.05 and abs(m["plant.z"][-1] - 1.0) < 0.02
    # The controller is sampled: its force is a staircase at the 10 ms points (held, then
    # recomputed), not the delay-free ModelExchange loop.
    all_me = tmp_path / "me.csv"
    (tmp_path / "me.toml").write_text(text.replace('interface = "cs"', 'interface = "me"'))
    ok(run_runner("run", tmp_path / "me.toml", "--csv", all_me, "-o", tmp_path / "e.rrd",
                  "--no-event-samples"))
    e = read(all_me)
    np.testing.assert_allclose(e["time"], m["time"], atol=1e-12)
    assert np.abs(m["controller.f"] - e["controller.f"]).max() > 1e-6


def test_mixed_systems_refuse_the_adaptive_master(run_runner, root, tmp_path):
    text = (root / "scenarios" / "mixed_cart_pendulum.toml").read_text()
    text = text.replace('"../target/fmus/', f'"{root / "target" / "fmus"}/')
    text = text.replace('master = "gauss-seidel"', 'master = "adaptive"')
    (tmp_path / "a.toml").write_text(text)
    proc = run_runner("run", tmp_path / "a.toml", "--csv", tmp_path / "a.csv", "-o",
                      tmp_path / "a.rrd")
    assert proc.returncode != 0 and "ModelExchange instances" in proc.stderr, proc.stderr
