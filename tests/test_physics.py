"""Physics of the six FMUs, checked through fmpy on both interfaces.

Every test loads target/fmus/<model>.fmu (fixture `fmu_path`) with fmpy 0.3.32 and compares what it
computes with something that could come out differently: closed-form solutions, equilibria, the
energy balance, the linearisation of MODELS.md (2.41, corrected), central finite differences.
"""
import ctypes
import math
import re
import shutil

import numpy as np
import pytest
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model

from conftest import MODELS

INTERFACES = ["ModelExchange", "CoSimulation"]


def defaults(path):
    """Start values of the model description, by name."""
    md = read_model_description(path)
    return {v.name: float(v.start) for v in md.modelVariables if v.start is not None}


class Log:
    """An fmpy logger callback that keeps every message (fmpy formats the varargs first)."""

    def __init__(self):
        self.messages = []

    def __call__(self, component, instance_name, status, category, message):
        self.messages.append(message.decode("utf-8", "replace"))

    @property
    def text(self):
        return "\n".join(self.messages)


# ---------------------------------------------------------------------------------------------
# Mass, spring and damper (Eqs. 2.4/2.6)

def linear_step_response(t, M, k, alpha, F, z0=0.0, v0=0.0):
    """Closed form of M z'' + alpha z' + k z = F (beta = 0, underdamped)."""
    sigma = alpha / (2 * M)
    wd = math.sqrt(k / M - sigma**2)
    A = z0 - F / k
    B = (v0 + sigma * A) / wd
    return F / k + np.exp(-sigma * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_mass_spring_damper_settles_at_f_over_k(fmu_path, fmi_type):
    path = fmu_path("MassSpringDamper")
    p = defaults(path)
    F = 0.8
    # zeta = alpha / (2 sqrt(k M)) ~ 0.08: the envelope decays as exp(-0.25 t), 0.08 e^-15 ~ 2e-8
    # at 60 s; the cubic damper only adds dissipation.
    res = simulate_fmu(path, fmi_type=fmi_type, start_values={"f": F}, stop_time=60.0,
                       relative_tolerance=1e-8, output_interval=0.01)
    assert res["time"][-1] == pytest.approx(60.0)
    assert res["z"][-1] == pytest.approx(F / p["k"], abs=1e-6)
    assert abs(res["v"][-1]) < 1e-6
    assert abs(res["a"][-1]) < 1e-5
    # it did swing: overshoot above F/k on the way
    assert res["z"].max() > 1.5 * F / p["k"]


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_mass_spring_damper_initial_acceleration(fmu_path, fmi_type):
    path = fmu_path("MassSpringDamper")
    p = defaults(path)
    F, z0, v0 = 1.3, 0.2, 0.5
    res = simulate_fmu(path, fmi_type=fmi_type, start_values={"f": F, "z": z0, "v": v0},
                       stop_time=0.1, output_interval=0.01)
    expected = (F - p["k"] * z0 - p["alpha"] * v0 - p["beta"] * v0**3) / p["M"]
    assert res["time"][0] == 0.0
    assert res["z"][0] == z0 and res["v"][0] == v0
    assert res["a"][0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_mass_spring_damper_linear_case_matches_closed_form(fmu_path, fmi_type):
    path = fmu_path("MassSpringDamper")
    p = defaults(path)
    F, z0, v0 = 1.0, -0.05, 0.3
    res = simulate_fmu(path, fmi_type=fmi_type, relative_tolerance=1e-8, output_interval=0.01,
                       start_values={"beta": 0.0, "f": F, "z": z0, "v": v0}, stop_time=20.0)
    exact = linear_step_response(res["time"], p["M"], p["k"], p["alpha"], F, z0, v0)
    # rtol 1e-8 with absolute tolerance 1e-8 (nominal 1): the local errors stay near 1e-8 of the
    # 0.1 m amplitude; over ~6 periods the global error may grow by one or two orders, so 1e-6 m
    # (1e-5 of the amplitude) is a bound the solvers must meet, not a loose one.
    assert np.max(np.abs(res["z"] - exact)) < 1e-6


def crossing_time(f, level, t_hi, n=100000):
    """First t in (0, t_hi] where f(t) reaches level, by a grid scan and bisection to 1e-14 s."""
    t = np.linspace(0.0, t_hi, n)
    i = int(np.argmax(f(t) >= level))
    assert i > 0, "no crossing"
    lo, hi = t[i - 1], t[i]
    while hi - lo > 1e-14:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) >= level else (mid, hi)
    return hi


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_mass_spring_damper_stops_when_leaving_validity_range(fmu_path, fmi_type):
    path = fmu_path("MassSpringDamper")
    p = defaults(path)
    F = 15.0  # F / k = 1.5 m > z_max = 1 m: the cart must leave the range on its first rise
    t_cross = crossing_time(lambda t: linear_step_response(t, p["M"], p["k"], p["alpha"], F),
                            p["z_max"], 2.0)
    log = Log()
    res = simulate_fmu(path, fmi_type=fmi_type, relative_tolerance=1e-9, output_interval=0.01,
                       start_values={"beta": 0.0, "f": F}, stop_time=5.0, logger=log,
                       debug_logging=True)
    t_end = res["time"][-1]
    assert t_end < 5.0, "the simulation must end at the crossing"
    # CS: fmi2DoStep locates the crossing of the indicator z_max - z inside the step and returns
    # fmi2Discard with fmi2Terminated; fmpy records fmi2LastSuccessfulTime.
    # ME: CVode locates the state event; in event mode fmi2NewDiscreteStates finds z > z_max and
    # sets terminateSimulation; fmpy has recorded the event time and stops.
    # Either way the last row is the crossing: with rtol 1e-9 the solution (and so the crossing,
    # where z' ~ 2.7 m/s) is accurate to far better than 1e-6 s.
    assert abs(t_end - t_cross) < 1e-6, (t_end, t_cross)
    assert res["z"][-1] == pytest.approx(p["z_max"], abs=1e-5)
    assert np.all(res["z"] <= p["z_max"] + 1e-6)
    assert re.search(r"\bz_max = 1 m\b", log.text), log.text


def msd_root_by_rk4(p, f, z_bound, h=1e-6, t_max=1.0):
    """Where z reaches z_bound from rest under force f (Eq. 2.6 with the cubic damper), by
    classical RK4 with step h and linear interpolation in the last step (error far below 1e-9 s)."""
    def rhs(x):
        z, v = x
        return np.array([v, (f - p["k"] * z - p["alpha"] * v - p["beta"] * v**3) / p["M"]])
    x, t = np.array([0.0, 0.0]), 0.0
    while t < t_max:
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x_new = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if x_new[0] >= z_bound:
            return t + h * (z_bound - x[0]) / (x_new[0] - x[0])
        x, t = x_new, t + h
    raise AssertionError("no crossing")


def test_mass_spring_damper_me_ends_at_the_root_cvode_located(fmu_path):
    # Issue 10: under CVode the root of the z_max indicator is located with z = z_max exactly
    # (the indicator is 0, the values still valid). The FMU must end the run at that event,
    # not at the next output point past the bound.
    path = fmu_path("MassSpringDamper")
    p = defaults(path)
    log = Log()
    res = simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", output_interval=1e-3,
                       start_values={"f": 1000.0}, stop_time=1.0, logger=log, debug_logging=True)
    t_root = msd_root_by_rk4(p, 1000.0, p["z_max"])
    assert abs(t_root - 0.0596665) < 1e-6, t_root
    t_end = res["time"][-1]
    assert abs(t_end - t_root) < 1e-6, (t_end, t_root)
    assert np.all(res["z"] <= p["z_max"] + 1e-9), res["z"][-3:]
    assert "terminateSimulation = fmi2True" in log.text, log.text


