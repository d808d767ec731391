"""Every packaged FMU passes fmpy's validation and simulates its default experiment with fmpy,
both as ModelExchange (CVode) and as CoSimulation (our Dormand-Prince 5(4) inside fmi2DoStep).

The FMUs are made by `cargo run -p fmu --bin package-fmus` (tests/run.sh does it first).
"""
import numpy as np
import pytest
import fmpy
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import MODELS


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validate_reports_no_problems(fmu_path, model):
    problems = validate_fmu(fmu_path(model))
    assert problems == [], f"{model}: fmpy validation problems: {problems}"


@pytest.mark.parametrize("model", MODELS)
def test_model_description_declares_both_interfaces(fmu_path, model):
    md = read_model_description(fmu_path(model), validate=True)
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == model == md.coSimulation.modelIdentifier
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.modelExchange.providesDirectionalDerivative
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    for v in md.modelVariables:
        assert v.unit is not None, f"{model}.{v.name} has no unit"
    # The GUID is in the documented {8-4-4-4-12} form.
    parts = md.guid.strip("{}").split("-")
    assert [len(p) for p in parts] == [8, 4, 4, 4, 12], md.guid


def _times(experiment):
    return float(experiment.startTime), float(experiment.stopTime)


def _expected_rows(experiment, output_interval):
    start, stop = _times(experiment)
    n = (stop - start) / output_interval
    return int(round(n)) + 1


@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulates_the_default_experiment(fmu_path, model, fmi_type):
    path = fmu_path(model)
    md = read_model_description(path)
    experiment = md.defaultExperiment
    messages = []

    def logger(component, instance_name, status, category, message):
        messages.append((status, category.decode(), message.decode()))

    start, stop = _times(experiment)
    interval = (stop - start) / 500
    result = simulate_fmu(path, fmi_type=fmi_type, output_interval=interval,
                          solver="CVode", logger=logger, validate=True)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert result["time"][0] == pytest.approx(start)
    assert result["time"][-1] == pytest.approx(stop)
    # ME records events as extra rows; CS gives exactly one row per communication point.
    rows = _expected_rows(experiment, interval)
    if fmi_type == "CoSimulation":
        assert len(result) == rows, f"{len(result)} rows, expected {rows}"
    else:
        assert len(result) >= rows
    for name in outputs:
        values = result[name]
        assert np.all(np.isfinite(values)), f"{model}.{name} is not finite ({fmi_type})"
    errors = [m for m in messages if m[0] >= 3]
    assert errors == [], errors


@pytest.mark.parametrize("model", MODELS)
def test_model_exchange_and_co_simulation_agree(fmu_path, model):
    """Two independent integrators (CVode in fmpy, DOPRI5 in the FMU) give the same outputs."""
    path = fmu_path(model)
    md = read_model_description(path)
    experiment = md.defaultExperiment
    start, stop = _times(experiment)
    interval = (stop - start) / 200
    me = simulate_fmu(path, fmi_type="ModelExchange", output_interval=interval, relative_tolerance=1e-8)
    cs = simulate_fmu(path, fmi_type="CoSimulation", output_interval=interval, relative_tolerance=1e-8)
    t_cs = cs["time"]
    for v in md.modelVariables:
        if v.causality != "output":
            continue
        me_on_cs = np.interp(t_cs, me["time"], me[v.name])
        scale = max(1e-9, np.max(np.abs(cs[v.name])))
        deviation = np.max(np.abs(me_on_cs - cs[v.name])) / scale
        assert deviation < 1e-4, f"{model}.{v.name}: ME and CS differ by {deviation:.2e} (relative)"


def _msd_linear_step(t, M, k, alpha, F):
    """Closed-form step response of the linear (beta = 0), underdamped mass-spring-damper."""
    wn = np.sqrt(k / M)
    zeta = alpha / (2 * np.sqrt(k * M))
    wd = wn * np.sqrt(1 - zeta**2)
    return F / k * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)))


@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
def test_leaving_the_validity_region_ends_the_simulation_at_the_crossing(fmu_path, fmi_type):
    """F/k = 1.5 m > z_max = 1 m: the simulation must end where z reaches z_max, in both
    interfaces (ME: terminateSimulation from fmi2NewDiscreteStates after the event indicator
    zero crossing; CS: fmi2Discard, fmi2Terminated, fmi2LastSuccessfulTime = crossing)."""
    path = fmu_path("MassSpringDamper")
    md = read_model_description(path)
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    F = 15.0
    messages = []

    def logger(component, instance_name, status, category, message):
        messages.append((status, message.decode()))

    result = simulate_fmu(path, fmi_type=fmi_type, start_values={"f": F, "beta": 0.0},
                          output_interval=0.01, relative_tolerance=1e-8, logger=logger)
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _msd_linear_step(mid, start["M"], start["k"], start["alpha"], F) > start["z_max"]:
            hi = mid
        else:
            lo = mid
    assert result["time"][-1] == pytest.approx(hi, abs=1e-6)
    assert result["z"][-1] == pytest.approx(start["z_max"], abs=1e-6)
    assert any("validity region" in text and "z_max" in text for _, text in messages), messages


@pytest.mark.parametrize("model", MODELS)
def test_archive_layout_and_documentation(fmu_path, model):
    import zipfile
    path = fmu_path(model)
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        assert {"modelDescription.xml", f"binaries/linux64/{model}.so", "documentation/index.html"} <= names
        html = zf.read("documentation/index.html").decode()
    md = read_model_description(path)
    for v in md.modelVariables:
        assert f"<code>{v.name}</code>" in html, f"{v.name} missing from the documentation of {model}"
    assert md.guid in html
