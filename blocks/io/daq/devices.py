"""The DAQ devices open in this process: one instance per device name, shared by every block
that names it, closed when the last of them lets go.

Blocks that name one device share one instance, so a simulated device's lab model sees every
output and serves every input of the graph's blocks in this process. Blocks of one device in
several node processes would each get an instance of their own: the simulated device refuses
that (see `simulated`), a real card arbitrates its own resources. However the process ends,
every output set still open is put in its safe state first (atexit), so an interpreter that
exits without the run's own clean-up still vents the valves.
"""
from __future__ import annotations

import atexit
from dataclasses import dataclass, field

from pipeline.errors import UserError, one_of

from .backend import Device
from .ni import NiDevice
from .simulated import SimulatedDevice

BACKENDS = {"simulated": SimulatedDevice, "nidaqmx": NiDevice}


@dataclass
class _Open:
    device: Device
    users: list = field(default_factory=list)     # the blocks holding it (instances)


_OPEN: dict[str, _Open] = {}


def open_device(backend: str, name: str, config: dict, user, lab_model=None) -> Device:
    """The process's device `name` on `backend`, opened on first use; `user` (the block)
    holds it until release(). Every block naming a device must name the same backend and give
    the same settings (`config`: a simulated device's lab graph and its parameters); lab_model
    runs a simulated device's lab (the run's ctx.run.lab_model)."""
    if backend not in BACKENDS:
        raise UserError(f"unknown DAQ backend '{backend}'", block=user.name, allowed=one_of(BACKENDS))
    entry = _OPEN.get(name)
    if entry is None:
        entry = _Open(BACKENDS[backend](name, config, lab_model) if backend == "simulated"
                      else BACKENDS[backend](name, config))
        _OPEN[name] = entry
    else:
        first = entry.users[0].name if entry.users else "another block"
        if entry.device.backend != backend:
            raise UserError(f"device '{name}' is open on the {entry.device.backend} backend (block "
                            f"'{first}'), but block '{user.name}' names it on {backend}", block=user.name,
                            hint="every block naming a device uses the same backend")
        if entry.device.config != config:
            raise UserError(f"device '{name}' is open with other settings (block '{first}': "
                            f"{_shown(entry.device.config)}) than block '{user.name}' gives "
                            f"({_shown(config)})", block=user.name,
                            hint="give every block of a simulated device the same lab and lab_params")
    if user not in entry.users:
        entry.users.append(user)
    return entry.device


def release(device: Device, user) -> None:
    """`user` lets go of the device; the last one closes it. Never raises."""
    entry = _OPEN.get(device.name)
    if entry is None or entry.device is not device:
        return
    if user in entry.users:
        entry.users.remove(user)
    if not entry.users:
        del _OPEN[device.name]
        try:
            device.close()
        except Exception:      # closing is best effort: the run is over either way
            pass


def open_devices() -> dict[str, Device]:
    """The devices open now, by name (for tests and status)."""
    return {name: entry.device for name, entry in _OPEN.items()}


def _shown(config: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in sorted(config.items())) or "no settings"


@atexit.register
def _safe_at_exit() -> None:
    for entry in list(_OPEN.values()):
        for outputs in entry.device.output_sets:
            outputs.write_safe()
