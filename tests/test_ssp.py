"""SSP out and back in: `runner export-ssp` writes a standard SSP 1.0 archive that fmpy.ssp
validates against the SSP schemas and simulates to the runner's numbers, and that `runner run`
reads back to the TOML's results bit for bit.

fmpy.ssp (SSP.md section 7) is a fixed-step Jacobi master that feeds 0.0 to every connected
input in its first step, reads outputs right after each fmi2DoStep, and records the values after
the step t -> t + h in its row t. The runner propagates the outputs of t0 (after initialisation)
in feedthrough order at every communication point. The two agree exactly on a system whose
connected outputs start at 0 and whose units have no direct feedthrough: two rate gyroscopes
driving each other through their gimbal rates (each one's theta_dot is the other's case turn
rate omega), the first released from a deflected gimbal. Measured: the two agree to a few ulp
(the runner steps t0 + n h, fmpy accumulates t += h).
"""
import csv
import pathlib
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest

SCENARIOS = pathlib.Path(__file__).resolve().parent.parent / "scenarios"


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def gyroscopes(tmp_path, fmu_path):
    path = tmp_path / "gyroscopes.toml"
    path.write_text(f"""
stop_time = 0.5
step = 0.001
master = "jacobi"
connections = ["a.theta_dot -> b.omega", "b.theta_dot -> a.omega"]
[[instance]]
name = "a"
fmu = "{fmu_path('RateGyroscope')}"
interface = "cs"
parameters = {{ Omega = 50.0, K_s = 5 }}
start = {{ theta = 0.1 }}
[[instance]]
name = "b"
fmu = "{fmu_path('RateGyroscope')}"
interface = "cs"
parameters = {{ Omega = 50.0, d = 0.01 }}
""")
    return path


def export(run_runner, scenario, out):
    proc = run_runner("export-ssp", scenario, out)
    assert proc.returncode == 0, proc.stderr
    assert zipfile.is_zipfile(out)
    return out


# fmpy.ssp in a fresh interpreter. In one process, fmpy's C logger proxy keeps the Python
# logger of the last `simulate_fmu(..., logger=...)` in a global; once that callback is
# collected, fmpy.ssp's instances (with fmpy's default callbacks) call freed memory when an FMU
# logs, a crash of fmpy's own (seen here after tests/test_physics.py).
FMPY_SSP = """
import os, sys, tempfile, zipfile
import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssv
ssp, stop, step, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
with tempfile.TemporaryDirectory() as d:
    # The exported .ssv as fmpy's parameter_set (fmpy does not apply SSD bindings).
    with zipfile.ZipFile(ssp) as z:
        z.extract("resources/parameters.ssv", d)
    parameters = read_ssv(os.path.join(d, "resources", "parameters.ssv"))
np.save(out, simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=parameters))
"""


