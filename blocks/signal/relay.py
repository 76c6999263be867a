import sys

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled

EPS = sys.float_info.epsilon


class Relay(Block):
    """Switches its output between two values, with hysteresis (Simulink's Relay).

    on(k) = true      if u(k) ≥ on_point
    on(k) = false     if u(k) ≤ off_point
    on(k) = on(k−1)   otherwise,          on(−1) = false (the relay starts off)
    y(k) = on_value if on(k) else off_value
    on_point > off_point gives hysteresis; equal points give a plain threshold. Each element of
    a vector input has its own relay.
    """

    type = "relay"
    domain = "signal"
    params = (Param("on_point", "float", tunable=True, default=EPS,
                    doc="input at or above which the relay switches on (Simulink's default: eps)"),
              Param("off_point", "float", tunable=True, default=EPS,
                    doc="input at or below which the relay switches off"),
              Param("on_value", "float", tunable=True, default=1.0, doc="output while on"),
              Param("off_value", "float", tunable=True, default=0.0, doc="output while off"))
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def check(self, ctx):
        if self.p.on_point < self.p.off_point:
            raise ParamError("on_point", f"the switch-on point {self.p.on_point:g} is below the "
                             f"switch-off point {self.p.off_point:g}",
                             f"on_point ≥ off_point = {self.p.off_point:g}")

    def data(self, ctx):
        return {"on_point": self.p.on_point, "off_point": self.p.off_point,
                "on_value": self.p.on_value, "off_value": self.p.off_value}

    def state(self, ctx):
        """on: whether each element's relay is on (starts off)."""
        return {"on": np.zeros(ctx.out_widths["out"], dtype=bool)}

    @compiled
    def step(on_point, off_point, on_value, off_value, on, u, y):
        for j in range(y.size):
            if u[j] >= on_point:
                on[j] = True
            elif u[j] <= off_point:
                on[j] = False
            y[j] = on_value if on[j] else off_value
