"""A reach-to-grasp recording read for its report: per trial, each joint's angle, desired
angle and tracking error (in degrees, on the time since the trial began), the RMS error per
trial against its target, and the hand's stimulation per channel with α and the grasp onsets.

The joints are found from the recorded graph: each tracking error `desired − angle` is a sum
fed by a trial_sequencer's desired angle and a joint's angle (pipeline/view/layout.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import Loc, UserError
from ..recording import Recording
from ..view.facts import GraphFacts, facts_of_recording
from ..view.layout import tracked_joints


@dataclass
class Joint:
    """One tracked joint: its angle and desired angle per trial, in degrees."""

    label: str
    angle: str                       # the recorded signals, "block.port"
    desired: str
    trials: list = field(default_factory=list)      # per trial: (t since its start, angle, desired)

    def error(self, trial: int) -> tuple[np.ndarray, np.ndarray]:
        """(t, θ_d − θ) of one trial (from 1), degrees."""
        t, angle, desired = self.trials[trial - 1]
        return t, desired - angle

    def rms(self) -> np.ndarray:
        """RMS tracking error of each trial, degrees."""
        return np.array([math.sqrt(float(np.mean((d - a) ** 2))) for _, a, d in self.trials])


@dataclass
class Session:
    """What the report shows of one recording."""

    rec: Recording
    facts: GraphFacts
    trial_seconds: float
    joints: list
    target: float                    # the RMS target, degrees (trial_metrics' threshold)
    current: str | None = None       # the stimulation per channel [mA], "block.port"
    alpha: str | None = None
    onsets: str | None = None        # grasp onsets

    @property
    def trials(self) -> int:
        return len(self.joints[0].trials) if self.joints else 0


def read_session(rec: Recording) -> Session:
    """The report's view of a reach-to-grasp recording (a UserError for any other)."""
    channels = [{"block": s.block, "port": s.port, "rate": s.rate, "width": s.width, "dtype": s.dtype}
                for s in rec.signals.values()]
    graph_file = rec.info.get("graph_file", "graph.yaml")
    text = rec.attachments.get(graph_file)
    facts = facts_of_recording(rec.graph_name, rec.base_rate, rec.attachments.get("resolved.yaml"), channels,
                               text.decode(errors="replace") if text else None, graph_file)
    sequencers = facts.of_type("trial_sequencer")
    joints = [Joint(label, actual, desired) for label, desired, actual in tracked_joints(facts)
              if actual in rec and desired in rec]
    if not sequencers or not joints:
        raise UserError(f"{rec.path} is not a reach-to-grasp session: the report needs a trial_sequencer and "
                        "the joint angles and desired angles it tracks, recorded", loc=Loc(rec.path),
                        hint="record graphs/reach_to_grasp.yaml (every signal, or at least the joints' "
                             "angles and the sequencer's desired angles)")
    trial_seconds = float(facts.param(sequencers[0], "trial_length"))
    for joint in joints:
        joint.trials = _per_trial(rec, joint.angle, joint.desired, trial_seconds)
    metrics = facts.of_type("trial_metrics")
    target = float(facts.param(metrics[0], "threshold", 2.0)) if metrics else 2.0
    return Session(rec, facts, trial_seconds, joints, target,
                   current=_first(rec, facts, "stim_intensity_law", "current"),
                   alpha=_first(rec, facts, "emg_normalize", "out"),
                   onsets=_first(rec, facts, "intent_threshold", "grasp_onset"))


def _per_trial(rec: Recording, angle: str, desired: str, trial_seconds: float) -> list:
    """Whole trials only: (t since the trial's start, angle°, desired°) for each."""
    a, d = rec[angle], rec[desired]
    if a.rate != d.rate:
        raise UserError(f"{angle} and {desired} are recorded at different rates ({a.rate:g}, {d.rate:g} Hz)")
    n = int(round(trial_seconds * a.rate))
    rows = min(len(a.data), len(d.data))
    degrees = 180.0 / math.pi
    angle_deg = np.asarray(a.data[:rows], np.float64).reshape(rows, -1)[:, 0] * degrees
    desired_deg = np.asarray(d.data[:rows], np.float64).reshape(rows, -1)[:, 0] * degrees
    t = np.arange(n) / a.rate
    return [(t, angle_deg[k * n:(k + 1) * n], desired_deg[k * n:(k + 1) * n]) for k in range(rows // n)]


def _first(rec: Recording, facts: GraphFacts, type_name: str, port: str) -> str | None:
    return next((f"{b}.{port}" for b in facts.of_type(type_name) if f"{b}.{port}" in rec), None)
