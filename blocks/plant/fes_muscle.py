import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from .recruitment import TABLE2_BETA, TABLE2_KNOT, check_recruitment, recruitment

#: The published denominator (Table 2, eq. 14) 1 − 1.21 q⁻¹ + 0.117 q⁻² has poles 1.104 and 0.106:
#: unstable. The shipped default reflects the unstable pole into the unit circle (p → 1/p) and
#: scales b0 by 1/|p|, which leaves the magnitude response |G(e^jω)| exactly as published.
PUBLISHED_A = (-1.21, 0.117)
PUBLISHED_B = (0.1, 0.0)
STABLE_A = (-1.0117533, 0.0959906)
STABLE_B = (0.0905777,)


def poles(a) -> np.ndarray:
    """Poles of 1 + a1 q⁻¹ + … + am q⁻ᵐ (roots of z^m + a1 z^(m−1) + … + am)."""
    return np.roots(np.concatenate(([1.0], np.asarray(a, dtype=float)))) if len(a) else np.zeros(0)


def unstable_pole(a):
    """The pole of largest magnitude if it is on or outside the unit circle, else None."""
    p = poles(a)
    if p.size and np.max(np.abs(p)) >= 1.0:
        return p[int(np.argmax(np.abs(p)))]
    return None


def describe_pole(p) -> str:
    z = f"{p.real:.6g}" if abs(p.imag) < 1e-12 else f"{p.real:.6g}{p.imag:+.6g}j"
    return f"z = {z} (|z| = {abs(p):.6g})"


PULSE_WIDTH = In("in", width=1, doc="pulse width u", unit="µs")
ANGLE = In("angle", width=1, rate="any", doc="joint angle θ", unit="rad")
VELOCITY = In("velocity", width=1, rate="any", doc="joint velocity θ'", unit="rad/s")
RESET = In("reset", width=1, dtype="any", rate="any", doc="nonzero: back to rest")
TORQUE = Out("out", width=1, doc="muscle torque τ_FES (eq. 24)")


