"""Reading `.rrd` recordings back with rerun-sdk 0.36.3 (the recorder's version), for the tests.

0.36 has no `rerun.dataframe`; these helpers iterate the chunks of `RrdReader(path).stream()`.
Signals are on the `sim_time` timeline (a duration, read here as int64 nanoseconds).
"""
import numpy as np
import pyarrow as pa
from rerun.experimental import RrdReader


def chunks(path, blueprint=False):
    reader = RrdReader(path)
    store = reader.blueprints()[0] if blueprint else None
    return list(reader.stream(store=store))


def columns(chunk):
    """{column name: python values} of a chunk; time columns as int64 nanoseconds."""
    batch = chunk.to_record_batch()
    out = {}
    for name in batch.schema.names:
        column = batch.column(name)
        if pa.types.is_duration(column.type) or pa.types.is_timestamp(column.type):
            column = column.cast(pa.int64())
        out[name] = column.to_pylist()
    return out


def temporal(path, entity, component):
    """(sim_time ns, values) of one component of an entity, over all its chunks, time-sorted."""
    rows = []
    for chunk in chunks(path):
        if chunk.entity_path != entity or chunk.is_static:
            continue
        cols = columns(chunk)
        if component in cols:
            rows += zip(cols["sim_time"], cols[component])
    rows.sort(key=lambda r: r[0])
    return [r[0] for r in rows], [r[1] for r in rows]


def static(path, entity):
    out = {}
    for chunk in chunks(path):
        if chunk.entity_path == entity and chunk.is_static:
            out.update(columns(chunk))
    return out


def final_value(path, entity):
    _, values = temporal(path, entity, "Scalars:scalars")
    assert values, f"{entity} has no samples in {path}"
    return values[-1][0]


def scalar_series(path, entity):
    """(t [s], values) arrays of the scalar signal recorded at `entity` (e.g. "/plant/z")."""
    times, values = temporal(path, entity, "Scalars:scalars")
    assert values, f"{entity} has no samples in {path}"
    return np.array(times, dtype=float) * 1e-9, np.array([v[0] for v in values])
