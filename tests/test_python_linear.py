"""fmi_runner.linearize / lqr give `runner linearize --json` / `runner lqr --json`'s numbers (the
same library call), as numpy matrices; the upright cart-pendulum is unstable open loop and the
LQR gain stabilises it (every closed-loop pole of A - B K in the left half plane)."""
import json
import math

import numpy as np
import pytest

fmi_runner = pytest.importorskip("fmi_runner")

UPRIGHT = {"beta": math.pi}


def test_linearize_equals_the_cli(fmu_path, run_runner, tmp_path):
    fmu = fmu_path("CartPendulum")
    out = tmp_path / "lin.json"
    proc = run_runner("linearize", fmu, "--start", f"beta={math.pi!r}", "--json", out)
    assert proc.returncode == 0, proc.stderr
    cli = json.loads(out.read_text())
    ours = fmi_runner.linearize(fmu, start_values=UPRIGHT)
    assert ours["states"] == cli["states"] == ["z", "z_dot", "beta", "beta_dot"]
    assert ours["inputs"] == cli["inputs"] == ["f"]
    for key in "ABCD":
        assert ours[key].dtype == np.float64 and ours[key].flags.c_contiguous
        np.testing.assert_array_equal(ours[key], np.array(cli[key], dtype=float).reshape(
            ours[key].shape), err_msg=key)
    assert max(np.linalg.eigvals(ours["A"]).real) > 0  # upright: unstable


def test_lqr_equals_the_cli_and_stabilises(fmu_path, run_runner, tmp_path):
    fmu = fmu_path("CartPendulum")
    q, r = [10.0, 1.0, 100.0, 1.0], [0.1]
    out = tmp_path / "lqr.json"
    proc = run_runner("lqr", fmu, "--start", f"beta={math.pi!r}", "--q", "10,1,100,1",
                      "--r", "0.1", "--json", out)
    assert proc.returncode == 0, proc.stderr
    cli = json.loads(out.read_text())
    design = fmi_runner.lqr(fmu, q, r, start_values=UPRIGHT)
    np.testing.assert_array_equal(design["K"], np.array(cli["K"], dtype=float).reshape(1, 4))
    closed = design["A"] - design["B"] @ design["K"]
    assert np.all(np.linalg.eigvals(closed).real < 0)
    np.testing.assert_allclose(np.sort_complex(design["poles"]),
                               np.sort_complex(np.linalg.eigvals(closed)), rtol=1e-9)


def test_bad_linear_inputs(fmu_path, tmp_path):
    fmu = fmu_path("CartPendulum")
    with pytest.raises(fmi_runner.Error, match="q"):
        fmi_runner.lqr(fmu, [1.0, 1.0], [1.0], start_values=UPRIGHT)
    with pytest.raises(fmi_runner.ScenarioError, match="nope"):
        fmi_runner.linearize(fmu, start_values={"nope": 1.0})
    with pytest.raises(fmi_runner.LoadError, match="missing.fmu"):
        fmi_runner.linearize(tmp_path / "missing.fmu")
