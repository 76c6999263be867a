import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled


def check_poles(poles, param: str, what: str = "pole") -> None:
    """Refuse a pole (or eigenvalue) on or outside the unit circle."""
    for pole in poles:
        if abs(pole) >= 1.0:
            raise ParamError(param, f"unstable: {what} at z = {pole:.6g} (|z| = {abs(pole):.6g})",
                             f"all {what}s inside the unit circle, |z| < 1")


def _coefficients(num, den):
    """b, a padded to one length and divided by den[0] (as scipy.signal.lfilter does)."""
    n = max(len(num), len(den))
    b = np.zeros(n)
    a = np.zeros(n)
    b[:len(num)] = num
    a[:len(den)] = den
    return b / den[0], a / den[0]


class DiscreteTransferFcn(Block):
    """Filters each element through a transfer function in z⁻¹ (Simulink's Discrete Transfer Fcn).

    H(z) = (b₀ + b₁z⁻¹ + … + b_n z⁻ⁿ) / (a₀ + a₁z⁻¹ + … + a_n z⁻ⁿ)   (num, den; normalised by a₀)
    Transposed direct form II, with z the n delays (zero at the start):
        y(k)    = b₀·u(k) + z₀(k−1)
        z_i(k)  = z_{i+1}(k−1) + b_{i+1}·u(k) − a_{i+1}·y(k),   z_n ≡ 0
    Bit-identical to scipy.signal.lfilter(num, den, u). Direct feedthrough iff b₀ ≠ 0.
    Coefficients go in ascending powers of z⁻¹ as in scipy and Simulink's Discrete Filter
    (Simulink's Discrete Transfer Fcn writes descending powers of z: the same lists when num
    and den have equal lengths). Poles on or outside the unit circle are refused.
    """

    type = "discrete_transfer_fcn"
    domain = "signal"
    params = (Param("num", "vector", default=1.0, doc="numerator coefficients, in powers of z⁻¹"),
              Param("den", "vector", default=[1.0, 0.5], doc="denominator coefficients, in powers of z⁻¹"))
    inputs = (In("in", doc="direct feedthrough iff num[0] ≠ 0"),)
    outputs = (Out("out"),)

    def feedthrough(self):
        return {"in": bool(self.p.num[0] != 0.0)}

    def check(self, ctx):
        den = self.p.den
        if den[0] == 0.0:
            raise ParamError("den", "the leading denominator coefficient den[0] is 0",
                             "den[0] ≠ 0 (it normalises the transfer function)")
        check_poles(np.roots(den), "den")

    def data(self, ctx):
        b, a = _coefficients(self.p.num, self.p.den)
        return {"b": b, "a": a, "direct": bool(b[0] != 0.0)}

    def state(self, ctx):
        """z: the n delays of the transposed direct form II, per element (start at rest)."""
        n = max(len(self.p.num), len(self.p.den))
        return {"z": np.zeros((ctx.out_widths["out"], n - 1))}

    @compiled
    def output(b, direct, z, u, y):
        n = b.size
        for j in range(y.size):
            if n == 1:                      # a pure gain
                y[j] = u[j % u.size] * b[0]
            elif direct:
                y[j] = z[j, 0] + b[0] * u[j % u.size]
            else:                           # b₀ = 0: u(k) is not read (it may not be computed yet)
                y[j] = z[j, 0]

    @compiled
    def update(b, a, z, u, y):
        n = b.size
        for j in range(y.size):
            x, out = u[j % u.size], y[j]
            for i in range(n - 2):
                z[j, i] = z[j, i + 1] + x * b[i + 1] - out * a[i + 1]
            if n > 1:
                z[j, n - 2] = x * b[n - 1] - out * a[n - 1]
