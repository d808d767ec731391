"""Simulate, run and sweep FMI 2.0 FMUs from Python, over the runner's Rust library.

- :func:`simulate` one FMU, with the keywords and the result of ``fmpy.simulate_fmu`` (a numpy
  structured array: ``time``, then one field per variable), so that changing the import is all a
  user of fmpy does to switch.
- :func:`run` a system: a scenario TOML file, or a dict of the same schema, with parameters set on
  top of it; the result has fields ``time`` and ``instance.variable``.
- :func:`sweep` a scenario over many samples of its parameters on several threads, each keeping
  its FMU instances loaded and reusing them; the result is a ``pyarrow.Table``, one row per
  sample. :mod:`fmi_runner.dask` spreads the same sweep over a Dask cluster.

Long calls release the GIL and stop on Ctrl-C within a fraction of a second (raising
KeyboardInterrupt). Failures raise :class:`Error` or one of its subclasses with the runner's
message, which names the file, instance, variable or value at fault::

    Error                  every failure of the runner
    ├── ScenarioError      the scenario, a name or a value cannot be used as given
    │   └── SamplesError   a sweep's samples: unequal lengths, unknown names, bad values, none
    ├── FmuError           an FMI function returned fmi2Error / fmi2Fatal / fmi2Discard
    │   └── LoadError      the FMU cannot be opened or its library loaded
    ├── SolverError        the ModelExchange integrator could not continue
    └── RecordError        an output file cannot be written

A run that fails after it started raises with the samples computed before the failure in the
exception's ``result`` attribute (the same structured array a successful run returns).

With ``isolate=True`` every FMU instance runs in a host process of its own (this interpreter
running :mod:`fmi_runner._host`): an FMU that crashes (a fatal signal, ``exit()``, a call that
outlasts ``call_timeout``) raises :class:`FmuError` naming the instance, the function, the time
and the cause, and this interpreter lives on.

Extracted FMUs are kept in the cache the ``runner`` command line uses (``RUNNER_FMU_CACHE``: a
folder, or ``off``; by default ``~/.cache/fmi-runner/fmus``), read when the package is imported.
An FMU of that cache stays loaded in this process once opened (up to 8 FMUs): calling
:func:`sweep` or :func:`run` again on the same scenario does not open its FMUs again. A rebuilt
FMU (another length or modification time) is opened anew.
"""
from __future__ import annotations

import os
import sys
import warnings
from typing import TYPE_CHECKING, Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

from . import _native
from ._native import (
    Error,
    FmuError,
    LoadError,
    RecordError,
    SamplesError,
    ScenarioError,
    SolverError,
)

__all__ = [
    "simulate",
    "run",
    "sweep",
    "linearize",
    "lqr",
    "Error",
    "ScenarioError",
    "SamplesError",
    "FmuError",
    "LoadError",
    "SolverError",
    "RecordError",
    "TerminatedWarning",
]
__version__ = "0.1.0"

if TYPE_CHECKING:
    import numpy as np
# numpy is imported where it is used, not here: a host process of an isolated instance
# (fmi_runner._host) imports this package and should start in tens of milliseconds, not the
# ~150 ms numpy's import takes.

# Isolated instances are hosted by this interpreter: `python -c <_HOST_MAIN> __host FD ...`,
# with this package's folder first on the path (found even when it was imported from a folder
# a script put on sys.path). RUNNER_HOST_PROGRAM (a runner binary), when set, wins.
_HOST_MAIN = ("import sys; sys.path.insert(0, sys.argv.pop(1)); "
              "import fmi_runner._host as host; host.main()")
if sys.executable:
    _native.set_host_program(
        sys.executable,
        ["-c", _HOST_MAIN, os.path.dirname(os.path.dirname(os.path.abspath(__file__)))])

