"""The NI-DAQmx backend: the lab's cards through the `nidaqmx` package (nidaqmx 1.x, the
optional extra `daq`). The paper's lab: a PCI-6229 for analogue I/O, a PCI-6602 for encoders.

What each channel set is on the driver (timing as `backend` states it):

- analogue inputs: one `nidaqmx.Task`, `ai_channels.add_ai_voltage_chan("Dev1/ai0", min_val=…,
  max_val=…)` per channel (the driver picks the card's smallest range holding [min, max]),
  `timing.cfg_samp_clk_timing(rate, sample_mode=AcquisitionType.CONTINUOUS,
  samps_per_chan=BUFFER_SECONDS · rate)`, started at once; `read(n)` is
  `task.read(number_of_samples_per_channel=n, timeout=…)`, which waits until the n samples exist.
- counters: one task per counter (a PCI-6602 buffers one counter per task),
  `ci_channels.add_ci_ang_encoder_chan("Dev2/ctr0", decoding_type=EncoderType.X_4,
  zidx_enable=False, units=AngleUnits.TICKS, pulses_per_rev=…, initial_angle=0.0)`: the count
  since the task started; sample clock from the `clock` terminal (the 6602 has none of its own).
- analogue outputs: one task, `ao_channels.add_ao_voltage_chan("Dev1/ao0", min_val, max_val)`,
  continuous sample-clock timing, `out_stream.regen_mode = DONT_ALLOW_REGENERATION` (the card
  outputs each sample once: a missing one is an underflow error, never a replayed old value),
  D samples of the initial value written before `start()` (the latency), then each frame's
  samples with `task.write(channels × n, auto_start=False)`.
- the safe value: `task.stop()` (queued samples dropped; the DAC keeps its last value), the
  timing switched to on-demand, `task.write(safe, auto_start=True)`: the outputs take it at
  once. Should that fail, a new on-demand task on the same channels writes it.

Not tested here: this machine has no NI-DAQmx driver and no card. The tests run this module
against a fake with the nidaqmx API's shape (tests/blocks/io/fake_nidaqmx.py), which checks the
calls made and their arguments, not what the driver does with them. Untested, then: that the
driver accepts these settings on a PCI-6229 and a PCI-6602 (ranges, TICKS units of an angular
encoder channel, a counter sample clock taken over RTSI); real timing (when each task starts,
hence the offset between the tasks' first samples and the session's start; that a read returns
when its last sample exists); buffer behaviour (input overflow when the graph falls behind by
BUFFER_SECONDS, output underflow when a frame is longer than D or a write comes late: the
driver's errors -200279 and -200290, which end the run as a failure naming the block); and the
on-demand safe write after a stopped buffered task.
"""
from __future__ import annotations

import numpy as np

from pipeline.errors import UserError, did_you_mean, one_of

from .backend import DECODING, AnalogInputs, AnalogOutputs, CounterInputs, Device, InputSet, OutputSet

#: how many seconds of samples each task's buffer holds (how far the graph may fall behind)
BUFFER_SECONDS = 10.0
#: what a read or write may wait beyond the time its samples take
TIMEOUT_MARGIN_S = 1.0
CHANNEL_LISTS = {"ai": "ai_physical_chans", "ci": "ci_physical_chans", "ao": "ao_physical_chans"}


def driver():
    """The nidaqmx module. Imported here, not at the top: it is the optional extra `daq`, and
    only a run on NI hardware needs it (tests put a fake in sys.modules)."""
    try:
        import nidaqmx
    except ImportError:
        raise UserError("the nidaqmx backend needs the nidaqmx package",
                        hint="pip install 'rehabflow[daq]' (and NI-DAQmx, NI's driver), or use "
                             "backend: simulated") from None
    return nidaqmx


