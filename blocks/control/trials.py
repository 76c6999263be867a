"""What every trial-domain block shares: the trial length in samples, and the ILC's plant model.

Trial-domain blocks run per sample like every block; they keep whole-trial arrays (N samples)
in their state and do their heavy work inside the per-sample function at the trial's last
sample, t = k mod N = N − 1, so their results cannot depend on the frame length.
"""
import math

import numpy as np
from blocks.signal.sos_filter import sos_sample
from pipeline.block import Param, ParamError, compiled_helper

TRIAL_LENGTH = Param("trial_length", "float", default=10.0, unit="s", range="(0, inf)",
                     doc="duration T of one trial (paper: 10 s)")


def trial_samples(seconds: float, fs: float, param: str = "trial_length") -> int:
    """N = T·fs, refused unless it is a whole number of samples at this block's rate."""
    n = seconds * fs
    if abs(n - round(n)) > 1e-9 * max(n, 1.0) or round(n) < 2:
        step = 1.0 / fs
        raise ParamError(param, f"{seconds:g} s at {fs:g} Hz is {n:.6g} samples, not a whole number ≥ 2",
                         f"a multiple of the sample period {step:g} s, at least {2 * step:g} s")
    return int(round(n))


# ------------------------------------------------------------------ the ILC's plant model
MODEL_PARAMS = (
    Param("model_inertia", "float", default=0.02, unit="kg·m²", range="(0, inf)",
          doc="M of the joint the ILC assumes (eq. 21: elbow 0.02)"),
    Param("model_damping", "float", default=0.03, unit="N·m·s/rad", range="[0, inf)",
          doc="B the ILC assumes (eq. 21: 0.03)"),
    Param("model_stiffness", "float", default=0.03, unit="N·m/rad", range="[0, inf)",
          doc="K + linearised gravity the ILC assumes (eq. 21: 0.01 + 0.02)"),
    Param("model_gain", "float", default=1.0,
          doc="torque per unit of the ILC's output (B_i of eq. 22; signed: measure the error "
              "in the direction this actuator pulls and keep it positive)"),
)


def joint_state_space(inertia, damping, stiffness, gain, lag, fs):
    """ZOH discretisation at fs of [lag →] joint: states [a (lag output),] θ, θ'; output θ."""
    from scipy.linalg import expm
    if lag > 0:
        a = np.array([[-1.0 / lag, 0.0, 0.0],
                      [0.0, 0.0, 1.0],
                      [gain / inertia, -stiffness / inertia, -damping / inertia]])
        b = np.array([1.0 / lag, 0.0, 0.0])
        c = np.array([0.0, 1.0, 0.0])
    else:
        a = np.array([[0.0, 1.0], [-stiffness / inertia, -damping / inertia]])
        b = np.array([0.0, gain / inertia])
        c = np.array([1.0, 0.0])
    n = len(b)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a, b
    e = expm(m / fs)
    return e[:n, :n].copy(), e[:n, n].copy(), c


@compiled_helper(inline=False, cache=True)
def _impulse_through(phi, gamma, c, drive, out):
    """out[k] = C·x(k), x(k+1) = Φ x(k) + Γ drive(k), x(0) = 0 (the output at k sees drive < k)."""
    x = np.zeros(gamma.size)
    for k in range(out.size):
        acc = 0.0
        for i in range(x.size):
            acc += c[i] * x[i]
        out[k] = acc
        nxt = gamma * drive[k]
        for i in range(x.size):
            for j in range(x.size):
                nxt[i] += phi[i, j] * x[j]
        for i in range(x.size):
            x[i] = nxt[i]


@compiled_helper(inline=False, cache=True)
def _filter(b, a, d, drive, out):
    """out = q⁻ᵈ B(q⁻¹)/A(q⁻¹) drive, from rest (a = [a1 … am])."""
    for k in range(out.size):
        acc = 0.0
        for j in range(b.size):
            i = k - d - j
            if i >= 0:
                acc += b[j] * drive[i]
        for j in range(a.size):
            i = k - 1 - j
            if i >= 0:
                acc -= a[j] * out[i]
        out[k] = acc


def markov_parameters(n, fs, inertia, damping, stiffness, gain, lag=0.0, muscle=None, output="angle"):
    """h_0 … h_{n−1}: the response of the assumed plant to a unit pulse at sample 0.

    muscle = (b, a, d): a discrete linear part at fs first (the Hammerstein muscle's G(q⁻¹)),
    its output held into the joint; output "torque" stops after it (times gain)."""
    impulse = np.zeros(n)
    impulse[0] = 1.0
    drive = impulse
    if muscle is not None:
        b, a, d = muscle
        drive = np.zeros(n)
        _filter(np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64), int(d), impulse, drive)
        if output == "torque":
            return gain * drive
    phi, gamma, c = joint_state_space(inertia, damping, stiffness, gain, lag, fs)
    h = np.zeros(n)
    _impulse_through(phi, gamma, c, drive, h)
    return h


def relative_degree(h) -> int | None:
    """The first sample at which the plant responds (None: it never does)."""
    scale = np.max(np.abs(h)) if len(h) else 0.0
    if not scale > 0:
        return None
    return int(np.argmax(np.abs(h) > 1e-12 * scale))


# ------------------------------------------------------------------- numerical kernels
@compiled_helper(inline=False, cache=True)
def reciprocal_series(h, g):
    """g = the first column of T(h)⁻¹ for the lower-triangular Toeplitz T(h) (h[0] ≠ 0):
    the power series 1/h(z), g_0 = 1/h_0, g_k = −(h_1 g_{k−1} + … + h_k g_0)/h_0."""
    g[0] = 1.0 / h[0]
    for k in range(1, g.size):
        acc = 0.0
        for j in range(1, k + 1):
            acc += h[j] * g[k - j]
        g[k] = -acc / h[0]


