import numpy as np

from pipeline.block import In, Param, ParamError

from .daq.backend import AnalogOutputs
from .daq.channel_block import BACKEND, DEVICE, LAB, LAB_PARAMS, DaqBlock, channel_param, per_channel, ranges_of


class AnalogOut(DaqBlock):
    """Analogue outputs of a DAQ card (the proportional valves), with a declared safe value.

    v_c(k) = clip(scale_c · u_c(k) + offset_c, min_c, max_c)        per channel c, volts
    Each tick's value is queued on the card's sample clock and leaves it `latency` D ticks later
    (the output runs D samples ahead: a frame must not be longer than D). A value outside
    `output_range` is clipped to it and counted; a NaN input writes the safe value (or, with
    none declared, the initial one) and is counted as invalid. Before the first frame the outputs
    hold the safe value (0 V, clipped to the range, if none is declared).
    safe: the voltage per channel that puts the actuator in its safe state (a valve's vent),
    written however the run ends — its last sample, a stop, an error, Ctrl-C — and at exit. A
    live run refuses an analog_out without one. A `--shadow` run (every actuator disarmed) writes
    only the safe value; what it would have written is its input, in the recording.
    backend simulated: the lab graph's inputs ao0 … receive the volts; nidaqmx: an NI card.
    """

    type = "analog_out"
    domain = "io"
    kind = "ao"
    actuator = True
    params = (
        BACKEND, DEVICE, channel_param("ao", "[ao0, ao1]"),
        Param("output_range", "data", default=[-10.0, 10.0], unit="V",
              doc="[min, max] of the outputs, or one [min, max] per channel: values beyond are clipped"),
        Param("scale", "vector", default=1.0, doc="volts per unit of the input, per channel (or one for all)"),
        Param("offset", "vector", default=0.0, unit="V", doc="volts at an input of 0, per channel"),
        Param("safe", "data", default=None, unit="V",
              doc="the safe voltage per channel (or one for all), e.g. the valves' vent; required live"),
        Param("latency", "int", range="[1, inf)",
              doc="D: samples (of the block's rate) between a tick's write and its output"),
        Param("unit", "string", default="V", doc="the unit of the input (for the documentation)"),
        LAB, LAB_PARAMS,
    )
    inputs = (In("in", width="channels", doc="one element per channel, in `unit`"),)

    def check_settings(self, ctx, count):
        ranges = ranges_of(self.p.output_range, count, "output_range")
        per_channel(self.p.scale, count, "scale")
        per_channel(self.p.offset, count, "offset")
        safe = self.safe_volts(count)
        if safe is not None:
            for value, (lo, hi) in zip(safe, ranges):
                if not lo <= value <= hi:
                    raise ParamError("safe", f"the safe value {value:g} V is outside the output range "
                                     f"[{lo:g}, {hi:g}] V", f"a voltage in [{lo:g}, {hi:g}]")

    def safe_volts(self, count: int) -> np.ndarray | None:
        if self.p.safe is None:
            return None
        try:
            return per_channel(self.p.safe, count, "safe")
        except (TypeError, ValueError):
            raise ParamError("safe", f"expected volts (one value, or one per channel), got {self.p.safe!r}",
                             "e.g. safe: 0.0") from None

    def longest_frame(self, rate: float) -> int:
        return self.p.latency           # the next frame's values are due D ticks after this one's

    def live_check(self, ctx):
        if self.p.safe is None:
            raise ParamError("safe", "analog_out drives an actuator, and no safe value is declared",
                             "safe: the voltage per channel that makes it safe, e.g. safe: 0.0 (vent)")
        super().live_check(ctx)

    def make_set(self, ctx):
        names = self.channel_names()
        count = len(names)
        self.scale, self.offset = per_channel(self.p.scale, count, "scale"), per_channel(self.p.offset, count, "offset")
        ranges = ranges_of(self.p.output_range, count, "output_range")
        self.lo, self.hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
        safe = self.safe_volts(count)
        self.initial = safe if safe is not None else np.clip(0.0, self.lo, self.hi)
        self.clipped = self.invalid = 0
        spec = AnalogOutputs(tuple(names), ctx.fs, tuple(ranges), self.p.latency, tuple(self.initial),
                             None if safe is None else tuple(safe))
        return self.device.analog_output(spec)

    def consume(self, k0, n, frames):
        rows = self.ticks(k0, n)
        u = frames["in"][:rows]
        volts = self.scale * u + self.offset                     # v = scale·u + offset
        bad = np.isnan(volts)
        self.invalid += int(bad.any(axis=1).sum())
        volts = np.where(bad, self.initial, volts)
        clipped = (volts < self.lo) | (volts > self.hi)
        self.clipped += int(clipped.any(axis=1).sum())
        if self.ctx.run.shadow:                                   # disarmed: the actuator stays safe
            volts = np.broadcast_to(self.initial, volts.shape)
        self.channel_set.write(np.clip(volts, self.lo, self.hi))

    def safe(self):
        channel_set = getattr(self, "channel_set", None)
        if channel_set is not None:
            channel_set.write_safe()
            self.state = "safe"

    def describe_set(self, channel_set):
        return {**channel_set.status(), "volts": channel_set.last_volts()}

    def status(self):
        out = {**super().status(), "clipped": getattr(self, "clipped", 0), "invalid": getattr(self, "invalid", 0)}
        if getattr(self, "ctx", None) is not None and self.ctx.run.shadow:
            out["shadow"] = "holding the safe value"
        return out
