"""The windows of a run: which base-rate samples each frame covers."""
from __future__ import annotations

import bisect
from collections.abc import Sequence


class Schedule(Sequence):
    """The windows (k0, n) of a run: frames of `frame` base samples, cut where a parameter
    changes (a change takes effect at the first sample of a window). Every node of a session,
    in one process or over zenoh, runs the same windows; a window's index is the sequence
    number of its frames. Computed on demand: memory grows with the changes, not the length."""

    def __init__(self, samples: int, frame: int, changes=()):
        cuts = sorted({c.sample for c in changes if 0 < c.sample < samples})
        self.frame = int(frame)
        self._starts, self._firsts, count = [], [], 0
        for start, end in zip([0] + cuts, cuts + [samples]):
            self._starts.append((start, end))
            self._firsts.append(count)
            count += -(-(end - start) // self.frame)
        self._count = count if samples > 0 else 0

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += self._count
        if not 0 <= i < self._count:
            raise IndexError(i)
        seg = bisect.bisect_right(self._firsts, i) - 1
        start, end = self._starts[seg]
        k0 = start + (i - self._firsts[seg]) * self.frame
        return k0, min(self.frame, end - k0)


def ticks(k0: int, n: int, ratio: int) -> int:
    """How many samples of a signal at `ratio` fall in base samples k0 … k0+n-1."""
    return -(-(k0 + n) // ratio) - -(-k0 // ratio)
