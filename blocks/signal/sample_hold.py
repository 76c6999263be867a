import numpy as np

from pipeline.block import Block, In, Out, Param, compiled

EDGES = ("rising", "falling", "either")


class SampleHold(Block):
    """Samples its input at each edge of a trigger and holds it (Simulink's Sample and Hold).

    y(k) = u(k)       at an edge of the trigger at k: rising  t(k−1) = 0 and t(k) ≠ 0,
                      falling  t(k−1) ≠ 0 and t(k) = 0, either  one of the two
    y(k) = y(k − 1)   otherwise;   y = initial before the first edge, and t(−1) = 0
    The trigger runs at the block's rate; the input may run at any rate whose ratio to it is
    whole (a slower input is read as held, a faster one at the block's ticks). E.g. the hand's
    posture error at the end of each grasp phase: trigger = the sequencer's grasp, edge falling.
    """

    type = "sample_hold"
    domain = "signal"
    params = (Param("edge", "choice", default="rising", choices=EDGES, doc="which edges of the trigger sample"),
              Param("initial", "float", default=0.0, doc="output before the first edge"))
    inputs = (In("in", rate="any", doc="the signal sampled"),
              In("trigger", width=1, dtype="any", doc="samples at its edges (nonzero = high)"))
    outputs = (Out("out", doc="the input at the last edge"),)
    sample_time = "the trigger's rate"

    def output_widths(self, in_widths):
        return {"out": in_widths["in"]}

    def data(self, ctx):
        return {"on_rise": self.p.edge in ("rising", "either"), "on_fall": self.p.edge in ("falling", "either")}

    def state(self, ctx):
        """held: the value sampled at the last edge; high: whether the trigger was high at the last sample."""
        return {"held": np.full(ctx.out_widths["out"], self.p.initial), "high": np.zeros(1, np.bool_)}

    @compiled
    def step(on_rise, on_fall, held, high, u, trigger, y):
        now = trigger[0] != 0
        edge = (now and not high[0] and on_rise) or (high[0] and not now and on_fall)
        high[0] = now
        for j in range(y.size):
            if edge:
                held[j] = u[j]
            y[j] = held[j]