def fmpy_ssp(ssp, stop_time, step_size, tmp_path):
    """fmpy.ssp.simulation.simulate_ssp on our SSP, with its .ssv as the parameter set."""
    out = tmp_path / f"{ssp.stem}.fmpy.npy"
    proc = subprocess.run([sys.executable, "-c", FMPY_SSP, str(ssp), str(stop_time),
                           str(step_size), str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return np.load(out)


def test_fmpy_simulates_our_exported_ssp_to_the_runners_numbers(run_runner, fmu_path, tmp_path):
    toml = gyroscopes(tmp_path, fmu_path)
    scenario = tomllib.loads(toml.read_text())
    ssp = export(run_runner, toml, tmp_path / "gyroscopes.ssp")
    ours_csv = tmp_path / "ours.csv"
    proc = run_runner("run", toml, "--csv", ours_csv)
    assert proc.returncode == 0, proc.stderr
    ours = read_csv(ours_csv)

    # fmpy's read_ssd validates SystemStructure.ssd against the SSP 1.0 schemas first.
    theirs = fmpy_ssp(ssp, scenario["stop_time"], scenario["step"], tmp_path)
    n = len(ours["time"]) - 1
    assert len(theirs) >= n
    theirs = theirs[:n]
    assert np.allclose(theirs["time"], ours["time"][:-1], rtol=0, atol=1e-9)
    for name in ["a.theta", "a.theta_dot", "a.e_out", "b.theta", "b.theta_dot", "b.e_out"]:
        # Our value at t + h against fmpy's row t.
        scale = np.max(np.abs(ours[name]))
        assert scale > 1e-3, f"{name} stays at rest: the comparison would show nothing"
        err = np.max(np.abs(ours[name][1:] - theirs[name]))
        assert err <= 1e-12 * scale, f"{name}: max |runner - fmpy.ssp| = {err} (scale {scale})"
    # A stable coupling (rotor spin 50 rad/s, against the gimbal damping): both come to rest.
    assert abs(ours["a.theta"][-1]) < 1e-6 and abs(ours["b.theta"][-1]) < 1e-6
    # The parameters reached fmpy through the .ssv: e_out = K_s theta with a's K_s = 5.
    assert np.allclose(theirs["a.e_out"], 5 * theirs["a.theta"], rtol=1e-12, atol=0)


def test_the_cart_pendulum_exported_and_read_back_gives_the_tomls_results_bit_for_bit(
        run_runner, tmp_path):
    toml = SCENARIOS / "cart_pendulum_cs.toml"
    scenario = tomllib.loads(toml.read_text())
    ssp = export(run_runner, toml, tmp_path / "cart_pendulum.ssp")
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
    assert {"SystemStructure.ssd", "resources/parameters.ssv", "resources/CartPendulum.fmu",
            "resources/StateFeedback.fmu"} <= names

    results = []
    for source, name in [(toml, "toml"), (ssp, "ssp")]:
        out = tmp_path / f"{name}.csv"
        rrd = tmp_path / f"{name}.rrd"
        proc = run_runner("run", source, "--csv", out, "--output", rrd)
        assert proc.returncode == 0, proc.stderr
        results.append(out.read_bytes())
    assert results[0] == results[1], "the SSP run differs from the TOML run"

    # And it is the balanced pendulum: upright, the cart at z_ref.
    ours = read_csv(tmp_path / "ssp.csv")
    z_ref = next(i for i in scenario["instance"] if i["name"] == "controller")["start"]["z_ref"]
    assert abs(ours["plant.beta"][-1] - np.pi) < 0.05
    assert abs(ours["plant.z"][-1] - z_ref) < 0.05

    # fmpy runs the same archive; its master delays the controller by one step, and the
    # pendulum is balanced all the same.
    theirs = fmpy_ssp(ssp, scenario["stop_time"], scenario["step"], tmp_path)
    assert abs(theirs["plant.beta"][-1] - np.pi) < 0.05
    assert abs(theirs["plant.z"][-1] - z_ref) < 0.05


def test_an_ssp_error_is_one_line_naming_the_file_element_and_attribute(run_runner, fmu_path,
                                                                       tmp_path):
    ssp = tmp_path / "broken.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="broken"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="Root"><ssd:Elements>
    <ssd:Component name="m" source="resources/MassSpringDamper.fmu" implementation="CoSimulation">
      <ssd:Connectors><ssd:Connector name="z" kind="input"/></ssd:Connectors>
    </ssd:Component>
  </ssd:Elements></ssd:System>
</ssd:SystemStructureDescription>
""")
        z.write(fmu_path("MassSpringDamper"), "resources/MassSpringDamper.fmu")
    proc = run_runner("run", ssp, "--csv", tmp_path / "out.csv")
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert f"{ssp}: SystemStructure.ssd:7: <ssd:Connector> attribute 'kind': 'input' differs " \
           "from the causality 'output' of z" in lines[0], lines[0]
    assert not (tmp_path / "out.csv").exists()


def test_a_signal_that_ssp_cannot_hold_is_refused_by_name(run_runner, tmp_path):
    out = tmp_path / "x.ssp"
    proc = run_runner("export-ssp", SCENARIOS / "cart_pendulum.toml", out)
    assert proc.returncode != 0
    assert "input to 'controller.z_ref': SSP 1.0 has no signal sources" in proc.stderr, proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("verbose", [False, True])
def test_unknown_annotations_are_one_note_per_type_at_verbose(run_runner, fmu_path, tmp_path,
                                                              verbose):
    ssp = tmp_path / "annotated.ssp"
    annotation = '<ssd:Annotations><ssc:Annotation type="com.example.{}"><x/></ssc:Annotation>' \
                 '</ssd:Annotations>'
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="annotated"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="Root"><ssd:Elements>
    <ssd:Component name="m" source="resources/MassSpringDamper.fmu">{annotation.format("a")}
    </ssd:Component>
    <ssd:Component name="n" source="resources/MassSpringDamper.fmu">{annotation.format("a")}
    </ssd:Component>
  </ssd:Elements>{annotation.format("b")}</ssd:System>
  <ssd:DefaultExperiment stopTime="0.1"/>
</ssd:SystemStructureDescription>
""")
        z.write(fmu_path("MassSpringDamper"), "resources/MassSpringDamper.fmu")
    args = ["-v"] if verbose else []
    proc = run_runner(*args, "run", ssp, "--csv", tmp_path / "out.csv")
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stderr.splitlines() if line.startswith("note: ")]
    if verbose:
        assert notes == [
            "note: ignored 2 annotation(s) of type 'com.example.a' (unknown to the runner)",
            "note: ignored 1 annotation(s) of type 'com.example.b' (unknown to the runner)",
        ], proc.stderr
    else:
        assert notes == []
    assert read_csv(tmp_path / "out.csv")["time"][-1] == pytest.approx(0.1)


