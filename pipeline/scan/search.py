"""The matrix scan's search: few stimulation trials, because each costs the patient time and fatigue.

The paper found its pads by trial and error over pad sets of n = 2…12 and amplitudes of 2–15 mA,
which for a 16-pad array are about 900,000 combinations. This search learns, from the postures
it measures, how each pad moves each finger joint, and stimulates only what that knowledge
predicts to be best:

1. measure the hand at rest (no stimulation);
2. explore: a few sets that together cover every usable pad, each pad at about 2 mA (more if
   the hand hardly moved), so every pad is seen once or twice;
3. then, trial after trial: fit a local linear model of the posture in the pads' currents
   (below), find the pad set and amplitude it predicts closest to the desired posture
   (eq. 15), and stimulate that one (never one already tried). Each measurement corrects the
   model where it matters, near the best trial so far. The session stops at the tolerance.

The model: the posture change from rest is Δφ ≈ J · i, i the current through each pad (the
amplitude shared equally by the set's pads), J (8 joints × pads) fitted by Bayesian linear
regression per joint. Its prior says that a pad moves a joint by a few degrees per mA and that
neighbouring pads act alike (a squared-exponential covariance over the pad grid: selectivity
overlaps), so a trial informs the pads around those it stimulated. The trials are weighted by
how close their pad currents are to the best trial's, so the fit is local where the true
response (thresholds, saturation, current division) is not linear. For a set S at amplitude I
the prediction is Δφ = I · mean_{p ∈ S} J_p, whose best amplitude has a closed form (then the
nearest amplitudes of the grid). Spaces of up to ENUMERATE sets are searched whole on the
model; larger ones (a 32-pad array has hundreds of millions) by hill climbing on the model
(add, remove or swap one pad) from several starts.

Everything is a function of the trials so far and the seed: the same history gives the same
next trial, which is what lets a scan resume after an interruption.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from .space import SearchSpace
from .trials import REST, Candidate

PRIOR_SCALE = 5.0       # °/mA: the prior standard deviation of one pad's effect on one joint
PRIOR_LENGTH = 1.0      # pad pitches: the distance over which pads are expected to act alike
NOISE = 1.0             # °: the measurement noise the fit assumes
LOCAL_FLOOR = 0.05      # the weight of a trial far from the best one
PAD_CURRENT = 2.2       # mA per pad in the exploration trials, at first
STILL = 3.0             # °: an exploration trial that moved no joint more than this raises the current
ENUMERATE = 150_000     # search the model over every set up to this many sets
SHORTLIST = 256         # of which the best this many are sorted first
STARTS = 6              # hill-climbing starts on the model, for larger spaces


class MatrixScan:
    """The model-based search (see the module docstring); `propose(history)` gives the next trial."""

    name = "matrix scan"

    def __init__(self, space: SearchSpace, seed: int = 0):
        self.space = space
        self.seed = int(seed)
        self._masks = self._sizes = None
        usable = len(space.usable)
        self.explore_size = int(np.clip(5, space.sizes[0], min(space.sizes[1], 7)))
        self.explorations = max(3, math.ceil(1.5 * usable / self.explore_size))

    # ----------------------------------------------------------------------- the next trial
    def propose(self, history) -> Candidate | None:
        if not history:
            return REST
        rest = history[0].measurement
        stimulated = history[1:]
        if len(stimulated) < self.explorations:
            return self._exploration(stimulated, rest)
        currents = np.array([self.space.pad_currents(t.candidate) for t in stimulated])
        changes = np.array([t.measurement.angles - rest.angles for t in stimulated])
        best = min(stimulated, key=lambda t: t.measurement.rms)
        effect = self._fit(currents, changes, self.space.pad_currents(best.candidate))
        wanted = rest.desired - rest.angles
        tried = {(t.candidate.pads, t.candidate.current) for t in history}
        for pads, current in self._ranked(effect, wanted, best):
            candidate = self.space.candidate(pads, current)
            if (candidate.pads, candidate.current) not in tried:
                return candidate
        return None

    def _exploration(self, stimulated, rest) -> Candidate:
        """Trial e of the exploration: deal the usable pads, shuffled, into sets of
        explore_size, so that the sets cover every pad; the amplitude gives each pad about
        PAD_CURRENT mA, times 1.4 for every earlier exploration trial that hardly moved the hand."""
        index = len(stimulated)
        rng = np.random.default_rng([self.seed, 7])
        deck = []
        while len(deck) < (index + 1) * self.explore_size:
            deck += list(rng.permutation(self.space.usable))
        pads = set(deck[index * self.explore_size:(index + 1) * self.explore_size])
        while len(pads) < self.explore_size:          # a pad dealt twice into one set
            pads.add(int(rng.choice(self.space.usable)))
        still = sum(np.max(np.abs(t.measurement.angles - rest.angles)) < STILL for t in stimulated)
        return self.space.candidate(pads, self._nearest(PAD_CURRENT * 1.4 ** still * len(pads)))

    def _nearest(self, current: float) -> float:
        grid = np.asarray(self.space.amplitudes)
        return float(grid[np.argmin(np.abs(grid - current))])

    # ------------------------------------------------------------------------- the model
    def _fit(self, currents, changes, around) -> np.ndarray:
        """J (joints × pads): the posterior mean of the local linear model, the trials weighted
        by the closeness of their pad currents to `around` (the best trial's)."""
        distance2 = ((currents - around[None, :]) ** 2).sum(axis=1)
        width2 = max(float(np.median(distance2)), 0.5)
        weight = np.exp(-distance2 / (2.0 * width2)) + LOCAL_FLOOR
        positions = self.space.positions
        apart2 = ((positions[:, None, :] - positions[None, :, :]) ** 2).sum(axis=2)
        prior = PRIOR_SCALE ** 2 * np.exp(-apart2 / (2.0 * PRIOR_LENGTH ** 2)) + 1e-6 * np.eye(len(positions))
        precision = currents.T @ (weight[:, None] * currents) / NOISE ** 2 + np.linalg.inv(prior)
        return np.linalg.solve(precision, currents.T @ (weight[:, None] * changes) / NOISE ** 2).T

    def _predict(self, per_ma: np.ndarray, wanted: np.ndarray):
        """For posture changes per mA b (sets × joints): each set's best amplitude I of the grid
        and the RMS the model predicts with it, √((|g|² − 2I·b·g + I²·|b|²)/8) for the wanted
        change g: the ideal I = b·g / |b|², then the grid's amplitudes on either side of it."""
        grid = np.asarray(self.space.amplitudes)
        along = per_ma @ wanted
        power = np.maximum((per_ma * per_ma).sum(axis=1), 1e-12)
        ideal = np.clip(along / power, grid[0], grid[-1])
        upper = np.clip(np.searchsorted(grid, ideal), 0, len(grid) - 1)
        best_rms = np.full(len(per_ma), np.inf)
        best_current = np.zeros(len(per_ma))
        for index in (np.maximum(upper - 1, 0), upper):
            current = grid[index]
            square = (wanted @ wanted - 2.0 * current * along + current * current * power) / len(wanted)
            rms = np.sqrt(np.maximum(square, 0.0))
            better = rms < best_rms
            best_rms[better], best_current[better] = rms[better], current[better]
        return best_current, best_rms

    def _ranked(self, effect, wanted, best):
        """(pads, current) pairs in the order of the RMS the model predicts, best first."""
        usable = np.asarray(self.space.usable)
        if self.space.set_count() > ENUMERATE:
            yield from self._climbed(effect, wanted, best)
            return
        masks, sizes = self._all_sets()
        per_ma = (masks @ effect[:, usable].T) / sizes[:, None]
        current, rms = self._predict(per_ma, wanted)
        first = min(SHORTLIST, len(rms) - 1)           # sort the best few first: usually enough
        shortlist = np.argpartition(rms, first)[:first + 1]
        ranked = shortlist[np.argsort(rms[shortlist], kind="stable")]
        for rows in (ranked, None):
            for row in rows if rows is not None else np.argsort(rms, kind="stable"):
                yield tuple(usable[masks[row] > 0]), float(current[row])

    def _all_sets(self):
        """Every allowed set, as rows of 0/1 over the usable pads, and their sizes (built once)."""
        if self._masks is None:
            count = len(self.space.usable)
            fewest, most = self.space.sizes
            if count <= 20:                # every subset as the bits of a number, then by size
                bits = (np.arange(1 << count)[:, None] >> np.arange(count)) & 1
                size = bits.sum(axis=1)
                rows = bits[(size >= fewest) & (size <= most)]
            else:                          # few sets of many pads: list them
                rows = [np.isin(np.arange(count), chosen) for n in range(fewest, most + 1)
                        for chosen in itertools.combinations(range(count), n)]
            self._masks = np.asarray(rows, dtype=np.float64)
            self._sizes = self._masks.sum(axis=1)
        return self._masks, self._sizes

    # ----------------------------------------------- hill climbing on the model (large arrays)
    def _climbed(self, effect, wanted, best):
        """Local optima of the model from STARTS starts (the best trial's set, then random
        sets), every set visited ranked by its predicted RMS."""
        rng = np.random.default_rng([self.seed, 11])
        usable = list(self.space.usable)
        fewest, most = self.space.sizes
        starts = [tuple(sorted(self.space.indices(best.candidate)))]
        for _ in range(STARTS - 1):
            n = int(rng.integers(fewest, most + 1))
            starts.append(tuple(sorted(int(p) for p in rng.choice(usable, n, replace=False))))
        seen = {}
        for start in starts:
            current = start
            while True:
                moves = one_pad_away(current, usable, fewest, most)
                per_ma = np.array([effect[:, list(s)].mean(axis=1) for s in moves])
                amps, rms = self._predict(per_ma, wanted)
                for s, a, r in zip(moves, amps, rms):
                    seen[s] = (float(r), float(a))
                step = int(np.argmin(rms))
                if moves[step] == current or rms[step] >= seen.get(current, (np.inf,))[0]:
                    break
                current = moves[step]
        for pads, (rms, amp) in sorted(seen.items(), key=lambda item: item[1][0]):
            yield pads, amp


def one_pad_away(pads: tuple, usable, fewest: int, most: int) -> list:
    """The set itself and every set one pad away (a pad added, removed or swapped for another),
    sizes kept within fewest … most; sets as sorted tuples of pad indices."""
    inside, outside = set(pads), [p for p in usable if p not in pads]
    moves = [pads]
    if len(pads) < most:
        moves += [tuple(sorted(inside | {p})) for p in outside]
    if len(pads) > fewest:
        moves += [tuple(sorted(inside - {p})) for p in pads]
    moves += [tuple(sorted((inside - {p}) | {q})) for p in pads for q in outside]
    return moves
