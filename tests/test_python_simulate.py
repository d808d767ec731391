"""fmi_runner.simulate against fmpy.simulate_fmu and against `runner simulate`.

CoSimulation: the same fmi2DoStep calls on the same FMU as fmpy makes, so the arrays are equal bit
for bit. ModelExchange: our dopri5 against fmpy's CVode, both tight (as test_runner_vs_fmpy.py).
The same call as the CLI gives the same numbers (its CSV holds the shortest round-trip text of
every float, so parsing it back is exact). A third-party FMU (PythonFMU, built here) runs in the
same interpreter without LD_PRELOAD: libpython is already loaded.
"""
import csv
import math
import pathlib
import sys
import warnings
import zipfile

import fmpy
import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")

# PyLag.fmu built by PythonFMU (x(t) = u + (x0 - u) e^(-t/T)), the fixture of the CLI tests.
from test_third_party import pylag_fmu  # noqa: E402,F401

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "cfmu"))
from build import build_fmu  # noqa: E402

CS_CASES = {
    # model: (stop time [s], start values, output interval [s])
    "MassSpringDamper": (5.0, {"f": 1.0, "M": 2.0}, 0.01),
    "CartPendulum": (5.0, {"beta": 2.5, "z_dot": 0.2}, 0.01),
    "RateGyroscope": (2.0, {}, 0.005),
    "CartPendulumLinear": (3.0, {"beta": 0.1}, 0.01),
}


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


@pytest.mark.parametrize("model", sorted(CS_CASES))
def test_co_simulation_equals_fmpy_bit_for_bit(model, fmu_path):
    stop, start, h = CS_CASES[model]
    fmu = fmu_path(model)
    ours = fmi_runner.simulate(fmu, fmi_type="CoSimulation", stop_time=stop,
                               output_interval=h, start_values=start)
    theirs = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=stop, output_interval=h,
                               start_values=start)
    assert isinstance(ours, np.ndarray) and ours.ndim == 1 and ours.flags.c_contiguous
    assert ours.dtype.names == theirs.dtype.names, (ours.dtype.names, theirs.dtype.names)
    assert ours.dtype.names[0] == "time"
    assert len(ours) == len(theirs) == round(stop / h) + 1
    for name in ours.dtype.names:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)


@pytest.mark.parametrize("model, start", [("MassSpringDamper", {"f": 1.0}),
                                          ("CartPendulum", {"beta": 2.5, "z_dot": 0.2})])
def test_model_exchange_is_close_to_fmpy_cvode(model, start, fmu_path):
    fmu = fmu_path(model)
    ours = fmi_runner.simulate(fmu, fmi_type="ModelExchange", stop_time=5.0,
                               output_interval=0.01, relative_tolerance=1e-10, start_values=start)
    theirs = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", stop_time=5.0,
                               output_interval=0.01, relative_tolerance=1e-12,
                               start_values=start)
    # fmpy may add rows at events; compare at the common output times.
    _, i_ours, i_theirs = np.intersect1d(ours["time"], theirs["time"], return_indices=True)
    assert len(i_ours) >= 0.95 * len(ours)
    for name in ours.dtype.names[1:]:
        a, b = ours[name][i_ours], theirs[name][i_theirs]
        assert np.all(np.abs(a - b) <= 1e-7 + 1e-7 * np.abs(b)), (name, np.abs(a - b).max())


def test_same_numbers_and_files_as_the_cli(fmu_path, run_runner, tmp_path):
    fmu = fmu_path("CartPendulum")
    cli_csv = tmp_path / "cli.csv"
    proc = run_runner("simulate", fmu, "--stop-time", 2, "--step", 0.01, "--tolerance", 1e-9,
                      "--start", "beta=2.9", "--csv", cli_csv)
    assert proc.returncode == 0, proc.stderr
    py_csv, py_rrd = tmp_path / "py.csv", tmp_path / "py.rrd"
    ours = fmi_runner.simulate(fmu, stop_time=2.0, output_interval=0.01,
                               relative_tolerance=1e-9, start_values={"beta": 2.9},
                               csv=py_csv, rrd=py_rrd)
    header, cli = read_csv(cli_csv)
    assert list(ours.dtype.names) == header
    for j, name in enumerate(header):
        np.testing.assert_array_equal(ours[name], cli[:, j], err_msg=name)
    assert py_csv.read_text() == cli_csv.read_text()
    assert py_rrd.stat().st_size > 1000


