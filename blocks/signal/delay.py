import numpy as np

from pipeline.block import Block, In, Out, Param, compiled


class InitialValued(Block):
    """A block whose output starts at `initial`: a vector initial value fixes the width,
    a scalar one takes the input's width (shared by delay and unit_delay)."""

    def output_widths(self, in_widths):
        n = len(self.p.initial)
        return {"out": n if n > 1 else in_widths["in"]}

    def check_widths(self, in_widths):
        n, w = len(self.p.initial), in_widths["in"]
        if n > 1 and w != n:
            return [("in", f"width {w} does not fit an initial value of {n} entries", f"width {n}")]
        return []


class Delay(InitialValued):
    """Delays its input by N sample periods (Simulink's Delay, z⁻ᴺ).

    y(k) = u(k − N),   y(k) = initial for k < N
    No direct feedthrough. Its next N outputs are known from its state, so a delay of at least
    one frame carries a feedback loop from one node to another without the transport adding any
    delay of its own (the loop's delay is this block's, whatever the frame or the split).
    """

    type = "delay"
    domain = "signal"
    params = (Param("length", "int", default=1, range="[1, inf)", unit="samples",
                    doc="N, in samples of the block's own rate"),
              Param("initial", "vector", default=0.0, doc="output for the first N samples"))
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def lookahead(self) -> int:
        return self.p.length

    def state(self, ctx):
        """ring: the last N inputs, oldest at pos (the next output); pos: its index."""
        width = ctx.out_widths["out"]
        ring = np.empty((self.p.length, width))
        ring[:] = np.broadcast_to(self.p.initial, (width,))
        return {"ring": ring, "pos": np.zeros(1, np.int64)}

    @compiled
    def output(ring, pos, y):       # y(k) = u(k − N): the oldest entry
        for j in range(y.size):
            y[j] = ring[pos[0], j]

    @compiled
    def update(ring, pos, u):       # the newest input replaces the oldest
        for j in range(u.size):
            ring[pos[0], j] = u[j]
        pos[0] = (pos[0] + 1) % ring.shape[0]

    @compiled
    def ahead(ring, pos, y):        # y is (rows × width) here: the next rows outputs, rows ≤ N
        for i in range(y.shape[0]):
            for j in range(y.shape[1]):
                y[i, j] = ring[(pos[0] + i) % ring.shape[0], j]
