"""A stand-in for the nidaqmx package (1.x) with its API's shape, for testing the NI-DAQmx
backend (blocks/io/daq/ni.py) where neither NI's driver nor a card exists.

Tests put this module in sys.modules["nidaqmx"] (see `installed`). It has what the backend
uses, with the real signatures (test_nidaqmx_backend.py compares them with the installed
nidaqmx): `Task` (`ai_channels.add_ai_voltage_chan`, `ci_channels.add_ci_ang_encoder_chan`,
`ao_channels.add_ao_voltage_chan`, `timing.cfg_samp_clk_timing`, `timing.samp_timing_type`,
`in_stream.avail_samp_per_chan`, `out_stream.regen_mode`, start, stop, read, write, close),
`system.System.local().devices`, `constants` and `errors`.

Every call is appended to `LOG` as (task number, call, arguments), and its arguments are checked
the way the driver would refuse them (DaqError with the driver's code): a physical channel the
device lacks, a range the card has not, two kinds of channel in one task, a read or write of
the wrong shape or on a task that is not running, an output value outside its channel's range,
a second task on a resource a running task holds. What it returns is a pure function of the
sample number, so a test computes the expected values itself: analogue input sample i of
channel aiN is `ai_volts(N, i)`, counter ctrN's is `counts(N, i)`.
"""
from __future__ import annotations

import contextlib
import enum
import sys
import types

import numpy as np

LOG: list = []
DEVICES: dict = {}
TASKS: list = []
_RESERVED: dict = {}        # physical channel -> the running task holding it


# ------------------------------------------------------------------------ constants, errors
class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class EncoderType(enum.Enum):
    X_1 = 10090
    X_2 = 10091
    X_4 = 10092
    TWO_PULSE_COUNTING = 10313


class EncoderZIndexPhase(enum.Enum):
    AHIGH_BHIGH = 10040


class AngleUnits(enum.Enum):
    DEGREES = 10146
    RADIANS = 10273
    FROM_CUSTOM_SCALE = 10065
    TICKS = 10304


class VoltageUnits(enum.Enum):
    VOLTS = 10348
    FROM_CUSTOM_SCALE = 10065


class TerminalConfiguration(enum.Enum):
    DEFAULT = -1
    RSE = 10083
    NRSE = 10078
    DIFF = 10106


class Edge(enum.Enum):
    RISING = 10280
    FALLING = 10171


class RegenerationMode(enum.Enum):
    ALLOW_REGENERATION = 10097
    DONT_ALLOW_REGENERATION = 10158


class SampleTimingType(enum.Enum):
    SAMPLE_CLOCK = 10388
    ON_DEMAND = 10390


constants = types.ModuleType("nidaqmx.constants")
for _enum in (AcquisitionType, EncoderType, EncoderZIndexPhase, AngleUnits, VoltageUnits,
              TerminalConfiguration, Edge, RegenerationMode, SampleTimingType):
    setattr(constants, _enum.__name__, _enum)


class Error(Exception):
    """nidaqmx.errors.Error."""


class DaqError(Error):
    def __init__(self, message, error_code, task_name=""):
        super().__init__(f"{message}\nStatus Code: {error_code}")
        self.error_code = error_code


class DaqNotFoundError(Error):
    """No NI-DAQmx installation (what the real package raises here)."""


errors = types.ModuleType("nidaqmx.errors")
errors.Error, errors.DaqError, errors.DaqNotFoundError = Error, DaqError, DaqNotFoundError


# ------------------------------------------------------------------------------ devices
class _ChannelNames:
    def __init__(self, names):
        self.channel_names = list(names)


class FakeDevice:
    """A device as nidaqmx.system.Device shows it: name, product type, physical channels."""

    #: a PCI-6229's analogue input ranges (±V)
    AI_RANGES = (0.2, 1.0, 5.0, 10.0)

    def __init__(self, name, product_type, ai=0, ao=0, ctr=0):
        self.name, self.product_type = name, product_type
        self.ai_physical_chans = _ChannelNames(f"{name}/ai{i}" for i in range(ai))
        self.ao_physical_chans = _ChannelNames(f"{name}/ao{i}" for i in range(ao))
        self.ci_physical_chans = _ChannelNames(f"{name}/ctr{i}" for i in range(ctr))


