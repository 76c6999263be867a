import math

import numpy as np

from pipeline.block import Block, In, Out, compiled

from .stim_period import PERIOD_PARAMS, stimulation_period

SQRT2 = math.sqrt(2.0)


class CombFilter(Block):
    """Comb filter: removes what repeats every stimulation period (paper eq. 16).

    y(k) = (x(k) − x(k − N_s)) / √2,    N_s = EMG rate / stimulation rate
    The stimulus artifact and the M-wave repeat every N_s samples and cancel; voluntary EMG,
    uncorrelated over N_s samples, keeps its power (the √2). Before the first N_s samples have
    arrived, x(k − N_s) = 0. A stimulation rate that gives a non-integer N_s is refused.
    """

    type = "comb_filter"
    domain = "emg"
    params = PERIOD_PARAMS
    inputs = (In("in", doc="EMG", unit="V"),)
    outputs = (Out("out", doc="filtered EMG", unit="V"),)
    sample_time = "inherited (the EMG rate); N_s is derived from it when stim_rate is given"

    def check(self, ctx):
        stimulation_period(self.p.period, self.p.stim_rate, ctx.fs)

    def data(self, ctx):
        return {"sqrt2": SQRT2}

    def state(self, ctx):
        """ring: the last N_s inputs per element; pos: where x(k − N_s) is (and x(k) goes)."""
        n = stimulation_period(self.p.period, self.p.stim_rate, ctx.fs)
        return {"ring": np.zeros((ctx.out_widths["out"], n)), "pos": np.zeros(1, np.int64)}

    @compiled
    def step(sqrt2, ring, pos, u, y):
        i = pos[0]
        for j in range(y.size):
            x = u[j]
            old = ring[j, i]                    # x(k − N_s)
            ring[j, i] = x
            y[j] = (x - old) / sqrt2            # eq. 16
        i += 1
        pos[0] = 0 if i == ring.shape[1] else i
