from pipeline.block import Block, In, Out, Param, ParamError, compiled


class DeadZone(Block):
    """Outputs zero inside a dead zone, and the excess beyond its edges (Simulink's Dead Zone).

    y(k) = 0              for start ≤ u(k) ≤ end
    y(k) = u(k) − end     for u(k) > end
    y(k) = u(k) − start   for u(k) < start
    """

    type = "dead_zone"
    domain = "signal"
    params = (Param("start", "float", tunable=True, default=-0.5, doc="lower edge of the dead zone"),
              Param("end", "float", tunable=True, default=0.5, doc="upper edge of the dead zone"))
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def check(self, ctx):
        if self.p.start > self.p.end:
            raise ParamError("start", f"the dead zone starts at {self.p.start:g}, above its end "
                             f"{self.p.end:g}", f"start ≤ end = {self.p.end:g}")

    def data(self, ctx):
        return {"start": self.p.start, "end": self.p.end}

    @compiled
    def step(start, end, u, y):
        for j in range(y.size):
            x = u[j]
            if x > end:
                y[j] = x - end
            elif x < start:
                y[j] = x - start
            else:
                y[j] = 0.0