class _DeviceCollection:
    @property
    def device_names(self):
        if DEVICES is None:
            raise DaqNotFoundError("Could not find an installation of NI-DAQmx.")
        return list(DEVICES)

    def __getitem__(self, name):
        return DEVICES[name]


class System:
    @staticmethod
    def local():
        return _SYSTEM

    @property
    def devices(self):
        return _DeviceCollection()


_SYSTEM = System()
system = types.ModuleType("nidaqmx.system")
system.System = System


# --------------------------------------------------------------------------------- tasks
def ai_volts(channel: int, i: np.ndarray) -> np.ndarray:
    """What analogue input aiN reads at sample i (a slow ramp, one volt apart per channel)."""
    return channel + 0.001 * i - 0.25


def counts(channel: int, i: np.ndarray) -> np.ndarray:
    """What counter ctrN reads at sample i (counts since start: up, then below zero)."""
    return (7 + channel) * i - 0.02 * i * i


class _Channels:
    def __init__(self, task):
        self._task = task

    def _add(self, kind, physical, **values):
        task = self._task
        device_name, _, short = physical.partition("/")
        device = DEVICES.get(device_name)
        have = getattr(device, {"ai": "ai_physical_chans", "ao": "ao_physical_chans",
                                "ci": "ci_physical_chans"}[kind]).channel_names if device else []
        if physical not in have:
            raise DaqError(f"Physical channel specified does not exist on this device: {physical}", -200170)
        if task.kind not in (None, kind):
            raise DaqError("Channels of different types cannot be in one task", -200559)
        if kind == "ci" and task.channels:
            raise DaqError("Only one counter channel per task on this device", -200147)
        if kind in ("ai", "ao"):
            lo, hi = values["min_val"], values["max_val"]
            if not lo < hi:
                raise DaqError("Maximum Value must be greater than Minimum Value", -200082)
            if kind == "ai" and not any(-r <= lo and hi <= r for r in FakeDevice.AI_RANGES):
                raise DaqError("Minimum/Maximum beyond the device's input ranges", -200077)
            if kind == "ao" and (lo < -10.0 or hi > 10.0):
                raise DaqError("Minimum/Maximum beyond the device's output range", -200077)
        task.kind = kind
        task.channels.append((physical, short, values))
        LOG.append((task.number, f"add_{kind}", {"physical_channel": physical, **values}))


class AIChannelCollection(_Channels):
    def add_ai_voltage_chan(self, physical_channel, name_to_assign_to_channel="",
                            terminal_config=TerminalConfiguration.DEFAULT, min_val=-5.0, max_val=5.0,
                            units=VoltageUnits.VOLTS, custom_scale_name=""):
        self._add("ai", physical_channel, min_val=min_val, max_val=max_val, terminal_config=terminal_config,
                  units=units)


class CIChannelCollection(_Channels):
    def add_ci_ang_encoder_chan(self, counter, name_to_assign_to_channel="", decoding_type=EncoderType.X_4,
                                zidx_enable=False, zidx_val=0, zidx_phase=EncoderZIndexPhase.AHIGH_BHIGH,
                                units=AngleUnits.DEGREES, pulses_per_rev=24, initial_angle=0.0,
                                custom_scale_name=""):
        if not isinstance(decoding_type, EncoderType) or not isinstance(units, AngleUnits):
            raise DaqError("decoding_type and units must be nidaqmx.constants members", -200077)
        if not isinstance(pulses_per_rev, int) or pulses_per_rev < 1:
            raise DaqError(f"pulses_per_rev must be a positive integer, got {pulses_per_rev!r}", -200077)
        self._add("ci", counter, decoding_type=decoding_type, zidx_enable=zidx_enable, units=units,
                  pulses_per_rev=pulses_per_rev, initial_angle=initial_angle)


