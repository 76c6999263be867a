"""The one interface every DAQ backend implements: a device, and the channel sets made on it.

A DAQ block opens its device (`devices.open_device`: one instance per process and name), makes
one channel set on it and then, frame after frame, reads or writes that set's samples:

    device = open_device("simulated", "Dev1", config, block)
    inputs = device.analog_input(AnalogInputs(("ai0", "ai1"), rate=1000.0, ranges=((-10, 10),) * 2))
    volts = inputs.read(n)                   # n × channels: the set's next n samples
    outputs = device.analog_output(AnalogOutputs(("ao0",), 1000.0, ((0, 10),), latency=20,
                                                 initial=(0.0,), safe=(0.0,)))
    outputs.write(rows)                      # n × channels volts, the set's next n samples
    outputs.write_safe()                     # the safe value, now (stop, error, exit)
    inputs.close(); outputs.close(); release(device, block)

Every mistake is a UserError that names what exists: a device that is not there names the
devices there are, a channel the device does not have names its channels of that kind.

**Timing: every channel set is hardware-timed at its block's rate.** Why: the sample clock is
the only time blocks see, so a block must get exactly one sample per tick of its rate, taken
when the tick is due, whatever the frame length and however late the software runs. A channel
set therefore runs continuously on the device's sample clock from the moment it is made
(open()), buffers what it acquires, and `read(n)` returns its next n samples (waiting until the
hardware has them); none is skipped or repeated. On-demand (software-timed) reads are not
offered: they would give every tick of a frame the reading of the moment the frame ran, so the
results would depend on the frame length.

- Analogue inputs: the device's AI sample clock at the block's rate.
- Counters (incremental encoders): the count is latched on each edge of a sample clock and
  buffered. A PCI-6602 has no sample clock of its own: the NI backend takes it from a terminal
  (`clock`, e.g. the PCI-6229's `/Dev1/ai/SampleClock` over RTSI, which also samples the encoders
  at the same instants as the analogue inputs). The simulated device has one clock for all.
- Analogue outputs: hardware-timed too, with a declared **latency of D samples**: the set starts
  with D samples of its initial value queued, so the sample a block writes for its tick j leaves
  the card at tick j + D, a fixed delay however the frames fall. A frame must not be longer than
  D: the values of the next frame would be due before the frame that computes them has run (an
  underflow on a card; an error in the simulated device). A value written on a real DAQ takes
  effect a frame later at the earliest anyway (the kernel runs after its inputs are read); D
  makes that delay declared and constant instead of depending on when each write happens.

A frame's reads come before its writes (sources, then the kernel, then sinks), which is what
makes a loop through the hardware causal with D ≥ frame.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from pipeline.errors import UserError, did_you_mean, one_of

#: the kinds of channel, by their NI-DAQmx physical names (ai0 …, ctr0 …, ao0 …)
KINDS = {"ai": "analogue input", "ci": "counter", "ao": "analogue output"}
#: quadrature decoding: counts per encoder line (pulse) of each mode
DECODING = {"x1": 1, "x2": 2, "x4": 4}


@dataclass(frozen=True)
class AnalogInputs:
    """An analogue-input channel set: its channels, rate and per-channel ADC input range."""

    channels: tuple[str, ...]
    rate: float                                 # Hz: the set's sample clock
    ranges: tuple[tuple[float, float], ...]     # V: (min, max) expected, per channel


@dataclass(frozen=True)
class CounterInputs:
    """Incremental encoders on counters: reads are counts (cumulative since the set started)."""

    channels: tuple[str, ...]
    rate: float
    pulses_per_rev: tuple[int, ...]             # encoder lines per revolution, per channel
    decoding: str                               # x1, x2 or x4 (counts per line: DECODING)
    clock: str = ""                             # the sample clock's terminal ("" = the device's)


@dataclass(frozen=True)
class AnalogOutputs:
    """An analogue-output channel set: its output range, latency, initial and safe values."""

    channels: tuple[str, ...]
    rate: float
    ranges: tuple[tuple[float, float], ...]     # V: (min, max) per channel
    latency: int                                # D: samples queued ahead of the first write
    initial: tuple[float, ...]                  # V: what the D queued samples hold
    safe: tuple[float, ...] | None = None       # V: written by write_safe (None: not declared)


class InputSet(ABC):
    """A running input channel set (analogue or counter)."""

    @abstractmethod
    def read(self, n: int) -> np.ndarray:
        """The set's next n samples, n × channels float64: volts (analogue), counts (counter)."""

    def status(self) -> dict:
        """Backend facts for the block's status (e.g. reads that had to wait)."""
        return {}

    @abstractmethod
    def close(self) -> None:
        """Stop the set and give its channels back (must not raise)."""


class OutputSet(ABC):
    """A running analogue-output channel set."""

    @abstractmethod
    def write(self, volts: np.ndarray) -> None:
        """Queue the set's next n samples (n × channels volts, inside the declared ranges)."""

    @abstractmethod
    def write_safe(self) -> None:
        """Stop the stream and put the declared safe value on the outputs now (must not raise
        for a missing device or a set already closed: it runs however a run ends)."""

    def last_volts(self) -> list[float]:
        """What the outputs hold now as far as this side knows (for status)."""
        return []

    def status(self) -> dict:
        return {}

    @abstractmethod
    def close(self) -> None:
        """Stop the set and give its channels back (must not raise)."""


class Device(ABC):
    """One DAQ device of one backend, open in this process (see devices.open_device)."""

    backend: ClassVar[str] = ""

    def __init__(self, name: str, config: dict):
        self.name = name
        self.config = config
        #: the output sets made on it and not closed yet (safe at exit: devices.py)
        self.output_sets: list[OutputSet] = []

    @abstractmethod
    def physical_channels(self, kind: str) -> list[str]:
        """The device's channels of a kind ("ai", "ci", "ao"), by short name (ai0, ctr0, ao0)."""

    @abstractmethod
    def analog_input(self, spec: AnalogInputs) -> InputSet: ...

    @abstractmethod
    def counter_input(self, spec: CounterInputs) -> InputSet: ...

    @abstractmethod
    def analog_output(self, spec: AnalogOutputs) -> OutputSet: ...

    @abstractmethod
    def close(self) -> None:
        """Close whatever the device still holds (called when its last block lets go)."""

    def check_channels(self, kind: str, wanted, block: str | None = None) -> None:
        """A UserError if the device lacks any of `wanted`, naming the channels it has."""
        have = self.physical_channels(kind)
        for channel in wanted:
            if channel not in have:
                raise UserError(f"device '{self.name}' ({self.backend}) has no {KINDS[kind]} channel "
                                f"'{channel}'", block=block, allowed=one_of(have, limit=40),
                                hint=did_you_mean(channel, have))
