"""The buffer between a stream that arrives in chunks, on its own clock, and the sample clock of
a graph that takes exactly the rows each frame needs (lsl_in's rules, kept apart from LSL so
they can be tested sample by sample).

Samples are kept in arrival order. A frame takes the oldest rows waiting; rows that have not
arrived are filled (`hold`: the last sample taken from the stream, zeros before the first one;
`zeros`) and counted by the caller. Filled rows do not consume the stream: samples that arrive
late are taken by the next frames, so a burst after a network hiccup is delivered, not lost,
and the latency it adds is bounded by the backlog rule: after each frame, samples waiting
beyond `limit` are dropped, oldest first (a source whose clock runs fast makes the backlog grow
by the difference, and this keeps the delay of the block's output bounded).
"""
from __future__ import annotations

import numpy as np

FILLS = ("hold", "zeros")


class StreamBuffer:
    """A FIFO of rows of one width (float64), with take/fill and the drop-oldest backlog rule."""

    def __init__(self, width: int, capacity: int = 256):
        self.width = width
        self._rows = np.zeros((max(capacity, 1), width))
        self._start = 0            # the oldest waiting row is _rows[_start]
        self._end = 0
        #: the last sample taken from the stream (what `hold` repeats)
        self.last = np.zeros(width)

    def __len__(self) -> int:
        return self._end - self._start

    def push(self, samples: np.ndarray) -> None:
        """Append arrived samples (rows × width, any numeric dtype: converted exactly to float64
        for the integer and float formats a stream carries)."""
        count = len(samples)
        if not count:
            return
        if self._end + count > len(self._rows):
            self._make_room(count)
        self._rows[self._end:self._end + count] = samples
        self._end += count

    def take(self, rows: int, fill: str) -> tuple[np.ndarray, int]:
        """The next `rows` rows (a new array) and how many of them were filled."""
        out = np.empty((rows, self.width))
        got = min(rows, len(self))
        out[:got] = self._rows[self._start:self._start + got]
        self._start += got
        if got:
            self.last = out[got - 1].copy()
        missing = rows - got
        if missing:
            out[got:] = self.last if fill == "hold" else 0.0
        return out, missing

    def keep_newest(self, rows: int) -> int:
        """Discard all but the newest `rows` waiting samples; how many were discarded."""
        extra = max(len(self) - rows, 0)
        self._start += extra
        return extra

    def drop_oldest_beyond(self, limit: int) -> int:
        """The backlog rule: drop the oldest samples waiting beyond `limit`; how many."""
        return self.keep_newest(limit)

    def _make_room(self, count: int) -> None:
        waiting = len(self)
        needed = waiting + count
        if needed > len(self._rows):
            grown = np.zeros((max(needed, 2 * len(self._rows)), self.width))
            grown[:waiting] = self._rows[self._start:self._end]
            self._rows = grown
        else:
            self._rows[:waiting] = self._rows[self._start:self._end]
        self._start, self._end = 0, waiting
