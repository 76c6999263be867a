"""Sliding-window statistics over the last `window` samples (Simulink DSP's Moving Average and
Moving RMS, sliding window, zero initial conditions)."""
import math

import numpy as np

from pipeline.block import Block, In, Out, Param, compiled, compiled_helper

_WINDOW = Param("window", "int", default=10, unit="samples", range="[1, 10000000]",
                doc="N, the number of samples averaged (the window length)")


@compiled_helper
def _push_and_sum(ring, pos, j, value):
    """Put `value` in element j's ring at the current position; the sum of that ring."""
    ring[j, pos[0]] = value
    acc = 0.0
    for i in range(ring.shape[1]):
        acc += ring[j, i]
    return acc


@compiled_helper
def _advance(ring, pos):
    pos[0] = pos[0] + 1 if pos[0] + 1 < ring.shape[1] else 0


class _MovingWindow(Block):
    domain = "signal"
    params = (_WINDOW,)
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def data(self, ctx):
        return {"n": float(self.p.window)}

    def state(self, ctx):
        """ring: the last N inputs (moving_rms: squares) per element, zeros at first; pos: the oldest."""
        return {"ring": np.zeros((ctx.out_widths["out"], self.p.window)), "pos": np.zeros(1, np.int64)}


class MovingAverage(_MovingWindow):
    """Mean of the last N samples, element by element (sliding window, zeros before).

    y(k) = (1/N) · Σ_{i=0}^{N−1} u(k − i),    u(k) = 0 for k < 0
    The sum is recomputed from the window at every sample (O(N)), so no rounding error builds
    up over a long run, as it would in a running sum.
    """

    type = "moving_average"

    @compiled
    def step(n, ring, pos, u, y):
        for j in range(y.size):
            y[j] = _push_and_sum(ring, pos, j, u[j % u.size]) / n
        _advance(ring, pos)


class MovingRms(_MovingWindow):
    """Root mean square of the last N samples, element by element (sliding window, zeros before).

    y(k) = √( (1/N) · Σ_{i=0}^{N−1} u(k − i)² ),    u(k) = 0 for k < 0
    The window keeps the squares; their sum is recomputed at every sample (O(N)), so it never
    drifts below zero.
    """

    type = "moving_rms"

    @compiled
    def step(n, ring, pos, u, y):
        for j in range(y.size):
            x = u[j % u.size]
            y[j] = math.sqrt(_push_and_sum(ring, pos, j, x * x) / n)
        _advance(ring, pos)
