"""`live:`: how a run paced by the wall clock treats an input that is late (see
pipeline/transport): `deadline_ms` it waits for it, then feeds `missing` (hold or zeros), and
tries to reconnect to a lost peer every `reconnect_s`."""
from __future__ import annotations

import math

from ..errors import Diagnostics
from .syntax import LIVE_KEYS
from .toplevel import check_keys
from .yamlsource import Document

#: (key, lowest value, whether the lowest is allowed, unit) of the numbers of live:
NUMBERS = (("deadline_ms", 0, False, "ms"), ("reconnect_s", 0, True, "s"))


def read_live(errors: Diagnostics, doc: Document, data: dict) -> dict | None:
    """The graph's `live:` mapping, checked: only its valid entries are kept."""
    spec = data.get("live")
    if spec is None:
        return None
    if not isinstance(spec, dict):
        errors.add("'live' must be a mapping", doc.loc(("live",)),
                   allowed="{deadline_ms: MS, missing: hold | zeros, reconnect_s: S}")
        return None
    check_keys(errors, doc, ("live",), spec, LIVE_KEYS, "live key")
    out = {}
    for key, low, closed, unit in NUMBERS:
        value = spec.get(key)
        if value is None:
            continue
        if not _number_from(value, low, closed):
            at_least = '≥' if closed else '>'
            errors.add(f"live.{key} must be a number {at_least} {low} [{unit}], got {value!r}",
                       doc.loc(("live", key)), allowed=f"a number {at_least} {low} [{unit}]")
            continue
        out[key] = float(value)
    missing = spec.get("missing")
    if missing is None:
        return out
    if missing not in ("hold", "zeros"):
        errors.add(f"live.missing must be hold or zeros, got {missing!r}", doc.loc(("live", "missing")),
                   allowed="hold, zeros", hint="hold repeats an input's last sample, zeros feeds zeros")
    else:
        out["missing"] = missing
    return out


def _number_from(value, low, closed: bool) -> bool:
    """Whether value is a finite number above low (or equal to it, if closed)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return (value >= low if closed else value > low) and value < math.inf
