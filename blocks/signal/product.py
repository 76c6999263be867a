import numpy as np

from pipeline.block import Block, Out, Param, ParamError, compiled, numbered_inputs


def _operators(value) -> str:
    """The inputs parameter as a string of '*' and '/', one per input port."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1:
        return "*" * int(value)
    if isinstance(value, str) and value and not set(value) - {"*", "/"}:
        return value
    raise ParamError("inputs", f"{value!r} is neither a number of inputs nor a string of '*' and '/'",
                     'a count ≥ 1 (e.g. 2), or one "*" (multiply) or "/" (divide) per input, e.g. "*/"')


class Product(Block):
    """Multiplies and divides its inputs, element by element (Simulink's Product).

    y(k) = (((1 ∘₁ u₁(k)) ∘₂ u₂(k)) ∘₃ …),   ∘ᵢ = × or ÷ from `inputs`
    "*/" gives u₁/u₂; a count n multiplies n inputs. Scalar inputs are broadcast to the width of
    the vector ones. With a single input the block collapses its elements, as Simulink does:
    "*" gives the product of the elements, "/" the successive inverses 1/u[0]/u[1]/….
    """

    type = "product"
    domain = "signal"
    params = (Param("inputs", "data", default=2,
                    doc='number of inputs, or one "*" or "/" per input (e.g. "*/")'),)

    def ports(self):
        return numbered_inputs(len(_operators(self.p.inputs))), [Out("out")]

    def output_widths(self, in_widths):
        if len(in_widths) == 1:
            return {"out": 1}
        return super().output_widths(in_widths)

    def data(self, ctx):
        ops = _operators(self.p.inputs)
        return {"divide": np.array([op == "/" for op in ops]), "collapse": len(ops) == 1}

    @compiled
    def step(divide, collapse, u, y):
        if collapse:
            x = u[0]
            acc = 1.0
            for i in range(x.size):
                acc = acc / x[i] if divide[0] else acc * x[i]
            y[0] = acc
            return
        for j in range(y.size):
            acc = 1.0
            for m in range(len(u)):
                x = u[m]
                acc = acc / x[j % x.size] if divide[m] else acc * x[j % x.size]
            y[j] = acc
