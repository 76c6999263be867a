from pipeline.block import Block, In, Out, Param, ParamError, compiled

CRITERIA = (">=", ">", "!=0")


class Switch(Block):
    """Passes its first or its third input, chosen by the second (Simulink's Switch).

    y(k) = u₁(k)   if u₂(k) ≥ threshold   (criteria ">=")
                   or u₂(k) > threshold   (criteria ">")
                   or u₂(k) ≠ 0           (criteria "!=0")
    y(k) = u₃(k)   otherwise
    in1 and in3 carry the data (any dtype, the same for both), in2 the control (any dtype; a
    bool is 0 or 1). A vector control switches each element on its own; scalars are broadcast.
    """

    type = "switch"
    domain = "signal"
    params = (Param("criteria", "choice", default=">=", choices=CRITERIA,
                    doc="criteria for passing the first input"),
              Param("threshold", "float", tunable=True, default=0.0, doc="compared with the control input"))
    inputs = (In("in1", dtype="any", doc="data passed when the criteria hold"),
              In("in2", dtype="any", doc="control"),
              In("in3", dtype="any", doc="data passed otherwise"))
    outputs = (Out("out", dtype="same"),)

    def output_dtypes(self, in_dtypes):
        return {"out": in_dtypes.get("in1") or in_dtypes.get("in3")}

    def check(self, ctx):
        d1, d3 = ctx.in_dtypes.get("in1"), ctx.in_dtypes.get("in3")
        if d1 != d3:
            raise ParamError(None, f"its data inputs differ in dtype: in1 is {d1}, in3 is {d3}",
                             "one dtype for in1 and in3 (convert one with data_type_conversion)")

    def data(self, ctx):
        return {"mode": CRITERIA.index(self.p.criteria), "threshold": self.p.threshold}

    @compiled
    def step(mode, threshold, u1, u2, u3, y):
        for j in range(y.size):
            c = u2[j % u2.size]
            if mode == 0:
                first = c >= threshold
            elif mode == 1:
                first = c > threshold
            else:
                first = c != 0
            y[j] = u1[j % u1.size] if first else u3[j % u3.size]
