import math

import numpy as np

from pipeline.block import Block, Out, Param, ParamError, compiled, compiled_helper

from .trials import TRIAL_LENGTH, trial_samples

PHASES = ("prepare", "reach", "grasp", "return")


class TrialSequencer(Block):
    """Repeats the reach-to-grasp trial of Figure 13: phases, desired joint angles, plant reset.

    phase(t): 0 prepare (t < t1), 1 reach out with the hand opening (t1 ≤ t < t2), 2 grasp at the
    goal (t2 ≤ t < t3), 3 return (t ≥ t3);   t = (k mod N)/rate,  N = trial_length × rate
    θ_d(t) = θ_s + (θ_g − θ_s)·s(τ1) − (θ_g − θ_s)·s(τ2),   minimum jerk s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
    τ1 = (t − t1)/(t2 − t1), τ2 = (t − t3)/(t4 − t3), each clipped to [0, 1]: the arm moves from
    the start to the goal during the reach, holds during the grasp and returns by t4.
    Per joint (shoulder, humeral rotation, elbow); the paper's goal is 60°, 30°, 45° with the
    humeral rotation held at 30° throughout (start = goal). reset is true at the first sample of
    every trial: the plant's external resets return it to its initial state (x_j(0) = x_0, the ILC
    reset condition); trial counts from 1. Angles out in rad, parameters in degrees.
    """

    type = "trial_sequencer"
    domain = "control"
    params = (
        TRIAL_LENGTH,
        Param("phase_times", "vector", default=(1.0, 4.0, 6.5, 9.5), unit="s", range="[0, inf)",
              doc="[t1 reach starts, t2 goal reached (grasp), t3 return starts, t4 back at the start]"),
        Param("start", "vector", default=(0.0, 30.0, 0.0), unit="°",
              doc="[shoulder, humeral rotation, elbow] at rest (the plant's initial position)"),
        Param("goal", "vector", default=(60.0, 30.0, 45.0), unit="°",
              doc="[shoulder, humeral rotation, elbow] at the goal (paper: 60, 30, 45)"),
    )
    outputs = (
        Out("shoulder", width=1, doc="desired shoulder flexion θ_d", unit="rad"),
        Out("humeral", width=1, doc="desired humeral rotation θ_d", unit="rad"),
        Out("elbow", width=1, doc="desired elbow angle θ_d", unit="rad"),
        Out("phase", width=1, dtype="int64", doc="0 prepare, 1 reach, 2 grasp, 3 return"),
        Out("trial", width=1, dtype="int64", doc="trial number, from 1"),
        Out("reset", width=1, dtype="bool", doc="true at the first sample of each trial"),
        Out("grasp", width=1, dtype="bool", doc="true in the grasp phase"),
        Out("hand_open", width=1, dtype="bool", doc="true in the reach phase (the hand opens)"),
        Out("time", width=1, doc="time since the trial started", unit="s"),
    )
    sample_time = "the base rate, or rate:"

    def check(self, ctx):
        n = trial_samples(self.p.trial_length, ctx.fs)
        times = self.p.phase_times
        if len(times) != 4:
            raise ParamError("phase_times", f"expected 4 times [t1, t2, t3, t4], got {len(times)}",
                             "[reach start, goal, return start, return end] in s")
        if not (times[0] < times[1] < times[2] < times[3] <= self.p.trial_length):
            raise ParamError("phase_times", f"[{', '.join(f'{t:g}' for t in times)}] s are not increasing within the "
                             f"{self.p.trial_length:g} s trial", f"0 ≤ t1 < t2 < t3 < t4 ≤ {self.p.trial_length:g}")
        for name in ("start", "goal"):
            if len(getattr(self.p, name)) != 3:
                raise ParamError(name, f"expected 3 angles, got {len(getattr(self.p, name))}",
                                 "[shoulder, humeral rotation, elbow] in degrees")
        del n

    def data(self, ctx):
        return {"n": trial_samples(self.p.trial_length, ctx.fs), "fs": ctx.fs,
                "times": np.asarray(self.p.phase_times, dtype=np.float64),
                "start": np.radians(np.asarray(self.p.start, dtype=np.float64)),
                "goal": np.radians(np.asarray(self.p.goal, dtype=np.float64))}

    @compiled
    def step(k, n, fs, times, start, goal, shoulder, humeral, elbow, phase, trial, reset, grasp,
             hand_open, time):
        i = k % n
        t = i / fs
        ph = 0
        for j in range(3):
            if t >= times[j]:
                ph = j + 1
        out = _min_jerk((t - times[0]) / (times[1] - times[0])) - _min_jerk((t - times[2]) / (times[3] - times[2]))
        shoulder[0] = start[0] + (goal[0] - start[0]) * out
        humeral[0] = start[1] + (goal[1] - start[1]) * out
        elbow[0] = start[2] + (goal[2] - start[2]) * out
        phase[0] = ph
        trial[0] = k // n + 1
        reset[0] = i == 0
        grasp[0] = ph == 2
        hand_open[0] = ph == 1
        time[0] = t


@compiled_helper(inline=False)
def _min_jerk(tau):
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ for τ in [0, 1], 0 before, 1 after."""
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))


del math
