import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper


def sos_state(sos: np.ndarray, width: int) -> dict:
    """zi: the two delays of each section, per element (zeros: the filter starts at rest)."""
    return {"zi": np.zeros((width, sos.shape[0], 2))}


def check_sos(sos: np.ndarray, param: str) -> None:
    """Refuse a cascade that is not second-order sections, or has a pole on or outside |z| = 1."""
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise ParamError(param, f"expected rows of 6 coefficients [b0 b1 b2 a0 a1 a2], got shape {sos.shape}",
                         "a list of sections, each [b0, b1, b2, 1, a1, a2]")
    if np.any(sos[:, 3] != 1.0):
        raise ParamError(param, "each section must have a0 = 1", "sections [b0, b1, b2, 1, a1, a2]")
    for s, row in enumerate(sos):
        for pole in np.roots(row[3:]):
            if abs(pole) >= 1.0:
                raise ParamError(param, f"section {s} is unstable: pole at z = {pole:.6g} "
                                 f"(|z| = {abs(pole):.6g})", "all poles inside the unit circle, |z| < 1")


class SosFilter(Block):
    """Filters each element through a cascade of second-order sections (scipy.signal.sosfilt).

    Each section, transposed direct form II, for x the section's input:
        y(k)  = b0·x(k) + z0(k−1)
        z0(k) = b1·x(k) − a1·y(k) + z1(k−1)
        z1(k) = b2·x(k) − a2·y(k)
    The output of a section is the input of the next. Bit-identical to scipy.signal.sosfilt.
    """

    type = "sos_filter"
    domain = "signal"
    params = (Param("sos", "matrix", doc="sections, one row [b0, b1, b2, 1, a1, a2] each"),)
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def check(self, ctx):
        check_sos(self.p.sos, "sos")

    def data(self, ctx):
        return {"sos": self.p.sos}

    def state(self, ctx):
        """zi: the two delays of each section, per element (starts at rest)."""
        return sos_state(self.p.sos, ctx.out_widths["out"])

    @compiled
    def step(sos, zi, u, y):
        sos_cascade(sos, zi, u, y)


@compiled_helper
def sos_cascade(sos, zi, u, y):
    """The cascade of sections, element by element (shared by every SOS-based block)."""
    for j in range(y.size):
        y[j] = sos_sample(sos, zi[j], u[j % u.size])


@compiled_helper
def sos_sample(sos, state, x):
    """One sample x through the cascade, transposed direct form II as scipy's sosfilt; state
    holds the two delays of each section (sections × 2), updated in place."""
    for s in range(sos.shape[0]):
        out = sos[s, 0] * x + state[s, 0]
        state[s, 0] = sos[s, 1] * x - sos[s, 4] * out + state[s, 1]
        state[s, 1] = sos[s, 2] * x - sos[s, 5] * out
        x = out
    return x