class NiDevice(Device):
    """An NI-DAQmx device by its name in NI MAX (Dev1, …)."""

    backend = "nidaqmx"

    def __init__(self, name: str, config: dict):
        super().__init__(name, config)
        self.nidaqmx = driver()
        self.device = self._find(name)

    def _find(self, name: str):
        errors = self.nidaqmx.errors
        try:
            devices = self.nidaqmx.system.System.local().devices
            names = list(devices.device_names)
        except errors.DaqNotFoundError:
            raise UserError("NI-DAQmx (NI's driver) is not installed on this machine",
                            hint="install NI-DAQmx, or use backend: simulated") from None
        except errors.Error as exc:
            raise UserError(f"NI-DAQmx cannot list its devices: {exc}") from None
        if name not in names:
            shown = [f"{n} ({devices[n].product_type})" for n in names]
            raise UserError(f"no NI-DAQmx device '{name}' on this machine", allowed=one_of(shown) if shown
                            else "(NI MAX lists no device)", hint=did_you_mean(name, names))
        return devices[name]

    def physical_channels(self, kind: str) -> list[str]:
        names = getattr(self.device, CHANNEL_LISTS[kind]).channel_names
        return [n.split("/", 1)[1] for n in names]

    def analog_input(self, spec: AnalogInputs) -> InputSet:
        self.check_channels("ai", spec.channels)

        def configure(task):
            for channel, (lo, hi) in zip(spec.channels, spec.ranges):
                task.ai_channels.add_ai_voltage_chan(f"{self.name}/{channel}", min_val=float(lo),
                                                     max_val=float(hi))
            self._continuous(task, spec.rate)
            task.start()
        return NiInputs([self._task(configure)], spec.rate, len(spec.channels))

    def counter_input(self, spec: CounterInputs) -> InputSet:
        self.check_channels("ci", spec.channels)
        if not spec.clock:
            raise UserError(f"NI-DAQmx counters of '{self.name}' need a sample clock terminal",
                            allowed="clock: e.g. /Dev1/ai/SampleClock (the PCI-6229's, over RTSI)",
                            hint="a PCI-6602 has no sample clock of its own")
        constants = self.nidaqmx.constants
        decoding = {1: constants.EncoderType.X_1, 2: constants.EncoderType.X_2,
                    4: constants.EncoderType.X_4}[DECODING[spec.decoding]]
        tasks = []
        try:
            for channel, lines in zip(spec.channels, spec.pulses_per_rev):
                def configure(task, channel=channel, lines=lines):
                    task.ci_channels.add_ci_ang_encoder_chan(
                        f"{self.name}/{channel}", decoding_type=decoding, zidx_enable=False,
                        units=constants.AngleUnits.TICKS, pulses_per_rev=int(lines), initial_angle=0.0)
                    self._continuous(task, spec.rate, source=spec.clock)
                    task.start()
                tasks.append(self._task(configure))
        except BaseException:
            for task in tasks:
                task.close()
            raise
        return NiInputs(tasks, spec.rate, 1)

    def analog_output(self, spec: AnalogOutputs) -> OutputSet:
        self.check_channels("ao", spec.channels)

        def configure(task):
            self._voltage_outputs(task, spec)
            self._continuous(task, spec.rate, samples=max(2 * spec.latency, _buffer(spec.rate)))
            task.out_stream.regen_mode = self.nidaqmx.constants.RegenerationMode.DONT_ALLOW_REGENERATION
            queued = np.tile(np.asarray(spec.initial, dtype=np.float64), (spec.latency, 1))   # the D samples
            task.write(as_written(queued), auto_start=False, timeout=_timeout(spec.latency, spec.rate))
            task.start()
        outputs = NiOutputs(self, self._task(configure), spec)
        self.output_sets.append(outputs)
        return outputs

    def _voltage_outputs(self, task, spec: AnalogOutputs) -> None:
        for channel, (lo, hi) in zip(spec.channels, spec.ranges):
            task.ao_channels.add_ao_voltage_chan(f"{self.name}/{channel}", min_val=float(lo), max_val=float(hi))

    def _task(self, configure):
        """A new task set up by configure(task); closed again if that fails."""
        task = self.nidaqmx.Task()
        try:
            configure(task)
        except BaseException:
            task.close()
            raise
        return task

    def close(self) -> None:
        self.output_sets.clear()

    def _continuous(self, task, rate: float, source: str = "", samples: int | None = None) -> None:
        task.timing.cfg_samp_clk_timing(float(rate), source=source,
                                        sample_mode=self.nidaqmx.constants.AcquisitionType.CONTINUOUS,
                                        samps_per_chan=samples or _buffer(rate))


