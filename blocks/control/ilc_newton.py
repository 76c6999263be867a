import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from blocks.plant.fes_muscle import STABLE_A, STABLE_B, describe_pole, unstable_pole
from blocks.plant.recruitment import TABLE2_BETA, TABLE2_KNOT, check_recruitment, newton_slope

from .trials import (MODEL_PARAMS, TRIAL_LENGTH, markov_parameters, real_causal_convolution,
                     reciprocal_series, relative_degree, rfft_plan, trial_samples)

GROWTH_LIMIT = 1e12


class IlcNewton(Block):
    """Newton-method ILC for a Hammerstein plant (eq. 18, 19; Lin, Owens & Hätönen 2006).

    u_{j+1} = sat( u_j + γ·g'(u_j)⁻¹·e_j ),   g'(u) = T(h)·diag(f'(u))
    θ = g(u) is the lifted plant over a trial of N samples: the recruitment f (eq. 12, as in
    fes_muscle) then the linear part, whose Markov parameters h_0, h_1, … make T(h), the lower
    triangular Toeplitz matrix of the lifted linear system. With r the relative degree (first
    h_r ≠ 0), the rows t = r … N−1 give Δw = T(h_r, h_{r+1}, …)⁻¹·e(· + r) and Δu = Δw / f'(u);
    the last r inputs do not reach this trial's output and are kept. Eq. 19 prints the signs
    inconsistently; this update is the one that reduces the error (e_{j+1} ≈ e_j − g'·Δu = 0).
    Structure, never a dense N×N matrix: T(h)⁻¹ is again lower-triangular Toeplitz, with first
    column the power series 1/h(z), computed once at load time; each update is one causal
    convolution by FFT, O(N log N) time and O(N) memory. f'(u) = 0 below the threshold would
    make g' singular: there the slope is the secant from (u, 0) to the threshold point (u_th,
    f(u_th)), so a step asking for the threshold activation lands on the threshold; above the
    saturation, the slope just below it. Per sample it outputs u_j(t), t = k mod N, and records
    e_j(t); at t = N−1 it updates the trial.
    The assumed linear part: the muscle's G(q⁻¹) = q⁻ᵈB/A at this block's rate (b, a, delay),
    its output held into the joint model (model_*, ZOH) when model_output is angle. Validation
    refuses a model without response, an unstable one, and one whose lifted inverse grows past
    1e12 (a zero outside the unit circle).
    """

    type = "ilc_newton"
    cache_data = True       # the design (scipy) and the lifted model are cached with the graph
    domain = "control"
    params = (
        TRIAL_LENGTH,
        Param("step", "float", tunable=True, default=1.0, range="(0, 2)", doc="γ: 1 = the full Newton step"),
        Param("lower", "float", tunable=True, default=0.0, unit="µs", doc="input limit below"),
        Param("upper", "float", tunable=True, default=350.0, unit="µs", doc="input limit above"),
        Param("beta", "vector", default=TABLE2_BETA, doc="recruitment β1 … β5 (eq. 12)"),
        Param("knot", "float", default=TABLE2_KNOT, unit="µs"),
        Param("threshold", "float", default=50.0, unit="µs", range="[0, inf)"),
        Param("saturation", "float", default=350.0, unit="µs", range="(0, inf)"),
        Param("b", "vector", default=STABLE_B, doc="muscle numerator b0 … bn"),
        Param("a", "vector", default=STABLE_A, doc="muscle denominator a1 … am"),
        Param("delay", "int", default=1, range="[0, 1000]", unit="samples"),
        Param("model_output", "choice", default="angle", choices=("angle", "torque"),
              doc="the plant output the error is measured on: the joint angle, or the muscle torque"),
        *MODEL_PARAMS,
        Param("markov", "data", default=None,
              doc="Python only: the linear part's Markov parameters h_0, h_1, … instead of b/a/model_*"),
    )
    inputs = (In("error", width=1, doc="tracking error e_j(t)"),)
    outputs = (Out("out", width=1, doc="the learned input u_j(t)", unit="µs"),)
    sample_time = "inherited from the error (the stimulation rate for an FES muscle)"

    def markov(self, n, fs):
        if self.p.markov is not None:
            h = np.asarray(self.p.markov, dtype=np.float64).ravel()
            return np.concatenate([h, np.zeros(max(0, n - h.size))])[:n]
        return markov_parameters(n, fs, self.p.model_inertia, self.p.model_damping, self.p.model_stiffness,
                                 self.p.model_gain, 0.0, muscle=(self.p.b, self.p.a, self.p.delay),
                                 output=self.p.model_output)

    def plan(self, fs):
        """The load-time half of the update: N, r, and the FFT of the first column of T(h)⁻¹."""
        cached = getattr(self, "_plan", None)
        if cached is not None and cached[0] == fs:
            return cached[1]
        plan = self._make_plan(fs)
        self._plan = (fs, plan)
        return plan

    def _make_plan(self, fs):
        n = trial_samples(self.p.trial_length, fs)
        h = self.markov(n, fs)
        r = relative_degree(h)
        if r is None:
            raise ParamError("markov" if self.p.markov is not None else "model_gain",
                             "the model has no response within the trial: g'(u) is singular",
                             "a model whose output responds to its input")
        m = n - r
        g = np.zeros(m)
        reciprocal_series(np.ascontiguousarray(h[r:]), g)
        growth = float(np.max(np.abs(g)) * abs(h[r])) if np.all(np.isfinite(g)) else np.inf
        if not growth < GROWTH_LIMIT:
            raise ParamError("markov" if self.p.markov is not None else "model_inertia",
                             f"the lifted inverse of the model grows by {growth:.3g} over the trial "
                             "(a zero outside the unit circle): a Newton step cannot invert it",
                             "a minimum-phase model (no actuator lag before a 2nd-order joint)")
        size = 4
        while size < 2 * m:
            size *= 2
        spec = np.fft.rfft(np.concatenate([g, np.zeros(size - m)]))
        return (n, r, spec.real.copy(), spec.imag.copy(), *rfft_plan(size))

    def check(self, ctx):
        check_recruitment(self.p.beta, self.p.threshold, self.p.saturation, self.p.knot)
        if not self.p.lower < self.p.upper:
            raise ParamError("upper", f"the limits [{self.p.lower:g}, {self.p.upper:g}] are inverted or empty",
                             "lower < upper")
        pole = unstable_pole(self.p.a)
        if pole is not None and self.p.markov is None:
            raise ParamError("a", f"the assumed muscle dynamics are unstable: pole at {describe_pole(pole)}",
                             "poles inside the unit circle |z| < 1")
        self.plan(ctx.fs)

    def data(self, ctx):
        n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m = self.plan(ctx.fs)
        return {"n": n, "r": r, "g_re": g_re, "g_im": g_im, "rev": rev, "cos_h": cos_h, "sin_h": sin_h,
                "cos_m": cos_m, "sin_m": sin_m,
                "gamma": self.p.step, "lower": self.p.lower, "upper": self.p.upper,
                "beta": np.asarray(self.p.beta, dtype=np.float64), "knot": self.p.knot,
                "threshold": self.p.threshold, "saturation": self.p.saturation}

    def state(self, ctx):
        """u_trial: the learned input of the current trial; e_trial: its error (at the trial's
        end: the previous trial's); rhs, dw, zr, zi, yr, yi: the update's scratch (O(N))."""
        n, r, g_re, *_ = self.plan(ctx.fs)
        u0 = min(max(0.0, self.p.lower), self.p.upper)
        half = g_re.size - 1
        return {"u_trial": np.full(n, u0), "e_trial": np.zeros(n), "rhs": np.zeros(n - r),
                "dw": np.zeros(n - r), "zr": np.zeros(half), "zi": np.zeros(half),
                "yr": np.zeros(half + 1), "yi": np.zeros(half + 1)}

    @compiled
    def output(k, n, u_trial, y):
        y[0] = u_trial[k % n]

    @compiled
    def update(k, n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m, gamma, lower, upper, beta, knot,
               threshold, saturation, u_trial, e_trial, rhs, dw, zr, zi, yr, yi, error):
        t = k % n
        e_trial[t] = error[0]
        if t == n - 1:
            newton_update(n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m, gamma, lower, upper, beta,
                          knot, threshold, saturation, u_trial, e_trial, rhs, dw, zr, zi, yr, yi)


@compiled_helper(inline=False)
def newton_update(n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m, gamma, lower, upper, beta, knot,
                  threshold, saturation, u_trial, e_trial, rhs, dw, zr, zi, yr, yi):
    """u ← sat(u + γ·diag(f'(u))⁻¹·T(h)⁻¹·e(· + r)) for the first N − r samples."""
    m = n - r
    for t in range(m):
        rhs[t] = e_trial[t + r]
    real_causal_convolution(g_re, g_im, rhs, dw, zr, zi, yr, yi, rev, cos_h, sin_h, cos_m, sin_m)
    for t in range(m):
        slope = newton_slope(beta, knot, threshold, saturation, u_trial[t])
        v = u_trial[t] + gamma * dw[t] / slope
        if v < lower:
            v = lower
        elif v > upper:
            v = upper
        u_trial[t] = v