def test_inputs_as_fmpy_takes_them(fmu_path):
    """A force table with a jump, as a structured array, drives both the same way."""
    fmu = fmu_path("MassSpringDamper")
    signal = np.array([(0.0, 0.0), (1.0, 2.0), (2.0, 2.0), (2.0, -1.0), (10.0, -1.0)],
                      dtype=[("time", np.float64), ("f", np.float64)])
    ours = fmi_runner.simulate(fmu, fmi_type="CoSimulation", stop_time=4.0,
                               output_interval=0.01, input=signal, output=["z", "v"])
    theirs = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=4.0,
                               output_interval=0.01, input=signal, output=["z", "v"])
    assert ours.dtype.names == ("time", "z", "v")
    for name in ours.dtype.names:
        np.testing.assert_allclose(ours[name], theirs[name], rtol=1e-9, atol=1e-12)
    assert abs(ours["z"][-1]) > 0.05  # the input did act


def test_defaults_come_from_the_default_experiment(fmu_path):
    fmu = fmu_path("MassSpringDamper")
    md = fmpy.read_model_description(fmu)
    result = fmi_runner.simulate(fmu)
    de = md.defaultExperiment
    stop = de.stopTime if de is not None and de.stopTime is not None else 1.0
    assert result["time"][0] == 0.0
    assert result["time"][-1] == pytest.approx(float(stop), abs=1e-9)


def test_a_third_party_fmu_equals_fmpy_and_the_closed_form(pylag_fmu):
    T, x0, u = 0.5, 1.0, 2.0
    start = {"T": T, "x0": x0, "u": u}
    ours = fmi_runner.simulate(pylag_fmu, stop_time=2.0, output_interval=0.1,
                               start_values=start)
    theirs = fmpy.simulate_fmu(pylag_fmu, stop_time=2.0, output_interval=0.1,
                               start_values=start)
    assert ours.dtype.names == theirs.dtype.names == ("time", "x", "n_steps")
    for name in ours.dtype.names:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)
    for t, x in zip(ours["time"][1:], ours["x"][1:]):
        assert x == pytest.approx(u + (x0 - u) * math.exp(-t / T), abs=1e-12)
    assert ours["n_steps"][-1] == 20


def test_a_model_ending_the_run_warns_and_keeps_the_samples(fmu_path):
    """The cart leaves its rail (z_max) under a constant force: terminated, not an error."""
    fmu = fmu_path("MassSpringDamper")
    with pytest.warns(fmi_runner.TerminatedWarning, match="ended the simulation"):
        result = fmi_runner.simulate(fmu, fmi_type="CoSimulation", stop_time=50.0,
                                     output_interval=0.01,
                                     start_values={"f": 100.0, "k": 0.0})
    assert 0.0 < result["time"][-1] < 50.0
    assert np.all(np.isfinite(result["z"]))


