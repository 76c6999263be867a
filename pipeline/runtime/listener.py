"""What a run hands out: the tapped signals as they come (`Listener`), and at the end (`Result`)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..changes import ParamChange
from ..errors import Loc, UserError
from ..validation import Model
from .ending import Ending

if TYPE_CHECKING:
    from .session import Session


class Listener:
    """Receives the tapped signals frame by frame (a recorder, a viewer, the in-memory collector)."""

    def begin(self, session: "Session") -> None:
        pass

    def frame(self, k0: int, n: int, frames: dict) -> None:
        """frames: signal -> (index of its first sample at its own rate, samples (rows × width))."""

    def param_change(self, change: ParamChange) -> None:
        pass

    def end(self, result: "Result") -> None:
        """Called once at the end, however the run ended (result.ending says how; its signals
        and samples hold what was computed until then)."""

    def event(self, event: dict) -> None:
        """Something an I/O block reported (a limit hit, arming, a device error): a JSON-able
        dict with at least "kind", "block" and "sample" (the base-rate sample it happened at)."""

    def timing(self, node: str, first_frame: int, rows: np.ndarray, devices: dict) -> None:
        """A live run's frame timing of one node: rows (frames × 4, pipeline.frames.TIMING_COLUMNS:
        start lateness [s], task execution time [s], overrun 0/1, inputs missed) for frames
        first_frame, first_frame + 1, …; and the state of its I/O blocks at the end of them
        (block -> its status() dict)."""


@dataclass
class Result:
    model: Model
    signals: dict                      # "block.port" -> array (samples first; 1-D if width 1)
    rates: dict                        # "block.port" -> Hz
    samples: int                       # base-rate samples run
    seconds: float                     # wall time of the run loop
    stopped_early: bool = False
    startup: dict = field(default_factory=dict)
    ending: Ending = field(default_factory=Ending)
    timing: dict = field(default_factory=dict)     # live: node -> TimingStats.summary()

    def save(self, path, names=None) -> None:
        """Write signals (all, or those in `names`) to an .npz: "block.port" arrays and their
        "block.port@rate"."""
        arrays = {k: v for k, v in self.signals.items() if names is None or k in names}
        for name in list(arrays):
            arrays[f"{name}@rate"] = np.float64(self.rates[name])
        meta = {"graph": self.model.name, "file": self.model.file, "base_rate": self.model.base_rate,
                "frame": self.model.frame, "samples": self.samples}
        arrays["@meta"] = np.asarray(json.dumps(meta))
        try:
            np.savez(path, **arrays)
        except OSError as exc:
            raise UserError(f"cannot write {path}: {exc.strerror}", loc=Loc(str(path))) from None


class _Collector(Listener):
    """Keeps every tapped frame in memory, for Result.signals."""

    def __init__(self, taps):
        self.chunks = {sig: [] for sig in taps}

    def frame(self, k0, n, frames):
        for sig, (_, data) in frames.items():
            if sig in self.chunks:
                self.chunks[sig].append(data.copy())
