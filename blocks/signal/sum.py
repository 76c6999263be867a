import numpy as np

from pipeline.block import Block, Out, Param, ParamError, compiled, numbered_inputs


class Sum(Block):
    """Adds or subtracts its inputs, element by element (Simulink's Sum).

    y(k) = s₁·u₁(k) + s₂·u₂(k) + …,   sᵢ = +1 or −1 from `signs`
    One input port per sign: "+-" has in1 (added) and in2 (subtracted). Scalar inputs are
    broadcast to the width of the vector ones.
    """

    type = "sum"
    domain = "signal"
    params = (Param("signs", "string", default="++", doc='one "+" or "-" per input, e.g. "+-+"'),)

    def ports(self):
        signs = self.p.signs.replace("|", "")
        if not signs or set(signs) - {"+", "-"}:
            raise ParamError("signs", f"{self.p.signs!r} is not a list of signs",
                             'a string of "+" and "-", one per input, e.g. "+-"')
        return numbered_inputs(len(signs)), [Out("out")]

    def data(self, ctx):
        signs = self.p.signs.replace("|", "")
        return {"signs": np.array([1.0 if s == "+" else -1.0 for s in signs])}

    @compiled
    def step(signs, u, y):
        for j in range(y.size):
            acc = 0.0
            for m in range(len(u)):
                x = u[m]
                acc += signs[m] * x[j % x.size]
            y[j] = acc
