import numpy as np

from pipeline.block import Out, Param, ParamError

from .daq.backend import AnalogInputs
from .daq.channel_block import (BACKEND, DEVICE, LAB, LAB_PARAMS, DaqBlock, channel_param, per_channel,
                                ranges_of)


class AnalogIn(DaqBlock):
    """Analogue inputs of a DAQ card (EMG sensors, pressure, force, absolute angles), in units.

    y_c(k) = scale_c · v_c(k) + offset_c        per channel c
    v_c(k) is channel c's voltage at tick k of the block's rate, from the card's ADC: sampled
    hardware-timed on the device's clock (one sample per tick, never skipped or repeated), on
    the card's smallest range that holds `input_range`, quantised to its resolution (PCI-6229
    and the simulated device: ±0.2, ±1, ±5 or ±10 V, 16 bits). A two-point calibration
    (`calibration: [[v1, x1], [v2, x2]]`, volts → units, one pair of points or one per channel)
    gives scale_c = (x2 − x1)/(v2 − v1) and offset_c = x1 − scale_c·v1 instead.
    backend simulated: the device runs its lab graph (`lab`), whose outputs ai0 … are the
    volts the sensors give; backend nidaqmx: an NI card (extra 'daq').
    """

    type = "analog_in"
    domain = "io"
    kind = "ai"
    acquisition = True          # a sensor: a replay plays the recorded samples instead
    params = (
        BACKEND, DEVICE, channel_param("ai", "[ai0, ai1]"),
        Param("input_range", "data", default=[-10.0, 10.0], unit="V",
              doc="[min, max] the ADC must hold, or one [min, max] per channel"),
        Param("scale", "vector", default=1.0, doc="units per volt, per channel (or one for all)"),
        Param("offset", "vector", default=0.0, doc="units at 0 V, per channel (or one for all)"),
        Param("calibration", "data", default=None,
              doc="[[v1, x1], [v2, x2]] (or one such pair per channel): scale and offset from two points"),
        Param("unit", "string", default="V", doc="the unit of the output (for the documentation and status)"),
        LAB, LAB_PARAMS,
    )
    outputs = (Out("out", width="channels", doc="one element per channel, in `unit`"),)
    sample_time = "the base rate, or rate: (the channel set's sample clock)"

    def check_settings(self, ctx, count):
        ranges_of(self.p.input_range, count, "input_range")
        self.coefficients(count)

    def coefficients(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(scale, offset) per channel, from scale/offset or the two-point calibration."""
        if self.p.calibration is None:
            return per_channel(self.p.scale, count, "scale"), per_channel(self.p.offset, count, "offset")
        points = self.p.calibration
        pairs = [points] if _is_pair_of_points(points) else points
        if not isinstance(pairs, list) or len(pairs) not in (1, count) or not all(map(_is_pair_of_points, pairs)):
            raise ParamError("calibration", f"expected [[v1, x1], [v2, x2]] or one such pair per channel, "
                             f"got {points!r}", "e.g. [[0, 0], [10, 600]] (0 V is 0 kPa, 10 V is 600 kPa)")
        scale, offset = [], []
        for (v1, x1), (v2, x2) in pairs:
            if v1 == v2:
                raise ParamError("calibration", f"the two points have the same voltage {v1:g} V",
                                 "two points at different voltages")
            scale.append((x2 - x1) / (v2 - v1))
            offset.append(x1 - scale[-1] * v1)
        return per_channel(scale, count, "calibration"), per_channel(offset, count, "calibration")

    def make_set(self, ctx):
        names = self.channel_names()
        self.scale, self.offset = self.coefficients(len(names))
        spec = AnalogInputs(tuple(names), ctx.fs, tuple(ranges_of(self.p.input_range, len(names), "input_range")))
        return self.device.analog_input(spec)

    def produce(self, k0, n):
        volts = self.channel_set.read(self.ticks(k0, n))
        return {"out": self.scale * volts + self.offset}       # y = scale·v + offset

    def status(self):
        return {**super().status(), "unit": self.p.unit}


def _is_pair_of_points(value) -> bool:
    return (isinstance(value, list) and len(value) == 2
            and all(isinstance(p, list) and len(p) == 2 and all(_is_number(x) for x in p) for p in value))


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)
