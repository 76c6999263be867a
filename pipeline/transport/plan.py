"""What every member of a session agrees on before it starts: the windows, who produces what,
who consumes what, the live policy, and one hash of it all.

The schedule is a list of windows (k0, n) over the base-rate samples: frames of `frame`
samples, split where a parameter change takes effect — exactly the windows the in-process
`Session` runs. Every node runs every window (in its own time), so a frame on a signal topic is
identified by its window: **its sequence number is the window index**. A window in which a slow
signal has no tick still gets a frame, with no rows, so sequence numbers never skip; a skip is
a lost frame.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

from ..validation import Model, ahead_signals, resolved_graph
from ..runtime import Schedule, ticks
from ..runtime.pacing import LiveOptions

CREDIT_WINDOWS = 64     # a producer runs at most this many windows ahead of its consumers


@dataclass
class RunPlan:
    """The run every member of a session agrees on: model, session id, frame, length, changes
    and live options; from them the windows, producers, consumers, stoppers and the hash."""

    model: Model
    session: str
    frame: int
    samples: int
    changes: list = field(default_factory=list)        # ParamChange
    live: LiveOptions = field(default_factory=LiveOptions)
    credit: int = CREDIT_WINDOWS

    def __post_init__(self):
        model = self.model
        self.windows = Schedule(self.samples, self.frame, self.changes)
        self.ahead = ahead_signals(model, self.frame)
        self.producer = {sig: model.blocks[sig[0]].node for sig in model.signals()}
        self.consumers: dict = {}        # signal -> nodes (other than its own) that read it
        for (dst, _), src in model.driver.items():
            node = model.blocks[dst].node
            if node != self.producer[src]:
                self.consumers.setdefault(src, set()).add(node)
        self.stoppers = {info.node for info in model.blocks.values()
                         if any("stop" in args for args in info.cls.functions().values())}
        self.hash = self._hash()

    # -- the schedule --
    def window_rows(self, window: int, ratio: int, length: int | None = None) -> tuple[int, int]:
        """(first sample index at the signal's rate, rows) of a window (`length`: its length if cut)."""
        start, full = self.windows[window]
        return -(-start // ratio), ticks(start, full if length is None else length, ratio)

    @property
    def frame_seconds(self) -> float:
        return self.frame / self.model.base_rate / (self.live.speed or 1.0)

    def node_signals(self, node: str) -> list[tuple]:
        return [sig for sig in self.model.signals() if self.producer[sig] == node]

    def downstream(self, node: str) -> set:
        """The nodes that read any signal of `node` (they give it credit)."""
        out = set()
        for sig in self.node_signals(node):
            out |= self.consumers.get(sig, set())
        return out

    def leader(self) -> str:
        return next(iter(self.model.nodes))

    # -- the hash every member compares --
    def _hash(self) -> str:
        model = self.model
        body = {
            "graph": resolved_graph(model),
            "code": sorted({f"{info.cls.type}:{info.cls.source_hash()}" for info in model.blocks.values()}),
            "frame": self.frame, "samples": self.samples,
            "changes": [[change.sample, change.block, change.param, repr(change.value)]
                        for change in self.changes],
            "live": [self.live.speed, self.live.deadline, self.live.missing, self.live.reconnect,
                     self.live.overrun, self.live.priority, self.live.arming, self.live.shadow],
        }
        text = json.dumps(body, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def describe_hash(self) -> str:
        return ("the graph after expansion (blocks, parameters, wires, nodes), its blocks' code, "
                "--frame, the run length, --change and the live options")
