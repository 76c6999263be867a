from pipeline.block import Block, Out, Param, compiled, numbered_inputs


class Mux(Block):
    """Concatenates its inputs into one vector signal (Simulink's Mux).

    y(k) = [u₁(k), u₂(k), …, uₙ(k)]      width = the sum of the inputs' widths
    The inputs share one dtype, which the output keeps.
    """

    type = "mux"
    domain = "signal"
    params = (Param("inputs", "int", default=2, range="[1, inf)", doc="number of inputs"),)

    def ports(self):
        return numbered_inputs(self.p.inputs, dtype="any"), [Out("out", dtype="same")]

    def output_widths(self, in_widths):
        widths = list(in_widths.values())
        return {"out": None if None in widths else sum(widths)}

    def check_widths(self, in_widths):
        return []

    @compiled
    def step(u, y):
        i = 0
        for m in range(len(u)):
            x = u[m]
            for j in range(x.size):
                y[i] = x[j]
                i += 1
