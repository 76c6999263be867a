"""The viewer's own thread: batches handed over through a bounded queue, logged off the
kernels' thread.

The thread that runs the kernels only copies a batch and puts it in the queue (a few µs).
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

#: batches waiting to be logged, at most (a batch is ~0.25 s of sample clock in-process)
QUEUE_BATCHES = 64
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
            if self.failure is not None:
                continue
            try:
                self._note_drops(item)
                self.logger.frames(item)
            except BaseException as exc:      # e.g. the viewer went away: keep the session going
                self.failure = exc

    def _note_drops(self, frames: dict) -> None:
        dropped = self.dropped
        if dropped == self._reported or not frames:
            return
        self.logger.warn(frames, f"the viewer fell behind: {dropped - self._reported} batches not shown")
        self._reported = dropped
