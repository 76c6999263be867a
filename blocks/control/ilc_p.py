import math

import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper

from .trials import MODEL_PARAMS, TRIAL_LENGTH, markov_parameters, relative_degree, sos_filtfilt, trial_samples


class IlcP(Block):
    """P-type iterative learning control across trials (eq. 18), with optional Q-filter.

    u_{j+1}(t) = sat( Q[ u_j(t) + L·e_j(t + δ) ] ),   t = 0 … N−1   (e_j(t + δ) = 0 past the end)
    j = trial, N = trial length in samples, δ = shift (the plant's relative degree, or a larger
    lead to compensate its phase lag), Q = zero-phase Butterworth low-pass (forward–backward,
    scipy.signal.sosfiltfilt with padtype=None) or none, sat = the input limits.
    Per sample it outputs u_j(t) for t = k mod N (no direct feedthrough: the learned input
    depends only on past trials) and records e_j(t); at t = N−1 it updates the whole trial.
    Validation: the convergence condition |1 − L·h_δ| < 1 (h_δ = C·A^(δ−1)·B, CB for δ = 1) with
    h the Markov parameters of the plant the ILC assumes (model_*: lag → joint, ZOH at this
    rate) — a gain that cannot converge is refused, naming L, h_δ and the allowed range. For
    δ = relative degree the condition is that of the lifted (triangular) system; with a larger
    lead it is necessary, not sufficient (monotone convergence then rests on Q and L, see tests).
    """

    type = "ilc_p"
    cache_data = True       # the design (scipy) and the lifted model are cached with the graph
    domain = "control"
    params = (
        Param("gain", "float", tunable=True, doc="learning gain L (input units per unit of error)"),
        Param("shift", "int", default=1, unit="samples", range="[0, inf)",
              doc="δ: the error sample the input at t learns from is e(t + δ)"),
        TRIAL_LENGTH,
        Param("q_cutoff", "float", tunable=True, default=0.0, unit="Hz", range="[0, inf)",
              doc="Q-filter cutoff (0: no Q-filter)"),
        Param("q_order", "int", default=2, range="[1, 8]", doc="Q-filter Butterworth order"),
        Param("lower", "float", tunable=True, default=-math.inf, doc="input limit below"),
        Param("upper", "float", tunable=True, default=math.inf, doc="input limit above"),
        *MODEL_PARAMS,
        Param("model_lag", "float", default=0.0, unit="s", range="[0, inf)",
              doc="first-order lag of the actuator before the joint (e.g. the valve's τ_v; 0: none)"),
        Param("markov", "data", default=None,
              doc="Python only: the plant's Markov parameters h_0, h_1, … instead of model_*"),
    )
    inputs = (In("error", width=1, doc="tracking error e_j(t) = θ_d(t) − θ_j(t)"),)
    outputs = (Out("out", width=1, doc="the learned input u_j(t)"),)
    sample_time = "inherited from the error (trial length N = trial_length × rate)"

    def markov(self, n, fs):
        if self.p.markov is not None:
            h = np.asarray(self.p.markov, dtype=np.float64).ravel()
            return np.concatenate([h, np.zeros(max(0, n - h.size))])[:max(n, h.size)]
        return markov_parameters(n, fs, self.p.model_inertia, self.p.model_damping,
                                 self.p.model_stiffness, self.p.model_gain, self.p.model_lag)

    def check(self, ctx):
        n = trial_samples(self.p.trial_length, ctx.fs)
        if self.p.shift >= n:
            raise ParamError("shift", f"{self.p.shift} samples is not shorter than the trial ({n} samples)",
                             f"0 ≤ shift < {n}")
        if not self.p.lower < self.p.upper:
            raise ParamError("upper", f"the limits [{self.p.lower:g}, {self.p.upper:g}] are inverted or empty",
                             "lower < upper")
        if self.p.q_cutoff and self.p.q_cutoff >= ctx.fs / 2:
            raise ParamError("q_cutoff", f"{self.p.q_cutoff:g} Hz is at or above the Nyquist frequency "
                             f"{ctx.fs / 2:g} Hz", f"0 < q_cutoff < {ctx.fs / 2:g} Hz, or 0 for none")
        h = self.markov(max(self.p.shift + 1, 64), ctx.fs)
        hd = float(h[self.p.shift])
        rho = abs(1.0 - self.p.gain * hd)
        if not rho < 1.0:
            r = relative_degree(h)
            if hd == 0.0:
                allowed = ("a model with a response" if r is None else
                           f"a shift ≥ the relative degree {r}" if self.p.shift < r else
                           "a shift at which the plant responds (h_δ ≠ 0)")
            else:
                lo, hi = sorted((0.0, 2.0 / hd))
                allowed = f"{lo:.6g} < L < {hi:.6g} (0 < L·h_δ < 2)"
            raise ParamError("gain", f"P-type ILC cannot converge: |1 − L·h_δ| = |1 − {self.p.gain:g} × "
                             f"{hd:.6g}| = {rho:.6g} ≥ 1 (h_δ: the plant's Markov parameter at shift "
                             f"δ = {self.p.shift}, CB for δ = 1)", allowed)

    def data(self, ctx):
        n = trial_samples(self.p.trial_length, ctx.fs)
        # sized by the order alone (a Butterworth low-pass of order N has ⌈N/2⌉ sections), so
        # that q_cutoff may change while the session runs, to or from 0 too
        sections = -(-self.p.q_order // 2)
        sos, zi = np.zeros((sections, 6)), np.zeros((sections, 2))
        if self.p.q_cutoff > 0:
            from scipy.signal import butter, sosfilt_zi
            sos = butter(self.p.q_order, self.p.q_cutoff, fs=ctx.fs, output="sos")
            zi = sosfilt_zi(sos)
        return {"n": n, "shift": self.p.shift, "gain": self.p.gain, "lower": self.p.lower,
                "upper": self.p.upper, "q": self.p.q_cutoff > 0, "sos": sos, "zi": zi}

    def state(self, ctx):
        """u_trial: the learned input of the current trial; e_trial: its error so far (at the
        trial's end: the previous trial's error); work: the update's scratch (N samples each)."""
        n = trial_samples(self.p.trial_length, ctx.fs)
        u0 = min(max(0.0, self.p.lower), self.p.upper)
        return {"u_trial": np.full(n, u0), "e_trial": np.zeros(n), "work": np.zeros(n), "work2": np.zeros(n)}

    @compiled
    def output(k, n, u_trial, y):
        y[0] = u_trial[k % n]

    @compiled
    def update(k, n, shift, gain, lower, upper, q, sos, zi, u_trial, e_trial, work, work2, error):
        t = k % n
        e_trial[t] = error[0]
        if t == n - 1:
            _learn(n, shift, gain, lower, upper, q, sos, zi, u_trial, e_trial, work, work2)


@compiled_helper(inline=False)
def _learn(n, shift, gain, lower, upper, q, sos, zi, u_trial, e_trial, work, work2):
    """The trial-boundary update: u ← sat(Q[u + L·e(· + δ)])."""
    for t in range(n):
        e = e_trial[t + shift] if t + shift < n else 0.0
        work[t] = u_trial[t] + gain * e
    if q:
        sos_filtfilt(sos, zi, work, work2)
    else:
        for t in range(n):
            work2[t] = work[t]
    for t in range(n):
        v = work2[t]
        if v < lower:
            v = lower
        elif v > upper:
            v = upper
        u_trial[t] = v