PathLike = Union[str, "os.PathLike[str]"]
Number = Union[float, int, bool, str]
#: A scenario: the path of a TOML file, or a dict of the same schema.
ScenarioLike = Union[PathLike, Mapping[str, Any]]
#: Samples: ``{"instance.variable": values}`` (equal lengths) or ``[{"instance.variable": v}]``.
SamplesLike = Union[Mapping[str, Sequence[Number]], Sequence[Mapping[str, Number]]]


class TerminatedWarning(UserWarning):
    """The model itself ended the simulation before the stop time (terminateSimulation, or
    fmi2Discard with fmi2Terminated, e.g. it left its validity region); the result holds every
    sample up to where it ended."""


_FMI_TYPES = {
    None: None,
    "ModelExchange": "me",
    "CoSimulation": "cs",
    "me": "me",
    "cs": "cs",
}
# fmpy's solver names: its CVode (adaptive, relative tolerance) becomes our adaptive dopri5.
_SOLVERS = {"cvode": "dopri5", "euler": "euler", "rk4": "rk4", "dopri5": "dopri5"}


def _warn_terminated(note: Optional[str]) -> None:
    if note:
        warnings.warn(note, TerminatedWarning, stacklevel=3)


def _input_table(input: Any):
    """fmpy's input (a structured array, ``time`` first, one field per input) as names and an
    (n, k) float64 array."""
    if input is None:
        return None, None
    import numpy as np

    dtype = getattr(input, "dtype", None)
    names = getattr(dtype, "names", None)
    if not names:
        raise TypeError(
            "input: expected a numpy structured array with a 'time' field first and one field "
            f"per input variable (fmpy's layout), got {type(input).__name__}"
        )
    if names[0] != "time":
        raise ScenarioError(
            f"input: the first field must be 'time' (fmpy's layout), got {names[0]!r}"
        )
    try:
        rows = np.column_stack([np.asarray(input[n], dtype=np.float64) for n in names])
    except (TypeError, ValueError) as e:
        raise TypeError(f"input: every field must be numeric: {e}") from None
    return list(names), np.ascontiguousarray(rows.reshape(len(input), len(names)))


