from pipeline.block import Block, In, Out, Param, compiled


class Gain(Block):
    """Multiplies the input by a constant gain, element by element.

    y(k) = K · u(k)
    A vector gain multiplies each element of the input by its own entry; a scalar input is
    broadcast to the width of a vector gain.
    """

    type = "gain"
    domain = "signal"
    params = (Param("gain", "vector", tunable=True, default=1.0, doc="K: a scalar, or one entry per element"),)
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def output_widths(self, in_widths):
        w = in_widths["in"]
        if w is None:
            return {"out": None}
        return {"out": max(w, len(self.p.gain))}

    def check_widths(self, in_widths):
        w, g = in_widths["in"], len(self.p.gain)
        if g > 1 and w not in (1, g):
            return [("in", f"width {w} does not fit a gain of {g} entries", f"width 1 or {g}")]
        return []

    def data(self, ctx):
        return {"gain": self.p.gain}

    @compiled
    def step(gain, u, y):
        for j in range(y.size):
            y[j] = gain[j % gain.size] * u[j % u.size]
