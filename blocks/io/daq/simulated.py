"""The simulated backend: a DAQ card whose channels are the ports of a lab graph.

The device behaves like the lab's cards (a PCI-6229's analogue side, a PCI-6602's counters)
and closes the loop with the plant blocks of its lab graph (`lab`), which it runs with the
engine itself on the device's sample clock (the lab's rate L):

- **Analogue outputs.** A set at rate r = L/m writes tick j; the DAC holds it (clipped to
  ±10 V, quantised to 16 bits: LSB = 20 V / 2¹⁶) and it reaches the lab after the set's latency
  of D ticks, at lab samples (j + D)·m … (j + D + 1)·m − 1. Before that the lab sees the set's
  initial value. A read that needs a tick not written yet (a frame longer than D) is refused.
- **Analogue inputs.** Reading a set's next n ticks advances the lab to the last of them and
  returns its outputs at lab samples i·m, as an ADC gives them: on the smallest of the card's
  ranges ±0.2, ±1, ±5, ±10 V that holds the requested input range, clipped and quantised to
  16 bits: v = clip(round(x / LSB), −2¹⁵, 2¹⁵ − 1)·LSB, LSB = 2R / 2¹⁶.
- **Counters.** A lab output ctrN is an encoder's position in lines (pulses); the counter
  counts d edges a line (decoding x1, x2, x4: d = 1, 2, 4), from zero when the set starts:
  count(i) = ⌊d·p(i·m)⌋ − ⌊d·p(0)⌋ (an ideal encoder: no glitches, no 32-bit roll-over).

Deterministic: the same lab graph and parameters (its seeds among them) and any frames ≤ D give
the same bytes. One instance per process and device name serves every block naming it; its
channel sets are made before the first frame. Blocks of one simulated device must run in one
node: used from a second thread (nodes as threads) it refuses, and a lab input that no block in
this process writes (its analog_out in another node's process) is refused at the first read.
"""
from __future__ import annotations

import threading

import numpy as np

from pipeline.errors import UserError, one_of

from .backend import (DECODING, AnalogInputs, AnalogOutputs, CounterInputs, Device, InputSet,
                      OutputSet)
from .lab import lab_ports

#: the card it behaves like: a PCI-6229's analogue input ranges (±V), output range and bits
AI_RANGES = (0.2, 1.0, 5.0, 10.0)
AO_RANGE = 10.0
BITS = 16


def quantise(volts: np.ndarray, full_scale: float) -> np.ndarray:
    """A 16-bit converter of range ±full_scale: round to the LSB, clip to its codes."""
    lsb = 2.0 * full_scale / 2.0 ** BITS
    codes = np.clip(np.round(volts / lsb), -2.0 ** (BITS - 1), 2.0 ** (BITS - 1) - 1)
    return codes * lsb