@pytest.mark.parametrize("kwargs, exception, words", [
    ({"fmi_type": "Both"}, fmi_runner.ScenarioError, ["fmi_type", "Both"]),
    ({"solver": "lsoda"}, fmi_runner.ScenarioError, ["solver", "lsoda"]),
    ({"stop_time": -1.0}, fmi_runner.ScenarioError, ["stop time -1"]),
    ({"output_interval": 0.0}, fmi_runner.ScenarioError, ["step must be positive"]),
    ({"start_values": {"nope": 1.0}}, fmi_runner.ScenarioError, ["nope"]),
    ({"start_values": {"M": "heavy"}}, fmi_runner.ScenarioError, ["M", "heavy"]),
    ({"start_values": {"M": [1.0]}}, TypeError, ["start_values"]),
    ({"start_values": {"M": -1.0}}, fmi_runner.FmuError, ["M"]),
    ({"output": ["nope*"]}, fmi_runner.ScenarioError, ["nope*"]),
    ({"input": [1, 2]}, TypeError, ["input", "structured"]),
    ({"input": np.zeros(2, dtype=[("f", "f8"), ("time", "f8")])}, fmi_runner.ScenarioError,
     ["time"]),
    ({"input": np.array([(1.0, 0.0), (0.0, 1.0)], dtype=[("time", "f8"), ("f", "f8")])},
     fmi_runner.ScenarioError, ["before"]),
    ({"input": np.array([(0.0, 0.0)], dtype=[("time", "f8"), ("z", "f8")])},
     fmi_runner.ScenarioError, ["z", "not an input"]),
    ({"stop_time": "soon"}, fmi_runner.ScenarioError, ["stop_time", "soon"]),
    ({"csv": 3}, TypeError, ["csv"]),
    ({"csv": "/proc/no/such/dir/x.csv"}, fmi_runner.RecordError, ["/proc/no/such/dir"]),
])
def test_each_bad_argument_gets_its_exception(fmu_path, kwargs, exception, words):
    fmu = fmu_path("MassSpringDamper")
    args = {"stop_time": 1.0, **kwargs}
    with pytest.raises(exception) as info:
        fmi_runner.simulate(fmu, **args)
    assert issubclass(exception, TypeError) or isinstance(info.value, fmi_runner.Error)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_bad_fmus_raise_load_errors(tmp_path):
    with pytest.raises(fmi_runner.LoadError, match="file not found"):
        fmi_runner.simulate(tmp_path / "missing.fmu")
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    with pytest.raises(fmi_runner.LoadError, match="junk.fmu"):
        fmi_runner.simulate(junk)
    with pytest.raises(TypeError, match="fmu"):
        fmi_runner.simulate(42)


def test_a_failure_after_the_start_keeps_the_samples_before_it(fmu_path):
    """CoSimulation with a step the FMU refuses mid-run would be ideal; here the FMU's error at
    initialisation: the exception carries the (empty) result, never a crash."""
    fmu = fmu_path("MassSpringDamper")
    with pytest.raises(fmi_runner.FmuError) as info:
        fmi_runner.simulate(fmu, stop_time=1.0, start_values={"M": -1.0})
    result = info.value.result
    assert result.dtype.names[0] == "time" and len(result) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fmi_runner.simulate(fmu, stop_time=1.0)  # and the package still works


# ---- Integer and Boolean fields --------------------------------------------------------------

@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory):
    """tests/cfmu's Probe: Real x (x' = u), Integer n_out = n_in and steps (CS steps taken),
    Boolean b_out = b_in."""
    return str(build_fmu("Probe", tmp_path_factory.mktemp("probe")))


PROBE_START = {"u": 2.0, "n_in": -7, "b_in": True}


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_integer_and_boolean_fields_have_fmpys_dtypes(probe_fmu, fmi_type):
    """fmpy gives Integer (and Enumeration) as int32, Boolean as bool, Real as float64."""
    kwargs = dict(fmi_type=fmi_type, stop_time=1.0, output_interval=0.1,
                  start_values=PROBE_START)
    ours = fmi_runner.simulate(probe_fmu, **kwargs)
    theirs = fmpy.simulate_fmu(probe_fmu, **kwargs)
    assert ours.dtype == theirs.dtype, (ours.dtype, theirs.dtype)
    assert ours.dtype["n_out"] == np.int32 and ours.dtype["b_out"] == np.bool_
    assert ours.dtype["x"] == np.float64
    assert len(ours) == len(theirs) == 11
    assert ours["n_out"].tolist() == [-7] * 11 and ours["b_out"].all()
    for name in ["time", "n_out", "restored", "b_out"] + (
            ["x", "x_alias", "steps"] if fmi_type == "CoSimulation" else []):
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)
    if fmi_type == "CoSimulation":
        assert ours["steps"].tolist() == list(range(11))
    else:
        np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-9)
    # The array is one packed C-contiguous block, as fmpy's.
    assert ours.flags.c_contiguous and ours.dtype.itemsize == theirs.dtype.itemsize


