"""fmi_runner's `real_time=` and `connect=` (issue "Watch it live", from Python): the same pacing
and the same live stream as the CLI's `--real-time` and `--connect`, checked against the run
without them. The listener is tests/test_live.py's `rerun --save` endpoint."""

import time

import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")

from test_live import SIGNALS, free_port, listener, scenario, series, wait_for_rows  # noqa: E402,F401

pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")


def test_simulate_paced_at_factor_10_takes_a_tenth_of_the_time_and_changes_no_number(fmu_path):
    fmu = fmu_path("MassSpringDamper")
    kwargs = dict(fmi_type="CoSimulation", stop_time=2.0, output_interval=1e-3,
                  start_values={"f": 2.0})
    free = fmi_runner.simulate(fmu, **kwargs)
    start = time.monotonic()
    paced = fmi_runner.simulate(fmu, real_time=10.0, **kwargs)
    wall = time.monotonic() - start
    # 2 s at x10 is 0.2 s; loosely, as a loaded 2-core machine keeps it (figures: bench RT).
    assert 0.18 <= wall < 1.5, wall
    np.testing.assert_array_equal(paced, free)


def test_run_streams_to_a_viewer_every_sample_of_the_file(root, tmp_path, listener):
    rrd = tmp_path / "run.rrd"
    result = fmi_runner.run(scenario(root), rrd=rrd, real_time=20.0, connect=listener.address)
    rows = len(series(rrd, "/plant/z")[0])
    assert rows == len(result)
    assert wait_for_rows(listener.path, "/controller/f", rows) == rows
    listener.stop()
    for entity in SIGNALS:
        t_file, v_file = series(rrd, entity)
        t_live, v_live = series(listener.path, entity)
        np.testing.assert_array_equal(t_live, t_file, err_msg=entity)
        np.testing.assert_array_equal(v_live, v_file, err_msg=entity)


def test_an_absent_viewer_is_a_warning_not_an_error(root, tmp_path, capfd):
    rrd = tmp_path / "run.rrd"
    result = fmi_runner.run(scenario(root), rrd=rrd, connect=f"127.0.0.1:{free_port()}")
    assert len(series(rrd, "/plant/z")[0]) == len(result)
    assert "viewer" in capfd.readouterr().err.lower()


def test_bad_live_arguments_raise(fmu_path):
    fmu = fmu_path("MassSpringDamper")
    with pytest.raises(TypeError, match="connect"):
        fmi_runner.simulate(fmu, connect=3.5)
    with pytest.raises(fmi_runner.Error, match="real"):
        fmi_runner.simulate(fmu, real_time=-1.0)
