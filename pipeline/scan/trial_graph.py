"""Trials that are one run each of a trial graph: graphs/scan_trial.yaml on the simulated hand
(`simulated`), graphs/scan_trial_live.yaml with a stimulator and a glove (`live`).

Both graphs keep one contract (their headers say the same): block `<posture>_on` (a step) says
when the stimulation is on, and its `time` how long; an electrode_array whose `sets` are the
trial's pads and a gain whose `gain` is its current (mA); `score`, posture_rms on the measured
posture (the mean over the measurement window); where the hand is simulated, a hand_model whose
`initial_fatigue` and `noise_seed` each trial sets, so that the hand carries its fatigue from one
trial to the next. The measurement is read at the last sample of the stimulation, the fatigue at
the trial's last sample.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..changes import ParamChange
from ..errors import Diagnostics, UserError, one_of
from ..graph import load_graph
from ..registry import load_library
from ..runtime import Session
from ..validation import validate
from .trials import Candidate, Measurement, Trials

POSTURES = ("grasp", "release")


@dataclass(frozen=True)
class TrialBlocks:
    """Where a trial graph keeps what each trial sets and reads."""

    array: str          # the electrode_array scanned: its `sets` are the trial's pads
    amplitude: str      # the gain whose `gain` is the trial's current, mA
    measured: str       # the signal of the measured posture ("block.port")
    hand: str           # the simulated hand_model, if the graph has one (a real hand has not)


def read_trial_graph(profile, posture: str, graph, set_args=()):
    """The trial graph (a FlatGraph) with the subject's profile, set to scan `posture`: only that
    array's channel stimulates, and the posture is scored against the desired one."""
    if posture not in POSTURES:
        raise UserError(f"unknown posture {posture!r}", allowed=one_of(POSTURES))
    types = load_library()
    errors = Diagnostics()
    flat = load_graph(str(graph), profile=str(profile), set_args=list(set_args),
                      is_type=lambda t: t in types, errors=errors)
    errors.raise_if_any()
    other = "release" if posture == "grasp" else "grasp"
    flat = flat.with_params(f"{posture}_on", "scan", initial=1.0)
    flat = flat.with_params(f"{other}_on", "scan", initial=0.0)
    return flat.with_params("score", "scan", posture=posture)


class TrialGraph(Trials):
    """One run of a trial graph per trial (see the module docstring); `seed` makes the simulated
    hand's measurement noise of every trial. Subclasses say how a run is made (`_run_graph`)."""

    def __init__(self, flat, posture: str, blocks: TrialBlocks, seed: int = 0):
        self.model = validate(flat)
        self.posture, self.seed, self.blocks = posture, int(seed), blocks
        layout = self.model.blocks[blocks.array].inst.layout()
        self.labels, self.positions = layout.labels, layout.positions
        rate = self.model.base_rate
        self.stimulation = int(round(self.model.blocks[f"{posture}_on"].inst.p.time * rate))
        self.samples = int(round(self.model.duration * rate))
        hand = self.model.blocks.get(blocks.hand)
        self.hand = blocks.hand if hand is not None and hand.inst.type == "hand_model" else None
        taps = ["score.rms", "score.error", blocks.measured] + ([f"{self.hand}.fatigue"] if self.hand else [])
        self.session = Session(self.model, taps=taps)
        self.fatigue = None
        if self.hand:
            self.fatigue = np.broadcast_to(hand.inst.p.initial_fatigue,
                                           (hand.out_widths["fatigue"],)).astype(np.float64)
        self.count = 0

    def stimulate(self, candidate: Candidate) -> Measurement:
        return self._run(list(candidate.pads), candidate.current)

    def measure_rest(self) -> Measurement:
        return self._run(None, 0.0)

    def _run(self, pads, current: float) -> Measurement:
        self.count += 1
        changes = [ParamChange(0, self.blocks.amplitude, "gain", float(current))]
        if self.hand:
            changes += [ParamChange(0, self.hand, "initial_fatigue", self.fatigue.tolist()),
                        ParamChange(0, self.hand, "noise_seed", self.seed * 1_000_003 + self.count)]
        if pads:
            changes.append(ParamChange(0, self.blocks.array, "sets", pads))
        signals = self._run_graph(changes)
        if self.hand:
            self.fatigue = signals[f"{self.hand}.fatigue"][-1].copy()
        at = self.stimulation - 1
        return Measurement(signals[self.blocks.measured][at].copy(), signals["score.error"][at].copy(),
                           float(signals["score.rms"][at]))

    def _run_graph(self, changes) -> dict:
        """One run of the trial graph with these changes: its tapped signals."""
        return self.session.run(self.samples, changes=changes).signals

    def snapshot(self) -> dict:
        if not self.hand:
            return {}
        return {"fatigue": self.fatigue.tolist(), "count": self.count}

    def restore(self, snapshot: dict) -> None:
        if snapshot and self.hand:
            self.fatigue = np.asarray(snapshot["fatigue"], dtype=np.float64)
            self.count = int(snapshot["count"])
