"""lsl_in's LSL backend: a real stream read through a liblsl inlet into a StreamBuffer, with the
block's rules for late, surplus and lost samples (blocks/io/lsl_in.py documents them)."""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from pipeline.errors import UserError

from . import lsl_config
from .lsl_resolve import channel_indices, check_stream, describe, find_stream
from .stream_buffer import StreamBuffer

LATE = ("hold", "zeros")
ON_LOST = ("stop", "continue")


class InletReader:
    """One lsl_in block's stream: found and checked in open(), then take(first, rows) hands out
    exactly `rows` rows per frame. The wall clock (time.monotonic) decides only how long a frame
    waits and when the stream counts as lost, never a value."""

    def __init__(self, params, block: str):
        self.p, self.block = params, block
        self.inlet = None
        self.state = "resolving"
        self.stream = ""
        self.received = self.missing = self.dropped = self.skipped = self.losses = 0
        self.started = False
        self.next_sample = 0           # the block's sample index of the buffer's oldest row
        self.buffer = None

    def open(self, rate: float) -> None:
        """Find the stream, check it against the block, connect; a UserError before the run."""
        p = self.p
        pylsl = lsl_config.pylsl(p.session_id, self.block)
        self.lost_error = pylsl.util.LostError
        info = find_stream(pylsl, name=p.name, stream_type=p.stream_type, source_id=p.source_id,
                           timeout=p.resolve_timeout, block=self.block, where=lsl_config.config_in_effect())
        check_stream(info, rate=rate, channels=p.channels, block=self.block)
        self.stream = describe(info)
        # the inlet keeps what the block may still take (the backlog) and what a loss holds back
        buffered = max(1, math.ceil(p.max_backlog + p.lost_after))
        self.inlet = pylsl.StreamInlet(info, max_buflen=buffered, recover=True)
        try:
            labels = self.inlet.info(timeout=p.resolve_timeout).get_channel_labels() or []
            self.indices = channel_indices(p.select, labels, p.channels, self.block, self.stream)
            self.inlet.open_stream(timeout=p.resolve_timeout)
        except pylsl.util.TimeoutError:
            self.close()
            raise UserError(f"block '{self.block}': LSL stream {self.stream} was found but did not "
                            f"answer within {p.resolve_timeout:g} s", block=self.block,
                            hint="is its program still running? resolve_timeout gives it longer") from None
        except Exception:
            self.close()
            raise
        self.buffer = StreamBuffer(len(self.indices))
        self.backlog_limit = int(p.max_backlog * rate + 1e-9)   # whole samples: 0.1 s at 1 kHz = 100
        self.last_arrival = time.monotonic()
        self.state = "streaming"

    def take(self, first: int, rows: int) -> np.ndarray:
        """The block's samples first … first+rows-1, by the block's rules."""
        if not rows:
            return np.zeros((0, self.buffer.width))
        self.next_sample = first
        self._receive(rows, wait=False)
        if not self.started:            # start with the newest samples, not those since open()
            self.skipped = self.buffer.keep_newest(rows)
            self.started = True
        if len(self.buffer) < rows and self.p.deadline > 0 and self.state != "lost":
            self._receive(rows, wait=True)
        if len(self.buffer) < rows:
            self._check_lost()
        out, missing = self.buffer.take(rows, self.p.late)
        self.missing += missing
        self.dropped += self.buffer.drop_oldest_beyond(self.backlog_limit)
        return out

    def _receive(self, rows: int, wait: bool) -> None:
        """Move what has arrived into the buffer; with wait, until it holds `rows` rows or the
        deadline has passed."""
        until = time.monotonic() + (self.p.deadline if wait else 0.0)
        while self.inlet is not None:
            need = rows - len(self.buffer)
            timeout = until - time.monotonic() if wait and need > 0 else 0.0
            try:
                samples, _ = self.inlet.pull_chunk(timeout=max(timeout, 0.0), min_samples=1,
                                                   max_samples=max(need, 1024), as_numpy=True)
            except self.lost_error:
                samples = None
            if samples is None:         # liblsl gives up on a source without a source_id
                self.inlet = None
                self._lose("liblsl reports its source gone")
                return
            if len(samples):
                self._arrived(samples)
            elif timeout <= 0.0:
                return

    def _arrived(self, samples: np.ndarray) -> None:
        self.buffer.push(samples[:, self.indices])
        self.received += len(samples)
        self.last_arrival = time.monotonic()
        if self.state == "lost":
            self.state = "streaming"
            self._report(f"LSL stream {self.stream} is back ({self.missing} samples filled so far)")

    def _check_lost(self) -> None:
        silent = time.monotonic() - self.last_arrival
        if self.state != "lost" and silent > self.p.lost_after:
            self._lose(f"no sample for {silent:.1f} s")

    def _lose(self, why: str) -> None:
        self.losses += 1
        self.state = "lost"
        at = f" at sample {self.next_sample + len(self.buffer)}"
        if self.p.on_lost == "stop":
            raise UserError(f"block '{self.block}': LSL stream {self.stream} was lost{at}: {why}",
                            block=self.block, allowed="on_lost: continue (fill by late) to go on without it")
        fill = "zeros" if self.p.late == "zeros" else "its last sample, held"
        self._report(f"LSL stream {self.stream} lost{at}: {why}; going on with {fill}")

    def _report(self, text: str) -> None:
        print(f"rehabflow: block '{self.block}' (lsl_in): {text}", file=sys.stderr, flush=True)

    def status(self) -> dict:
        out = {"state": self.state}
        if self.buffer is not None:
            out.update(stream=self.stream, received=self.received, missing=self.missing,
                       dropped=self.dropped, skipped=self.skipped, losses=self.losses,
                       backlog=len(self.buffer))
        return out

    def close(self) -> None:
        inlet, self.inlet = self.inlet, None
        if inlet is not None:
            inlet.close_stream()
        if self.state != "lost":
            self.state = "closed"
