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
import os
import pathlib
import tomllib
import zipfile

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssv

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


def parameter_set(ssp, tmp_path):
    """The exported .ssv, as fmpy's `parameter_set` (fmpy does not apply SSD bindings)."""
    with zipfile.ZipFile(ssp) as z:
        z.extract("resources/parameters.ssv", tmp_path)
    return read_ssv(str(tmp_path / "resources" / "parameters.ssv"))


def test_fmpy_simulates_our_exported_ssp_to_the_runners_numbers(run_runner, fmu_path, tmp_path):
    toml = gyroscopes(tmp_path, fmu_path)
    scenario = tomllib.loads(toml.read_text())
    ssp = export(run_runner, toml, tmp_path / "gyroscopes.ssp")
    ours_csv = tmp_path / "ours.csv"
    proc = run_runner("run", toml, "--csv", ours_csv)
    assert proc.returncode == 0, proc.stderr
    ours = read_csv(ours_csv)

    # read_ssd validates SystemStructure.ssd against the SSP 1.0 schemas first.
    theirs = simulate_ssp(str(ssp), stop_time=scenario["stop_time"], step_size=scenario["step"],
                          parameter_set=parameter_set(ssp, tmp_path))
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
    theirs = simulate_ssp(str(ssp), stop_time=scenario["stop_time"], step_size=scenario["step"],
                          parameter_set=parameter_set(ssp, tmp_path))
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