class SimulatedDevice(Device):
    """A card whose inputs and outputs are a lab graph's ports (see the module)."""

    backend = "simulated"

    def __init__(self, name: str, config: dict, lab_model=None):
        super().__init__(name, config)
        if not config.get("lab"):
            raise UserError(f"simulated device '{name}' has no lab graph", allowed="lab: a lab graph file",
                            hint="give the block lab: graphs/lab/….yaml")
        self.ports = lab_ports(config["lab"])
        self.rate = self.ports.rate
        if lab_model is None:
            raise UserError(f"simulated device '{name}': its lab graph runs only within a run (the "
                            "run gives its blocks ctx.run.lab_model)")
        self.lab = lab_model(config["lab"], dict(config.get("lab_params") or {}), name, self.ports)
        self.thread = threading.get_ident()
        self.writers: dict[str, tuple["SimulatedOutputs", int]] = {}     # ao → (set, column)
        self.readers: list[_SimulatedInputs] = []
        self.kept_from = 0                         # the lab sample of history's first row
        self.history = np.zeros((0, len(self.ports.outputs)))
        self.column = {name: i for i, name in enumerate(self.ports.outputs)}

    # -- the interface --
    def physical_channels(self, kind: str) -> list[str]:
        return self.ports.channels(kind)

    def analog_input(self, spec: AnalogInputs) -> InputSet:
        self._before_start(spec.channels, "ai")
        ranges = [self._ai_range(lo, hi) for lo, hi in spec.ranges]
        return self._reader(SimulatedAnalogInputs(self, spec.channels, self._ratio(spec.rate), ranges))

    def counter_input(self, spec: CounterInputs) -> InputSet:
        self._before_start(spec.channels, "ci")
        decoding = DECODING[spec.decoding]
        return self._reader(SimulatedCounters(self, spec.channels, self._ratio(spec.rate), decoding))

    def analog_output(self, spec: AnalogOutputs) -> OutputSet:
        self._before_start(spec.channels, "ao")
        for lo, hi in spec.ranges:
            if lo < -AO_RANGE or hi > AO_RANGE:
                raise UserError(f"simulated device '{self.name}': output range [{lo:g}, {hi:g}] V is "
                                f"outside its ±{AO_RANGE:g} V", allowed=f"a range within ±{AO_RANGE:g} V")
        outputs = SimulatedOutputs(self, spec, self._ratio(spec.rate))
        for column, channel in enumerate(spec.channels):
            if channel in self.writers:
                raise UserError(f"simulated device '{self.name}': {channel} is written by two channel sets",
                                hint="each analogue output belongs to one analog_out block")
            self.writers[channel] = (outputs, column)
        self.output_sets.append(outputs)
        return outputs

    def close(self) -> None:
        self.readers.clear()
        self.writers.clear()

    # -- the lab on the device's clock --
    def advance_to(self, end: int) -> None:
        """Run the lab up to (not including) lab sample `end`, keeping its outputs."""
        self.check_thread()
        rows = []
        while self.lab.reached < end:
            start = self.lab.reached
            n = min(self.lab.frame, end - start)
            inputs = {channel: self._lab_input(channel, start, n) for channel in self.ports.inputs}
            out = self.lab.step(n, inputs)
            rows.append(np.column_stack([out[name] for name in self.ports.outputs])
                        if out else np.zeros((n, 0)))
        if rows:
            self.history = np.concatenate([self.history] + rows)

    def outputs_at(self, samples: np.ndarray, channels) -> np.ndarray:
        """The lab's outputs `channels` at these lab samples (already advanced to), rows × channels."""
        columns = [self.column[c] for c in channels]
        return self.history[samples - self.kept_from][:, columns]

    def forget_before(self) -> None:
        """Drop the history no reader needs any more."""
        if not self.readers:
            return
        first = min([reader.next_sample() for reader in self.readers] + [self.lab.reached])
        if first > self.kept_from:
            self.history = self.history[first - self.kept_from:]
            self.kept_from = first

    def check_thread(self) -> None:
        if threading.get_ident() != self.thread:
            raise UserError(f"simulated device '{self.name}' is used from two threads: its blocks run "
                            "in more than one node", hint="keep every block of a simulated device in "
                            "one node (nodes over zenoh run in threads or processes of their own)")

    def _lab_input(self, channel: str, start: int, n: int) -> np.ndarray:
        writer = self.writers.get(channel)
        if writer is None:
            raise UserError(f"the lab graph of simulated device '{self.name}' takes {channel}, but no "
                            "analog_out block in this process writes it",
                            allowed="analog_out channels: " + one_of(self.ports.inputs),
                            hint="wire an analog_out to it, and keep every block of a simulated device "
                                 "in one node (one process)")
        outputs, column = writer
        return outputs.lab_values(start, n, column)

    def _reader(self, reader: "_SimulatedInputs") -> InputSet:
        self.readers.append(reader)
        return reader

    def _before_start(self, channels, kind: str) -> None:
        self.check_thread()
        if self.lab.reached:
            raise UserError(f"simulated device '{self.name}' is already running (lab sample "
                            f"{self.lab.reached}): its channel sets are made before the first frame",
                            hint="a block of an earlier run in this process did not close it")
        self.check_channels(kind, channels)

    def _ratio(self, rate: float) -> int:
        m = self.rate / rate
        if rate <= 0 or abs(m - round(m)) > 1e-9 * m:
            raise UserError(f"simulated device '{self.name}' runs at {self.rate:g} Hz (its lab graph's "
                            f"rate); a channel set at {rate:g} Hz does not divide it",
                            allowed=f"a block rate that divides {self.rate:g} Hz")
        return int(round(m))

    def _ai_range(self, lo: float, hi: float) -> float:
        for full_scale in AI_RANGES:
            if -full_scale <= lo and hi <= full_scale:
                return full_scale
        raise UserError(f"simulated device '{self.name}': input range [{lo:g}, {hi:g}] V exceeds its "
                        f"largest range ±{AI_RANGES[-1]:g} V",
                        allowed="a range within ±" + ", ±".join(f"{r:g}" for r in AI_RANGES) + " V")


