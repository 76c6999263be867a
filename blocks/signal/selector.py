import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled


class Selector(Block):
    """Picks elements of a vector signal by index (Simulink's Selector, one-based indices).

    y_i(k) = u_{indices[i]}(k)      indices start at 1 (Simulink's default), as in u₁ … u_w
    Indices may repeat and come in any order; each must lie within the input's width.
    """

    type = "selector"
    domain = "signal"
    params = (Param("indices", "int_vector", default=1, range="[1, inf)",
                    doc="one-based indices of the elements to output, in order"),)
    inputs = (In("in", dtype="any"),)
    outputs = (Out("out", width="indices", dtype="same"),)

    def check(self, ctx):
        width = ctx.in_widths["in"]
        for i in self.p.indices:
            if i > width:
                raise ParamError("indices", f"index {i} is beyond the input's {width} element(s)",
                                 f"indices 1 … {width} (one-based)")

    def data(self, ctx):
        return {"picks": (self.p.indices - 1).astype(np.int64)}

    @compiled
    def step(picks, u, y):
        for i in range(y.size):
            y[i] = u[picks[i]]
