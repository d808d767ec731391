"""fmi_runner.run: a scenario dict gives what `runner run` gives for the same TOML, bit for bit.

The system is scenarios/cart_pendulum.toml (StateFeedback balancing CartPendulum, both
ModelExchange, one ODE system) cut to 3 s. The CLI's CSV holds the shortest round-trip text of
each float, so parsing it back is exact and the comparison can be one of equality.
"""
import copy
import csv
import tomllib

import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


@pytest.fixture(scope="module")
def cart_pendulum(root, fmu_path):
    """The scenario as a dict (paths absolute, 3 s, no output files)."""
    fmu_path("CartPendulum"), fmu_path("StateFeedback")  # fail clearly when not packaged
    path = root / "scenarios" / "cart_pendulum.toml"
    scenario = tomllib.loads(path.read_text())
    for instance in scenario["instance"]:
        instance["fmu"] = str((path.parent / instance["fmu"]).resolve())
    scenario["stop_time"] = 3.0
    del scenario["output"]
    return scenario


def toml_text(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_text(v)}" for k, v in value.items()) + " }"
    raise TypeError(value)


def write_toml(scenario, path):
    """The dict as a TOML file (what a user would have written)."""
    lines = []
    tables = {}
    for key, value in scenario.items():
        if isinstance(value, list) and value and isinstance(value[0], dict):
            tables[key] = value
        elif isinstance(value, dict):
            tables[key] = value
        else:
            lines.append(f"{key} = {toml_text(value)}")
    for key, value in tables.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {toml_text(v)}" for k, v in value.items()]
        else:
            for item in value:
                lines.append(f"[[{key}]]")
                lines += [f"{k} = {toml_text(v)}" for k, v in item.items()]
    path.write_text("\n".join(lines) + "\n")
    assert tomllib.loads(path.read_text()) == scenario
    return path


def cli_run(run_runner, scenario, tmp_path, name="cli"):
    toml = write_toml(scenario, tmp_path / f"{name}.toml")
    out = tmp_path / f"{name}.csv"
    proc = run_runner("run", toml, "--csv", out)
    assert proc.returncode == 0, proc.stderr
    return read_csv(out)


def assert_equal_to_cli(result, header, cli):
    assert list(result.dtype.names) == header, (result.dtype.names, header)
    assert len(result) == len(cli)
    for j, name in enumerate(header):
        np.testing.assert_array_equal(result[name], cli[:, j], err_msg=name)


def test_a_dict_runs_as_runner_run_of_the_same_toml(cart_pendulum, run_runner, tmp_path):
    header, cli = cli_run(run_runner, cart_pendulum, tmp_path)
    result = fmi_runner.run(cart_pendulum)
    assert header[0] == "time" and "plant.beta" in header and "controller.f" in header
    assert_equal_to_cli(result, header, cli)
    assert result["time"][-1] == 3.0
    # The controller did balance it: beta near pi.
    assert abs(result["plant.beta"][-1] - np.pi) < 0.05


def test_a_toml_path_gives_the_same_as_its_dict(cart_pendulum, tmp_path):
    toml = write_toml(cart_pendulum, tmp_path / "s.toml")
    a = fmi_runner.run(toml)
    b = fmi_runner.run(str(toml))
    c = fmi_runner.run(cart_pendulum)
    assert a.tobytes() == b.tobytes() == c.tobytes()


def test_parameters_override_like_an_edited_toml(cart_pendulum, run_runner, tmp_path):
    edited = copy.deepcopy(cart_pendulum)
    edited["instance"][1].setdefault("parameters", {})["K_beta"] = 60.0
    edited["instance"][0]["start"]["beta"] = 2.8
    header, cli = cli_run(run_runner, edited, tmp_path, "edited")
    result = fmi_runner.run(cart_pendulum,
                            parameters={"controller.K_beta": 60.0, "plant.beta": 2.8})
    assert_equal_to_cli(result, header, cli)
    assert result["plant.beta"][0] == 2.8
    unchanged = fmi_runner.run(cart_pendulum)
    assert not np.array_equal(unchanged["plant.z"], result["plant.z"])


