"""Reading an .rrd back in tests: an entity's rows (sample-clock times, values) and texts."""
from __future__ import annotations

import numpy as np
from rerun.chunk import RrdReader


def entity_paths(path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(str(path)).stream()}


def scalars(path, entity: str, timeline: str = "t") -> tuple[np.ndarray, np.ndarray]:
    """(times in s, values as rows × series) of every Scalars row logged to `entity`, in time order."""
    times, rows = [], []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        column = next((n for n in names if n.endswith("Scalars:scalars")), None)
        if column is None or timeline not in names:
            continue
        times.append(_seconds(batch.column(timeline)))
        rows.extend(batch.column(column).to_pylist())
    if not times:
        return np.zeros(0), np.zeros((0, 0))
    t = np.concatenate(times)
    values = np.array(rows, dtype=np.float64)
    order = np.argsort(t, kind="stable")
    return t[order], values[order]


def texts(path, entity: str) -> list[tuple[float, str]]:
    out = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        column = next((n for n in batch.schema.names if n.endswith("TextLog:text")), None)
        if column is None:
            continue
        values = [v[0] if isinstance(v, list) else v for v in batch.column(column).to_pylist()]
        out.extend(zip(_seconds(batch.column("t")), values))
    return sorted(out)


def blueprint_count(path) -> int:
    return len(RrdReader(str(path)).blueprints())


def _seconds(column) -> np.ndarray:
    """A duration timeline column (int ns) as seconds."""
    values = column.to_numpy(zero_copy_only=False)
    return values.astype("timedelta64[ns]").astype(np.int64) / 1e9 if values.dtype.kind == "m" else values / 1e9
