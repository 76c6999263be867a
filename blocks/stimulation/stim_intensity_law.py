import numpy as np

from pipeline.block import Block, In, Out, Param, ParamError, compiled, compiled_helper


CHANNELS = ("FPL (grasp)", "EDC (release)")


class StimIntensityLaw(Block):
    """Stimulation intensity from α: grasp on FPL above 0.3, release on EDC below (paper eq. 26).

    PA_FPL = k1 · (α − 0.3)   for α > 0.3,   else 0        (grasp: flexor pollicis longus array)
    PA_EDC = k2 · α           for α < 0.3,   else 0        (release: extensor digitorum array;
                                                           the paper writes FDC)
    Then, per channel: PA < min → 0 (below the effective current nothing moves), PA > max → max.
    At α = 0.3 exactly neither channel stimulates. It runs once per stimulation pulse: its rate
    (rate: in the graph) must be the stimulation frequency (20 Hz), and it samples α, produced
    at the EMG rate, at its own ticks. Pulse width (350 µs) and frequency are constant outputs per
    channel, for the stimulator. A NaN (or infinite) α never produces a command: both channels
    get 0 mA, the tick is flagged `invalid` and counted in `nan_count`. Tuned while the
    stimulator may be armed (`rehabflow set`), max_current and pulse_width may only go down.
    """

    type = "stim_intensity_law"
    domain = "stimulation"
    params = (Param("k1", "float", tunable=True, unit="mA", range="[0, inf)",
                    doc="grasp gain (paper: 14, 13, 17 for subjects 1–3)"),
              Param("k2", "float", tunable=True, unit="mA", range="[0, inf)", doc="release gain (paper: 43, 43, 47)"),
              Param("level", "float", tunable=True, default=0.3, range="[0, 1]",
                    doc="α threshold between release and grasp"),
              Param("min_current", "vector", tunable=True, default=2.0, unit="mA", range="[0, inf)",
                    doc="minimum effective amplitude per channel [FPL, EDC] (below it: 0)"),
              Param("max_current", "vector", tunable=True, default=15.0, unit="mA", range="(0, inf)",
                    doc="maximum amplitude per channel [FPL, EDC] (above it: clipped)"),
              Param("pulse_width", "vector", tunable=True, default=350.0, unit="µs", range="(0, inf)",
                    doc="pulse width per channel (constant, paper: 350 µs)"),
              Param("frequency", "float", default=20.0, unit="Hz", range="(0, inf)",
                    doc="stimulation frequency; the block's rate must equal it"))
    inputs = (In("alpha", width=1, rate="any", doc="α, intent coefficient (sampled at the block's ticks)"),)
    outputs = (Out("current", width=2, doc="pulse amplitude [FPL, EDC]", unit="mA"),
               Out("pulse_width", width=2, doc="pulse width [FPL, EDC]", unit="µs"),
               Out("frequency", width=2, doc="stimulation frequency [FPL, EDC]", unit="Hz"),
               Out("invalid", width=1, dtype="bool", doc="true at a tick whose α was NaN or infinite"),
               Out("nan_count", width=1, dtype="int64", doc="ticks with a NaN or infinite α so far"))
    sample_time = "rate: (required to be the stimulation frequency, 20 Hz); α is sampled at its ticks"

    def _per_channel(self, name):
        value = getattr(self.p, name)
        if len(value) not in (1, 2):
            raise ParamError(name, f"{len(value)} entries for 2 channels", "one value, or [FPL, EDC]")
        return np.broadcast_to(value, (2,)).astype(np.float64)

    def check(self, ctx):
        lo, hi = self._per_channel("min_current"), self._per_channel("max_current")
        self._per_channel("pulse_width")
        for c in range(2):
            if lo[c] > hi[c]:
                raise ParamError("min_current", f"{CHANNELS[c]}: minimum {lo[c]:g} mA is above the "
                                 f"maximum {hi[c]:g} mA", f"min_current ≤ max_current = {hi[c]:g} mA")
        if abs(ctx.fs - self.p.frequency) > 1e-9 * self.p.frequency:
            raise ParamError("frequency", f"the law runs once per pulse, but this block runs at "
                             f"{ctx.fs:g} Hz while stimulating at {self.p.frequency:g} Hz",
                             f"rate: {self.p.frequency:g} on this block (or frequency: {ctx.fs:g})")

    def check_change(self, param, old, new, armed):
        """While the stimulator may be armed, a current or width limit may only go down."""
        if not armed or param not in ("max_current", "pulse_width"):
            return
        before, after = (np.broadcast_to(np.asarray(value, np.float64), (2,)) for value in (old, new))
        for c, (was, now) in enumerate(zip(before, after)):
            if now > was:
                unit = "mA" if param == "max_current" else "µs"
                raise ParamError(param, f"{CHANNELS[c]}: {param} would rise from {was:g} to {now:g} {unit} "
                                 "while the stimulator may be armed", f"at most {was:g} {unit} while armed")

    def data(self, ctx):
        return {"k1": self.p.k1, "k2": self.p.k2, "level": self.p.level,
                "lo": self._per_channel("min_current"), "hi": self._per_channel("max_current"),
                "width": self._per_channel("pulse_width"), "freq": float(self.p.frequency)}

    def state(self, ctx):
        """count: ticks with a NaN or infinite α so far."""
        return {"count": np.zeros(1, np.int64)}

    @compiled
    def step(k1, k2, level, lo, hi, width, freq, count, alpha, current, pulse_width, frequency,
             invalid, nan_count):
        a = alpha[0]
        bad = not np.isfinite(a)
        fpl, edc = 0.0, 0.0                          # a NaN or infinite α: no stimulation
        if not bad:
            fpl = k1 * (a - level) if a > level else 0.0     # eq. 26, grasp (FPL)
            edc = k2 * a if a < level else 0.0              # eq. 26, release (EDC)
            fpl = _effective(fpl, lo[0], hi[0])
            edc = _effective(edc, lo[1], hi[1])
        n = count[0] + 1 if bad else count[0]
        count[0] = n
        current[0], current[1] = fpl, edc
        for c in range(2):
            pulse_width[c] = width[c]
            frequency[c] = freq
        invalid[0] = bad
        nan_count[0] = n


@compiled_helper
def _effective(pa, lo, hi):
    """Below the minimum effective current nothing moves: 0; above the maximum: the maximum."""
    if pa < lo:
        return 0.0
    return hi if pa > hi else pa
