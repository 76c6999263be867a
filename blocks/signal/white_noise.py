import math

from pipeline.block import Block, Out, Param, compiled

from .rng import next_normal, seed_states


class WhiteNoise(Block):
    """Outputs Gaussian white noise, deterministic from its seed (Simulink's Random Number).

    y_j(k) = mean + √variance · z_j(k),   z_j(k) ~ N(0, 1) independent over k and j
    Each element j has its own xoshiro256** generator (rng.seed_states(seed, width)); each
    z_j(k) is one Box–Muller draw (two uniforms). The same seed gives the same bytes on every
    run, whatever the frame length; element 0 is the stream of a scalar block with that seed.
    """

    type = "white_noise"
    domain = "signal"
    params = (Param("mean", "float", default=0.0),
              Param("variance", "float", default=1.0, range="[0, inf)", doc="σ²"),
              Param("seed", "int", default=0, range="[0, inf)", doc="seed of the generators"),
              Param("width", "int", default=1, range="[1, inf)", doc="number of elements"))
    outputs = (Out("out", doc="width: the width parameter"),)
    sample_time = "the base rate, or rate:"

    def output_widths(self, in_widths):
        return {"out": self.p.width}

    def data(self, ctx):
        return {"mean": self.p.mean, "sigma": math.sqrt(self.p.variance)}

    def state(self, ctx):
        """rng: one xoshiro256** state (4 words) per element, from the seed."""
        return {"rng": seed_states(self.p.seed, self.p.width)}

    @compiled
    def step(mean, sigma, rng, y):
        for j in range(y.size):
            y[j] = mean + sigma * next_normal(rng[j])
