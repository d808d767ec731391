"""`runner linearize` and `runner lqr` against scipy and the analytic linearisation.

The Riccati solver of the runner (runner/src/linear/care.rs: sign function of the Hamiltonian,
then Newton-Kleinman steps) must give the gains of scipy.linalg.solve_continuous_are (QZ on the
extended pencil) within 1e-9 relative, on the cart-pendulum and on random stabilisable systems up
to 20 states; StateFeedback's default gains are the output of `runner lqr`; the closed-loop
scenario has the poles its module comment states.
"""
import json
import math
import re

import numpy as np
import pytest
import scipy.linalg

from test_physics import upright_or_hanging_ab, defaults

JSON_KEYS = {"states", "inputs", "outputs", "A", "B", "C", "D", "eigenvalues", "method"}


def scipy_gain(A, B, q, r):
    Q, R = np.diag(q), np.diag(r)
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P), P


def relative(a, b):
    gap, size = np.linalg.norm(np.asarray(a) - np.asarray(b)), np.linalg.norm(b)
    return gap / size if size > 0 else gap


def lqr_json(run_runner, model, tmp_path, q, r, *extra):
    out = tmp_path / "lqr.json"
    res = run_runner("lqr", model, "--q", ",".join(repr(float(v)) for v in q),
                     "--r", ",".join(repr(float(v)) for v in r),
                     "--json", out, *extra)
    assert res.returncode == 0, res.stderr
    return json.loads(out.read_text()), res.stdout


def random_system(rng, n, m):
    """A random (A, B) that is stabilisable (checked by the PBH test on the unstable poles)."""
    while True:
        A = rng.standard_normal((n, n)) / math.sqrt(n)
        B = rng.standard_normal((n, m))
        unstable = [p for p in np.linalg.eigvals(A) if p.real >= 0]
        if all(np.linalg.matrix_rank(np.hstack([A - p * np.eye(n), B]), tol=1e-8) == n
               for p in unstable):
            return A, B


def well_conditioned(A, B, q, r, K_ref, P):
    """Whether the reference itself is good to 1e-9: one Newton-Kleinman step from scipy's P
    (a Lyapunov solve) changes its gain by less than that. A barely stabilisable draw (|P| of
    1e7 and more) has a Riccati condition number that makes 1e-9 agreement between any two
    solvers meaningless (scipy's own gain moves by 1e-8 to 1e-7 there)."""
    G = B @ np.linalg.solve(np.diag(r), B.T)
    residual = A.T @ P + P @ A - P @ G @ P + np.diag(q)
    X = scipy.linalg.solve_continuous_lyapunov((A - G @ P).T, -residual)
    return relative(np.linalg.solve(np.diag(r), B.T @ (P + X)), K_ref) < 1e-9


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 12, 16, 20])
def test_lqr_matches_scipy_on_random_stabilisable_systems(run_runner, tmp_path, n):
    rng = np.random.default_rng(1000 + n)
    compared = 0
    draws = 8
    for trial in range(draws):
        m = int(rng.integers(1, min(n, 4) + 1))
        A, B = random_system(rng, n, m)
        q = rng.uniform(0.1, 10.0, n)
        if trial % 3 == 2:
            q[rng.integers(0, n)] = 0.0  # semidefinite Q
        r = rng.uniform(0.1, 10.0, m)
        K_ref, P = scipy_gain(A, B, q, r)
        if not well_conditioned(A, B, q, r, K_ref, P):
            continue
        model = tmp_path / f"random_{n}_{trial}.json"
        model.write_text(json.dumps({"states": [f"x{i}" for i in range(n)],
                                     "inputs": [f"u{j}" for j in range(m)], "outputs": [],
                                     "A": A.tolist(), "B": B.tolist()}))
        out, _ = lqr_json(run_runner, model, tmp_path, q, r)
        K = np.array(out["K"])
        assert relative(K, K_ref) <= 1e-9, (n, trial, relative(K, K_ref))
        poles = np.array([complex(re, im) for re, im in out["poles"]])
        assert np.all(poles.real < 0)
        np.testing.assert_allclose(np.sort_complex(poles),
                                   np.sort_complex(np.linalg.eigvals(A - B @ K_ref)),
                                   rtol=1e-6, atol=1e-8)  # poles are ill-conditioned in K
        compared += 1
    # (with these seeds 6 to 8 of the 8 draws per size are compared)
    assert compared >= draws - 2, f"only {compared} of {draws} draws were well-conditioned"


def state_feedback_constants(root):
    """LQR_GAINS as written in fmu/src/models/state_feedback.rs."""
    text = (root / "fmu/src/models/state_feedback.rs").read_text()
    body = re.search(r"pub const LQR_GAINS: \[f64; 4\] = \[([^\]]*)\]", text).group(1)
    return np.array([float(v) for v in body.replace("\n", " ").split(",") if v.strip()])