def _buffer(rate: float) -> int:
    return int(round(BUFFER_SECONDS * rate))


def as_written(volts: np.ndarray):
    """Samples × channels as task.write takes them: 1-D for one channel, channels × samples."""
    return volts[:, 0].copy() if volts.shape[1] == 1 else np.ascontiguousarray(volts.T)


def _timeout(n: int, rate: float) -> float:
    return n / rate + TIMEOUT_MARGIN_S


class NiInputs(InputSet):
    """Tasks read side by side: one task of several analogue channels, or a task per counter."""

    def __init__(self, tasks, rate: float, per_task: int):
        self.tasks, self.rate, self.per_task = tasks, rate, per_task
        self.waited = 0          # reads whose samples were not all there yet when asked

    def read(self, n: int) -> np.ndarray:
        if n == 0:
            return np.zeros((0, len(self.tasks) * self.per_task))
        columns = []
        for task in self.tasks:
            if task.in_stream.avail_samp_per_chan < n:
                self.waited += 1
            data = task.read(number_of_samples_per_channel=n, timeout=_timeout(n, self.rate))
            columns.append(np.asarray(data, dtype=np.float64).reshape(self.per_task, n).T)
        return np.hstack(columns)

    def status(self) -> dict:
        return {"waited": self.waited}

    def close(self) -> None:
        for task in self.tasks:
            try:
                task.close()
            except Exception:    # the driver may be gone already; closing is best effort
                pass
        self.tasks = []


class NiOutputs(OutputSet):
    """A buffered analogue-output task (see the module for the safe write)."""

    def __init__(self, device: NiDevice, task, spec: AnalogOutputs):
        self.device, self.task, self.spec = device, task, spec
        self.last = list(spec.initial)
        self.safe_written = False
        self.safe_error = ""

    def write(self, volts: np.ndarray) -> None:
        volts = np.asarray(volts, dtype=np.float64).reshape(-1, len(self.spec.channels))
        if not len(volts):
            return
        self.task.write(as_written(volts), auto_start=False, timeout=_timeout(len(volts), self.spec.rate))
        self.last = volts[-1].tolist()

    def write_safe(self) -> None:
        if self.spec.safe is None or self.task is None:
            return
        safe = [float(v) for v in self.spec.safe]
        value = safe[0] if len(safe) == 1 else safe
        constants = self.device.nidaqmx.constants
        try:
            self.task.stop()
            self.task.timing.samp_timing_type = constants.SampleTimingType.ON_DEMAND
            self.task.write(value, auto_start=True, timeout=TIMEOUT_MARGIN_S)
        except Exception as first:          # it must not raise: try a fresh on-demand task
            try:
                self._write_on_new_task(value)
            except Exception as second:
                self.safe_error = f"{type(first).__name__}: {first}; then {type(second).__name__}: {second}"
                return
        self.safe_written, self.last = True, safe

    def _write_on_new_task(self, value) -> None:
        self.task.close()
        self.task = self.device._task(lambda task: self.device._voltage_outputs(task, self.spec))
        self.task.write(value, auto_start=True, timeout=TIMEOUT_MARGIN_S)

    def last_volts(self) -> list[float]:
        return list(self.last)

    def status(self) -> dict:
        out = {"safe_written": self.safe_written}
        if self.safe_error:
            out["safe_error"] = self.safe_error
        return out

    def close(self) -> None:
        if self in self.device.output_sets:
            self.device.output_sets.remove(self)
        if self.task is not None:
            try:
                self.task.close()
            except Exception:    # the driver may be gone already; closing is best effort
                pass
            self.task = None
