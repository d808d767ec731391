"""Recording end to end: what the runner's observers write, read back with the real clients.

The Rerun recording is read with rerun-sdk 0.36.3 (the recorder's version): entity paths
`/<instance>/<variable>`, the `sim_time` timeline, the samples, names with units, the embedded
blueprint and the cart-pendulum geometry. The CSV file is read with fmpy's `read_csv` and must be
byte for byte what fmpy's `write_csv` writes for the same result.

The signals come from `runner/examples/record_demo.rs`, which samples known functions of time:
osc.x = sin t [m], osc.v = cos t [m/s], clock.n = k, plant.z = 1 - exp(-t) [m],
plant.beta = pi (1 - exp(-t/2)) + 0.3 sin(3t) exp(-t/3) [rad], at t_k = k dt.
"""
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest

from fmpy.util import read_csv, write_csv

from rrd_reader import chunks, columns, final_value, static, temporal

ROOT = pathlib.Path(__file__).resolve().parent.parent

STEPS = 9000  # more than two blocks of 4096 rows: the columns arrive in several chunks
DT = 0.002
ROD_LENGTH = 0.5
ANIMATION_FPS = 60.0

SIGNALS = {  # entity -> (series name, f(k, t))
    "/osc/x": ("x [m]", lambda k, t: math.sin(t)),
    "/osc/v": ("v [m/s]", lambda k, t: math.cos(t)),
    "/clock/n": ("n", lambda k, t: float(k)),
    "/plant/z": ("z [m]", lambda k, t: 1.0 - math.exp(-t)),
    "/plant/beta": ("beta [rad]", lambda k, t: math.pi * (1.0 - math.exp(-t / 2.0))
                    + 0.3 * math.sin(3.0 * t) * math.exp(-t / 3.0)),
}
ANIMATION = ["/plant/animation/rail", "/plant/animation/cart", "/plant/animation/rod",
             "/plant/animation/bob"]


