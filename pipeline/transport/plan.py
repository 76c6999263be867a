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
import math
from dataclasses import dataclass, field

from ..errors import Loc, UserError
from ..validation import Model, ahead_signals, resolved_graph
from ..runtime import Schedule, ticks

CREDIT_WINDOWS = 64     # a producer runs at most this many windows ahead of its consumers
MISSING_POLICIES = ("hold", "zeros")


@dataclass(frozen=True)
class LiveOptions:
    """How a live run (paced by the wall clock) treats an input that is not there in time.

    speed: pacing, × real time (None: simulation, as fast as possible, never skips a frame);
    deadline: seconds after a window is due that a node waits for a missing input (None: one
    frame's duration, at least 2 ms); missing: "hold" repeats the input's last received sample,
    "zeros" feeds zeros; reconnect: seconds a live session keeps running without a lost node
    (its inputs replaced by the policy) before it stops; 0 stops at once.
    """

    speed: float | None = None
    deadline: float | None = None
    missing: str = "hold"
    reconnect: float = 0.0

    @property
    def live(self) -> bool:
        return self.speed is not None

    def deadline_for(self, frame_seconds: float) -> float:
        if self.deadline is not None:
            return self.deadline
        return max(frame_seconds, 0.002)

    @classmethod
    def from_graph(cls, spec: dict | None, speed: float | None) -> "LiveOptions":
        """From a graph's `live:` mapping (deadline_ms, missing, reconnect_s), validated."""
        spec = dict(spec or {})
        deadline = spec.get("deadline_ms")
        missing = spec.get("missing", "hold")
        reconnect = spec.get("reconnect_s", 0.0)
        if deadline is not None and (isinstance(deadline, bool) or not isinstance(deadline, (int, float))
                                     or not 0 < deadline < math.inf):
            raise UserError(f"live: deadline_ms must be a positive number of milliseconds, got {deadline!r}",
                            loc=Loc("live"), allowed="a number > 0 [ms]")
        if missing not in MISSING_POLICIES:
            raise UserError(f"live: missing must be hold or zeros, got {missing!r}", loc=Loc("live"),
                            allowed=", ".join(MISSING_POLICIES))
        if isinstance(reconnect, bool) or not isinstance(reconnect, (int, float)) or not 0 <= reconnect < math.inf:
            raise UserError(f"live: reconnect_s must be a number of seconds ≥ 0, got {reconnect!r}",
                            loc=Loc("live"), allowed="a number ≥ 0 [s]")
        return cls(speed, None if deadline is None else deadline / 1000.0, missing, float(reconnect))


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
            "live": [self.live.speed, self.live.deadline, self.live.missing, self.live.reconnect],
        }
        text = json.dumps(body, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def describe_hash(self) -> str:
        return ("the graph after expansion (blocks, parameters, wires, nodes), its blocks' code, "
                "--frame, the run length, --change and the live options")
