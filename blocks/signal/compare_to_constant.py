from pipeline.block import Block, In, Out, Param, compiled

OPERATORS = ("==", "!=", "<", "<=", ">", ">=")


class CompareToConstant(Block):
    """Compares its input with a constant, element by element (Simulink's Compare To Constant).

    y(k) = u(k) ∘ constant,   ∘ one of ==, !=, <, <=, >, >=      (y is bool)
    The input may be of any dtype (a bool is 0 or 1).
    """

    type = "compare_to_constant"
    domain = "signal"
    params = (Param("operator", "choice", default="<=", choices=OPERATORS),
              Param("constant", "float", tunable=True, default=3.0, doc="the value compared with"))
    inputs = (In("in", dtype="any"),)
    outputs = (Out("out", dtype="bool"),)

    def data(self, ctx):
        return {"op": OPERATORS.index(self.p.operator), "constant": self.p.constant}

    @compiled
    def step(op, constant, u, y):
        for j in range(y.size):
            x = u[j]
            if op == 0:
                y[j] = x == constant
            elif op == 1:
                y[j] = x != constant
            elif op == 2:
                y[j] = x < constant
            elif op == 3:
                y[j] = x <= constant
            elif op == 4:
                y[j] = x > constant
            else:
                y[j] = x >= constant
