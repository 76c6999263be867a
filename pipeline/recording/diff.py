"""Comparing two recordings channel by channel, and tracing where they start to diverge."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .reader import Recording, Signal


@dataclass
class ChannelDiff:
    """How one signal compares between recording A and recording B."""

    name: str
    status: str                 # "same", "differs", "only in A", "only in B", "shape"
    first_sample: int | None = None     # index (at the signal's rate) of the first difference
    first_time: float | None = None
    max_abs: float = 0.0
    count: int = 0              # differing samples


def diff(a: Recording, b: Recording, tolerance: float = 0.0) -> tuple[list[ChannelDiff], str | None]:
    """Compare two recordings channel by channel; also name where the divergence starts.

    The origin is the differing channel whose first difference comes earliest in sample-clock
    time; ties go to the block earliest in the recorded sorted order (upstream first), so a
    change that propagates down a chain is traced to the block that changed.
    """
    out = []
    for name in sorted(set(a.signals) | set(b.signals)):
        if name not in b.signals:
            out.append(ChannelDiff(name, "only in A"))
        elif name not in a.signals:
            out.append(ChannelDiff(name, "only in B"))
        else:
            out.append(_compare(name, a.signals[name], b.signals[name], tolerance))
    order = {blk: i for i, blk in enumerate(a.resolved.get("order", []))}
    differing = [d for d in out if d.status == "differs"]
    origin = None
    if differing:
        first = min(differing, key=lambda d: (d.first_time, order.get(d.name.rsplit(".", 1)[0], 1 << 30)))
        origin = first.name
    return out, origin


def _compare(name: str, sa: Signal, sb: Signal, tolerance: float) -> ChannelDiff:
    """One signal of both recordings, row by row (NaN equals NaN; a longer one differs at the
    first row the other lacks)."""
    n = min(len(sa.data), len(sb.data))
    da = sa.data[:n].reshape(n, -1).astype(np.float64)
    db = sb.data[:n].reshape(n, -1).astype(np.float64)
    if da.shape[1] != db.shape[1] or sa.rate != sb.rate:
        return ChannelDiff(name, "shape", 0, 0.0)
    delta = np.abs(da - db)
    bad = ~((delta <= tolerance) | (np.isnan(da) & np.isnan(db)))
    rows = np.flatnonzero(bad.any(axis=1))
    if len(sa.data) != len(sb.data) and not rows.size:
        rows = np.array([n])
    if not rows.size:
        return ChannelDiff(name, "same")
    first = int(rows[0])
    idx = int(sa.index[first]) if first < len(sa.index) else int(sb.index[first])
    finite = delta[np.isfinite(delta)]
    return ChannelDiff(name, "differs", idx, idx / sa.rate,
                       float(finite.max()) if finite.size else math.inf, int(rows.size))