@pytest.fixture(scope="module")
def probe_enum_fmu(probe_fmu, tmp_path_factory):
    """Probe with its Integer output n_out declared an Enumeration (read with fmi2GetInteger,
    as FMI 2.0 section 2.2.3 has it): the same library, another modelDescription.xml."""
    out = tmp_path_factory.mktemp("probe_enum") / "ProbeEnum.fmu"
    with zipfile.ZipFile(probe_fmu) as z_in, zipfile.ZipFile(out, "w") as z_out:
        for item in z_in.infolist():
            data = z_in.read(item)
            if item.filename == "modelDescription.xml":
                xml = data.decode()
                n_out = xml.index('name="n_out"')
                element = xml.index("<Integer/>", n_out)
                xml = xml[:element] + '<Enumeration declaredType="Gear"/>' + \
                    xml[element + len("<Integer/>"):]
                xml = xml.replace("  <ModelVariables>", (
                    '  <TypeDefinitions><SimpleType name="Gear"><Enumeration>'
                    '<Item name="reverse" value="-1"/><Item name="first" value="1"/>'
                    '<Item name="second" value="2"/></Enumeration></SimpleType>'
                    "</TypeDefinitions>\n  <ModelVariables>"), 1)
                data = xml.encode()
            z_out.writestr(item, data)
    return str(out)


def test_an_enumeration_field_is_int32_as_fmpys(probe_enum_fmu):
    kwargs = dict(fmi_type="CoSimulation", stop_time=1.0, output_interval=0.1,
                  start_values={"n_in": 2})
    ours = fmi_runner.simulate(probe_enum_fmu, **kwargs)
    theirs = fmpy.simulate_fmu(probe_enum_fmu, **kwargs)
    types = {v.name: v.type for v in fmpy.read_model_description(probe_enum_fmu).modelVariables}
    assert types["n_out"] == "Enumeration"
    assert ours.dtype == theirs.dtype and ours.dtype["n_out"] == np.int32
    assert ours["n_out"].tolist() == theirs["n_out"].tolist() == [2] * 11


def test_run_gives_the_same_dtypes_and_an_all_real_result_stays_float64(probe_fmu, fmu_path):
    scenario = {"stop_time": 1.0, "step": 0.1,
                "instance": [{"name": "probe", "fmu": probe_fmu, "interface": "cs",
                              "start": PROBE_START}]}
    ran = fmi_runner.run(scenario)
    simulated = fmi_runner.simulate(probe_fmu, fmi_type="CoSimulation", stop_time=1.0,
                                    output_interval=0.1, start_values=PROBE_START)
    assert ran.dtype.names == ("time",) + tuple(f"probe.{n}" for n in simulated.dtype.names[1:])
    for name in simulated.dtype.names[1:]:
        assert ran.dtype[f"probe.{name}"] == simulated.dtype[name], name
        np.testing.assert_array_equal(ran[f"probe.{name}"], simulated[name], err_msg=name)
    # A failure keeps its samples with their dtypes too (a step longer than h_max: discarded).
    with pytest.raises(fmi_runner.FmuError, match="h_max") as caught:
        fmi_runner.simulate(probe_fmu, fmi_type="CoSimulation", stop_time=1.0,
                            output_interval=0.1, start_values={**PROBE_START, "h_max": 0.05})
    assert caught.value.result.dtype == simulated.dtype
    assert caught.value.result["n_out"].tolist() == [-7]
    # A model of Reals only is all <f8 (a view of one float64 block, as before).
    result = fmi_runner.simulate(fmu_path("MassSpringDamper"), stop_time=0.1)
    assert {result.dtype[n] for n in result.dtype.names} == {np.dtype("<f8")}
