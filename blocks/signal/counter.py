from pipeline.block import Block, Out, Param, compiled


class Counter(Block):
    """Counts samples from 0 up to a limit, then wraps to 0 (Simulink's Counter Limited).

    y(k) = k mod (upper_limit + 1)        (int64; k = the block's own sample index)
    """

    type = "counter"
    domain = "signal"
    params = (Param("upper_limit", "int", default=7, range="[1, 1e18]",
                    doc="the last count before the counter wraps to 0"),)
    outputs = (Out("out", width=1, dtype="int64"),)
    sample_time = "the base rate, or rate:"

    def data(self, ctx):
        return {"modulus": self.p.upper_limit + 1}

    @compiled
    def step(k, modulus, y):
        y[0] = k % modulus
