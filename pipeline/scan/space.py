"""The search space of a scan: which pads of the array may be stimulated together, at which
amplitudes, and the check every candidate passes before it is stimulated.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from ..errors import Loc, UserError, one_of
from .envelope import Envelope
from .trials import Candidate


@dataclass(frozen=True)
class SearchSpace:
    """Pad sets of `sizes` pads among `usable` (indices into `labels`), at `amplitudes` mA."""

    labels: tuple
    positions: np.ndarray        # pads × 2, grid positions in pad pitches
    usable: tuple                # the pads that may be stimulated (not excluded), in array order
    sizes: tuple                 # (fewest, most) pads per set
    amplitudes: tuple            # mA, increasing
    max_current: float

    @classmethod
    def of(cls, labels, positions, envelope: Envelope) -> "SearchSpace":
        """The space of an array under an envelope; an excluded pad that is not on the array, or
        too few usable pads for the smallest set, is a UserError at the profile's line."""
        labels = tuple(labels)
        where = envelope.exclude_loc or Loc("scan.exclude")
        for label in envelope.exclude:
            if label not in labels:
                raise UserError(f"scan.exclude: pad {label!r} is not on the array", loc=where,
                                allowed="pads of the array: " + one_of(labels, limit=64))
        usable = tuple(i for i, label in enumerate(labels) if label not in envelope.exclude)
        fewest, most = envelope.sizes
        if len(usable) < fewest:
            raise UserError(f"scan.exclude leaves {len(usable)} usable pads, fewer than the {fewest} of the "
                            "smallest set", loc=where, allowed=f"at most {len(labels) - fewest} pads excluded")
        return cls(labels, np.asarray(positions, dtype=np.float64), usable, (fewest, min(most, len(usable))),
                   tuple(envelope.amplitudes()), envelope.max_current)

    def candidate(self, pads, current: float) -> Candidate:
        """A Candidate from pad indices (any order) and an amplitude."""
        return Candidate(tuple(self.labels[i] for i in sorted(pads)), float(current))

    def indices(self, candidate: Candidate) -> list:
        return [self.labels.index(label) for label in candidate.pads]

    def set_count(self) -> int:
        """How many pad sets the space holds."""
        return sum(comb(len(self.usable), n) for n in range(self.sizes[0], self.sizes[1] + 1))

    def check(self, candidate: Candidate) -> None:
        """Refuse, before it is stimulated, a candidate outside the space: pads not on the array
        or excluded, a set size or an amplitude outside the envelope (the rest measurement, no
        pads at 0 mA, is allowed)."""
        if candidate.is_rest and candidate.current == 0:
            return
        for label in candidate.pads:
            if label not in self.labels:
                raise UserError(f"pad {label!r} is not on the array; nothing was stimulated",
                                loc=Loc("scan"), allowed="pads of the array: " + one_of(self.labels, limit=64))
            if self.labels.index(label) not in self.usable:
                raise UserError(f"pad {label} is excluded (scan.exclude); nothing was stimulated",
                                loc=Loc("scan"), allowed="pads not in scan.exclude")
        if len(set(candidate.pads)) != len(candidate.pads):
            raise UserError(f"a pad appears twice in {candidate.describe()}; nothing was stimulated", loc=Loc("scan"))
        fewest, most = self.sizes
        if not fewest <= len(candidate.pads) <= most:
            raise UserError(f"a set of {len(candidate.pads)} pads is outside the scan's sizes; nothing was "
                            "stimulated", loc=Loc("scan"), allowed=f"{fewest} to {most} pads")
        if candidate.current not in self.amplitudes:
            raise UserError(f"{candidate.current:g} mA is outside the safety envelope; nothing was stimulated",
                            loc=Loc("scan"), allowed=f"one of {', '.join(f'{a:g}' for a in self.amplitudes)} mA "
                            f"(at most max_current = {self.max_current:g} mA)")

    def pad_currents(self, candidate: Candidate) -> np.ndarray:
        """The current through each pad, as the scan models the array: the amplitude shared
        equally by the candidate's pads (electrode_array with equal conductances)."""
        currents = np.zeros(len(self.labels))
        if candidate.pads:
            currents[self.indices(candidate)] = candidate.current / len(candidate.pads)
        return currents
