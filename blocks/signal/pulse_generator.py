from pipeline.block import Block, Out, Param, ParamError, compiled


def whole_samples(param: str, seconds: float, fs: float, minimum: int) -> int:
    """`seconds` as a whole number of samples at fs, or a ParamError naming both."""
    exact = seconds * fs
    n = round(exact)
    if abs(exact - n) > 1e-9 * max(1.0, abs(exact)):
        raise ParamError(param, f"{seconds:g} s is {exact:.6g} samples at this block's {fs:g} Hz, "
                         "not a whole number of samples",
                         f"a multiple of the sample period 1/{fs:g} s = {1 / fs:g} s")
    if n < minimum:
        raise ParamError(param, f"{seconds:g} s is {n} samples at this block's {fs:g} Hz",
                         f"at least {minimum} sample(s), {minimum / fs:g} s")
    return int(n)


class PulseGenerator(Block):
    """Outputs rectangular pulses counted on the sample clock (Simulink's Pulse Generator).

    N = period · rate,  D = phase_delay · rate  (whole numbers of samples),  W = pulse_width/100 · N
    y(k) = amplitude   if k ≥ D and (k − D) mod N < W
    y(k) = 0           otherwise (also before the delay)
    Simulink's time-based pulse on a fixed step. Integer sample counts keep every edge on the
    same sample, however long the run.
    """

    type = "pulse_generator"
    domain = "signal"
    params = (Param("amplitude", "float", default=1.0, doc="output during a pulse"),
              Param("period", "float", default=10.0, unit="s", range="(0, inf)",
                    doc="pulse period; a whole number of samples"),
              Param("pulse_width", "float", default=5.0, unit="% of period", range="[0, 100]",
                    doc="duty cycle: the share of each period the pulse is high"),
              Param("phase_delay", "float", default=0.0, unit="s", range="[0, inf)",
                    doc="delay of the first pulse; a whole number of samples"))
    outputs = (Out("out", width=1),)
    sample_time = "the base rate, or rate: (period and delay must be whole numbers of samples)"

    def check(self, ctx):
        whole_samples("period", self.p.period, ctx.fs, 1)
        whole_samples("phase_delay", self.p.phase_delay, ctx.fs, 0)

    def data(self, ctx):
        n = whole_samples("period", self.p.period, ctx.fs, 1)
        return {"amplitude": self.p.amplitude, "n": n,
                "d": whole_samples("phase_delay", self.p.phase_delay, ctx.fs, 0),
                "w": self.p.pulse_width / 100.0 * n}

    @compiled
    def step(k, amplitude, n, d, w, y):
        y[0] = amplitude if k >= d and (k - d) % n < w else 0.0
