"""The sweep of :func:`fmi_runner.sweep` spread over a Dask cluster.

``sweep(client, scenario, samples, outputs)`` checks the samples on the client (the same checks
as the local sweep, before anything is sent), splits them into chunks, ships the scenario and its
files (FMUs, input tables) to the workers once, as bytes (the workers need no shared file system
and no copy of the project), runs each chunk with :func:`fmi_runner.sweep` on a worker, and
returns the same ``pyarrow.Table`` the local sweep returns. A worker that dies costs the chunks it
was running, which the scheduler runs again elsewhere; a chunk whose task fails is retried.

Needs the ``dask`` extra (``pip install "fmi-runner[dask]"``: dask and distributed).
"""
from __future__ import annotations

import hashlib
import math
import os
import pathlib
import sys
import tempfile
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import SamplesError, SamplesLike, ScenarioLike

__all__ = ["sweep"]


def sweep(
    client: Any,
    scenario: ScenarioLike,
    samples: SamplesLike,
    outputs: Union[str, Sequence[str], None] = None,
    chunk_size: Optional[int] = None,
    retries: int = 2,
    isolate: bool = False,
    call_timeout: Optional[float] = None,
):
    """Runs :func:`fmi_runner.sweep` over a Dask cluster and returns the same table.

    Args:
        client: a ``distributed.Client``.
        scenario: a TOML scenario file or a dict of the same schema (as :func:`fmi_runner.run`);
            its FMUs and input tables are read here and sent to the workers as bytes.
        samples: as :func:`fmi_runner.sweep`.
        outputs: as :func:`fmi_runner.sweep`.
        chunk_size: samples per task; None: about four chunks per worker thread, so that the
            cluster stays busy to the end and a lost worker costs little.
        retries: how often a chunk whose task raised is run again.
        isolate, call_timeout: as :func:`fmi_runner.sweep` (each worker hosts its instances in
            processes of its own, started by the worker's interpreter): a crashing sample is an
            error row, its chunk and its worker go on.

    Returns:
        The ``pyarrow.Table`` of :func:`fmi_runner.sweep`, rows in sample order.

    Each chunk runs on one thread of its worker (``workers=1``): Dask's worker threads and
    processes give the parallelism, and a chunk releases the GIL while it runs.
    """
    import fmi_runner

    payload = _payload(scenario)
    names_outputs = fmi_runner._outputs(outputs)
    call_timeout = fmi_runner._float(call_timeout, "call_timeout")
    columns = _columns(samples)
    n = len(next(iter(columns.values()))) if columns else 0
    # The local sweep's checks (shape, names, values, outputs), before any task is sent.
    fmi_runner._native.check_sweep(scenario, columns, names_outputs, call_timeout)
    if chunk_size is None:
        threads = sum(client.nthreads().values()) or 1
        chunk_size = max(1, math.ceil(n / (4 * threads)))
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"chunk_size: expected a positive integer, got {chunk_size!r}")
    chunks = [(start, {name: values[start:start + chunk_size] for name, values in
                       columns.items()}) for start in range(0, n, chunk_size)]
    # hash=False: the payload is named by its digest already; Dask's own hash of its bytes
    # (tokenize) was most of the scatter's time.
    [shipped] = client.scatter([payload], broadcast=True, hash=False)
    futures = client.map(_run_chunk, chunks, payload=shipped, outputs=names_outputs,
                         isolate=bool(isolate), call_timeout=call_timeout, retries=retries,
                         pure=False)
    parts = client.gather(futures)
    return fmi_runner._table(_concatenate(parts))


def _columns(samples: SamplesLike) -> Dict[str, List[Any]]:
    """The samples as equal-length lists by name (the shape is checked by check_sweep)."""
    if isinstance(samples, Mapping):
        columns = {}
        for name, values in samples.items():
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
                raise TypeError(f"samples[{name!r}]: expected a sequence of values, got "
                                f"{type(values).__name__}")
            columns[name] = list(values)
        return columns
    if isinstance(samples, (str, bytes)) or not hasattr(samples, "__iter__"):
        raise TypeError("samples: expected a dict of equal-length sequences or a list of "
                        f"dicts, got {type(samples).__name__}")
    records = list(samples)
    for k, record in enumerate(records):
        if not isinstance(record, Mapping):
            raise TypeError(f"samples[{k}]: expected a dict, got {type(record).__name__}")
    names = list(records[0]) if records else []
    for k, record in enumerate(records):
        if set(record) != set(names):
            raise SamplesError(f"samples: sample {k} names {sorted(record)}, sample 0 "
                               f"names {sorted(names)} (every sample must name the same)")
    return {name: [record[name] for record in records] for name in names}


# ---------------------------------------------------------------------------------------------
# The scenario and its files as bytes