class AOChannelCollection(_Channels):
    def add_ao_voltage_chan(self, physical_channel, name_to_assign_to_channel="", min_val=-10.0,
                            max_val=10.0, units=VoltageUnits.VOLTS, custom_scale_name=""):
        self._add("ao", physical_channel, min_val=min_val, max_val=max_val, units=units)


class Timing:
    def __init__(self, task):
        self._task = task
        self.samp_timing_type = SampleTimingType.ON_DEMAND

    def cfg_samp_clk_timing(self, rate, source="", active_edge=Edge.RISING, sample_mode=AcquisitionType.FINITE,
                            samps_per_chan=1000):
        if not isinstance(rate, float) or not rate > 0:
            raise DaqError(f"rate must be a positive float, got {rate!r}", -200077)
        if not isinstance(sample_mode, AcquisitionType) or not isinstance(active_edge, Edge):
            raise DaqError("sample_mode and active_edge must be nidaqmx.constants members", -200077)
        if not isinstance(samps_per_chan, int) or samps_per_chan < 2:
            raise DaqError(f"samps_per_chan must be an integer ≥ 2, got {samps_per_chan!r}", -200077)
        if self._task.kind == "ci" and not source:
            raise DaqError("A counter measurement with a sample clock needs its source terminal", -200303)
        self.samp_timing_type = SampleTimingType.SAMPLE_CLOCK
        self._task.clock = {"rate": rate, "source": source, "sample_mode": sample_mode,
                            "samps_per_chan": samps_per_chan}
        LOG.append((self._task.number, "cfg_samp_clk_timing", dict(self._task.clock, active_edge=active_edge)))


class _InStream:
    def __init__(self, task):
        self._task = task

    @property
    def avail_samp_per_chan(self):
        return 10 ** 9 if self._task.running else 0   # a card that always has the samples


class _OutStream:
    def __init__(self, task):
        self._task = task
        self.regen_mode = RegenerationMode.ALLOW_REGENERATION


class _Unset:
    """The real package's 'argument not given' sentinels."""


NUM_SAMPLES_UNSET, AUTO_START_UNSET = _Unset(), _Unset()


