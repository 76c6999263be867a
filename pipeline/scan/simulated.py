"""Trials on the simulated hand: graphs/scan_trial.yaml (the arrays and the hand model), run once
per trial by the engine, with the hand carrying its fatigue from one trial to the next.

The trial graph's contract (pipeline/scan/trial_graph.py; its header says the same): for the
posture scanned, block `<posture>_on` (a step) says when the stimulation is on,
`hand.<posture>_array` is the array (its `sets` are the trial's pads) and
`hand.<posture>_amplitude` its current (a gain); `score` is posture_rms on `glove`, the mean
posture over the measurement window; `hand.model` is the hand_model, whose `initial_fatigue` and
`noise_seed` each trial sets.
"""
from __future__ import annotations

from .trial_graph import TrialBlocks, TrialGraph, read_trial_graph

DEFAULT_TRIAL_GRAPH = "graphs/scan_trial.yaml"
HAND = "hand.model"


class SimulatedTrials(TrialGraph):
    """The scan's world in simulation: one run of the trial graph per trial (see the module
    docstring). `seed` makes the measurement noise of every trial; the same seed and the same
    trials give the same measurements."""

    def __init__(self, profile, posture: str, *, graph=DEFAULT_TRIAL_GRAPH, seed: int = 0, set_args=()):
        flat = read_trial_graph(profile, posture, graph, set_args)
        blocks = TrialBlocks(array=f"hand.{posture}_array", amplitude=f"hand.{posture}_amplitude",
                             measured="glove.out", hand=HAND)
        super().__init__(flat, posture, blocks, seed)
