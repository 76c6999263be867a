"""What the DAQ blocks have in common: the device they name on a backend, their channel set,
and the parameters that say so (backend, device, channels; a simulated device's lab).

A DAQ block (analog_in, counter_in, analog_out, emg_source with backend: daq) checks at load
time what it can without hardware (its channels' names, and on the simulated backend that its
lab graph has them), checks a real device exists before a live run (`live_check`), opens the
process's instance of its device and makes its channel set in `open()`, moves the samples of
its ticks frame by frame, and lets the device go in `close()`.
"""
from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from pipeline.block import IOBlock, Param, ParamError
from pipeline.errors import UserError, did_you_mean, one_of

from .backend import KINDS
from .devices import BACKENDS, open_device, release
from .lab import lab_ports
from .ni import NiDevice

BACKEND = Param("backend", "choice", default="simulated", choices=tuple(BACKENDS),
                doc="simulated: a device running a lab graph; nidaqmx: an NI card (extra 'daq')")
DEVICE = Param("device", "string", default="Dev1",
               doc="the device: its NI MAX name (Dev1, …), or any name for a simulated one")
LAB = Param("lab", "string", default="",
            doc="simulated backend: the lab graph the device runs (its ports are the channels); "
                "nidaqmx ignores it")
LAB_PARAMS = Param("lab_params", "data", default={},
                   doc="simulated backend: parameters of the lab graph (a mapping)")


def channel_param(kind: str, example: str) -> Param:
    return Param("channels", "data", doc=f"{KINDS[kind]} channels by physical name, e.g. {example}")


def names_of(value, param: str) -> list[str]:
    """Channel names from a parameter: one name, or a list of distinct names."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items or not all(isinstance(x, str) and x for x in items):
        raise ParamError(param, f"expected a channel name or a list of them, got {value!r}", "e.g. [ai0, ai1]")
    twice = sorted({x for x in items if items.count(x) > 1})
    if twice:
        raise ParamError(param, f"channel {', '.join(twice)} is listed twice", "each channel once")
    return list(items)


def per_channel(value, count: int, param: str) -> np.ndarray:
    """A vector parameter with one entry, or one per channel, as `count` entries."""
    value = np.asarray(value, dtype=np.float64).ravel()
    if value.size not in (1, count):
        raise ParamError(param, f"{value.size} values for {count} channels", f"1 value or {count}")
    return np.broadcast_to(value, (count,)).copy()


def ranges_of(value, count: int, param: str) -> list[tuple[float, float]]:
    """[min, max] for every channel, or one [min, max] per channel, in volts."""
    rows = value if isinstance(value, list) and value and isinstance(value[0], list) else [value]
    try:
        pairs = [(float(lo), float(hi)) for lo, hi in rows]
    except (TypeError, ValueError):
        raise ParamError(param, f"expected [min, max] or one [min, max] per channel, got {value!r}",
                         "e.g. [-10, 10] or [[0, 10], [-5, 5]]") from None
    if len(pairs) not in (1, count):
        raise ParamError(param, f"{len(pairs)} ranges for {count} channels", f"1 range or {count}")
    for lo, hi in pairs:
        if not lo < hi:
            raise ParamError(param, f"range [{lo:g}, {hi:g}] V is empty", "min < max")
    return pairs * count if len(pairs) == 1 else pairs


class DaqBlock(IOBlock):
    """The life of a DAQ block on its device (see the module); a subclass says which kind of
    channel it uses (`kind`), makes its set (`make_set`) and moves its samples."""

    kind: ClassVar[str] = ""          # "ai", "ci" or "ao"
    #: the parameter that lists the channels (for errors)
    channel_param: ClassVar[str] = "channels"

    # -- the parameters as the subclass names them (emg_source's daq backend has its own names) --
    def daq_backend(self) -> str:
        return self.p.backend

    def channel_names(self) -> list[str]:
        return names_of(self.p.channels, "channels")

    def lab_file(self) -> str:
        return str(Path(self.path(self.p.lab)).resolve()) if self.p.lab else ""

    def device_config(self) -> dict:
        """What every block naming the device must agree on (a simulated device's lab)."""
        if self.daq_backend() != "simulated":
            return {}
        return {"lab": self.lab_file(), "lab_params": dict(self.p.lab_params)}

    # -- the life cycle --
    def check(self, ctx):
        names = self.channel_names()
        if not isinstance(self.p.lab_params, dict):
            raise ParamError("lab_params", f"expected a mapping of lab graph parameters, got "
                             f"{self.p.lab_params!r}", "e.g. {trial_length: 10.0}")
        if self.daq_backend() == "simulated":
            self._check_lab(names)
        self.check_settings(ctx, len(names))

    def check_settings(self, ctx, count: int) -> None:
        """The subclass's own rules (its per-channel parameters)."""

    def _check_lab(self, names) -> None:
        if not self.p.lab:
            raise ParamError("lab", f"simulated device '{self.p.device}' needs a lab graph",
                             "lab: a lab graph file whose ports are the device's channels")
        have = lab_ports(self.lab_file()).channels(self.kind)
        missing = [name for name in names if name not in have]
        if missing:
            hint = did_you_mean(missing[0], have)
            raise ParamError(self.channel_param, f"simulated device '{self.p.device}' has no "
                             f"{KINDS[self.kind]} channel '{missing[0]}': its lab graph {self.p.lab} "
                             f"declares {one_of(have)}" + (f" ({hint})" if hint else ""), one_of(have))

    def live_check(self, ctx):
        if self.daq_backend() != "nidaqmx":
            return
        try:
            NiDevice(self.p.device, {}).check_channels(self.kind, self.channel_names())
        except UserError as exc:
            first = exc.diagnostics[0]
            raise ParamError("device", first.message, first.allowed) from None

    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        self.next_k0 = 0
        self.samples = 0
        self.channel_set = None
        self.device = open_device(self.daq_backend(), self.p.device, self.device_config(), self,
                                  lab_model=ctx.run.lab_model)
        try:
            self.channel_set = self.make_set(ctx)
        except BaseException:
            release(self.device, self)
            self.device = None
            raise
        self.state = "running"

    def make_set(self, ctx):
        raise NotImplementedError

    def ticks(self, k0: int, n: int) -> int:
        """How many of the block's ticks fall in base samples k0 … k0+n−1 (frames follow each
        other: the channel set's samples are consecutive)."""
        if k0 != self.next_k0:
            raise RuntimeError(f"frame at sample {k0}, expected {self.next_k0}: DAQ frames follow each other")
        self.next_k0 = k0 + n
        rows = -(-(k0 + n) // self.ratio) - -(-k0 // self.ratio)
        self.samples += rows
        return rows

    def close(self):
        channel_set, device = getattr(self, "channel_set", None), getattr(self, "device", None)
        if channel_set is not None:
            self.set_facts()             # kept for status() after the run
            channel_set.close()
            self.channel_set = None
        if device is not None:
            release(device, self)
            self.device = None
        self.state = "closed"

    def status(self):
        out = {"state": getattr(self, "state", "closed"), "backend": self.daq_backend(),
               "device": self.p.device, "channels": self.channel_names(),
               "samples": getattr(self, "samples", 0)}
        return {**out, **self.set_facts()}

    def set_facts(self) -> dict:
        """What the channel set reports (the last report is kept once it is closed)."""
        channel_set = getattr(self, "channel_set", None)
        if channel_set is not None:
            self.facts = self.describe_set(channel_set)
        return getattr(self, "facts", {})

    def describe_set(self, channel_set) -> dict:
        return channel_set.status()
