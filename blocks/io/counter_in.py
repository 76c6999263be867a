import math

import numpy as np

from pipeline.block import Out, Param, ParamError

from .daq.backend import DECODING, CounterInputs
from .daq.channel_block import BACKEND, DEVICE, LAB, LAB_PARAMS, DaqBlock, channel_param, per_channel

TURN = {"rad": 2.0 * math.pi, "deg": 360.0}


class CounterIn(DaqBlock):
    """Incremental encoders on a DAQ card's counters: counts → joint angle.

    θ_c(k) = initial_c + direction_c · n_c(k) · T / (d · N_c)        per channel c
    n_c(k): the counts of encoder c since the run started (zero at start), latched at tick k of
    the block's rate by the sample clock; N_c its lines (pulses) per revolution; d the counts
    per line of the quadrature decoding (x1: 1, x2: 2, x4: 4); T one turn (2π rad or 360°).
    So θ = initial at the first tick, whatever angle the joint stands at: put it at its
    reference position before the run (a PCI-6602 counter, like the simulated device's).
    backend nidaqmx: buffered angular-encoder tasks (units: ticks) clocked by `clock`, a
    terminal such as /Dev1/ai/SampleClock (the 6602 has no sample clock of its own); backend
    simulated: the lab graph's outputs ctr0 … are the encoders' positions in lines.
    """

    type = "counter_in"
    domain = "io"
    kind = "ci"
    acquisition = True          # a sensor: a replay plays the recorded samples instead
    params = (
        BACKEND, DEVICE, channel_param("ci", "[ctr0, ctr1]"),
        Param("pulses_per_rev", "int_vector", default=1024, range="[1, inf)",
              doc="N: encoder lines per revolution, per channel (or one for all)"),
        Param("decoding", "choice", default="x4", choices=tuple(DECODING),
              doc="quadrature decoding: counts per line 1, 2 or 4"),
        Param("units", "choice", default="rad", choices=tuple(TURN), doc="the output's angle unit"),
        Param("initial", "vector", default=0.0, doc="the angle at the first tick, per channel [units]"),
        Param("direction", "vector", default=1.0, doc="+1, or −1 for an encoder counting the other way"),
        Param("clock", "string", default="",
              doc="nidaqmx: the sample clock's terminal (e.g. /Dev1/ai/SampleClock); simulated: unused"),
        LAB, LAB_PARAMS,
    )
    outputs = (Out("out", width="channels", doc="joint angle per channel, in `units`"),)
    sample_time = "the base rate, or rate: (the counters' sample clock)"

    def check_settings(self, ctx, count):
        per_channel(self.p.pulses_per_rev, count, "pulses_per_rev")
        per_channel(self.p.initial, count, "initial")
        direction = per_channel(self.p.direction, count, "direction")
        if not np.all(np.abs(direction) == 1.0):
            raise ParamError("direction", f"{direction.tolist()} is not ±1 per channel", "1 or -1")
        if self.daq_backend() == "nidaqmx" and not self.p.clock:
            raise ParamError("clock", "NI-DAQmx counters need a sample clock terminal (a PCI-6602 has "
                             "none of its own)", "clock: e.g. /Dev1/ai/SampleClock (over RTSI)")

    def make_set(self, ctx):
        names = self.channel_names()
        lines = per_channel(self.p.pulses_per_rev, len(names), "pulses_per_rev")
        self.initial = per_channel(self.p.initial, len(names), "initial")
        # radians (or degrees) per count: T / (d · N)
        self.per_count = per_channel(self.p.direction, len(names), "direction") * TURN[self.p.units] / (
            DECODING[self.p.decoding] * lines)
        spec = CounterInputs(tuple(names), ctx.fs, tuple(int(x) for x in lines), self.p.decoding, self.p.clock)
        return self.device.counter_input(spec)

    def produce(self, k0, n):
        counts = self.channel_set.read(self.ticks(k0, n))
        self.last_counts = counts[-1] if len(counts) else getattr(self, "last_counts", None)
        return {"out": self.initial + counts * self.per_count}      # θ = initial + n·T/(d·N)

    def status(self):
        last = getattr(self, "last_counts", None)
        return {**super().status(), "counts": None if last is None else [int(c) if np.isfinite(c) else None for c in last]}
