"""emg_source's daq backend: the EMG read from a DAQ card's analogue input, as an I/O block.

`EmgSource.implementation` returns `daq_implementation(EmgSource)`, a subclass of
`EmgDaqReader` declaring `implements = EmgSource`: a block of type emg_source with backend: daq
runs it, with emg_source's parameters and documentation.
"""
import functools

import numpy as np

from pipeline.block import Out

from blocks.io.daq.backend import AnalogInputs
from blocks.io.daq.channel_block import DaqBlock, names_of


class EmgDaqReader(DaqBlock):
    """EMG sampling from a DAQ analogue input: y(k) = gain · v(k), v on the ADC range ±full_scale.

    The analogue channel(s) `channel` of `device`, hardware-timed at the block's rate, on the
    card's range that holds ±full_scale (PCI-6229: ±0.2, ±1, ±5, ±10 V, 16 bits); `daq_backend`
    chooses the card: simulated (its lab graph's ai… outputs are the electrode's volts) or nidaqmx.
    """

    kind = "ai"
    channel_param = "channel"
    acquisition = True          # the EMG as acquired: a replay plays the recorded samples instead

    def daq_backend(self) -> str:
        return self.p.daq_backend

    def channel_names(self) -> list[str]:
        return names_of("ai0" if self.p.channel is None else self.p.channel, "channel")

    def ports(self):
        return [], [Out("out", width=len(self.channel_names()), doc="sampled EMG (one element per channel)",
                        unit="V")]

    def make_set(self, ctx):
        names = self.channel_names()
        scale = self.p.full_scale
        return self.device.analog_input(AnalogInputs(tuple(names), ctx.fs, ((-scale, scale),) * len(names)))

    def produce(self, k0, n):
        volts = self.channel_set.read(self.ticks(k0, n))
        return {"out": self.p.gain * np.asarray(volts)}        # y = gain · v


@functools.cache
def daq_implementation(block_type: type) -> type:
    """The class that runs `block_type` (emg_source) with backend: daq, made once. It is no
    module attribute: a library class carrying a type is the registered one of that type
    (tests/engine/test_registry.py), and this one carries emg_source's without being it."""
    return type("EmgSourceDaq", (EmgDaqReader,), {
        "__doc__": f"{block_type.type} with backend: daq (see {block_type.__name__}).",
        "__module__": __name__, "implements": block_type})
