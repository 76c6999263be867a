
from pipeline.block import (Block, Out, Param, ParamError, compiled, compiled_helper,
                            numbered_inputs)

OPERATORS = ("AND", "OR", "NAND", "NOR", "XOR", "NOT")


@compiled_helper
def _combine(op, count, n):
    """The operator's value from how many of its n operands are true."""
    if op == 0:
        return count == n          # AND
    if op == 1:
        return count > 0           # OR
    if op == 2:
        return count != n          # NAND
    if op == 3:
        return count == 0          # NOR
    return count % 2 == 1          # XOR


class LogicalOperator(Block):
    """Combines its inputs with a logical operator (Simulink's Logical Operator).

    AND: all true    OR: any true    NAND: not AND    NOR: not OR
    XOR: an odd number true          NOT: y = not u (one input)
    Any dtype goes in (one dtype for all the inputs of a block), nonzero = true; y is bool.
    With n ≥ 2 inputs the operator works element by element (scalars broadcast); with one
    input (except NOT) it reduces across the elements of that vector, as Simulink does.
    """

    type = "logical_operator"
    domain = "signal"
    params = (Param("operator", "choice", default="AND", choices=OPERATORS),
              Param("inputs", "int", default=2, range="[1, inf)",
                    doc="number of inputs (NOT: 1); one input reduces across its elements"))

    def ports(self):
        if self.p.operator == "NOT" and self.p.inputs != 1:
            raise ParamError("inputs", f"NOT takes one input, not {self.p.inputs}",
                             "inputs: 1 with operator NOT")
        return numbered_inputs(self.p.inputs, dtype="any"), [Out("out", dtype="bool")]

    def output_widths(self, in_widths):
        if self.p.inputs == 1 and self.p.operator != "NOT":
            return {"out": 1}
        return super().output_widths(in_widths)

    def output_dtypes(self, in_dtypes):
        return {"out": "bool"}

    def data(self, ctx):
        return {"op": OPERATORS.index(self.p.operator),
                "reduce": self.p.inputs == 1 and self.p.operator != "NOT"}

    @compiled
    def step(op, reduce, u, y):
        if op == 5:                                   # NOT
            x = u[0]
            for j in range(y.size):
                y[j] = x[j] == 0
            return
        if reduce:
            x = u[0]
            count = 0
            for i in range(x.size):
                if x[i] != 0:
                    count += 1
            y[0] = _combine(op, count, x.size)
            return
        for j in range(y.size):
            count = 0
            for m in range(len(u)):
                x = u[m]
                if x[j % x.size] != 0:
                    count += 1
            y[j] = _combine(op, count, len(u))

