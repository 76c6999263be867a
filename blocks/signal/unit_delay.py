import numpy as np

from pipeline.block import In, Out, Param, compiled

from .delay import InitialValued


class UnitDelay(InitialValued):
    """Delays its input by one sample period (z⁻¹).

    y(k) = u(k − 1),   y(0) = initial
    No direct feedthrough: it breaks feedback loops (Simulink's Unit Delay).
    """

    type = "unit_delay"
    domain = "signal"
    params = (Param("initial", "vector", default=0.0, doc="output before the first input arrives"),)
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def state(self, ctx):
        """x: the held sample (width of the signal)."""
        width = ctx.out_widths["out"]
        return {"x": np.broadcast_to(self.p.initial, (width,)).astype(np.float64)}

    @compiled
    def output(x, y):          # y(k) = x        (no input: no direct feedthrough)
        for j in range(y.size):
            y[j] = x[j]

    @compiled
    def update(x, u):          # x ← u(k)
        for j in range(x.size):
            x[j] = u[j]