def fft_plan(n: int):
    """Bit-reversal permutation and twiddles for an in-place radix-2 FFT of size n (a power of 2)."""
    bits = n.bit_length() - 1
    rev = np.zeros(n, dtype=np.int64)
    for i in range(n):
        rev[i] = int(format(i, f"0{bits}b")[::-1], 2) if bits else 0
    angle = -2.0 * math.pi * np.arange(n // 2) / n
    return rev, np.cos(angle), np.sin(angle)


@compiled_helper(inline=False, cache=True)
def fft_inplace(re, im, rev, cos_t, sin_t, inverse):
    """Iterative radix-2 Cooley–Tukey FFT of (re, im), in place; inverse: conjugate twiddles
    (no 1/n scaling)."""
    n = re.size
    for i in range(n):
        j = rev[i]
        if j > i:
            re[i], re[j] = re[j], re[i]
            im[i], im[j] = im[j], im[i]
    size = 2
    while size <= n:
        half = size // 2
        step = n // size
        for start in range(0, n, size):
            for m in range(half):
                wr = cos_t[m * step]
                wi = -sin_t[m * step] if inverse else sin_t[m * step]
                a = start + m
                b = a + half
                tr = wr * re[b] - wi * im[b]
                ti = wr * im[b] + wi * re[b]
                re[b] = re[a] - tr
                im[b] = im[a] - ti
                re[a] += tr
                im[a] += ti
        size *= 2


def rfft_plan(size: int):
    """For a real FFT of `size` (a power of 2 ≥ 4) done as a complex FFT of size/2: that FFT's
    plan, and the twiddles cos, sin(2πk/size) for k = 0 … size/2 that untangle it."""
    rev, cos_h, sin_h = fft_plan(size // 2)
    k = np.arange(size // 2 + 1)
    return rev, cos_h, sin_h, np.cos(2.0 * math.pi * k / size), np.sin(2.0 * math.pi * k / size)


@compiled_helper(inline=False, cache=True)
def real_causal_convolution(g_re, g_im, x, out, zr, zi, yr, yi, rev, cos_h, sin_h, cos_m, sin_m):
    """out[t] = Σ_{j ≤ t} g_j·x_{t−j} for t < out.size, with G = rfft(g) of size M = 2·zr.size
    ≥ 2·out.size (so the circular convolution is the linear one). The real FFTs are complex
    FFTs of half the size: z[n] = x[2n] + i·x[2n+1], then X[k] = E[k] + e^(−2πik/M)·O[k] with
    E, O the even/odd halves untangled from Z[k] and conj(Z[M/2 − k]); the inverse reverses it."""
    h = zr.size
    for n in range(h):
        a = 2 * n
        zr[n] = x[a] if a < x.size else 0.0
        zi[n] = x[a + 1] if a + 1 < x.size else 0.0
    fft_inplace(zr, zi, rev, cos_h, sin_h, False)
    for k in range(h + 1):
        zkr, zki = zr[k % h], zi[k % h]
        zcr, zci = zr[(h - k) % h], -zi[(h - k) % h]            # conj(Z[h − k])
        er, ei = 0.5 * (zkr + zcr), 0.5 * (zki + zci)
        orr, oi = 0.5 * (zki - zci), -0.5 * (zkr - zcr)          # −i·(Z[k] − conj(Z[h − k]))/2
        c, s = cos_m[k], -sin_m[k]                               # e^(−2πik/M)
        xr = er + c * orr - s * oi
        xi = ei + c * oi + s * orr
        yr[k] = xr * g_re[k] - xi * g_im[k]
        yi[k] = xr * g_im[k] + xi * g_re[k]
    for k in range(h):
        ykr, yki = yr[k], yi[k]
        ycr, yci = yr[h - k], -yi[h - k]                          # conj(Y[h − k])
        fer, fei = 0.5 * (ykr + ycr), 0.5 * (yki + yci)
        dr, di = 0.5 * (ykr - ycr), 0.5 * (yki - yci)
        c, s = cos_m[k], sin_m[k]                                # e^(+2πik/M)
        for_r, for_i = dr * c - di * s, dr * s + di * c
        zr[k] = fer - for_i                                      # Fe + i·Fo
        zi[k] = fei + for_r
    fft_inplace(zr, zi, rev, cos_h, sin_h, True)
    for t in range(out.size):
        n = t // 2
        out[t] = (zr[n] if t % 2 == 0 else zi[n]) / h


@compiled_helper(inline=False, cache=True)
def sos_filtfilt(sos, zi, x, y):
    """Zero-phase filtering: forward then backward through the sections, each pass started at
    steady state for its first sample (zi·x[0]), like scipy.signal.sosfiltfilt(padtype=None)."""
    n = x.size
    ns = sos.shape[0]
    state = np.zeros((ns, 2))
    for s in range(ns):
        state[s, 0] = zi[s, 0] * x[0]
        state[s, 1] = zi[s, 1] * x[0]
    for i in range(n):
        v = x[i]
        v = sos_sample(sos, state, v)
        y[i] = v
    last = y[n - 1]
    for s in range(ns):
        state[s, 0] = zi[s, 0] * last
        state[s, 1] = zi[s, 1] * last
    for i in range(n - 1, -1, -1):
        v = y[i]
        v = sos_sample(sos, state, v)
        y[i] = v
