import numpy as np

from pipeline.block import Block, In, Param, ParamError, compiled, numbered_outputs


class Demux(Block):
    """Splits a vector signal into consecutive parts (Simulink's Demux).

    y_i(k) = [u_{s_i}(k), …, u_{s_i + w_i − 1}(k)],   s_i = w_1 + … + w_{i−1}   (0-based)
    `outputs` is a count n (the input splits into n parts of equal width) or a list of the
    parts' widths, which must add up to the input's width.
    """

    type = "demux"
    domain = "signal"
    params = (Param("outputs", "int_vector", default=2, range="[1, inf)",
                    doc="number of outputs (one value), or the width of each (a list)"),)
    inputs = (In("in", dtype="any"),)

    def _count(self):
        values = self.p.outputs
        return int(values[0]) if len(values) == 1 else len(values)

    def ports(self):
        return list(self.inputs), numbered_outputs(self._count(), dtype="same")

    def _widths(self, width):
        """The output widths for an input of this width (None while it is not known)."""
        values = self.p.outputs
        if len(values) > 1:
            return [int(v) for v in values]
        if width is None:
            return None
        n = int(values[0])
        return [width // n] * n

    def output_widths(self, in_widths):
        widths = self._widths(in_widths["in"])
        return {f"out{i + 1}": (widths[i] if widths else None) for i in range(self._count())}

    def check_widths(self, in_widths):
        return []

    def check(self, ctx):
        width, values = ctx.in_widths["in"], self.p.outputs
        if len(values) == 1 and width % int(values[0]):
            raise ParamError("outputs", f"an input of width {width} does not split into {values[0]} "
                             "equal parts", "a count that divides the input width, or a list of widths")
        total = sum(self._widths(width))
        if total != width:
            listing = " + ".join(str(int(v)) for v in values)
            raise ParamError("outputs", f"the widths {listing} = {total} do not add up to the input "
                             f"width {width}", f"widths that add up to {width}")

    def data(self, ctx):
        widths = self._widths(ctx.in_widths["in"])
        return {"starts": np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.int64)}

    @compiled
    def step(starts, u, y):
        for m in range(len(y)):
            part = y[m]
            for j in range(part.size):
                part[j] = u[starts[m] + j]
