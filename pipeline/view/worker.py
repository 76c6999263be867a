"""The viewer's own thread: batches handed over through a bounded queue, logged off the
kernels' thread.

The thread that runs the kernels only copies a batch and puts it in the queue (a few µs); the
viewer's thread joins the batches waiting behind one (GATHER_SECONDS) into larger sends.
When the viewer falls behind and the queue is full (`QUEUE_BATCHES`):

- in a run paced by the wall clock (live, `--speed`), the batch is dropped for the viewer —
  never for the session, its results or its recording — and counted; the viewer gets a warning
  line at the next batch it logs, and the run's summary says how many were dropped. A live
  session is never slowed down by its viewer.
- in a simulation (as fast as possible), the session waits for room instead (back-pressure, as
  the recorder does), so that an .rrd of a simulation is complete.
"""
from __future__ import annotations

import queue
import threading
import time

import numpy as np

#: batches waiting to be logged, at most (a batch is ~0.25 s of sample clock in-process)
QUEUE_BATCHES = 64
#: after a batch arrives, the thread waits this long (wall clock) and logs it together with the
#: batches that came meanwhile: a send costs ~1 ms however few rows it has, so a simulation
#: running far faster than real time is logged in large pieces, and the thread holds the GIL
#: less often; a live view lags by this much more
GATHER_SECONDS = 0.05
_END = object()


class LoggingThread:
    """Logs batches with a FrameLogger on its own thread."""

    def __init__(self, logger, drop_when_full: bool, size: int = QUEUE_BATCHES):
        self.logger = logger
        self.drop_when_full = drop_when_full
        self.queue: queue.Queue = queue.Queue(maxsize=size)
        self.dropped = 0                 # batches dropped because the viewer fell behind
        self._reported = 0
        self.failure: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="rehabflow-viewer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def put(self, frames: dict) -> None:
        """Hand over a batch {"block.port": (first, rows)}; the rows must be copies."""
        if self.failure is not None:
            return          # reported at the end; viewing never stops a session
        if not self.drop_when_full:
            self.queue.put(frames)
            return
        try:
            self.queue.put_nowait(frames)
        except queue.Full:
            self.dropped += 1

    def finish(self) -> None:
        """Log what is queued, then stop the thread."""
        self.queue.put(_END)
        self._thread.join()

    def _loop(self) -> None:
        while True:
            item = self.queue.get()
            if item is _END:
                return
            time.sleep(GATHER_SECONDS)        # let the batches behind it come: fewer, larger calls
            item, ended = self._with_waiting(item)
            if self.failure is None:
                try:
                    self._note_drops(item)
                    self.logger.frames(item)
                except BaseException as exc:      # e.g. the viewer went away: keep the session going
                    self.failure = exc
            if ended:
                return

    def _with_waiting(self, item: dict) -> tuple[dict, bool]:
        """The batch, joined with those already waiting behind it (each signal's rows in one
        piece where they follow on): a viewer that fell behind catches up in fewer, larger
        calls. (batch, whether the end came too)."""
        parts = {name: [(first, rows)] for name, (first, rows) in item.items()}
        for _ in range(self.queue.maxsize):
            try:
                more = self.queue.get_nowait()
            except queue.Empty:
                break
            if more is _END:
                return _joined(parts), True
            for name, (first, rows) in more.items():
                pieces = parts.setdefault(name, [])
                if pieces and pieces[-1][0] + sum(len(r) for _, r in pieces) != first:
                    self.logger.frames(_joined({name: pieces}))      # a gap: send what came before
                    pieces.clear()
                pieces.append((first, rows))
        return _joined(parts), False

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
