from pipeline.block import Block, Out, Param, compiled


class Constant(Block):
    """Outputs a constant value (scalar or vector).

    y(k) = value
    Rate-free, like Simulink's constant (sample time inf): it can feed a block of any rate.
    """

    type = "constant"
    domain = "signal"
    params = (Param("value", "vector", tunable=True, default=1.0, doc="the value; a list gives a vector signal"),)
    outputs = (Out("out", width="value"),)
    sample_time = "constant (rate-free): compatible with every rate"
    rate_free = True

    def data(self, ctx):
        return {"value": self.p.value}

    @compiled
    def step(value, y):
        for j in range(y.size):
            y[j] = value[j]