# ---------------------------------------------------------------------------------------------
# Rate gyroscope (Eqs. 2.15-2.18)

@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_gyroscope_scale_factor(fmu_path, fmi_type):
    path = fmu_path("RateGyroscope")
    p = defaults(path)
    rate = 0.3
    # omega_n ~ 141 rad/s, zeta ~ 0.71: decays as exp(-100 t), e^-30 at 0.3 s
    log = Log()
    res = simulate_fmu(path, fmi_type=fmi_type, start_values={"omega": rate}, stop_time=0.3,
                       relative_tolerance=1e-8, output_interval=1e-3, logger=log,
                       debug_logging=True)
    scale = p["K_s"] * p["I_R"] * p["Omega"] / p["k"]  # Eq. 2.17
    assert res["e_out"][-1] == pytest.approx(scale * rate, rel=1e-6)
    assert res["theta"][-1] == pytest.approx(p["I_R"] * p["Omega"] / p["k"] * rate, rel=1e-6)
    assert np.allclose(res["e_out"], p["K_s"] * res["theta"], rtol=0, atol=1e-12)  # Eq. 2.16
    assert "small-angle" not in log.text  # theta stays below 0.1 rad


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_gyroscope_warns_beyond_small_angles(fmu_path, fmi_type):
    path = fmu_path("RateGyroscope")
    log = Log()
    res = simulate_fmu(path, fmi_type=fmi_type, start_values={"omega": 2.0}, stop_time=0.1,
                       output_interval=1e-3, logger=log, debug_logging=True)
    assert res["theta"].max() > 0.15  # theta_ss = 0.2 rad
    assert res["time"][-1] == pytest.approx(0.1)  # a warning, not the end of the simulation
    assert "small-angle" in log.text, log.text


