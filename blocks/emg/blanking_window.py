import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled

from .stim_period import PERIOD_PARAMS, stimulation_period


class BlankingWindow(Block):
    """Blanking window: suppresses the samples just after each stimulation pulse (paper section 3.2).

    p(k) = (k − offset) mod N_s                     (samples since the last pulse)
    y(k) = x(k)              if p(k) ≥ W
    y(k) = y(last unblanked) if p(k) < W and mode = hold;   0 if mode = zero
    W = round(window · rate) samples, N_s as for the comb filter. The paper's alternative to the
    comb filter: it removes the artifact and M-wave by discarding the EMG where they are.
    Before any unblanked sample, hold gives 0.
    """

    type = "blanking_window"
    domain = "emg"
    params = PERIOD_PARAMS + (
        Param("window", "float", tunable=True, default=0.02, unit="s", range="(0, inf)",
              doc="length W of the blanked window after each pulse"),
        Param("offset", "int", default=0, unit="samples", range="[0, inf)",
              doc="sample index of the first pulse (pulses at offset + m·N_s)"),
        Param("mode", "choice", default="hold", choices=("hold", "zero"),
              doc="inside the window: hold the last unblanked sample, or output 0"),
    )
    inputs = (In("in", doc="EMG", unit="V"),)
    outputs = (Out("out", doc="EMG with the post-pulse windows blanked", unit="V"),)
    sample_time = "inherited (the EMG rate)"

    def _window(self, fs):
        n = stimulation_period(self.p.period, self.p.stim_rate, fs)
        w = int(round(self.p.window * fs))
        return n, w

    def check(self, ctx):
        n, w = self._window(ctx.fs)
        if w < 1:
            raise ParamError("window", f"{self.p.window:g} s is less than one sample at {ctx.fs:g} Hz",
                             f"window ≥ {0.5 / ctx.fs:g} s")
        if w >= n:
            raise ParamError("window", f"{self.p.window:g} s = {w} samples blanks the whole stimulation "
                             f"period of N_s = {n} samples", f"window < {n / ctx.fs:g} s")

    def data(self, ctx):
        n, w = self._window(ctx.fs)
        return {"n_s": n, "w": w, "offset": self.p.offset % n, "hold": self.p.mode == "hold"}

    def state(self, ctx):
        """held: the last unblanked sample, per element."""
        return {"held": np.zeros(ctx.out_widths["out"])}

    @compiled
    def step(k, n_s, w, offset, hold, held, u, y):
        blank = (k - offset) % n_s < w
        for j in range(y.size):
            if not blank:
                held[j] = u[j]
                y[j] = u[j]
            elif hold:
                y[j] = held[j]
            else:
                y[j] = 0.0