def test_the_csv_is_the_clis(cart_pendulum, run_runner, tmp_path):
    write_toml(cart_pendulum, tmp_path / "cli.toml")
    proc = run_runner("run", tmp_path / "cli.toml", "--csv", tmp_path / "cli.csv")
    assert proc.returncode == 0, proc.stderr
    fmi_runner.run(cart_pendulum, csv=tmp_path / "sub" / "py.csv", rrd=tmp_path / "py.rrd")
    assert (tmp_path / "sub" / "py.csv").read_text() == (tmp_path / "cli.csv").read_text()
    assert (tmp_path / "py.rrd").stat().st_size > 1000


def test_the_scenarios_own_output_files_are_not_written(root, tmp_path):
    scenario = {
        "stop_time": 0.5,
        "output": {"csv": str(tmp_path / "should_not_exist.csv")},
        "instance": [{"name": "m", "fmu": str(root / "target" / "fmus" /
                                                "MassSpringDamper.fmu")}],
    }
    result = fmi_runner.run(scenario)
    assert len(result) > 1 and "m.z" in result.dtype.names
    assert not (tmp_path / "should_not_exist.csv").exists()


BAD = [
    # (change to the scenario dict, parameters, exception, words in the message)
    (lambda s: s.update(stop_tme=3.0), None, fmi_runner.ScenarioError, ["stop_tme"]),
    (lambda s: s.update(stop_time="late"), None, fmi_runner.ScenarioError, ["stop_time"]),
    (lambda s: s.update(solver="magic"), None, fmi_runner.ScenarioError, ["magic"]),
    (lambda s: s["connections"].append("plant.z -> controller.nope"), None,
     fmi_runner.ScenarioError, ["controller", "nope"]),
    (lambda s: s["connections"].append("plant.z -> controller.z"), None,
     fmi_runner.ScenarioError, ["connected twice"]),
    (lambda s: s["instance"][0].update(fmu="/no/such/Plant.fmu"), None, fmi_runner.LoadError,
     ["/no/such/Plant.fmu", "not found"]),
    (lambda s: s.update(instance=[]), None, fmi_runner.ScenarioError, ["no [[instance]]"]),
    (lambda s: s.update(stop_time=object()), None, TypeError, ["stop_time", "object"]),
    (lambda s: None, {"plant.nope": 1.0}, fmi_runner.ScenarioError, ["plant", "nope"]),
    (lambda s: None, {"ghost.M": 1.0}, fmi_runner.ScenarioError, ["ghost"]),
    (lambda s: None, {"M": 1.0}, fmi_runner.ScenarioError, ["instance.variable"]),
    (lambda s: None, {"plant.M": "heavy"}, fmi_runner.ScenarioError, ["plant.M", "heavy"]),
    (lambda s: None, {"plant.E": 1.0}, fmi_runner.ScenarioError, ["E", "calculated"]),
    (lambda s: None, {"plant.M": -2.0}, fmi_runner.FmuError, ["plant"]),
    (lambda s: None, [("plant.M", 1.0)], TypeError, ["parameters", "dict"]),
]


@pytest.mark.parametrize("change, parameters, exception, words", BAD)
def test_each_bad_input_gets_its_exception(cart_pendulum, change, parameters, exception, words):
    scenario = copy.deepcopy(cart_pendulum)
    change(scenario)
    with pytest.raises(exception) as info:
        fmi_runner.run(scenario, parameters=parameters)
    message = str(info.value)
    for word in words:
        assert word in message, message


def test_a_missing_or_broken_toml_file_is_named(tmp_path):
    with pytest.raises(fmi_runner.ScenarioError, match="nope.toml"):
        fmi_runner.run(tmp_path / "nope.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("stop_time = = 3\n")
    with pytest.raises(fmi_runner.ScenarioError, match="broken.toml"):
        fmi_runner.run(broken)
    with pytest.raises(TypeError, match="scenario"):
        fmi_runner.run(3.5)