# ---------------------------------------------------------------------------------------------
# Cart with pendulum (Eqs. 2.32-2.44)

@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_cart_pendulum_conserves_energy_without_friction(fmu_path, fmi_type):
    path = fmu_path("CartPendulum")
    res = simulate_fmu(path, fmi_type=fmi_type, relative_tolerance=1e-10, output_interval=0.01,
                       start_values={"D": 0.0, "f": 0.0, "beta": 1.0, "beta_dot": 0.5},
                       stop_time=10.0)
    E = res["E"]
    drift = np.max(np.abs(E - E[0])) / abs(E[0])
    assert drift < 1e-6, drift
    # the motion is large: the cart moves and the pendulum swings through wide angles
    assert np.ptp(res["beta"]) > 1.5 and np.ptp(res["z"]) > 0.05


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_cart_pendulum_friction_dissipates(fmu_path, fmi_type):
    path = fmu_path("CartPendulum")
    D = 0.5
    res = simulate_fmu(path, fmi_type=fmi_type, relative_tolerance=1e-10, output_interval=0.01,
                       start_values={"D": D, "f": 0.0, "beta": 1.0}, stop_time=10.0)
    # dE/dt = -D z'^2 <= 0: E never rises, and E(0) - E(t) = integral of D z'^2 (trapezoid rule,
    # error ~ dt^2/12 of the integral, far below the bound)
    E, zd, t = res["E"], res["z_dot"], res["time"]
    assert np.all(np.diff(E) <= 1e-9)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (zd[1:]**2 + zd[:-1]**2) * np.diff(t))])
    assert E[0] - E[-1] > 1e-3 * abs(E[0])  # friction did take energy out
    np.testing.assert_allclose(E[0] - E, D * integral, rtol=0, atol=1e-4 * abs(E[0]))


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_linear_and_nonlinear_cart_pendulum_agree_for_small_swings(fmu_path, fmi_type):
    beta0 = 0.01
    opts = dict(fmi_type=fmi_type, relative_tolerance=1e-10, output_interval=0.01, stop_time=10.0,
                start_values={"beta": beta0, "f": 0.0})
    nl = simulate_fmu(fmu_path("CartPendulum"), **opts)
    lin = simulate_fmu(fmu_path("CartPendulumLinear"), **opts)
    np.testing.assert_allclose(nl["time"], lin["time"])
    # the neglected terms are O(beta^3) against O(beta): relative differences of order
    # beta0^2 = 1e-4, accumulated as a phase drift over ~7 periods; 2e-3 of the amplitude bounds it
    # while a wrong coefficient (e.g. (m l^2) g for (m l)^2 g) differs by far more.
    assert np.max(np.abs(nl["beta"] - lin["beta"])) < 2e-3 * beta0
    z_amp = np.max(np.abs(lin["z"]))
    assert z_amp > 1e-4
    assert np.max(np.abs(nl["z"] - lin["z"])) < 2e-3 * z_amp
    assert np.ptp(lin["beta"]) > 1.9 * beta0  # it swings