def simulate(
    fmu: PathLike,
    fmi_type: Optional[str] = None,
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    output_interval: Optional[float] = None,
    relative_tolerance: Optional[float] = None,
    start_values: Optional[Mapping[str, Number]] = None,
    input: Optional[np.ndarray] = None,
    output: Optional[Sequence[str]] = None,
    solver: str = "dopri5",
    rrd: Optional[PathLike] = None,
    csv: Optional[PathLike] = None,
    real_time: Optional[float] = None,
    connect: Union[bool, str, None] = None,
    isolate: bool = False,
    call_timeout: Optional[float] = None,
) -> np.ndarray:
    """Simulates one FMU, like ``fmpy.simulate_fmu`` (same keywords, same result layout) and
    like ``runner simulate`` (same numbers).

    Args:
        fmu: the ``.fmu`` file (or an extracted FMU folder).
        fmi_type: ``"ModelExchange"`` or ``"CoSimulation"``; None: ModelExchange when the FMU
            provides it, else CoSimulation (as ``runner simulate``; fmpy prefers CoSimulation).
        start_time: [s]; None: the DefaultExperiment's, else 0.
        stop_time: [s]; None: the DefaultExperiment's, else start + 1.
        output_interval: the output interval, which is also the communication step
            (CoSimulation) and the step of the fixed-step solvers [s]; None: the
            DefaultExperiment's stepSize, else (stop - start) / 500.
        relative_tolerance: of dopri5; None: the DefaultExperiment's, else 1e-6.
        start_values: parameters and start values by variable name.
        input: input signals as fmpy takes them: a structured array with ``time`` first, then
            one field per input variable; linear interpolation, a repeated time is a jump.
        output: the variables to record (names, ``*`` patterns); None: every output.
        solver: ModelExchange integrator: ``"dopri5"`` (adaptive), ``"rk4"`` or ``"euler"``;
            fmpy's ``"CVode"`` means dopri5 here.
        rrd: also write a Rerun recording to this file.
        csv: also write the result as CSV in fmpy's layout.
        real_time: pace the run against the wall clock at this factor (1.0: real time, 10.0:
            ten times faster; each sample waits for its own instant, so nothing drifts); a run
            that cannot keep up says so once. None: as fast as possible.
        connect: stream the recording to a running Rerun viewer as the run goes: True for
            Rerun's default address (where ``rerun`` listens), or an address such as
            ``"127.0.0.1:9876"``. A viewer that is absent or goes away is a warning, never an
            error; with ``rrd`` the file is complete whatever happens to the viewer.
        isolate: run every FMU instance in a host process of its own (the CLI's
            ``--isolate``): an FMU that crashes, exits or hangs past `call_timeout` raises
            :class:`FmuError` ("instance 'x' crashed in fmi2DoStep at t = 1 s: SIGSEGV") with
            the samples before it in ``result``, and this interpreter lives on. The numbers are
            those of the run in process, bit for bit; a host takes tens of milliseconds to
            start, and each communication step a round trip through shared memory.
        call_timeout: isolated instances: a call into an FMU that does not return within this
            many seconds kills its host and fails the run [s]; None: no limit.

    Returns:
        A structured array, field ``time`` then one field per recorded variable, with fmpy's
        dtypes: float64 for Real, int32 for Integer and Enumeration, bool for Boolean.

    Raises:
        ScenarioError, LoadError, FmuError, SolverError, RecordError (see the module), TypeError
        for an argument of the wrong kind. A model that ends the simulation early is not an
        error: the result stops there and a :class:`TerminatedWarning` says why.
    """
    if fmi_type not in _FMI_TYPES:
        raise ScenarioError(
            f"fmi_type: expected 'ModelExchange' or 'CoSimulation' (or None), got {fmi_type!r}"
        )
    method = _SOLVERS.get(str(solver).lower()) if isinstance(solver, str) else None
    if method is None:
        raise ScenarioError(
            f"solver: expected 'dopri5', 'rk4' or 'euler' (fmpy's 'CVode' means dopri5), "
            f"got {solver!r}"
        )
    if isinstance(output, str):
        output = [output]
    names, rows = _input_table(input)
    result, note = _native.simulate(
        fmu,
        interface=_FMI_TYPES[fmi_type],
        start_time=_float(start_time, "start_time"),
        stop_time=_float(stop_time, "stop_time"),
        step=_float(output_interval, "output_interval"),
        tolerance=_float(relative_tolerance, "relative_tolerance"),
        start_values=start_values,
        input_names=names,
        input_rows=rows,
        output=None if output is None else list(output),
        solver=method,
        rrd=rrd,
        csv=csv,
        real_time=_float(real_time, "real_time"),
        connect=connect,
        isolate=bool(isolate),
        call_timeout=_float(call_timeout, "call_timeout"),
    )
    _warn_terminated(note)
    return result


