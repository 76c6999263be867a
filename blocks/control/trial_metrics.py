import math

import numpy as np

from pipeline.block import Block, In, Out, Param, compiled, numbered_inputs

from .trials import TRIAL_LENGTH, trial_samples


class TrialMetrics(Block):
    """Per-trial tracking error: RMS and maximum per joint, and the ILC's stop criterion.

    RMS_i = √( (1/N)·Σ_t e_i(t)² ),  max_i = max_t |e_i(t)|   over each trial's N samples, in °
    converged = RMS_i < threshold for every joint (paper: 2°);  end = converged, or the trial
    count reaching max_trials (0: no limit).
    One numbered input per joint (in1 … inJ, the errors θ_d − θ). At each trial's last sample
    done is true and rms, max, trial (the trial just finished, from 1) take that trial's values;
    they hold until the next trial ends (zeros before). converged / exhausted / end are true only
    at that sample (wire end to stop_simulation; done to a console's trigger).
    """

    type = "trial_metrics"
    domain = "control"
    params = (
        TRIAL_LENGTH,
        Param("inputs", "int", default=2, range="[1, 32]", doc="number of joints (inputs in1 … inJ)"),
        Param("unit", "choice", default="rad", choices=("rad", "deg"), doc="unit of the error inputs"),
        Param("threshold", "float", tunable=True, default=2.0, unit="°", range="(0, inf)",
              doc="stop when every joint's RMS error is below it (paper: 2°)"),
        Param("max_trials", "int", tunable=True, default=0, range="[0, inf)",
              doc="stop after this many trials (0: no limit)"),
    )
    sample_time = "inherited from the errors"

    def ports(self):
        j = self.p.inputs
        return numbered_inputs(j, width=1), [
            Out("rms", width=j, doc="RMS error of the last finished trial, per joint", unit="°"),
            Out("max", width=j, doc="maximum |error| of the last finished trial, per joint", unit="°"),
            Out("trial", width=1, dtype="int64", doc="the last finished trial, from 1 (0 before)"),
            Out("done", width=1, dtype="bool", doc="true at each trial's last sample"),
            Out("converged", width=1, dtype="bool", doc="true at the end of a trial below the threshold"),
            Out("exhausted", width=1, dtype="bool", doc="true at the end of trial max_trials if not converged"),
            Out("end", width=1, dtype="bool", doc="converged or exhausted: wire it to stop_simulation"),
        ]

    def output_widths(self, in_widths):
        j = self.p.inputs
        return {"rms": j, "max": j, "trial": 1, "done": 1, "converged": 1, "exhausted": 1, "end": 1}

    def data(self, ctx):
        return {"n": trial_samples(self.p.trial_length, ctx.fs),
                "scale": 180.0 / math.pi if self.p.unit == "rad" else 1.0,
                "threshold": self.p.threshold, "max_trials": self.p.max_trials}

    def state(self, ctx):
        """acc: [Σe², max|e|] per joint over the running trial; held: the last trial's RMS, max."""
        j = self.p.inputs
        return {"acc": np.zeros((j, 2)), "held": np.zeros((j, 2))}

    @compiled
    def step(k, n, scale, threshold, max_trials, acc, held, u, rms, max, trial, done, converged,
             exhausted, end):
        t = k % n
        for i in range(len(u)):
            e = u[i][0] * scale
            acc[i, 0] += e * e
            if abs(e) > acc[i, 1]:
                acc[i, 1] = abs(e)
        last = t == n - 1
        ok = True
        if last:
            for i in range(acc.shape[0]):
                held[i, 0] = math.sqrt(acc[i, 0] / n)
                held[i, 1] = acc[i, 1]
                acc[i, 0] = 0.0
                acc[i, 1] = 0.0
                ok = ok and held[i, 0] < threshold
        for i in range(acc.shape[0]):
            rms[i] = held[i, 0]
            max[i] = held[i, 1]
        finished = (k + 1) // n
        trial[0] = finished
        done[0] = last
        converged[0] = last and ok
        exhausted[0] = last and not ok and max_trials > 0 and finished == max_trials
        end[0] = converged[0] or exhausted[0]


class TrialEvent(Block):
    """Whether and when an event happened in each trial (e.g. the grasp intent in the grasp phase).

    fired = ∃t: in(t) ≠ 0 and enable(t) ≠ 0;   time = the first such t since the trial's start [s]
    At each trial's last sample, fired, time (NaN if it did not fire) and the pulses fired_done /
    missed_done (true at that sample when it fired / did not) take that trial's values; fired and
    time hold until the next trial ends.
    """

    type = "trial_event"
    domain = "control"
    params = (TRIAL_LENGTH,)
    inputs = (In("in", width=1, dtype="any", doc="the event (nonzero = happening)"),
              In("enable", width=1, dtype="any", doc="count the event only while this is nonzero"))
    outputs = (Out("fired", width=1, dtype="bool", doc="the last finished trial had the event"),
               Out("time", width=1, doc="its first time in that trial (NaN: none)", unit="s"),
               Out("fired_done", width=1, dtype="bool", doc="true at a trial's end if it fired"),
               Out("missed_done", width=1, dtype="bool", doc="true at a trial's end if it did not"))
    sample_time = "inherited from the inputs"

    def data(self, ctx):
        return {"n": trial_samples(self.p.trial_length, ctx.fs), "fs": ctx.fs}

    def state(self, ctx):
        """first: the running trial's first event sample (−1: none yet); held: [fired, time]."""
        return {"first": np.full(1, -1, np.int64), "held": np.array([0.0, np.nan])}

    @compiled
    def step(k, n, fs, first, held, u, enable, fired, time, fired_done, missed_done):
        t = k % n
        if first[0] < 0 and u[0] != 0 and enable[0] != 0:
            first[0] = t
        end = t == n - 1
        if end:
            held[0] = 1.0 if first[0] >= 0 else 0.0
            held[1] = first[0] / fs if first[0] >= 0 else np.nan
            first[0] = -1
        fired[0] = held[0] != 0.0
        time[0] = held[1]
        fired_done[0] = end and held[0] != 0.0
        missed_done[0] = end and held[0] == 0.0