@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_linear_cart_pendulum_warns_beyond_small_motion(fmu_path, fmi_type):
    path = fmu_path("CartPendulumLinear")
    quiet, loud = Log(), Log()
    simulate_fmu(path, fmi_type=fmi_type, stop_time=2.0, logger=quiet, debug_logging=True)
    res = simulate_fmu(path, fmi_type=fmi_type, stop_time=2.0, start_values={"beta": 0.3},
                       logger=loud, debug_logging=True)
    assert "small-motion" not in quiet.text  # the default release at 0.1 rad stays inside
    assert "small-motion" in loud.text, loud.text  # |beta| > 0.2 rad
    assert res["time"][-1] == pytest.approx(2.0)  # a warning, not the end of the simulation


# ---------------------------------------------------------------------------------------------
# Jacobians through fmi2GetDirectionalDerivative

class MEInstance:
    """A ModelExchange instance in continuous-time mode, with the given start values."""

    def __init__(self, path, start):
        self.md = read_model_description(path)
        self.unzipdir = extract(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Model(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.modelExchange.modelIdentifier,
                             instanceName="jacobian")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in start.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()
        while True:
            needed, terminate, *_ = self.fmu.newDiscreteStates()
            assert not terminate
            if not needed:
                break
        self.fmu.enterContinuousTimeMode()
        self.der_vrs = [d.variable.valueReference for d in self.md.derivatives]
        self.state_vrs = [d.variable.derivative.valueReference for d in self.md.derivatives]
        self.input_vrs = [v.valueReference for v in self.md.modelVariables if v.causality == "input"]
        self.output_vrs = [o.variable.valueReference for o in self.md.outputs]
        self.nx = len(self.der_vrs)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)

    def states(self):
        x = (ctypes.c_double * self.nx)()
        if self.nx:
            self.fmu.getContinuousStates(x, self.nx)
        return np.array(x[:])

    def set_states(self, x):
        self.fmu.setContinuousStates((ctypes.c_double * self.nx)(*x), self.nx)

    def unknowns(self):
        """Derivatives (fmi2GetDerivatives) followed by the outputs (fmi2GetReal)."""
        dx = (ctypes.c_double * self.nx)()
        if self.nx:
            self.fmu.getDerivatives(dx, self.nx)
        return np.array(dx[:] + list(self.fmu.getReal(self.output_vrs)))

    def jacobian(self, known_vrs):
        """Columns d(unknowns)/d(known) by fmi2GetDirectionalDerivative, one seed per known."""
        unknown = self.der_vrs + self.output_vrs
        cols = [self.fmu.getDirectionalDerivative(unknown, [vr], [1.0]) for vr in known_vrs]
        return np.array(cols).T


def upright_or_hanging_ab(p, upright):
    """A, B of the cart-pendulum about beta = pi or beta = 0 (MODELS.md section 3: Eq. 2.41
    corrected, and about the upright position a42, a43, b4 change sign)."""
    M, m, J_CM, l, D, g = (p[k] for k in ("M", "m", "J_CM", "l", "D", "g"))
    n0 = (M + m) * J_CM + m * M * l**2
    jp = J_CM + m * l**2
    s = 1.0 if upright else -1.0
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -D * jp / n0, (m * l) ** 2 * g / n0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -s * m * l * D / n0, s * m * l * g * (M + m) / n0, 0.0],
    ])
    B = np.array([[0.0], [jp / n0], [0.0], [s * m * l / n0]])
    return A, B


@pytest.mark.parametrize("beta0,upright", [(0.0, False), (math.pi, True)])
def test_cart_pendulum_jacobian_at_rest_is_the_linearisation(fmu_path, beta0, upright):
    path = fmu_path("CartPendulum")
    p = defaults(path)
    A, B = upright_or_hanging_ab(p, upright)
    # a23 of the notes' misprint, (m l^2) g / N0, differs from (m l)^2 g / N0 by the factor m:
    # the test can tell them apart
    assert abs(A[1, 2] * (1 - 1 / p["m"])) > 1e-2
    inst = MEInstance(path, {"beta": beta0, "beta_dot": 0.0, "z": 0.0, "z_dot": 0.0, "f": 0.0})
    try:
        order = {vr: i for i, vr in enumerate(inst.state_vrs)}
        state_names = ["z", "z_dot", "beta", "beta_dot"]
        assert sorted(order) == sorted(inst.vr[n] for n in state_names)
        known = [inst.vr[n] for n in state_names] + [inst.vr["f"]]
        J = inst.jacobian(known)[: inst.nx]
        # rows of J follow the FMU's state order; map them to (z, z_dot, beta, beta_dot)
        rows = [order[inst.vr[n]] for n in state_names]
        J = J[rows, :]
        np.testing.assert_allclose(J[:, :4], A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J[:, 4:], B, rtol=1e-12, atol=1e-12)
    finally:
        inst.close()


