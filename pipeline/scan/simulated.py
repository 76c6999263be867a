"""Trials on the simulated hand: graphs/scan_trial.yaml (the arrays and the hand model), run once
per trial by the engine, with the hand carrying its fatigue from one trial to the next.

The trial graph's contract (its header says the same): for the posture scanned, block
`<posture>_on` (a step) says when the stimulation is on, `hand.<posture>_array` is the array
(its `sets` are the trial's pads) and `hand.<posture>_amplitude` its current (a gain); `score`
is posture_rms on `glove`, the mean posture over the measurement window; `hand.model` is the
hand_model, whose `initial_fatigue` and `noise_seed` each trial sets. The measurement is read
at the last sample of the stimulation, the fatigue at the trial's last sample.
"""
from __future__ import annotations

import numpy as np

from ..changes import ParamChange
from ..errors import Diagnostics, UserError, one_of
from ..graph import load_graph
from ..registry import load_library
from ..runtime import Session
from ..validation import validate
from .trials import Candidate, Measurement, Trials

POSTURES = ("grasp", "release")
DEFAULT_TRIAL_GRAPH = "graphs/scan_trial.yaml"
HAND = "hand.model"


class SimulatedTrials(Trials):
    """The scan's world in simulation: one run of the trial graph per trial (see the module
    docstring). `seed` makes the measurement noise of every trial; the same seed and the same
    trials give the same measurements."""

    def __init__(self, profile, posture: str, *, graph=DEFAULT_TRIAL_GRAPH, seed: int = 0, set_args=()):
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
        flat = flat.with_params("score", "scan", posture=posture)
        self.model = validate(flat)
        self.posture, self.seed = posture, int(seed)
        self.array, self.amplitude = f"hand.{posture}_array", f"hand.{posture}_amplitude"
        layout = self.model.blocks[self.array].inst.layout()
        self.labels, self.positions = layout.labels, layout.positions
        rate = self.model.base_rate
        self.stimulation = int(round(self.model.blocks[f"{posture}_on"].inst.p.time * rate))
        self.samples = int(round(self.model.duration * rate))
        self.session = Session(self.model, taps=["score.rms", "score.error", "glove.out", f"{HAND}.fatigue"])
        self.fatigue = np.broadcast_to(self.model.blocks[HAND].inst.p.initial_fatigue,
                                       (self.model.blocks[HAND].out_widths["fatigue"],)).astype(np.float64)
        self.count = 0

    def stimulate(self, candidate: Candidate) -> Measurement:
        return self._run(list(candidate.pads), candidate.current)

    def measure_rest(self) -> Measurement:
        return self._run(None, 0.0)

    def _run(self, pads, current: float) -> Measurement:
        self.count += 1
        changes = [ParamChange(0, self.amplitude, "gain", float(current)),
                   ParamChange(0, HAND, "initial_fatigue", self.fatigue.tolist()),
                   ParamChange(0, HAND, "noise_seed", self.seed * 1_000_003 + self.count)]
        if pads:
            changes.append(ParamChange(0, self.array, "sets", pads))
        signals = self.session.run(self.samples, changes=changes).signals
        self.fatigue = signals[f"{HAND}.fatigue"][-1].copy()
        at = self.stimulation - 1
        return Measurement(signals["glove.out"][at].copy(), signals["score.error"][at].copy(),
                           float(signals["score.rms"][at]))

    def snapshot(self) -> dict:
        return {"fatigue": self.fatigue.tolist(), "count": self.count}

    def restore(self, snapshot: dict) -> None:
        if snapshot:
            self.fatigue = np.asarray(snapshot["fatigue"], dtype=np.float64)
            self.count = int(snapshot["count"])
