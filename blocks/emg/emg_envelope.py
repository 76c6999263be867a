import math
from types import SimpleNamespace

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled

from blocks.signal.butterworth import ButterLowpass
from blocks.signal.moving_window import MovingRms
from blocks.signal.sos_filter import sos_cascade, sos_state

moving_rms = MovingRms.compiled_function("step").dispatcher     # numba calls the dispatcher itself


class EmgEnvelope(Block):
    """EMG envelope EMG_f (paper section 3.2): rectify and low-pass, or moving RMS.

    method lowpass:  EMG_f(k) = LP(|x|)(k)        LP: Butterworth low-pass (order N, cutoff f_c),
                                                   the abs and butter_lowpass blocks in one
    method rms:      EMG_f(k) = √((1/W)·Σ_{i<W} x(k − i)²)      W = round(window · rate), as moving_rms
    A NaN (or infinite) input sample is counted (nan_count) and gives a NaN output for that
    sample, but the filter is fed the last finite rectified sample instead, so its state never
    turns NaN and the envelope recovers as soon as the input does.
    Ripple: the envelope of a random EMG wanders around its mean, by a fixed fraction of it in a
    steady contraction (sd/mean, measured at calibration as α's noise ν): about 0.1 for the
    synthetic subjects and 0.23 for real surface EMG at the EMG chain's 8 Hz. On real EMG a lower
    cutoff lowers it slowly (0.17 at 2 Hz: most of it is the contraction's own fluctuation below
    2 Hz) while the lag grows as 1/f_c (√2/(2π·f_c) on a ramp: 28 ms at 8 Hz), so the chain keeps
    8 Hz and intent_threshold sizes its release band to the ripple instead.
    """

    type = "emg_envelope"
    cache_data = True       # its low-pass is a scipy design: cached with the graph
    domain = "emg"
    params = (Param("method", "choice", default="lowpass", choices=("lowpass", "rms"),
                    doc="rectify + low-pass, or moving RMS"),
              Param("cutoff", "float", tunable=True, default=4.0, unit="Hz", range="(0, inf)",
                    doc="lowpass: the −3 dB cutoff f_c"),
              Param("order", "int", default=2, range="[1, 20]", doc="lowpass: the Butterworth order N"),
              Param("window", "float", default=0.1, unit="s", range="(0, inf)", doc="rms: the window length"))
    inputs = (In("in", doc="EMG (after the comb filter)", unit="V"),)
    outputs = (Out("out", doc="envelope EMG_f", unit="V"),
               Out("nan_count", width=1, dtype="int64", doc="NaN or infinite input samples so far"))
    sample_time = "inherited (the EMG rate); the design uses the block's own rate"

    @property
    def rms(self) -> bool:
        return self.p.method == "rms"

    def output_widths(self, in_widths):
        return {"out": in_widths["in"], "nan_count": 1}

    def _lowpass(self, fs):
        return ButterLowpass(self.name, SimpleNamespace(cutoff=self.p.cutoff, order=self.p.order)).sos(fs)

    def _window(self, fs):
        return int(round(self.p.window * fs))

    def check(self, ctx):
        if self.rms:
            if self._window(ctx.fs) < 1:
                raise ParamError("window", f"{self.p.window:g} s is less than one sample at {ctx.fs:g} Hz",
                                 f"window ≥ {1 / ctx.fs:g} s")
        elif self.p.cutoff >= ctx.fs / 2:
            raise ParamError("cutoff", f"{self.p.cutoff:g} Hz is at or above the Nyquist frequency "
                             f"{ctx.fs / 2:g} Hz of this block's {ctx.fs:g} Hz rate", f"0 < cutoff < {ctx.fs / 2:g} Hz")

    def _moving_rms_block(self, fs):
        return MovingRms(self.name, SimpleNamespace(window=self._window(fs) if self.rms else 1))

    def data(self, ctx):
        sos = np.zeros((1, 6)) if self.rms else self._lowpass(ctx.fs)
        # moving_rms's own constants (its window length n), so its function gets what it expects
        return {"use_rms": self.rms, "sos": sos, **self._moving_rms_block(ctx.fs).data(ctx)}

    def state(self, ctx):
        """zi: the low-pass delays; ring/pos: the moving-RMS window of squares; held: the last
        finite rectified sample; rect/env: the filter's input and output; count: NaN samples so far."""
        w = ctx.out_widths["out"]
        sos = np.zeros((1, 6)) if self.rms else self._lowpass(ctx.fs)
        return {**sos_state(sos, w), **self._moving_rms_block(ctx.fs).state(ctx),
                "held": np.zeros(w), "rect": np.zeros(w), "env": np.zeros(w),
                "count": np.zeros(1, np.int64)}

    @compiled
    def step(use_rms, sos, n, zi, ring, pos, held, rect, env, count, u, y, nan_count):
        bad = 0
        for j in range(y.size):
            x = u[j]
            if math.isfinite(x):
                r = abs(x)
                held[j] = r
            else:
                r = held[j]                      # the last finite rectified sample
                bad += 1
            rect[j] = r
        if use_rms:
            moving_rms(n, ring, pos, rect, env)
        else:
            sos_cascade(sos, zi, rect, env)
        for j in range(y.size):
            y[j] = env[j] if math.isfinite(u[j]) else np.nan
        total = count[0] + bad
        count[0] = total
        nan_count[0] = total