# A point inside each model's smooth region (no saturation switch, no event) with nonzero states.
JACOBIAN_POINTS = {
    "MassSpringDamper": {"z": 0.3, "v": -0.4, "f": 2.0},
    "RateGyroscope": {"theta": 0.02, "theta_dot": -0.5, "omega": 0.4},
    "CartPendulum": {"z": 0.1, "z_dot": 0.3, "beta": 2.0, "beta_dot": -1.2, "f": 1.5},
    "CartPendulumLinear": {"z": 0.1, "z_dot": 0.3, "beta": 0.05, "beta_dot": -0.2, "f": 1.5},
    "PIDController": {"r": 0.8, "y": 0.3, "x_i": 0.5, "x_f": 0.1},
    "StateFeedback": {"z": 0.2, "z_dot": 0.1, "beta": math.pi + 0.05, "beta_dot": -0.1,
                      "z_ref": 0.4},
}


@pytest.mark.parametrize("model", MODELS)
def test_directional_derivatives_match_finite_differences(fmu_path, model):
    inst = MEInstance(fmu_path(model), JACOBIAN_POINTS[model])
    try:
        x0 = inst.states()
        known = inst.state_vrs + inst.input_vrs
        assert known, model
        J = inst.jacobian(known)
        u0 = {vr: inst.fmu.getReal([vr])[0] for vr in inst.input_vrs}
        for col, vr in enumerate(known):
            if col < inst.nx:
                h = 1e-6 * max(1.0, abs(x0[col]))

                def at(s):
                    x = x0.copy()
                    x[col] += s
                    inst.set_states(x)
                    return inst.unknowns()
            else:
                h = 1e-6 * max(1.0, abs(u0[vr]))

                def at(s):
                    inst.fmu.setReal([vr], [u0[vr] + s])
                    return inst.unknowns()
            fd = (at(h) - at(-h)) / (2 * h)
            at(0.0)  # restore
            scale = max(1.0, np.max(np.abs(fd)))
            np.testing.assert_allclose(J[:, col], fd, rtol=1e-6, atol=1e-6 * scale,
                                       err_msg=f"{model}: column of value reference {vr}")
        assert np.any(J != 0.0)
    finally:
        inst.close()


# ---------------------------------------------------------------------------------------------
# Bad parameters

BAD_PARAMETERS = [
    ("MassSpringDamper", "M", 0.0),
    ("MassSpringDamper", "z_min", 1.0),  # z_min >= z_max (= 1 m by default)
    ("MassSpringDamper", "alpha", float("nan")),
    ("CartPendulum", "l", -1.0),
    ("CartPendulum", "M", float("nan")),
    ("CartPendulumLinear", "m", 0.0),
    ("RateGyroscope", "k", 0.0),
    ("PIDController", "Tf", 0.0),
    ("StateFeedback", "f_max", float("inf")),
]


@pytest.mark.parametrize("fmi_type", INTERFACES)
@pytest.mark.parametrize("model,name,value", BAD_PARAMETERS)
def test_bad_parameters_are_refused_by_name(fmu_path, fmi_type, model, name, value):
    log = Log()
    with pytest.raises(Exception):
        simulate_fmu(fmu_path(model), fmi_type=fmi_type, start_values={name: value},
                     stop_time=0.1, logger=log, debug_logging=True)
    assert re.search(rf"(?<![A-Za-z_]){re.escape(name)} = ", log.text), log.text


# ---------------------------------------------------------------------------------------------
# Controllers

