from pipeline.block import Block, Out, Param, compiled


class Step(Block):
    """Steps from an initial to a final value at a given time (Simulink's Step).

    y(k) = initial   for t < time
    y(k) = final     for t ≥ time,      t = k / rate
    Time comes from the sample index, so the step lands on the same sample whatever the frame.
    """

    type = "step"
    domain = "signal"
    params = (Param("time", "float", default=1.0, unit="s", doc="step time"),
              Param("initial", "float", default=0.0, doc="output before the step time"),
              Param("final", "float", default=1.0, doc="output from the step time on"))
    outputs = (Out("out", width=1),)
    sample_time = "the base rate, or rate:"

    def data(self, ctx):
        return {"time": self.p.time, "initial": self.p.initial, "final": self.p.final, "fs": ctx.fs}

    @compiled
    def step(k, time, initial, final, fs, y):
        y[0] = initial if k / fs < time else final
