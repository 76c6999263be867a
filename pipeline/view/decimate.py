"""Min/max decimation: the overview of a long signal, its envelope kept.

The rows are cut into buckets of `bucket` samples, from the first sample given (and afresh
after a gap);
each bucket becomes two rows, the minimum and the maximum of each element over the bucket, at
the bucket's first sample and at its middle. Drawn as a line, that is the band the signal
spans, so a spike or a burst of EMG stays visible however far it is zoomed out, which
averaging or keeping one sample in N would hide. A partial bucket waits for the next rows
(`flush` gives it at the end).
"""
from __future__ import annotations

import numpy as np


class MinMaxDecimator:
    """Decimates one signal's consecutive rows, batch by batch."""

    def __init__(self, bucket: int, rate: float):
        self.bucket = int(bucket)
        self.rate = float(rate)
        self._first: int | None = None      # sample index of the first row held back
        self._held = None

    def add(self, first: int, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(times in s, rows) of the buckets these rows complete; `first` is the sample index
        of the first row at the signal's rate."""
        rows = np.asarray(rows, np.float64).reshape(len(rows), -1)
        times, out = [], []
        if self._held is not None and self._first + len(self._held) == first:
            first, rows = self._first, np.vstack([self._held, rows])
        elif self._held is not None:        # a gap: what was held back is a bucket of its own
            held_times, held = self.flush()
            times.append(held_times)
            out.append(held)
        complete = len(rows) // self.bucket
        if complete:
            body = rows[:complete * self.bucket].reshape(complete, self.bucket, -1)
            pairs = np.stack([body.min(axis=1), body.max(axis=1)], axis=1).reshape(2 * complete, -1)
            starts = first + self.bucket * np.arange(complete)
            times.append(np.stack([starts, starts + self.bucket / 2], axis=1).reshape(-1) / self.rate)
            out.append(pairs)
        used = complete * self.bucket
        self._first, self._held = (first + used, rows[used:]) if used < len(rows) else (None, None)
        if not times:
            return np.zeros(0), np.zeros((0, rows.shape[1]))
        return np.concatenate(times), np.vstack(out)

    def flush(self) -> tuple[np.ndarray, np.ndarray]:
        """The partial bucket held back, if any."""
        if self._held is None or not len(self._held):
            return np.zeros(0), np.zeros((0, 1))
        times, rows = self._times(self._first, len(self._held)), _min_max(self._held)
        self._first, self._held = None, None
        return times, rows

    def _times(self, first: int, count: int) -> np.ndarray:
        return np.array([first, first + count / 2]) / self.rate


def _min_max(rows: np.ndarray) -> np.ndarray:
    return np.vstack([rows.min(axis=0), rows.max(axis=0)])
