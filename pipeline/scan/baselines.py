"""Two searches to compare the matrix scan with, as a benchmark runs them: random trial and error,
and a clinician proceeding by hand one pad at a time. Both propose candidates like MatrixScan
(`propose(history)`), so the same session and the same world run them.
"""
from __future__ import annotations

import numpy as np

from .search import one_pad_away
from .space import SearchSpace
from .trials import Candidate


class RandomSearch:
    """Trial and error: a set size, the pads and an amplitude drawn uniformly at every trial
    (never a candidate tried before)."""

    name = "random search"

    def __init__(self, space: SearchSpace, seed: int = 0):
        self.space, self.seed = space, int(seed)

    def propose(self, history) -> Candidate:
        rng = np.random.default_rng([self.seed, len(history)])
        tried = {t.candidate for t in history}
        fewest, most = self.space.sizes
        while True:
            n = int(rng.integers(fewest, most + 1))
            pads = rng.choice(self.space.usable, n, replace=False)
            candidate = self.space.candidate(pads, float(rng.choice(self.space.amplitudes)))
            if candidate not in tried:
                return candidate


class GreedySearch:
    """One pad at a time, as a clinician would by hand.

    Start at the amplitude nearest `start_current` with every pad paired with its neighbour in
    the row (one trial each) and keep the best pair. Then repeat: turn the amplitude one step up,
    and on while it helps (else one step down, and on); then try every set one pad away (a pad
    added, removed, or moved to another place) at that amplitude and keep the best. Stop when no such change helps
    (a local optimum: it gives up) — the session stops it earlier at the tolerance.
    """

    name = "greedy one pad at a time"

    def __init__(self, space: SearchSpace, start_current: float = 10.0):
        self.space = space
        grid = np.asarray(space.amplitudes)
        self.start = int(np.argmin(np.abs(grid - start_current)))
        self._steps, self._fed, self._next = None, 0, None

    def propose(self, history) -> Candidate | None:
        """The procedure's next trial: its generator is sent the RMS of each trial in the history
        (replayed from the start when the history is not the one it was fed); None when it stops."""
        if self._steps is None or self._fed > len(history):
            self._steps, self._fed = self._procedure(), 0
            self._next = next(self._steps, None)
        try:
            while self._fed < len(history) and self._next is not None:
                self._next = self._steps.send(history[self._fed].measurement.rms)
                self._fed += 1
        except StopIteration:
            self._next = None
        return self._next

    def _procedure(self):
        """A generator: yields each trial's candidate, is sent back its RMS (eq. 15)."""
        space, grid = self.space, self.space.amplitudes
        best_rms, best = np.inf, None
        for pad in space.usable:
            partner = self._neighbour(pad)
            if partner is None:
                continue
            candidate = space.candidate((pad, partner), grid[self.start])
            rms = yield candidate
            if rms < best_rms:
                best_rms, best = rms, candidate
        if best is None:
            return
        pads, level = set(space.indices(best)), self.start
        while True:
            for step in (1, -1):                  # the amplitude knob, one step at a time
                moved = False
                while 0 <= level + step < len(grid):
                    rms = yield space.candidate(pads, grid[level + step])
                    if rms >= best_rms:
                        break
                    best_rms, level, moved = rms, level + step, True
                if moved:
                    break
            options = one_pad_away(tuple(sorted(pads)), space.usable, *space.sizes)[1:]
            change = None
            for option in options:
                rms = yield space.candidate(option, grid[level])
                if rms < best_rms:
                    best_rms, change = rms, option
            if change is None:
                return
            pads = set(change)

    def _neighbour(self, pad):
        """The pad to the right of `pad` in its row (the left one at the row's end), if usable."""
        row, column = self.space.positions[pad]
        for offset in (1, -1):
            for other in self.space.usable:
                if tuple(self.space.positions[other]) == (row, column + offset):
                    return other
        return None
