import math

from pipeline.block import Block, Out, Param, compiled


class SineWave(Block):
    """Outputs a sine wave computed from the sample clock (Simulink's Sine Wave, time-based).

    y(k) = amplitude · sin(2π · frequency · t + phase) + bias,   t = k / rate
    Time comes from the sample index, never the wall clock, so the output is the same whatever
    the frame length or pacing.
    """

    type = "sine_wave"
    domain = "signal"
    params = (Param("amplitude", "float", tunable=True, default=1.0),
              Param("frequency", "float", default=1.0, unit="Hz", range="[0, inf)"),
              Param("phase", "float", default=0.0, unit="rad"),
              Param("bias", "float", tunable=True, default=0.0))
    outputs = (Out("out", width=1),)
    sample_time = "the base rate, or rate:"

    def data(self, ctx):
        return {"amplitude": self.p.amplitude, "omega": 2.0 * math.pi * self.p.frequency,
                "phase": self.p.phase, "bias": self.p.bias, "fs": ctx.fs}

    @compiled
    def step(k, amplitude, omega, phase, bias, fs, y):
        y[0] = amplitude * math.sin(omega * (k / fs) + phase) + bias