def run(
    scenario: ScenarioLike,
    parameters: Optional[Mapping[str, Number]] = None,
    rrd: Optional[PathLike] = None,
    csv: Optional[PathLike] = None,
    real_time: Optional[float] = None,
    connect: Union[bool, str, None] = None,
    isolate: bool = False,
    call_timeout: Optional[float] = None,
) -> np.ndarray:
    """Runs a scenario: instances, connections, inputs, experiment (``runner run``'s numbers).

    Args:
        scenario: a TOML scenario file (paths inside relative to it), or a dict of the same
            schema (``{"stop_time": 10.0, "instance": [{"name": ..., "fmu": ...}], ...}``,
            paths relative to the current directory), to script systems without writing files.
        parameters: ``{"instance.variable": value}`` set on top of the scenario's parameters
            and start values.
        rrd: write a Rerun recording here. The scenario's own ``[output]`` files are not
            written by ``run`` (a script asks for what it wants).
        csv: write CSV here, columns ``time`` and ``instance.variable``.
        real_time: pace the run against the wall clock at this factor (1.0: real time, 10.0:
            ten times faster; each sample waits for its own instant, so nothing drifts); a run
            that cannot keep up says so once. None: the scenario's ``real_time``, else as
            fast as possible.
        connect: stream the recording to a running Rerun viewer as the run goes: True for
            Rerun's default address (where ``rerun`` listens), or an address such as
            ``"127.0.0.1:9876"``. A viewer that is absent or goes away is a warning, never an
            error; with ``rrd`` the file is complete whatever happens to the viewer.
        isolate: run every FMU instance in a host process of its own (the CLI's
            ``--isolate``; instances the scenario marks ``isolate = true`` are hosted
            anyway): an FMU that crashes, exits or hangs past `call_timeout` raises
            :class:`FmuError` ("instance 'x' crashed in fmi2DoStep at t = 1 s: SIGSEGV") with
            the samples before it in ``result``, and this interpreter lives on. The numbers are
            those of the run in process, bit for bit; a host takes tens of milliseconds to
            start, and each communication step a round trip through shared memory.
        call_timeout: isolated instances: a call into an FMU that does not return within this
            many seconds kills its host and fails the run [s]; None: the scenario's
            ``call_timeout``, else no limit.

    Returns:
        A structured array, fields ``time`` and ``instance.variable`` (every recorded signal),
        dtypes as :func:`simulate`'s.

    Raises:
        as :func:`simulate`.
    """
    result, note = _native.run(
        scenario,
        parameters=parameters,
        rrd=rrd,
        csv=csv,
        real_time=_float(real_time, "real_time"),
        connect=connect,
        isolate=bool(isolate),
        call_timeout=_float(call_timeout, "call_timeout"),
    )
    _warn_terminated(note)
    return result


def sweep(
    scenario: ScenarioLike,
    samples: SamplesLike,
    outputs: Union[str, Sequence[str], None] = None,
    workers: Optional[int] = None,
    rrd_dir: Optional[PathLike] = None,
    isolate: bool = False,
    call_timeout: Optional[float] = None,
):
    """Runs `scenario` once per sample, on `workers` threads that keep their FMU instances
    loaded and reuse them (fmi2Reset between samples), so that a sample costs its simulation.

    Args:
        scenario: as :func:`run`.
        samples: ``{"instance.variable": values}`` (sequences of equal length) or a list of
            ``{"instance.variable": value}`` dicts, one per sample.
        outputs: the ``instance.variable`` names (or ``*`` patterns) whose final values go into
            the table; None: every signal the scenario records.
        workers: threads (default: every core). The table does not depend on it: each sample's
            result is bit-identical to running it alone.
        rrd_dir: write each sample's Rerun recording into this folder (``sample_<k>.rrd``, all
            of one application, so the viewer overlays them on one layout).
        isolate: every FMU instance in a host process of its own (one per instance and
            worker, kept between samples like an instance in process): a sample whose FMU
            crashes, exits or hangs past `call_timeout` is a row with status ``error`` and the
            crash in its message, and the sweep goes on with a new host.
        call_timeout: isolated instances: a call that does not return within this many seconds
            fails its sample [s]; None: no limit (or the scenario's ``call_timeout``).

    Returns:
        A ``pyarrow.Table``, one row per sample in sample order: ``sample``, each swept
        parameter, ``status`` (``ok``, ``terminated`` or ``error``), ``message``, ``t_end`` [s]
        and the final value of each output in its type (as fmpy's results: a Real float64, NaN
        where the sample failed; an Integer or Enumeration int32 and a Boolean bool, null where
        the sample failed). An output that is also a swept name is called ``<name> (final)``.

    Raises:
        SamplesError for samples that cannot be run (before any run), ScenarioError/LoadError for
        the scenario. A sample that fails is a row with its status and message: the sweep goes
        on.
    """
    columns = _native.sweep(scenario, samples, _outputs(outputs), workers, rrd_dir,
                            isolate=bool(isolate),
                            call_timeout=_float(call_timeout, "call_timeout"))
    return _table(columns)