def test_cart_pendulum_lqr_is_scipys_and_the_state_feedback_defaults(run_runner, fmu_path,
                                                                     tmp_path, root):
    q, r = [10.0, 1.0, 100.0, 1.0], [1.0]
    gains = "controller.K_z,controller.K_z_dot,controller.K_beta,controller.K_beta_dot"
    out, text = lqr_json(run_runner, fmu_path("CartPendulum"), tmp_path, q, r,
                         "--at", f"beta={math.pi!r}", "--gains", gains)
    assert JSON_KEYS | {"K", "poles"} == set(out)
    assert out["method"] == "directional derivatives"
    K = np.array(out["K"])
    # scipy on the runner's A, B and on MODELS.md's upright linearisation
    A, B = np.array(out["A"]), np.array(out["B"])
    assert relative(K, scipy_gain(A, B, q, r)[0]) <= 1e-9
    A_ref, B_ref = upright_or_hanging_ab(defaults(fmu_path("CartPendulum")), upright=True)
    np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-14)
    assert relative(K, scipy_gain(A_ref, B_ref, q, r)[0]) <= 1e-9
    # the constants of StateFeedback are this output, and so are its FMU's start values
    constants = state_feedback_constants(root)
    np.testing.assert_allclose(K.ravel(), constants, rtol=1e-12, atol=0)
    sf = defaults(fmu_path("StateFeedback"))
    np.testing.assert_array_equal([sf["K_z"], sf["K_z_dot"], sf["K_beta"], sf["K_beta_dot"]],
                                  constants)
    # the line to paste into a scenario
    line = next(l for l in text.splitlines() if l.startswith("parameters = {"))
    pasted = dict(kv.split(" = ") for kv in line.strip("parameters = {} ").split(", "))
    np.testing.assert_allclose([float(pasted[k]) for k in ("K_z", "K_z_dot", "K_beta",
                                                           "K_beta_dot")], K.ravel(), rtol=1e-15)


def test_the_closed_loop_scenario_has_the_poles_of_the_module_comment(run_runner, tmp_path):
    out_file = tmp_path / "closed.json"
    res = run_runner("linearize", "scenarios/cart_pendulum.toml",
                     "--start", f"plant.beta={math.pi!r}", "--json", out_file)
    assert res.returncode == 0, res.stderr
    out = json.loads(out_file.read_text())
    assert set(out) == JSON_KEYS
    assert out["inputs"] == ["controller.z_ref"]
    assert out["states"] == ["plant.z", "plant.z_dot", "plant.beta", "plant.beta_dot"]
    poles = [round(re, 3) + 1j * round(im, 3) for re, im in out["eigenvalues"]]
    assert sorted(poles, key=lambda p: (p.real, p.imag)) == [
        -4.400 - 1.542j, -4.400 + 1.542j, -1.106 - 0.930j, -1.106 + 0.930j]
    assert "stable: yes" in res.stdout
    assert "controllable: rank 4 of 4" in res.stdout


@pytest.mark.parametrize("args,message", [
    (["linearize", "{CartPendulum}", "--start", "bogus=1"], "bogus"),
    (["linearize", "{StateFeedback}"], "no continuous states"),
    (["linearize", "{CartPendulum}", "--start", "f=1", "--steady-state"], "no steady state"),
    (["linearize", "scenarios/cart_pendulum.toml", "--start", "nobody.z=1"],
     "unknown instance 'nobody'"),
    (["lqr", "{CartPendulum}", "--q", "1,1,1", "--r", "1"], "3 weights, the model has 4 states"),
    (["lqr", "{CartPendulum}", "--q", "1,-1,1,1", "--r", "1"], "Q is not positive semidefinite"),
    (["lqr", "{CartPendulum}", "--q", "1,1,1,1", "--r", "0"], "R is not positive definite"),
    (["lqr", "{CartPendulum}", "--q", "1,1,1,1", "--r", "1", "--gains", "c.K_z"],
     "--gains names 1 parameters, K has 1x4"),
    (["lqr", "{uncontrollable}", "--q", "1,1", "--r", "1"], "not stabilisable"),
])
def test_bad_input_is_a_clear_error(run_runner, fmu_path, tmp_path, args, message):
    uncontrollable = tmp_path / "uncontrollable.json"  # x1' = x1 with no input, x2' = -x2 + u
    uncontrollable.write_text(json.dumps({"states": ["x1", "x2"], "inputs": ["u"], "outputs": [],
                                          "A": [[1, 0], [0, -1]], "B": [[0], [1]]}))
    names = {"{CartPendulum}": fmu_path("CartPendulum"),
             "{StateFeedback}": fmu_path("StateFeedback"),
             "{uncontrollable}": str(uncontrollable)}
    res = run_runner(*[names.get(a, a) for a in args])
    assert res.returncode == 1, res.stdout
    assert res.stderr.startswith("error: ") and message in res.stderr, res.stderr
    assert "panicked" not in res.stderr