def test_integer_and_boolean_mappings_through_a_nested_system(run_runner, tmp_path):
    """Probe (tests/cfmu) passes n_in to n_out and b_in to b_out, and counts its steps: p1's
    step count, mapped twice on the way into p2 (the maps compose), comes out of p2."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "cfmu"))
    from build import build_fmu
    probe = build_fmu("Probe", tmp_path)
    ssp = tmp_path / "mapped.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="mapped"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="Root">
    <ssd:Elements>
      <ssd:Component name="p1" source="resources/Probe.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="steps" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b_out" kind="output"><ssc:Boolean/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:System name="Sub">
        <ssd:Connectors>
          <ssd:Connector name="n" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b" kind="input"/>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="p2" source="resources/Probe.fmu" implementation="CoSimulation">
            <ssd:Connectors>
              <ssd:Connector name="n_in" kind="input"/><ssd:Connector name="b_in" kind="input"/>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="n" endElement="p2" endConnector="n_in">
            <ssc:IntegerMappingTransformation><ssc:MapEntry source="10" target="-1"/>
            </ssc:IntegerMappingTransformation>
          </ssd:Connection>
          <ssd:Connection startConnector="b" endElement="p2" endConnector="b_in"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="p1" startConnector="steps" endElement="Sub" endConnector="n">
        <ssc:IntegerMappingTransformation>
          <ssc:MapEntry source="1" target="10"/><ssc:MapEntry source="2" target="20"/>
          <ssc:MapEntry source="3" target="30"/>
        </ssc:IntegerMappingTransformation>
      </ssd:Connection>
      <ssd:Connection startElement="Sub" startConnector="b" endElement="p1" endConnector="b_out">
        <ssc:BooleanMappingTransformation><ssc:MapEntry source="false" target="true"/>
        </ssc:BooleanMappingTransformation>
      </ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.1">
    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
      <osp:FixedStepAlgorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
          baseStepSize="0.01"/>
    </ssc:Annotation></ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
""")
        z.write(probe, "resources/Probe.fmu")
    out = tmp_path / "out.csv"
    proc = run_runner("run", ssp, "--csv", out)
    assert proc.returncode == 0, proc.stderr
    result = read_csv(out)
    steps, n_out = result["p1.steps"], result["Sub_p2.n_out"]
    assert len(steps) == 11 and list(steps) == list(range(11)), "the OSP step of 10 ms"
    # The two maps composed: 1 -> 10 -> -1, and 10 passes the first unmapped to become -1.
    mapped = {1: -1, 2: 20, 3: 30, 10: -1}
    assert list(n_out) == [mapped.get(int(k), int(k)) for k in steps]
    assert list(result["p1.b_out"]) == [0] * 11
    assert list(result["Sub_p2.b_out"]) == [1] * 11, "false mapped to true"


def test_the_hand_written_ssd_is_valid_ssp_and_runs_like_its_toml(run_runner, fmu_path, tmp_path):
    """scenarios/cart_pendulum.ssd, a bare SSD with its .ssv beside it, is valid against the SSP
    1.0 schemas (as fmpy ships them) and gives the numbers of the same system written as TOML."""
    from lxml import etree
    from fmpy.ssp.ssd import validate_tree
    validate_tree(etree.parse(str(SCENARIOS / "cart_pendulum.ssd")).getroot(),
                  "SystemStructureDescription.xsd")
    validate_tree(etree.parse(str(SCENARIOS / "cart_pendulum.ssv")).getroot(),
                  "SystemStructureParameterValues.xsd")

    toml = tmp_path / "cart_pendulum.toml"
    toml.write_text(f"""
stop_time = 15.0
step = 0.01
solver = "dopri5"
tolerance = 1e-8
connections = ["plant.z -> controller.z", "plant.z_dot -> controller.z_dot",
               "plant.beta -> controller.beta", "plant.beta_dot -> controller.beta_dot",
               "controller.f -> plant.f"]
[[instance]]
name = "plant"
fmu = "{fmu_path('CartPendulum')}"
interface = "me"
start = {{ beta = 2.9415926535897931 }}
[[instance]]
name = "controller"
fmu = "{fmu_path('StateFeedback')}"
interface = "me"
parameters = {{ beta_ref = 3.1415926535897931 }}
start = {{ z_ref = 1.0 }}
""")
    outputs = []
    for source in [SCENARIOS / "cart_pendulum.ssd", toml]:
        out = tmp_path / f"{source.suffix[1:]}.csv"
        proc = run_runner("run", source, "--csv", out)
        assert proc.returncode == 0, proc.stderr
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1]
    result = read_csv(tmp_path / "ssd.csv")
    assert abs(result["plant.beta"][0] - (np.pi - 0.2)) < 1e-12
    assert abs(result["plant.beta"][-1] - np.pi) < 0.05 and abs(result["plant.z"][-1] - 1.0) < 0.05