def linearize(
    model: ScenarioLike,
    start_values: Optional[Mapping[str, Number]] = None,
    time: Optional[float] = None,
    steady_state: bool = False,
    finite_differences: bool = False,
) -> Dict[str, Any]:
    """The linear model x' = A x + B u, y = C x + D u of an FMU, or of a scenario's system with
    its connections closed, at an operating point (``runner linearize``'s numbers).

    Args:
        model: an ``.fmu`` (or extracted FMU folder), a scenario ``.toml`` or a scenario dict.
        start_values: the operating point's parameters and start values (``name`` for an FMU,
            ``instance.name`` for a scenario).
        time: the operating point's time [s]; None: the experiment's start time.
        steady_state: trim the states to der(x) = 0 for the given inputs first (Newton).
        finite_differences: central differences even where the FMUs give directional
            derivatives.

    Returns:
        ``{"A", "B", "C", "D"}`` (numpy float64 matrices), ``"states"``, ``"inputs"``,
        ``"outputs"`` (names), ``"time"``, ``"x0"``, ``"u0"`` (the operating point) and
        ``"method"``.
    """
    return _native.linear_model(model, start_values=start_values, time=_float(time, "time"),
                                steady_state=bool(steady_state),
                                finite_differences=bool(finite_differences))


def lqr(
    model: ScenarioLike,
    q: Sequence[float],
    r: Sequence[float],
    start_values: Optional[Mapping[str, Number]] = None,
    time: Optional[float] = None,
    steady_state: bool = False,
    finite_differences: bool = False,
) -> Dict[str, Any]:
    """The LQR gain u = -K x on the linear model of :func:`linearize` (``runner lqr``).

    Args:
        model, start_values, time, steady_state, finite_differences: as :func:`linearize`.
        q: the state weights, the diagonal of Q (one per state, >= 0).
        r: the input weights, the diagonal of R (one per input, > 0).

    Returns:
        The linear model's dict (see :func:`linearize`) with ``"K"`` (inputs x states), ``"P"``
        (the Riccati solution) and ``"poles"`` (the closed-loop poles, complex numpy array).
    """
    out = _native.linear_model(model, start_values=start_values, time=_float(time, "time"),
                               steady_state=bool(steady_state),
                               finite_differences=bool(finite_differences),
                               q=[float(v) for v in q], r=[float(v) for v in r])
    import numpy as np

    out["poles"] = np.array([complex(re, im) for re, im in out["poles"]], dtype=complex)
    return out


def _table(columns: Mapping[str, Any]):
    """The ``pyarrow.Table`` of a sweep's columns (the form :func:`_native.sweep` returns)."""
    import pyarrow as pa

    return pa.table({name: _column(pa, name, values) for name, values in columns.items()})


def _column(pa, name: str, values: Any):
    if name in ("status", "message"):
        return pa.array(values, type=pa.string())
    # numpy columns keep their type (a masked one's mask becomes nulls); a swept parameter's
    # values come as given (int, float, bool or str; a mix of ints and floats is float64).
    return pa.array(values)


def _outputs(outputs: Union[str, Sequence[str], None]) -> List[str]:
    if outputs is None:
        return []
    if isinstance(outputs, str):
        return [outputs]
    if not isinstance(outputs, Iterable):
        raise TypeError(f"outputs: expected a list of names, got {type(outputs).__name__}")
    names = list(outputs)
    for name in names:
        if not isinstance(name, str):
            raise TypeError(f"outputs: names must be strings, got {type(name).__name__}")
    return names


def _float(value: Any, what: str) -> Optional[float]:
    if value is None:
        return None
    if isinstance(value, str):
        # fmpy accepts numbers as text too.
        try:
            return float(value)
        except ValueError:
            raise ScenarioError(f"{what}: expected a number, got {value!r}") from None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{what}: expected a number, got {type(value).__name__}") from None

