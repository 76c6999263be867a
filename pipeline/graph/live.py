"""`live:`: how a run paced by the wall clock behaves (pipeline/runtime/pacing.py,
pipeline/transport): `overrun` says what a frame that ends after its deadline does (count,
warn, stop), `priority` whether the pacing thread asks for real-time scheduling; an input from
another node that is late is waited for `deadline_ms`, then replaced as `missing` says (hold or
zeros); a lost peer may come back within `reconnect_s`."""
from __future__ import annotations

import math

from ..errors import Diagnostics
from .syntax import LIVE_KEYS
from .toplevel import check_keys
from .yamlsource import Document

#: (key, lowest value, whether the lowest is allowed, unit) of the numbers of live:
NUMBERS = (("deadline_ms", 0, False, "ms"), ("reconnect_s", 0, True, "s"))
#: (key, its choices, what they mean) of the words of live:
CHOICES = (("missing", ("hold", "zeros"), "hold repeats an input's last sample, zeros feeds zeros"),
           ("overrun", ("count", "warn", "stop"),
            "what a frame that ends after its deadline does: counted, counted and reported, or "
            "the end of the run (sinks safe)"),
           ("priority", ("auto", "realtime", "normal"),
            "realtime: the pacing thread under SCHED_FIFO (refused where not allowed); auto: realtime "
            "where the system allows it; normal: an ordinary thread"))


def read_live(errors: Diagnostics, doc: Document, data: dict) -> dict | None:
    """The graph's `live:` mapping, checked: only its valid entries are kept."""
    spec = data.get("live")
    if spec is None:
        return None
    if not isinstance(spec, dict):
        errors.add("'live' must be a mapping", doc.loc(("live",)),
                   allowed="{deadline_ms: MS, missing: hold | zeros, reconnect_s: S, overrun: count | warn | stop, "
                           "priority: auto | realtime | normal}")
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
    for key, choices, hint in CHOICES:
        value = spec.get(key)
        if value is None:
            continue
        if value not in choices:
            errors.add(f"live.{key} must be {_either(choices)}, got {value!r}", doc.loc(("live", key)),
                       allowed=", ".join(choices), hint=hint)
        else:
            out[key] = value
    return out


def _either(choices) -> str:
    """'a or b', 'a, b or c'."""
    return ", ".join(choices[:-1]) + " or " + choices[-1]


def _number_from(value, low, closed: bool) -> bool:
    """Whether value is a finite number above low (or equal to it, if closed)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return (value >= low if closed else value > low) and value < math.inf
