import math


from pipeline.block import Block, In, Out, Param, compiled, compiled_helper

DTYPES = ("float64", "int64", "bool")
ROUNDING = ("floor", "nearest", "zero")
INT64_MAX = 9223372036854775807
INT64_MIN = -9223372036854775808
TWO63 = 9223372036854775808.0         # 2⁶³: the first float beyond the int64 range


@compiled_helper
def round_to_int(x, rounding):
    """A float to int64: floor, nearest (ties toward +∞, as Simulink's Nearest) or toward
    zero; NaN becomes 0 and values beyond the int64 range saturate."""
    if x != x:
        return 0
    if x >= TWO63:
        return INT64_MAX
    if x < -TWO63:
        return INT64_MIN
    r = math.floor(x)
    if rounding == 1 and x - r >= 0.5:          # x − floor(x) is exact for every double
        r += 1.0
    elif rounding == 2 and x < 0.0 and r != x:
        r += 1.0
    if r >= TWO63:
        return INT64_MAX
    return int(r)


class DataTypeConversion(Block):
    """Converts its input to another dtype (Simulink's Data Type Conversion).

    to bool:     y = (u ≠ 0)
    to int64:    from a float, y = round(u) by `rounding`: floor ⌊u⌋, nearest ⌊u + ½⌋ (ties
                 toward +∞, Simulink's Nearest), zero (truncation); NaN → 0, saturating at the
                 int64 limits. From an int or bool, the value itself.
    to float64:  y = u (an int beyond 2⁵³ rounds to the nearest double)
    """

    type = "data_type_conversion"
    domain = "signal"
    params = (Param("dtype", "choice", default="float64", choices=DTYPES, doc="dtype of the output"),
              Param("rounding", "choice", default="floor", choices=ROUNDING,
                    doc="integer rounding mode, for floats converted to int64"))
    inputs = (In("in", dtype="any"),)
    outputs = (Out("out", doc="dtype: the dtype parameter"),)

    def output_dtypes(self, in_dtypes):
        return {"out": self.p.dtype}

    def data(self, ctx):
        float_to_int = ctx.in_dtypes["in"] == "float64" and self.p.dtype == "int64"
        return {"float_to_int": float_to_int, "to_bool": self.p.dtype == "bool",
                "rounding": ROUNDING.index(self.p.rounding)}

    @compiled
    def step(float_to_int, to_bool, rounding, u, y):
        for j in range(y.size):
            if to_bool:
                y[j] = u[j] != 0
            elif float_to_int:
                y[j] = round_to_int(u[j], rounding)
            else:
                y[j] = u[j]
