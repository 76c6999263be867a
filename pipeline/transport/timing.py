"""A live node's frame timing: its pacer, and what it tells the session about it.

Every frame is timed by a `Pacer` (pipeline/runtime/pacing.py) whose t0 is the session's start
instant. A node with no input from another node's current frames (a source node, or one fed
only frames sent ahead) waits for each frame's release itself; the others begin as soon as
their inputs are gathered (or at their deadline), and are timed from there.

The rows (pipeline.frames.TIMING_COLUMNS) of the frames timed since the last batch go out every
BATCH_SECONDS as one frame on `rehabflow/<s>/@timing/<node>` while someone listens (the
launcher's collector, for the terminal and the recording; `rehabflow tap @timing/<node>`); the
node's devices' state (its I/O blocks' status()) goes out on `@devices/<node>` when it changes.
"""
from __future__ import annotations

import json
import time

import numpy as np
import zenoh

from ..frames import devices_key, encode, timing_key
from ..runtime.pacing import Pacer

BATCH_SECONDS = 0.25


class NodeTiming:
    """The pacer of a live node, the rows it has timed, and their publishers."""

    def __init__(self, plan, name: str, connection, node, warn):
        live = plan.live
        self.pacer = Pacer(plan.model.base_rate, live.speed, plan.frame, live.overrun, warn)
        self.node = node
        self.rows: list = []
        self.first = 0
        self._flush_at = 0.0
        self._devices = None
        never_drop = {"congestion_control": zenoh.CongestionControl.BLOCK,
                      "reliability": zenoh.Reliability.RELIABLE}
        self._timing = connection.declare_publisher(timing_key(plan.session, name), **never_drop)
        self._devices_pub = connection.declare_publisher(devices_key(plan.session, name), **never_drop)
        self._rate = plan.model.base_rate / plan.frame      # timing frames per second of sample clock

    def start(self, go_at: float) -> None:
        """The session's start instant (monotonic): sample 0 was due then."""
        self.pacer.t0 = go_at
        self._flush_at = time.monotonic() + BATCH_SECONDS

    def done(self, window: int, next_end_sample: int, lateness: float, missed: int, end: float) -> None:
        """A frame's work ended at `end` (monotonic): time it (the overrun policy may raise
        Overrun), batch its row."""
        timing = self.pacer.done(next_end_sample, lateness, missed, end)
        if not self.rows:
            self.first = window
        self.rows.append(timing.row())
        if time.monotonic() >= self._flush_at:
            self.flush()

    def flush(self) -> None:
        """Send the batch of rows (if anyone listens) and the devices' state if it changed."""
        self._flush_at = time.monotonic() + BATCH_SECONDS
        if self.rows and self._timing.matching_status.matching:
            rows = np.asarray(self.rows, dtype=np.float64)
            self._timing.put(encode(self.first, self.first, self._rate, rows))
        self.rows = []
        devices = self.node.io_status()
        if devices and devices != self._devices:
            self._devices = devices
            self._devices_pub.put(json.dumps(devices, default=str).encode())

    def summary(self) -> dict:
        """For the status queryable: TimingStats.summary() and the devices' state."""
        return {**self.pacer.stats.summary(), "devices": self.node.io_status()}
