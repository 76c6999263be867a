"""Slow force ramps built from real surface EMG: a recording's rest and contraction samples,
cross-faded by an isometric trapezoid (rest, ramp up, hold, ramp down, rest).

    x(k) = (1 − m(k))·r(k) + m(k)·c(k)

m is the trapezoid (0 at rest, `peak` on the hold, linear ramps between); r is the recording's
rest segment and c its contraction samples, each repeated as long as the ramp needs. A repeat
joins the end of one copy to the start of the next by an equal-power cross-fade (weights
sin and cos of a quarter period over `fade` seconds): a hard splice of a recording under
stimulation would put a step into its periodic artifact, which the comb filter turns into a
burst that looks like a contraction, and over a long fade the artifact's phase changes slowly
enough for the comb to follow. Where m is between 0 and 1 the EMG is a mix of the rest and the
contraction, as a partial contraction is; its amplitude follows m, its noise is the recording's.
"""
import numpy as np


def trapezoid(fs: float, ramp: float, peak: float = 1.0, rest: float = 3.0, hold: float = 3.0) -> np.ndarray:
    """m(k): `rest` s at 0, `ramp` s up to `peak`, `hold` s there, `ramp` s down, `rest` s at 0."""
    samples = lambda seconds: int(round(seconds * fs))
    up = np.arange(samples(ramp)) / samples(ramp)
    return peak * np.concatenate([np.zeros(samples(rest)), up, np.ones(samples(hold)), 1 - up,
                                  np.zeros(samples(rest))])


def crossfade_join(parts: list, fade: int) -> np.ndarray:
    """The parts one after the other, each overlapping the next by `fade` samples."""
    rise = np.sin(0.5 * np.pi * (np.arange(fade) + 0.5) / fade)
    fall = rise[::-1]
    out = parts[0]
    for part in parts[1:]:
        out = np.concatenate([out[:-fade], out[-fade:] * fall + part[:fade] * rise, part[fade:]])
    return out


def repeated(x: np.ndarray, n: int, fade: int) -> np.ndarray:
    """x repeated (cross-faded at each join) to n samples."""
    copies = 1 + max(0, -(-(n - len(x)) // (len(x) - fade)))
    return crossfade_join([x] * copies, fade)[:n]


def ramp_signal(rest: np.ndarray, contraction: np.ndarray, m: np.ndarray, fade: int) -> np.ndarray:
    """x = (1 − m)·r + m·c, r and c repeated to the trapezoid's length."""
    return (1 - m) * repeated(rest, len(m), fade) + m * repeated(contraction, len(m), fade)