@pytest.fixture(scope="module")
def demo_bin():
    """The record_demo example, built here (a no-op when `cargo test` has built it already).
    RECORD_DEMO=PATH uses a prebuilt binary instead."""
    if os.environ.get("RECORD_DEMO"):
        return pathlib.Path(os.environ["RECORD_DEMO"])
    path = ROOT / "target" / "debug" / "examples" / "record_demo"
    done = subprocess.run(["cargo", "build", "-q", "-p", "runner", "--example", "record_demo"],
                          cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0 or not path.is_file():
        pytest.fail(f"cannot build runner/examples/record_demo.rs:\n{done.stderr}")
    return path


@pytest.fixture(scope="module")
def recorded(demo_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("recording")
    rrd, csv = out / "demo.rrd", out / "demo.csv"
    done = subprocess.run([demo_bin, "--rrd", rrd, "--csv", csv, "--steps", str(STEPS),
                           "--dt", str(DT)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return rrd, csv


def expected_times():
    return [k * DT for k in range(STEPS + 1)]


def test_entities_are_instance_slash_variable(recorded):
    rrd, _ = recorded
    entities = {c.entity_path for c in chunks(rrd)} - {"/__properties"}
    assert entities == set(SIGNALS) | set(ANIMATION)
    data_chunks = [c for c in chunks(rrd) if c.entity_path == "/osc/x" and not c.is_static]
    assert len(data_chunks) >= 3, "sent in blocks, not in one chunk nor one chunk per sample"
    assert all(c.timeline_names == ["sim_time"] for c in data_chunks), "no log_time column"


@pytest.mark.parametrize("entity", list(SIGNALS))
def test_samples_and_sim_time_read_back(recorded, entity):
    rrd, _ = recorded
    times, values = temporal(rrd, entity, "Scalars:scalars")
    assert times == [round(t * 1e9) for t in expected_times()]
    f = SIGNALS[entity][1]
    expected = [f(k, t) for k, t in enumerate(expected_times())]
    assert all(len(v) == 1 for v in values)
    np.testing.assert_allclose([v[0] for v in values], expected, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("entity", list(SIGNALS))
def test_series_are_named_with_units(recorded, entity):
    rrd, _ = recorded
    assert static(rrd, entity)["SeriesLines:names"] == [[SIGNALS[entity][0]]]


def test_blueprint_is_embedded(recorded):
    rrd, _ = recorded
    views = {}
    contents = {}
    panel = {}
    for chunk in chunks(rrd, blueprint=True):
        cols = columns(chunk)
        if "ViewBlueprint:class_identifier" in cols:
            views[chunk.entity_path] = (cols["ViewBlueprint:class_identifier"][-1][0],
                                        cols["ViewBlueprint:space_origin"][-1][0])
        if "ViewContents:query" in cols:
            contents[chunk.entity_path.removesuffix("/ViewContents")] = cols["ViewContents:query"][-1]
        if chunk.entity_path == "/time_panel":
            panel.update(cols)
    kinds = sorted(kind for kind, _ in views.values())
    assert kinds.count("2D") == 1
    assert ("2D", "/plant/animation") in views.values()
    # One time-series view per instance and unit: every signal is shown once, with its peers.
    shown = {}
    for path, (kind, origin) in views.items():
        if kind != "TimeSeries":
            continue
        entities = [q.removeprefix("+ ") for q in contents[path]]
        assert all(e.startswith(origin + "/") for e in entities)
        units = {SIGNALS[e][0].partition(" [")[2] for e in entities}
        assert len(units) == 1, f"a view mixes units: {entities}"
        for e in entities:
            assert e not in shown
            shown[e] = path
    assert set(shown) == set(SIGNALS)
    assert kinds.count("TimeSeries") == 5  # osc [m], osc [m/s], clock, plant [m], plant [rad]
    assert panel["TimePanelBlueprint:timeline"][-1] == ["sim_time"]


def test_cart_pendulum_geometry(recorded):
    rrd, _ = recorded
    f_z, f_beta = SIGNALS["/plant/z"][1], SIGNALS["/plant/beta"][1]
    t_cart, centers = temporal(rrd, "/plant/animation/cart", "Boxes2D:centers")
    t_bob, bobs = temporal(rrd, "/plant/animation/bob", "Points2D:positions")
    t_rod, rods = temporal(rrd, "/plant/animation/rod", "LineStrips2D:strips")
    assert t_cart == t_bob == t_rod
    t_end = round(STEPS * DT * 1e9)
    assert t_cart[0] == 0 and t_cart[-1] == t_end, "the first and the final pose are drawn"
    gaps = np.diff(t_cart[:-1]) * 1e-9
    assert gaps.min() >= 1.0 / ANIMATION_FPS - 1e-9 and gaps.max() < 1.0 / ANIMATION_FPS + DT
    sample_index = {round(t * 1e9): k for k, t in enumerate(expected_times())}
    for t_ns, center, bob, rod in zip(t_cart, centers, bobs, rods):
        k = sample_index[t_ns]
        t = expected_times()[k]
        z, beta = f_z(k, t), f_beta(k, t)
        # beta counterclockwise from the downward vertical; the 2D view's y axis points down.
        pivot = np.float32([z, 0.0])
        tip = np.float32([z + ROD_LENGTH * math.sin(beta), ROD_LENGTH * math.cos(beta)])
        assert np.array_equal(np.float32(center[0]), pivot)
        assert np.array_equal(np.float32(bob[0]), tip)
        assert np.array_equal(np.float32(rod[0]), np.stack([pivot, tip]))
    # At the end the pendulum is nearly upright: the bob is above the pivot (smaller y).
    assert bobs[-1][0][1] < -0.99 * ROD_LENGTH
    cart = static(rrd, "/plant/animation/cart")
    assert cart["Boxes2D:half_sizes"][0][0][0] > 0
    (rail,) = static(rrd, "/plant/animation/rail")["LineStrips2D:strips"][0]
    z_all = [f_z(k, t) for k, t in enumerate(expected_times())]
    assert rail[0][0] < min(z_all) - ROD_LENGTH and rail[1][0] > max(z_all) + ROD_LENGTH
    assert rail[0][1] == rail[1][1] > 0, "the rail is a horizontal line under the pivot"


def test_rrd_verifies(recorded):
    rrd, _ = recorded
    rerun = ROOT / ".venv" / "bin" / "rerun"
    done = subprocess.run([rerun, "rrd", "verify", rrd], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_csv_reads_with_fmpy_and_matches_its_writer(recorded, tmp_path):
    _, csv = recorded
    result = read_csv(csv)
    assert result.dtype.names == ("time", "osc.x", "osc.v", "clock.n", "plant.z", "plant.beta")
    times = expected_times()
    assert [t for t in result["time"]] == times, "times round-trip exactly"
    for name, entity in [("osc.x", "/osc/x"), ("osc.v", "/osc/v"), ("clock.n", "/clock/n"),
                         ("plant.z", "/plant/z"), ("plant.beta", "/plant/beta")]:
        f = SIGNALS[entity][1]
        np.testing.assert_allclose(result[name], [f(k, t) for k, t in enumerate(times)],
                                   rtol=1e-15, atol=1e-15)
    again = tmp_path / "fmpy.csv"
    write_csv(again, result)
    assert again.read_bytes() == pathlib.Path(csv).read_bytes()


def test_rrd_and_csv_agree(recorded):
    rrd, csv = recorded
    result = read_csv(csv)
    _, values = temporal(rrd, "/plant/beta", "Scalars:scalars")
    assert [v[0] for v in values] == list(result["plant.beta"])


def test_csv_rows_survive_a_crash(demo_bin, tmp_path):
    """A process that dies mid-run leaves every CSV row up to the last periodic flush."""
    csv = tmp_path / "crash.csv"
    rows = 2500
    done = subprocess.run([demo_bin, "--csv", csv, "--steps", "100000", "--abort-after",
                           str(rows)], capture_output=True, text=True)
    assert done.returncode != 0, "the demo aborts"
    lines = csv.read_text().splitlines()
    assert lines[0].startswith('"time",')
    assert 2000 <= len(lines) - 1 <= rows
    read_csv(csv)  # the rows on disk are whole


def set_point(scenario):
    """The z set point of the scenario: the final value of its input to `*.z_ref`."""
    for spec in scenario.get("input", []):
        if spec["to"].endswith(".z_ref"):
            if spec["kind"] == "step":
                return spec["after"]
            if spec["kind"] == "constant":
                return spec["value"]
    for spec in scenario.get("instance", []):
        for table in ("parameters", "start"):
            if "z_ref" in spec.get(table, {}):
                return spec[table]["z_ref"]
    pytest.fail("cannot tell the z set point of the scenario (no input to *.z_ref)")


def test_cart_pendulum_scenario_balances_upright(run_runner, root, tmp_path):
    """`runner run scenarios/cart_pendulum.toml`: the recording ends upright at the set point."""
    import tomllib

    path = root / "scenarios" / "cart_pendulum.toml"
    if not path.is_file():
        pytest.skip(f"{path} is not there yet (SYSTEM engineer)")
    scenario = tomllib.loads(path.read_text())
    (animation,) = [a for a in scenario["animation"] if a["kind"] == "cart_pendulum"]
    instance, z, beta = animation["instance"], animation["z"], animation["beta"]
    rrd = tmp_path / "cart_pendulum.rrd"
    done = run_runner("run", path, "--output", rrd, "--csv", tmp_path / "cart_pendulum.csv")
    assert done.returncode == 0, done.stderr
    assert abs(final_value(rrd, f"/{instance}/{beta}") - math.pi) < 0.05
    assert abs(final_value(rrd, f"/{instance}/{z}") - set_point(scenario)) < 0.05
    entities = {c.entity_path for c in chunks(rrd)}
    for part in ("rail", "cart", "rod", "bob"):
        assert f"/{instance}/animation/{part}" in entities
    _, bobs = temporal(rrd, f"/{instance}/animation/bob", "Points2D:positions")
    _, centers = temporal(rrd, f"/{instance}/animation/cart", "Boxes2D:centers")
    rod = animation["rod_length"]
    assert bobs[-1][0][1] < -0.99 * rod, "upright: the bob is above the cart (the view's y is down)"
    assert abs(bobs[-1][0][0] - centers[-1][0][0]) < 0.05 * rod
