from pipeline.block import Block, In, Out, Param, ParamError, compiled


def check_vector_widths(block, names, width):
    """Vector parameters must have one entry, or one per element of the input."""
    problems = []
    for name in names:
        n = len(getattr(block.p, name))
        if n > 1 and width not in (1, n):
            problems.append(("in", f"width {width} does not fit {name} with {n} entries", f"width 1 or {n}"))
    return problems


def widest(block, names, width):
    """The output width: the input's, or a vector parameter's when the input is a scalar."""
    if width is None:
        return None
    return max([width] + [len(getattr(block.p, name)) for name in names])


class Saturation(Block):
    """Limits its input to the range [lower, upper], element by element (Simulink's Saturation).

    y(k) = lower    if u(k) < lower
    y(k) = upper    if u(k) > upper
    y(k) = u(k)     otherwise
    Vector limits give each element its own range (e.g. one per joint).
    """

    type = "saturation"
    domain = "signal"
    params = (Param("upper", "vector", tunable=True, default=0.5, doc="upper limit: a scalar, or one per element"),
              Param("lower", "vector", tunable=True, default=-0.5, doc="lower limit: a scalar, or one per element"))
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def output_widths(self, in_widths):
        return {"out": widest(self, ("lower", "upper"), in_widths["in"])}

    def check_widths(self, in_widths):
        return check_vector_widths(self, ("lower", "upper"), in_widths["in"])

    def check(self, ctx):
        lower, upper = self.p.lower, self.p.upper
        if len(lower) > 1 and len(upper) > 1 and len(lower) != len(upper):
            raise ParamError("upper", f"{len(upper)} upper limits but {len(lower)} lower limits",
                             f"one upper limit, or {len(lower)}")
        width = max(len(lower), len(upper))
        for j in range(width):
            lo, hi = lower[j % len(lower)], upper[j % len(upper)]
            if lo > hi:
                where = f" (element {j})" if width > 1 else ""
                raise ParamError("lower", f"lower limit {lo:g} is above the upper limit {hi:g}{where}",
                                 f"lower ≤ upper = {hi:g}")

    def data(self, ctx):
        return {"lower": self.p.lower, "upper": self.p.upper}

    @compiled
    def step(lower, upper, u, y):
        for j in range(y.size):
            x = u[j % u.size]
            lo, hi = lower[j % lower.size], upper[j % upper.size]
            y[j] = lo if x < lo else (hi if x > hi else x)
