"""The shipped scenarios (scenarios/*.toml) reach their goals, read back from the `.rrd` the run
wrote (rerun-sdk of the recorder's version); the run's CSV must hold the same samples.

The goals come from the physics (MODELS.md): the balanced pendulum upright with the cart at its
set point, the mass-spring-damper at rest at z = F / k, the rate gyroscope's output at its scale
factor e_out / omega = K_s I_R Omega / k (Eq. 2.17). The numbers are read from the scenario files
and the FMUs' modelDescription.xml, not repeated here.
"""
import csv
import math
import pathlib
import tomllib

import fmpy
import numpy as np
import pytest

from rrd_reader import scalar_series

SCENARIOS = pathlib.Path(__file__).resolve().parent.parent / "scenarios"


def load(name):
    path = SCENARIOS / f"{name}.toml"
    with open(path, "rb") as f:
        return path, tomllib.load(f)


def run(run_runner, tmp_path, path):
    out = tmp_path / f"{path.stem}.csv"
    rrd = tmp_path / f"{path.stem}.rrd"
    proc = run_runner("run", path, "--csv", out, "--output", rrd)
    assert proc.returncode == 0, proc.stderr
    assert rrd.is_file() and rrd.stat().st_size > 0
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    from_csv = {name: data[:, i] for i, name in enumerate(rows[0])}
    # The goals are read from the recording: /<instance>/<variable> on sim_time (ns resolution).
    result = {"time": from_csv["time"]}
    for name in rows[0][1:]:
        instance, variable = name.split(".", 1)
        t, values = scalar_series(rrd, f"/{instance}/{variable}")
        assert np.allclose(t, from_csv["time"], rtol=0, atol=1e-9), name
        assert np.array_equal(values, from_csv[name]), f"{name}: the .rrd and the CSV differ"
        result[name] = values
    return result


def start_value(fmu, name):
    md = fmpy.read_model_description(fmu)
    return float(next(v for v in md.modelVariables if v.name == name).start)


def instance(scenario, name):
    return next(i for i in scenario["instance"] if i["name"] == name)


def input_to(scenario, target):
    return next(i for i in scenario.get("input", []) if i["to"] == target)


def test_cart_pendulum_is_balanced_at_its_set_point(run_runner, tmp_path):
    path, scenario = load("cart_pendulum")
    result = run(run_runner, tmp_path, path)
    assert result["time"][-1] == pytest.approx(scenario["stop_time"])
    z_ref = input_to(scenario, "controller.z_ref")["after"]
    beta, z = result["plant.beta"], result["plant.z"]
    # Released away from upright, it ends upright within 0.05 rad, the cart at its set point.
    assert abs(beta[0] - math.pi) > 0.1
    assert abs(beta[-1] - math.pi) < 0.05, beta[-1]
    assert abs(z[-1] - z_ref) < 0.05, z[-1]
    # It stayed balanced over the last second (not passing through upright by chance).
    last = result["time"] > scenario["stop_time"] - 1.0
    assert np.all(np.abs(beta[last] - math.pi) < 0.05)
    # The controller respected its force limit.
    f_max = start_value(str((path.parent / instance(scenario, "controller")["fmu"]).resolve()),
                        "f_max")
    assert np.all(np.abs(result["controller.f"]) <= f_max + 1e-9)


def test_mass_spring_damper_comes_to_rest_at_f_over_k(run_runner, tmp_path):
    path, scenario = load("mass_spring_damper")
    result = run(run_runner, tmp_path, path)
    plant = instance(scenario, "plant")
    force = input_to(scenario, "plant.f")["after"]
    k = plant["parameters"]["k"]
    z = result["plant.z"]
    assert abs(z[-1] - force / k) < 1e-3, (z[-1], force / k)
    assert abs(result["plant.v"][-1]) < 1e-3
    # Before the step the cart rests at 0.
    step_time = input_to(scenario, "plant.f")["time"]
    assert np.all(np.abs(z[result["time"] <= step_time]) < 1e-12)


def test_rate_gyroscope_output_reaches_its_scale_factor(run_runner, tmp_path):
    path, scenario = load("rate_gyroscope")
    result = run(run_runner, tmp_path, path)
    gyro = instance(scenario, "gyro")
    fmu = str((path.parent / gyro["fmu"]).resolve())
    p = {name: gyro.get("parameters", {}).get(name, start_value(fmu, name))
         for name in ["K_s", "I_R", "Omega", "k"]}
    scale = p["K_s"] * p["I_R"] * p["Omega"] / p["k"]  # Eq. 2.17 [V/(rad/s)]
    omega = input_to(scenario, "gyro.omega")["after"]
    e_out = result["gyro.e_out"][-1]
    assert e_out / omega == pytest.approx(scale, rel=1e-3), (e_out, omega, scale)
    # The gimbal stayed in the validity region |theta| <= 0.1 rad.
    assert np.all(np.abs(result["gyro.theta"]) <= 0.1)
