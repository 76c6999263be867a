import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

METHODS = ("forward_euler", "backward_euler", "trapezoidal")


@compiled_helper
def _clip(v, lower, upper):
    return lower if v < lower else (upper if v > upper else v)


class DiscreteIntegrator(Block):
    """Integrates its input in discrete time (Simulink's Discrete-Time Integrator).

    y(0) = initial, and for k > 0, with T = 1 / rate:
        forward_euler:    y(k) = y(k−1) + K·T·u(k−1)               (no direct feedthrough)
        backward_euler:   y(k) = y(k−1) + K·T·u(k)
        trapezoidal:      y(k) = y(k−1) + K·T·(u(k) + u(k−1)) / 2
    realised as Simulink does, with state x:
        forward_euler:    y(k) = x(k);                 x(k+1) = x(k) + K·T·u(k)
        backward_euler:   y(k) = x(k) + K·T·u(k);      x(k+1) = y(k)
        trapezoidal:      y(k) = x(k) + K·T/2·u(k);    x(k+1) = y(k) + K·T/2·u(k)
    With limits, the output (and so the state that follows it) is clipped to [lower, upper],
    and so is the initial value.
    """

    type = "discrete_integrator"
    domain = "signal"
    params = (Param("gain", "float", tunable=True, default=1.0, doc="K, the gain applied to the input"),
              Param("initial", "vector", default=0.0, doc="y(0): a scalar, or one per element"),
              Param("method", "choice", default="forward_euler", choices=METHODS,
                    doc="integration method"),
              Param("upper", "float", default=math.inf, doc="upper saturation limit (inf: none)"),
              Param("lower", "float", default=-math.inf, doc="lower saturation limit (-inf: none)"))
    inputs = (In("in", doc="direct feedthrough except with forward_euler"),)
    outputs = (Out("out"),)
    sample_time = "inherited; T is the block's own sample period"

    def feedthrough(self):
        return {"in": self.p.method != "forward_euler"}

    def output_widths(self, in_widths):
        n = len(self.p.initial)
        return {"out": n if n > 1 else in_widths["in"]}

    def check_widths(self, in_widths):
        n, w = len(self.p.initial), in_widths["in"]
        if n > 1 and w not in (1, n):
            return [("in", f"width {w} does not fit an initial value of {n} entries", f"width 1 or {n}")]
        return []

    def check(self, ctx):
        if self.p.lower > self.p.upper:
            raise ParamError("lower", f"lower limit {self.p.lower:g} is above the upper limit "
                             f"{self.p.upper:g}", f"lower ≤ upper = {self.p.upper:g}")

    def data(self, ctx):
        kt = self.p.gain / ctx.fs
        method = METHODS.index(self.p.method)
        # kt: what one unit of input adds per step (K·T/2 for each half of the trapezoid)
        return {"method": method, "kt": kt / 2.0 if method == 2 else kt,
                "lower": self.p.lower, "upper": self.p.upper}

    def state(self, ctx):
        """x: the integrator state per element, starting at the initial value (clipped)."""
        width = ctx.out_widths["out"]
        x0 = np.broadcast_to(self.p.initial, (width,)).astype(np.float64)
        return {"x": np.clip(x0, self.p.lower, self.p.upper)}

    @compiled
    def output(k, method, kt, lower, upper, x, u, y):
        for j in range(y.size):
            if method == 0 or k == 0:       # forward Euler, or y(0) = initial
                y[j] = x[j]
            else:
                y[j] = _clip(x[j] + kt * u[j % u.size], lower, upper)

    @compiled
    def update(method, kt, lower, upper, x, u, y):
        for j in range(y.size):
            if method == 0:
                x[j] = _clip(x[j] + kt * u[j % u.size], lower, upper)
            elif method == 1:
                x[j] = y[j]
            else:
                x[j] = y[j] + kt * u[j % u.size]