class FesMuscle(Block):
    """FES-induced muscle torque: Hammerstein model at the stimulation rate (eq. 4–14, 24).

    τ(k) = F_lv(θ, θ') · y(k)                                        (eq. 24)
    y(k) = b0·w(k−d) + … + bn·w(k−d−n) − a1·y(k−1) − … − am·y(k−m)  (eq. 4: q⁻ᵈB(q⁻¹)/A(q⁻¹))
    w(k) = f(u(k)): β1·|u − 150|³ + β2 + β3·u + β4·u² + β5·u³        (eq. 6, 12, Table 2)
    u = pulse width [µs], one model sample per stimulation pulse (the block's rate, e.g. 20 Hz).

    Recruitment: no torque below the threshold pulse width (the fitted spline has f(0) ≈ 0.052,
    an offset of the fit), the curve held above the saturation (the identified range ends at
    350 µs). Linear part: any coefficients; validation refuses poles on or outside the unit circle
    (naming the pole) unless allow_unstable is set. DEVIATION: the published denominator
    1 − 1.21q⁻¹ + 0.117q⁻² (Table 2 and eq. 14) has a pole at z = 1.104, so the shipped default
    reflects it to 1/1.104 = 0.9058 and scales b0 to 0.1/1.104: the same magnitude response
    |G(e^jω)| (DC gain 1.076), stable, a time constant of 0.5 s at 20 Hz. The published model is
    a = [-1.21, 0.117], b = [0.1, 0] (Table 2) or b = [1, -0.364] (eq. 14).
    F_lv (eq. 24, form not given in the paper): 1 by default; `hill` multiplies a Gaussian
    force–length factor exp(−((θ − θ_opt)/w)²) by a Hill force–velocity factor of the muscle's
    shortening velocity v = s·θ' (s = −1 when the muscle pulls towards −θ, as FES does in eq. 1):
    (1 − v/v_max)/(1 + v/(c·v_max)) when shortening (≥ 0), f_ecc − (f_ecc − 1)(1 + v/v_max)/
    (1 − v/(c·v_max)) when lengthening (up to f_ecc at v = −v_max).
    """

    type = "fes_muscle"
    domain = "plant"
    params = (
        Param("beta", "vector", default=TABLE2_BETA, doc="β1 … β5 of eq. 12 (Table 2)"),
        Param("knot", "float", default=TABLE2_KNOT, unit="µs", doc="interior knot of the spline (eq. 12: 150)"),
        Param("threshold", "float", default=50.0, unit="µs", range="[0, inf)",
              doc="pulse width below which no fibre is recruited (not given in the paper)"),
        Param("saturation", "float", default=350.0, unit="µs", range="(0, inf)",
              doc="end of the identified range; f is held above it"),
        Param("b", "vector", default=STABLE_B, doc="numerator b0 … bn of G(q⁻¹) (shipped: stable, see above)"),
        Param("a", "vector", default=STABLE_A, doc="denominator a1 … am of G(q⁻¹) (the leading 1 is implied)"),
        Param("delay", "int", default=1, range="[0, 1000]", unit="samples", doc="d of eq. 4 (Table 2: 1)"),
        Param("allow_unstable", "bool", default=False,
              doc="simulate an unstable linear part (e.g. the published one) instead of refusing it"),
        Param("flv", "choice", default="none", choices=("none", "hill"),
              doc="force–length/velocity factor F_lv of eq. 24"),
        Param("optimal_angle", "float", default=0.0, unit="rad", doc="θ_opt of the force–length factor"),
        Param("flv_width", "float", default=1.0, unit="rad", range="(0, inf)", doc="w of the force–length factor"),
        Param("v_max", "float", default=6.0, unit="rad/s", range="(0, inf)", doc="maximum shortening velocity"),
        Param("curvature", "float", default=0.25, range="(0, inf)", doc="Hill's c = a/F_max"),
        Param("eccentric", "float", default=1.5, range="[1, inf)", doc="f_ecc: force factor in fast lengthening"),
        Param("shortening", "choice", default="negative", choices=("negative", "positive"),
              doc="the direction of θ the muscle pulls towards (eq. 1: FES pulls towards −θ)"),
        Param("external_reset", "choice", default="none", choices=("none", "level"),
              doc="level: a `reset` input; where it is nonzero the muscle is back at rest"),
    )
    sample_time = "inherited (the stimulation rate: one sample per pulse)"

    optional_ports = (ANGLE, VELOCITY, RESET)

    def ports(self):
        ins = [PULSE_WIDTH] + ([ANGLE, VELOCITY] if self.p.flv == "hill" else [])
        ins += [RESET] if self.p.external_reset == "level" else []
        return ins, [TORQUE]

    def feedthrough(self):
        ft = {"in": self.p.delay == 0}
        if self.p.flv == "hill":
            ft.update(angle=True, velocity=True)
        if self.p.external_reset == "level":
            ft["reset"] = True
        return ft

    def check(self, ctx):
        check_recruitment(self.p.beta, self.p.threshold, self.p.saturation, self.p.knot)
        pole = unstable_pole(self.p.a)
        if pole is not None and not self.p.allow_unstable:
            published = np.allclose(self.p.a, PUBLISHED_A)
            raise ParamError("a", f"the linear dynamics are unstable: pole at {describe_pole(pole)}"
                             + (" — this is the published model of Table 2" if published else ""),
                             "coefficients whose poles are all inside the unit circle |z| < 1 "
                             "(e.g. the shipped default a = [-1.0117533, 0.0959906]), "
                             "or allow_unstable: true")

    def data(self, ctx):
        nb = len(self.p.b)
        return {"beta": np.asarray(self.p.beta, dtype=np.float64), "knot": self.p.knot,
                "threshold": self.p.threshold, "saturation": self.p.saturation,
                "bcoef": np.asarray(self.p.b, dtype=np.float64),
                "acoef": np.asarray(self.p.a, dtype=np.float64) if len(self.p.a) else np.zeros(0),
                "d": int(self.p.delay), "nb": nb, "hill": self.p.flv == "hill",
                "flv_p": np.array([self.p.optimal_angle, self.p.flv_width, self.p.v_max,
                                   self.p.curvature, self.p.eccentric,
                                   -1.0 if self.p.shortening == "negative" else 1.0])}

    def state(self, ctx):
        """w_hist: the recruitments w(k−1), w(k−2), … (d+n−1 of them); y_hist: the last m
        outputs of G (rest: zeros); last: G's output at the current sample."""
        return {"w_hist": np.zeros(max(self.p.delay + len(self.p.b) - 1, 1)),
                "y_hist": np.zeros(max(len(self.p.a), 1)), "last": np.zeros(1)}

    @compiled
    def output(beta, knot, threshold, saturation, bcoef, acoef, d, nb, hill, flv_p,
               w_hist, y_hist, last, u, y, angle, velocity, reset):
        if reset[0] != 0:
            w_hist[:] = 0.0
            y_hist[:] = 0.0
        acc = 0.0
        for j in range(nb):
            lag = d + j                      # b_j multiplies w(k − d − j)
            if lag == 0:                     # d = 0 only: then the input is direct feedthrough
                acc += bcoef[j] * _recruit(beta, knot, threshold, saturation, u[0])
            else:
                acc += bcoef[j] * w_hist[lag - 1]
        for i in range(acoef.size):
            acc -= acoef[i] * y_hist[i]
        last[0] = acc
        factor = 1.0
        if hill:
            factor = _flv(flv_p, angle[0], velocity[0])
        y[0] = factor * acc

    @compiled
    def update(beta, knot, threshold, saturation, w_hist, y_hist, last, u):
        for i in range(w_hist.size - 1, 0, -1):
            w_hist[i] = w_hist[i - 1]
        w_hist[0] = _recruit(beta, knot, threshold, saturation, u[0])
        for i in range(y_hist.size - 1, 0, -1):
            y_hist[i] = y_hist[i - 1]
        y_hist[0] = last[0]


@compiled_helper(inline=False)
def _recruit(beta, knot, threshold, saturation, u):
    return recruitment(beta, knot, threshold, saturation, u)


@compiled_helper(inline=False)
def _flv(p, theta, omega):
    """Force–length (Gaussian) × force–velocity (Hill) factor; p = [θ_opt, w, v_max, c, f_ecc, s]."""
    fl = math.exp(-((theta - p[0]) / p[1]) ** 2)
    v = p[5] * omega
    vmax, c, fecc = p[2], p[3], p[4]
    if v >= 0.0:
        fv = (1.0 - v / vmax) / (1.0 + v / (c * vmax))
        if fv < 0.0:
            fv = 0.0
    else:
        if v < -vmax:
            v = -vmax
        fv = fecc - (fecc - 1.0) * (1.0 + v / vmax) / (1.0 - v / (c * vmax))
    return fl * fv
