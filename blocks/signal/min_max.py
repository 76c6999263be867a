
from pipeline.block import Block, Out, Param, compiled, compiled_helper, numbered_inputs


@compiled_helper
def _pick(best, x, is_max):
    """The larger (or smaller) of two values; a NaN wins, so that it propagates."""
    if best != best or x != x:
        return best + x   # NaN
    if is_max:
        return x if x > best else best
    return x if x < best else best


class MinMax(Block):
    """Outputs the minimum or maximum of its inputs (Simulink's MinMax).

    one input:    y(k) = min_j u_j(k)             (or max): across the elements of the vector
    n ≥ 2 inputs: y_j(k) = min(u₁,j(k), …, uₙ,j(k))  (or max): element by element
    Scalar inputs are broadcast to the width of the vector ones. A NaN anywhere among the
    values compared makes the result NaN (as numpy's min/minimum).
    """

    type = "min_max"
    domain = "signal"
    params = (Param("function", "choice", default="min", choices=("min", "max")),
              Param("inputs", "int", default=1, range="[1, inf)",
                    doc="number of inputs; 1 reduces across the elements of one vector"))

    def ports(self):
        return numbered_inputs(self.p.inputs), [Out("out")]

    def output_widths(self, in_widths):
        if self.p.inputs == 1:
            return {"out": 1}
        return super().output_widths(in_widths)

    def data(self, ctx):
        return {"is_max": self.p.function == "max", "reduce": self.p.inputs == 1}

    @compiled
    def step(is_max, reduce, u, y):
        if reduce:
            x = u[0]
            best = x[0]
            for i in range(1, x.size):
                best = _pick(best, x[i], is_max)
            y[0] = best
            return
        for j in range(y.size):
            x = u[0]
            best = x[j % x.size]
            for m in range(1, len(u)):
                x = u[m]
                best = _pick(best, x[j % x.size], is_max)
            y[j] = best