@pytest.mark.parametrize("fmi_type", INTERFACES)
def test_pid_step_saturation_and_anti_windup(fmu_path, fmi_type):
    path = fmu_path("PIDController")
    p = defaults(path)
    r, y = 1.0, 0.0
    res = simulate_fmu(path, fmi_type=fmi_type, start_values={"r": r, "y": y}, stop_time=12.0,
                       relative_tolerance=1e-8, output_interval=0.01, output=["u", "x_i"])
    t = res["time"]
    e = r - y
    Kp, Ki, Kd, Tf, u_max = p["Kp"], p["Ki"], p["Kd"], p["Tf"], p["u_max"]
    # open loop, constant e: until saturation x_i = Ki e t and the filtered derivative is
    # Kd e exp(-t/Tf) / Tf; u reaches u_max at t_sat = (u_max - Kp e) / (Ki e) = 8 s
    t_sat = (u_max - Kp * e) / (Ki * e)
    assert t_sat < 12.0
    early = t < t_sat - 0.05
    u_v = Kp * e + Ki * e * t + Kd * e / Tf * np.exp(-t / Tf)
    np.testing.assert_allclose(res["u"][early], np.minimum(u_v, u_max)[early], atol=1e-5)
    np.testing.assert_allclose(res["x_i"][early], (Ki * e * t)[early], atol=1e-5)
    # saturated: u = u_max, and back-calculation holds x_i at u_max - Kp e + Ki Tf e instead of
    # winding up (without anti-windup it would reach Ki e 12 s = 6)
    assert np.all(res["u"][t > t_sat + 0.01] == u_max)
    x_eq = u_max - Kp * e + Ki * Tf * e
    assert res["x_i"][-1] == pytest.approx(x_eq, abs=1e-5)
    assert np.max(res["x_i"]) < x_eq + 1e-5


def test_state_feedback_default_gains_stabilise_the_upright_plant(fmu_path):
    # (that they are the LQR design of `runner lqr` is tests/test_linear.py's check)
    p = defaults(fmu_path("StateFeedback"))
    K = np.array([p["K_z"], p["K_z_dot"], p["K_beta"], p["K_beta_dot"]])
    cp = defaults(fmu_path("CartPendulum"))
    A, B = upright_or_hanging_ab(cp, upright=True)
    assert np.max(np.linalg.eigvals(A).real) > 1.0  # the plant alone falls
    poles = np.linalg.eigvals(A - B @ K.reshape(1, 4))
    assert np.max(poles.real) < -1.0, poles
    assert p["beta_ref"] == pytest.approx(math.pi)


def test_state_feedback_balances_the_pendulum_in_co_simulation(fmu_path):
    """CartPendulum and StateFeedback coupled by hand (fmpy CoSimulation instances, 5 ms steps)."""
    def cs(path, start):
        md = read_model_description(path)
        unzipdir = extract(path)
        fmu = instantiate_fmu(unzipdir, md, fmi_type="CoSimulation")
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu.setupExperiment(startTime=0.0, tolerance=1e-8)
        fmu.enterInitializationMode()
        for name, value in start.items():
            fmu.setReal([vr[name]], [value])
        fmu.exitInitializationMode()
        return fmu, vr, unzipdir

    z_ref = 0.5
    plant, pv, d1 = cs(fmu_path("CartPendulum"), {"beta": math.pi + 0.15})
    ctrl, cv, d2 = cs(fmu_path("StateFeedback"), {"z_ref": z_ref})
    names = ["z", "z_dot", "beta", "beta_dot"]
    try:
        t, dt = 0.0, 5e-3
        while t < 10.0 - 1e-9:
            x = plant.getReal([pv[n] for n in names])
            ctrl.setReal([cv[n] for n in names], x)
            ctrl.doStep(t, dt)
            f = ctrl.getReal([cv["f"]])[0]
            plant.setReal([pv["f"]], [f])
            plant.doStep(t, dt)
            t += dt
        z, z_dot, beta, beta_dot = plant.getReal([pv[n] for n in names])
        assert abs(beta - math.pi) < 1e-3 and abs(beta_dot) < 1e-3
        assert abs(z - z_ref) < 1e-3 and abs(z_dot) < 1e-3
    finally:
        for fmu, d in [(plant, d1), (ctrl, d2)]:
            fmu.terminate()
            fmu.freeInstance()
            shutil.rmtree(d, ignore_errors=True)
