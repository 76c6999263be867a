"""The scan's settings from the subject profile's `scan:` section, checked before anything is
stimulated: the safety envelope (the highest current, the amplitudes tried), the pad-set sizes,
the posture tolerance and the pads never to use.

    scan:
      max_current: 15      # mA, the subject's tolerance (at most 15)
      currents: [2, 15]    # mA, the amplitudes tried (within 2-15 mA, the paper's range)
      current_step: 1      # mA, the stimulator's resolution
      pads: [2, 12]        # set sizes (within the paper's n = 2-12)
      tolerance: 3         # °, the target of eq. 15 (paper: ±3°)
      exclude: []          # pads never stimulated

Every key is optional (the paper's values); a mistake is a UserError at its file:line:column
saying what is allowed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import Diagnostics, Loc, UserError, did_you_mean, one_of
from ..graph import load_file

#: the hard envelope of every scan: the paper's range of amplitudes (section 3.1) and set sizes
CURRENT_RANGE = (2.0, 15.0)
SIZE_RANGE = (2, 12)
KEYS = ("max_current", "currents", "current_step", "pads", "tolerance", "exclude")


@dataclass(frozen=True)
class Envelope:
    """What a scan may stimulate and when it stops (defaults: the paper's)."""

    max_current: float = CURRENT_RANGE[1]
    currents: tuple = CURRENT_RANGE
    current_step: float = 1.0
    sizes: tuple = SIZE_RANGE
    tolerance: float = 3.0
    exclude: tuple = ()
    #: where `exclude` is written (its pads are checked against the array later)
    exclude_loc: Loc | None = None

    def amplitudes(self) -> list:
        """The amplitudes tried: currents[0], + current_step, … up to min(currents[1], max_current)."""
        top = min(self.currents[1], self.max_current)
        count = int(math.floor((top - self.currents[0]) / self.current_step + 1e-9)) + 1
        return [round(self.currents[0] + i * self.current_step, 9) for i in range(count)]

    def as_dict(self) -> dict:
        return {"max_current": self.max_current, "currents": list(self.currents),
                "current_step": self.current_step, "pads": list(self.sizes),
                "tolerance": self.tolerance, "exclude": list(self.exclude)}


def read_envelope(profile) -> Envelope:
    """The Envelope of a subject profile's `scan:` section (the defaults where it has none)."""
    doc = load_file(Path(profile))
    section = doc.data.get("scan") if isinstance(doc.data, dict) else None
    if section is None:
        return Envelope()
    errors = Diagnostics()
    if not isinstance(section, dict):
        raise UserError("scan: must be a mapping of the scan's settings", loc=doc.loc(("scan",)),
                        allowed=one_of(KEYS))
    for key in section:
        if key not in KEYS:
            errors.add(f"unknown scan setting '{key}'", doc.key_loc(("scan", key)), allowed=one_of(KEYS),
                       hint=did_you_mean(key, KEYS))
    lo, hi = CURRENT_RANGE

    def where(key):
        return doc.loc(("scan", key))
    max_current = _number(errors, section, "max_current", where, hi, lambda v: lo <= v <= hi,
                          f"a current in [{lo:g}, {hi:g}] mA (the safety envelope: the paper's range)",
                          "outside the safety envelope")
    currents = _pair(errors, section, "currents", where, CURRENT_RANGE, float,
                     f"[lowest, highest] mA within [{lo:g}, {hi:g}] (the safety envelope)")
    if currents and max_current is not None and currents[0] > max_current:
        errors.add(f"scan.currents start at {currents[0]:g} mA, above scan.max_current = {max_current:g} mA",
                   where("currents"), allowed=f"a lowest current ≤ {max_current:g} mA")
    step = _number(errors, section, "current_step", where, 1.0, lambda v: 0 < v <= hi - lo,
                   f"a step in (0, {hi - lo:g}] mA", "not a usable step")
    sizes = _pair(errors, section, "pads", where, SIZE_RANGE, int,
                  f"[fewest, most] pads per set, whole numbers within [{SIZE_RANGE[0]}, {SIZE_RANGE[1]}]")
    tolerance = _number(errors, section, "tolerance", where, 3.0, lambda v: v > 0,
                        "a positive angle in degrees (paper: 3)", "not a tolerance")
    exclude = section.get("exclude", [])
    if exclude is None:
        exclude = []
    if not isinstance(exclude, list) or not all(isinstance(p, str) for p in exclude):
        errors.add(f"scan.exclude must list pad labels, got {exclude!r}", where("exclude"),
                   allowed="a list of pad labels, e.g. [C4, D4]")
        exclude = []
    errors.raise_if_any()
    return Envelope(max_current, currents, step, sizes, tolerance, tuple(exclude), where("exclude"))


def _number(errors, section, key, where, default, ok, allowed, what):
    value = section.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        errors.add(f"scan.{key} must be a number, got {value!r}", where(key), allowed=allowed)
        return None
    if not ok(value):
        errors.add(f"scan.{key} = {value:g} is {what}", where(key), allowed=allowed)
        return None
    return float(value)


def _pair(errors, section, key, where, limits, kind, allowed):
    value = section.get(key, list(limits))
    numbers = isinstance(value, list) and len(value) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not numbers or (kind is int and any(v != int(v) for v in value)):
        errors.add(f"scan.{key} must be [lowest, highest], got {value!r}", where(key), allowed=allowed)
        return None
    low, high = kind(value[0]), kind(value[1])
    if not limits[0] <= low <= high <= limits[1]:
        unit = " mA" if kind is float else ""
        errors.add(f"scan.{key} [{low:g}, {high:g}]{unit} is outside the safety envelope"
                   if kind is float else f"scan.{key} [{low}, {high}] is outside the paper's n = 2-12",
                   where(key), allowed=allowed)
        return None
    return (low, high)
