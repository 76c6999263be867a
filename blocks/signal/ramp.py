from pipeline.block import Block, Out, Param, compiled


class Ramp(Block):
    """Rises (or falls) at a constant slope from a start time on (Simulink's Ramp).

    y(k) = initial                          for t < start
    y(k) = initial + slope · (t − start)    for t ≥ start,      t = k / rate
    """

    type = "ramp"
    domain = "signal"
    params = (Param("slope", "float", default=1.0, unit="1/s", doc="rate of change of the output"),
              Param("start", "float", default=0.0, unit="s", doc="time the ramp starts"),
              Param("initial", "float", default=0.0, doc="output before the start (and at it)"))
    outputs = (Out("out", width=1),)
    sample_time = "the base rate, or rate:"

    def data(self, ctx):
        return {"slope": self.p.slope, "start": self.p.start, "initial": self.p.initial, "fs": ctx.fs}

    @compiled
    def step(k, slope, start, initial, fs, y):
        t = k / fs
        y[0] = initial + slope * (t - start) if t >= start else initial