class Task:
    """nidaqmx.Task: channels, timing, start/stop, read/write, close (see the module)."""

    def __init__(self, new_task_name="", *, grpc_options=None):
        if DEVICES is None:
            raise DaqNotFoundError("Could not find an installation of NI-DAQmx.")
        self.number = len(TASKS)
        TASKS.append(self)
        self.name, self.kind, self.channels, self.clock = new_task_name, None, [], None
        self.running = self.closed = False
        self.position = 0                    # samples read so far, per channel
        self.written = []                    # arrays written (channels × n), in order
        self.ai_channels, self.ci_channels = AIChannelCollection(self), CIChannelCollection(self)
        self.ao_channels = AOChannelCollection(self)
        self.timing, self.in_stream, self.out_stream = Timing(self), _InStream(self), _OutStream(self)
        LOG.append((self.number, "Task", {"new_task_name": new_task_name}))

    def _alive(self):
        if self.closed:
            raise DaqError("The task has been closed", -200088)

    def start(self):
        self._alive()
        if self.running:
            raise DaqError("The task is running already", -200479)
        for physical, _, _ in self.channels:
            if physical in _RESERVED and _RESERVED[physical] is not self:
                raise DaqError(f"The specified resource is reserved: {physical}", -50103)
        if self.kind == "ao" and self.clock and self.out_stream.regen_mode is RegenerationMode.DONT_ALLOW_REGENERATION \
                and not self.written:
            raise DaqError("Regeneration is off and no data was written before the start", -200462)
        for physical, _, _ in self.channels:
            _RESERVED[physical] = self
        self.running = True
        LOG.append((self.number, "start", {}))

    def stop(self):
        self._alive()
        self.running = False
        self._release()
        LOG.append((self.number, "stop", {}))

    def close(self):
        if not self.closed:
            self.running, self.closed = False, True
            self._release()
            LOG.append((self.number, "close", {}))

    def _release(self):
        for physical, _, _ in self.channels:
            if _RESERVED.get(physical) is self:
                del _RESERVED[physical]

    def read(self, number_of_samples_per_channel=NUM_SAMPLES_UNSET, timeout=10.0):
        self._alive()
        n = number_of_samples_per_channel
        if self.kind not in ("ai", "ci") or not self.running or self.clock is None:
            raise DaqError("Read on a task that is not a running sample-clocked input task", -200473)
        if not isinstance(n, int) or isinstance(n, bool) or n < 1 or not timeout > 0:
            raise DaqError(f"number_of_samples_per_channel must be an integer ≥ 1, got {n!r}", -200096)
        i = self.position + np.arange(n)
        self.position += n
        rows = []
        for _, short, _ in self.channels:
            number = int(short.lstrip("aictr"))
            rows.append((ai_volts if self.kind == "ai" else counts)(number, i).tolist())
        LOG.append((self.number, "read", {"number_of_samples_per_channel": n, "timeout": timeout}))
        return rows[0] if len(rows) == 1 else rows       # the real package's shape

    def write(self, data, auto_start=AUTO_START_UNSET, timeout=10.0):
        self._alive()
        if self.kind != "ao":
            raise DaqError("Write on a task that is not an output task", -200473)
        on_demand = self.timing.samp_timing_type is SampleTimingType.ON_DEMAND
        array = np.asarray(data, dtype=np.float64)
        count = len(self.channels)
        if count == 1:
            if array.ndim not in ((0,) if on_demand else (1,)):
                raise DaqError(f"one channel takes {'a number' if on_demand else 'a 1-D array'}, got "
                               f"shape {array.shape}", -200524)
            array = array.reshape(1, -1)
        elif array.ndim != (1 if on_demand else 2) or array.shape[0] != count:
            raise DaqError(f"{count} channels take {'one value each' if on_demand else 'channels × samples'},"
                           f" got shape {array.shape}", -200524)
        array = array.reshape(count, -1)
        for (physical, _, values), row in zip(self.channels, array):
            if row.min() < values["min_val"] or row.max() > values["max_val"]:
                raise DaqError(f"Requested value is not supported for {physical}", -200561)
        if not on_demand and self.running and auto_start is True:
            raise DaqError("auto_start on a running buffered task", -200479)
        self.written.append(array.copy())
        LOG.append((self.number, "write", {"data": array.copy(), "auto_start": auto_start, "timeout": timeout,
                                           "on_demand": on_demand, "running": self.running}))
        if auto_start is True and on_demand:
            self.running = True


# ------------------------------------------------------------------------- installing it
def reset(devices=None) -> None:
    """Empty the log and the tasks; `devices` are FakeDevices (None: no driver installed)."""
    global DEVICES
    LOG.clear()
    TASKS.clear()
    _RESERVED.clear()
    DEVICES = None if devices is None else {d.name: d for d in devices}


def the_lab() -> list:
    """The paper's lab: a PCI-6229 (Dev1) and a PCI-6602 (Dev2)."""
    return [FakeDevice("Dev1", "PCI-6229", ai=32, ao=4, ctr=2), FakeDevice("Dev2", "PCI-6602", ctr=8)]


@contextlib.contextmanager
def installed(devices=None, driver=True):
    """This module as `nidaqmx` (and its submodules) for the duration, with these devices
    (default: the_lab()); driver=False: as if NI-DAQmx were not installed."""
    reset((the_lab() if devices is None else devices) if driver else None)
    me = sys.modules[__name__]
    names = {"nidaqmx": me, "nidaqmx.constants": constants, "nidaqmx.errors": errors,
             "nidaqmx.system": system}
    saved = {name: sys.modules.get(name) for name in names}
    sys.modules.update(names)
    try:
        yield me
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