def _payload(scenario: ScenarioLike) -> Dict[str, Any]:
    """``{"scenario": dict with file names in place of paths, "files": {name: bytes}}``."""
    if isinstance(scenario, Mapping):
        data, base = _deep_copy(scenario), pathlib.Path.cwd()
    elif isinstance(scenario, (str, os.PathLike)):
        path = pathlib.Path(scenario)
        try:
            text = path.read_text()
        except OSError as e:
            from . import ScenarioError
            raise ScenarioError(f"{path}: cannot read the scenario: {e}") from None
        data, base = _toml_loads(text, path), path.parent
    else:
        raise TypeError("scenario: expected a path to a TOML file or a dict of the same schema, "
                        f"got {type(scenario).__name__}")
    data.pop("output", None)  # the client's files; a sweep writes none of them
    files: Dict[str, bytes] = {}
    names: Dict[str, str] = {}

    def ship(path_text: str) -> str:
        path = (base / path_text).resolve()
        key = str(path)
        if key not in names:
            name = f"{len(names)}_{path.name}"
            try:
                files[name] = path.read_bytes()
            except OSError:
                # Left as it is: the check on the client reports the missing file by its path.
                return key
            names[key] = name
        return names[key]

    for instance in data.get("instance", []) or []:
        if isinstance(instance, dict) and isinstance(instance.get("fmu"), (str, os.PathLike)):
            instance["fmu"] = ship(os.fspath(instance["fmu"]))
    for signal in data.get("input", []) or []:
        if isinstance(signal, dict) and signal.get("kind") == "table" and "file" in signal:
            signal["file"] = ship(os.fspath(signal["file"]))
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode())
        digest.update(hashlib.sha256(files[name]).digest())
    return {"scenario": data, "files": files, "digest": digest.hexdigest()[:32],
            "shipped": sorted(names.values())}


def _toml_loads(text: str, path: pathlib.Path) -> Dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # the dask extra pins tomli there
        import tomli as tomllib
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        from . import ScenarioError
        raise ScenarioError(f"{path}: {e}") from None


def _deep_copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_deep_copy(v) for v in value]
    return value


def _localised(payload: Dict[str, Any], folder: pathlib.Path) -> Dict[str, Any]:
    """The shipped scenario with its file names as paths into `folder`."""
    scenario = _deep_copy(payload["scenario"])
    shipped = set(payload["shipped"])
    for instance in scenario.get("instance", []) or []:
        if isinstance(instance, dict) and instance.get("fmu") in shipped:
            instance["fmu"] = str(folder / instance["fmu"])
    for signal in scenario.get("input", []) or []:
        if isinstance(signal, dict) and signal.get("file") in shipped:
            signal["file"] = str(folder / signal["file"])
    return scenario


_MATERIALISED: Dict[str, pathlib.Path] = {}


def _materialised(payload: Dict[str, Any]) -> pathlib.Path:
    """The shipped files written once per process into a folder named by their content."""
    digest = payload["digest"]
    folder = _MATERIALISED.get(digest)
    if folder is not None and folder.is_dir():
        return folder
    folder = pathlib.Path(tempfile.gettempdir()) / "fmi_runner_dask" / digest
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in payload["files"].items():
        target = folder / name
        if target.is_file() and target.stat().st_size == len(data):
            continue
        # Written aside and renamed: a reader (another worker process) never sees half a file.
        fd, partial = tempfile.mkstemp(dir=folder, prefix=".partial-")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(partial, target)
    _MATERIALISED[digest] = folder
    return folder


# ---------------------------------------------------------------------------------------------
# On a worker


def _run_chunk(chunk: Tuple[int, Dict[str, List[Any]]], payload: Dict[str, Any],
               outputs: List[str], isolate: bool = False,
               call_timeout: Optional[float] = None) -> Dict[str, Any]:
    """One chunk on one worker thread: the local sweep's columns, sample indices global."""
    from . import _native

    start, samples = chunk
    scenario = _localised(payload, _materialised(payload))
    columns = _native.sweep(scenario, samples, outputs, 1, None, isolate=isolate,
                            call_timeout=call_timeout)
    columns["sample"] = columns["sample"] + start
    return columns


def _concatenate(parts: List[Dict[str, Any]]) -> Dict[str, Any]:
    merged: Dict[str, Any] = {}
    for name in parts[0]:
        values = [part[name] for part in parts]
        if isinstance(values[0], np.ma.MaskedArray):  # an Integer or Boolean output
            merged[name] = np.ma.concatenate(values)
        elif isinstance(values[0], np.ndarray):
            merged[name] = np.concatenate(values)
        else:
            merged[name] = [v for part in values for v in part]
    return merged