class _SimulatedInputs(InputSet):
    """An input set: the lab's outputs at its ticks i·m."""

    def __init__(self, device: SimulatedDevice, channels, ratio: int):
        self.device, self.channels, self.ratio = device, tuple(channels), ratio
        self.position = 0                          # ticks read so far

    def next_sample(self) -> int:
        return self.position * self.ratio

    def raw(self, n: int) -> np.ndarray:
        samples = (self.position + np.arange(n)) * self.ratio
        if n:
            self.device.advance_to(int(samples[-1]) + 1)
        values = self.device.outputs_at(samples, self.channels)
        self.position += n
        self.device.forget_before()
        return values

    def close(self) -> None:
        if self in self.device.readers:
            self.device.readers.remove(self)


class SimulatedAnalogInputs(_SimulatedInputs):
    """Analogue inputs: the lab's volts through a 16-bit ADC on the chosen range."""

    def __init__(self, device, channels, ratio, full_scales):
        super().__init__(device, channels, ratio)
        self.full_scales = np.asarray(full_scales)

    def read(self, n: int) -> np.ndarray:
        volts = self.raw(n)
        return np.column_stack([quantise(volts[:, j], fs) for j, fs in enumerate(self.full_scales)]) \
            if n else volts


class SimulatedCounters(_SimulatedInputs):
    """Encoders: counts of d edges per line since the set started."""

    def __init__(self, device, channels, ratio, decoding: int):
        super().__init__(device, channels, ratio)
        self.decoding = decoding
        self.zero = None                           # ⌊d·p(0)⌋ per channel, at the first read

    def read(self, n: int) -> np.ndarray:
        first = self.position == 0
        edges = np.floor(self.decoding * self.raw(n))
        if first and n:
            self.zero = edges[0].copy()
        return edges - self.zero if n else edges


class SimulatedOutputs(OutputSet):
    """Analogue outputs: what the blocks wrote, as the lab sees it after D ticks."""

    def __init__(self, device: SimulatedDevice, spec: AnalogOutputs, ratio: int):
        self.device, self.spec, self.ratio = device, spec, ratio
        self.initial = quantise(np.asarray(spec.initial, dtype=np.float64), AO_RANGE)
        self.safe = None if spec.safe is None else quantise(np.asarray(spec.safe, dtype=np.float64), AO_RANGE)
        self.written = np.zeros((0, len(spec.channels)))
        self.safe_from = None                      # the lab sample from which the safe value holds

    def write(self, volts: np.ndarray) -> None:
        self.device.check_thread()
        held = quantise(np.clip(np.asarray(volts, dtype=np.float64), -AO_RANGE, AO_RANGE), AO_RANGE)
        self.written = np.concatenate([self.written, held.reshape(-1, len(self.spec.channels))])

    def write_safe(self) -> None:
        if self.safe is not None and self.safe_from is None:
            self.safe_from = self.device.lab.reached

    def last_volts(self) -> list[float]:
        if self.safe_from is not None:
            return self.safe.tolist()
        return (self.written[-1] if len(self.written) else self.initial).tolist()

    def status(self) -> dict:
        return {"safe_written": self.safe_from is not None}

    def lab_values(self, start: int, n: int, column: int) -> np.ndarray:
        """Channel `column` as the lab sees it at lab samples start … start+n−1."""
        samples = start + np.arange(n)
        ticks = samples // self.ratio - self.spec.latency
        values = np.full(n, self.initial[column])
        written = ticks >= 0
        missing = ticks >= len(self.written)
        if missing.any():
            tick = int(ticks[missing][0])
            latency = self.spec.latency
            raise UserError(f"simulated device '{self.device.name}': the lab needs "
                            f"{self.spec.channels[column]} at tick {tick} before it is written: a frame "
                            f"is longer than the output latency D = {latency} samples "
                            f"({latency / self.spec.rate * 1000:g} ms at {self.spec.rate:g} Hz)",
                            allowed=f"frames of at most {latency} samples at {self.spec.rate:g} Hz",
                            hint="run with a shorter --frame, or raise the analog_out block's latency")
        values[written] = self.written[ticks[written], column]
        if self.safe_from is not None:
            values[samples >= self.safe_from] = self.safe[column]
        return values

    def close(self) -> None:
        for channel in self.spec.channels:
            if self.device.writers.get(channel, (None,))[0] is self:
                del self.device.writers[channel]
        if self in self.device.output_sets:
            self.device.output_sets.remove(self)
