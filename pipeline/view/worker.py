"""The viewer's own thread: batches handed over into a bounded mailbox, logged off the
kernels' thread.

The thread that runs the kernels only copies a batch and puts it in the mailbox (a few µs); the
viewer's thread waits GATHER_SECONDS after a batch arrives, or until what came spans
GATHER_SECONDS of sample clock, and logs everything that came meanwhile in one piece per
signal (a run over zenoh hands over a node's tap bundle, up to 0.25 s, at a time: it is logged
as it comes). The mailbox holds at most
`PENDING_ROWS` rows; when the viewer falls behind and it is full:

- in a run paced by the wall clock (live, `--speed`), the batch is dropped for the viewer —
  never for the session, its results or its recording — and counted; the viewer gets a warning
  line at the next batch it logs, and the run's summary says how many were dropped. A live
  session is never slowed down by its viewer.
- in a simulation (as fast as possible), the session waits for room instead (back-pressure, as
  the recorder does), so that an .rrd of a simulation is complete.
"""
from __future__ import annotations

import threading

import numpy as np

#: rows waiting to be logged, at most (all signals together): ~30 s of 16 signals at 2 kHz, 8 MB
PENDING_ROWS = 1_000_000
#: after a batch arrives, the thread waits this long (wall clock) and logs it together with the
#: batches that came meanwhile: a send costs ~0.35 ms however few rows it has (rerun's own
#: column conversion: 16 signals sent 10 times a second were 5% of a core), so a run is logged
#: in few, large pieces and the thread holds the GIL less often; a live view is drawn 4 times a
#: second and lags by this much more
GATHER_SECONDS = 0.25


class LoggingThread:
    """Logs batches with a FrameLogger on its own thread."""

    def __init__(self, logger, paced: bool, size: int = PENDING_ROWS):
        """paced: the run follows the wall clock (a batch that finds the mailbox full is
        dropped; one that spans GATHER_SECONDS of sample clock is logged as it comes);
        otherwise it is a simulation (waits for room; batches are gathered by size). size: the
        rows the mailbox holds at most."""
        self.logger = logger
        self.paced = paced
        self.size = size
        self.dropped = 0                 # batches dropped because the viewer fell behind
        self._reported = 0
        self.failure: BaseException | None = None
        self._pending: dict = {}         # "block.port" -> [(first, rows), …] in arrival order
        self._pending_rows = 0
        self._span: tuple | None = None  # (earliest, latest) s of sample clock pending
        self._ended = False
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._loop, name="rehabflow-viewer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def put(self, frames: dict, span: tuple[float, float] = (0.0, 0.0)) -> None:
        """Hand over a batch {"block.port": (first, rows)}; the rows must be copies. span: the
        (start, end) s of sample clock it covers."""
        if self.failure is not None:
            return          # reported at the end; viewing never stops a session
        rows = sum(len(r) for _, r in frames.values())
        with self._changed:
            if not self._room_for(rows):
                if self.paced:
                    self.dropped += 1
                    return
                self._changed.wait_for(lambda: self._room_for(rows) or self.failure is not None)
            for name, piece in frames.items():
                self._pending.setdefault(name, []).append(piece)
            self._pending_rows += rows
            self._span = span if self._span is None else (min(self._span[0], span[0]), max(self._span[1], span[1]))
            self._changed.notify_all()

    def _room_for(self, rows: int) -> bool:
        return self._pending_rows == 0 or self._pending_rows + rows <= self.size

    def finish(self) -> None:
        """Log what is pending, then stop the thread."""
        with self._changed:
            self._ended = True
            self._changed.notify_all()
        self._thread.join()

    def _loop(self) -> None:
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._pending or self._ended)
                # let the batches behind it come (fewer, larger calls), but not past half full
                # (a simulation that waits for room would wait for nothing) nor, paced, past
                # GATHER_SECONDS of sample clock (a bundle that brings as much is logged at once;
                # a simulation makes that much in a moment and is sent in large pieces)
                self._changed.wait_for(lambda: self._ended or self._pending_rows >= self.size // 2
                                       or (self.paced and self._span[1] - self._span[0] >= GATHER_SECONDS),
                                       timeout=GATHER_SECONDS)
                pending, self._pending, self._pending_rows, self._span = self._pending, {}, 0, None
                ended = self._ended
                self._changed.notify_all()        # room again for a simulation that waits
            if self.failure is None and pending:
                try:
                    self._log(pending)
                except BaseException as exc:      # e.g. the viewer went away: keep the session going
                    self.failure = exc
                    with self._changed:
                        self._changed.notify_all()
            if ended:
                with self._changed:
                    if not self._pending:
                        return

    def _log(self, pending: dict) -> None:
        """Each signal's pieces in one send where they follow on (a dropped batch leaves a gap:
        what came before it is sent first)."""
        joined = {}
        for name, pieces in pending.items():
            runs, follows = [[]], pieces[0][0]        # follows: the first row after the run so far
            for first, rows in pieces:
                if first != follows:
                    runs.append([])
                runs[-1].append((first, rows))
                follows = first + len(rows)
            for run in runs[:-1]:
                self.logger.frames(_joined({name: run}))
            joined[name] = runs[-1]
        frames = _joined(joined)
        self._note_drops(frames)
        self.logger.frames(frames)

    def _note_drops(self, frames: dict) -> None:
        dropped = self.dropped
        if dropped == self._reported or not frames:
            return
        self.logger.warn(frames, f"the viewer fell behind: {dropped - self._reported} batches not shown")
        self._reported = dropped


def _joined(parts: dict) -> dict:
    """{"block.port": [(first, rows), …] in order, following on} -> {"block.port": (first, rows)}."""
    out = {}
    for name, pieces in parts.items():
        if pieces:
            out[name] = (pieces[0][0], pieces[0][1] if len(pieces) == 1 else np.concatenate([r for _, r in pieces]))
    return out
