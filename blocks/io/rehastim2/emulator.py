"""A Rehastim2 on a pseudo-terminal: device.py's state machine behind a real serial port, with
injectable faults and a log of everything it did.

    with Rehastim2Emulator(record="emulator.jsonl") as device:
        link = Rehastim2Link.open(device.port)      # or any pyserial client at 460800 8E1
        ...
        device.electrode_error()                     # StimulationError −2, back to start mode
        device.pulses()                              # every pulse it would have delivered

The port is the slave end of `os.openpty()`; both ends are in raw mode (a pty applies no baud
rate or parity, so a client's 460800 8E1 is accepted and ignored). One thread reads the master
end, runs the device and writes its frames.

A pty cannot keep even parity: it drops PARENB from every setting, and this machine's Linux
then refuses (EINVAL) a setting that changes nothing else, so a second pyserial open at 460800
8E1 fails where the first passed (the speed changed then). The emulator therefore sets the
port's speed back to 38400 baud whenever it finds it changed (each pass of its thread, at least
every 50 ms, and on every call of its API), so that each client's 460800 is a change again; a
client that reopens the port at once calls `ready_for_a_client()` first. The emulator keeps the slave end open itself, so the
device goes on between clients as a powered device on a USB adapter does; what it sends while no
client reads is dropped once the pty's buffer is full, and pyserial flushes the rest on open.

Faults: `electrode_error`, `emergency_switch`, `module_error` (a StimulationError, back to start
mode); `drop_answers` (no answer), `set_answer_delay` (late answers, −8 for a command that comes
before them); `go_silent` (a dead serial side: nothing read or sent, while stimulation and the
watchdog go on); `send_garbage`; `drop_byte` and `corrupt_checksum` (in the next frames sent);
`garble_output` (every byte sent changed, as a port at the wrong baud rate reads it); `restart`
(spontaneous: stop, disconnected, Init again); `unplug` (the master closed: a client's next
read raises pyserial's SerialException).

Logs, through the Python API (`pulses`, `received`, `sent`, `events`, `update_times`,
`keepalive_gaps`, `stop_times`) and, with `record=PATH`, in a file (device_log.py): PATH.jsonl,
one JSON object a line, written as it happens and flushed at least every 50 ms, so a killed
emulator loses at most that; or PATH.mcap, the same records as a recording, a topic per kind. Times `t` are seconds on the emulator's monotonic clock since it started (`now()`).

    {"kind": "start", "format": "rehabflow.rehastim2-emulator", "version": 1,
     "wall_clock": "<ISO 8601>", "port": "/dev/pts/N", "options": {...}}
    {"kind": "pulse", "t": 1.2345, "channel": 1, "width_us": 200, "current_ma": 20, "mode": 0,
     "repeat": 0, "source": "list"}
    {"kind": "received" | "sent", "t": ..., "bytes": "f0 81 ...", "number": 3,
     "packet": "StartChannelListMode(...)" | null, "problem": "bad checksum: ..." | null}
    {"kind": "event", "t": ..., "what": "connected"}

Not through pipeline.recording: its writer records the sampled signals of a graph (a model,
frames at a rate) from the runtime's layer, which the block library may not import; this log is
irregular events from a process that runs no graph. `device_log.load_log` reads either file back.
"""
from __future__ import annotations

import errno
import fcntl
import math
import os
import select
import termios
import threading
import time
import tty
from contextlib import ExitStack
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path

from pipeline.heap import frozen_heap

from .codec import (ELECTRODE_ERROR, EMERGENCY_SWITCH, MODULE_ERROR, StartChannelListMode,
                    StopChannelListMode)
from .device import DeviceOptions, Outgoing, PacketRecord, Pulse, Rehastim2Device
from .device_log import open_log

LOG_FORMAT = "rehabflow.rehastim2-emulator"
LOG_VERSION = 1
FLUSH_EVERY = 0.05          # s: the longest the thread sleeps, and the log's flush period


class Rehastim2Emulator:
    """A Rehastim2 on a pty (see the module docstring). Starts at once; `close()` or the `with`
    block ends it. Every method may be called from any thread."""

    def __init__(self, options: DeviceOptions | None = None, record: str | Path | None = None,
                 silent: bool = False, on_event=None):
        """options: the device's behaviour (device.DeviceOptions); record: a JSON-lines log to
        write; silent: start with a dead serial side (a device that never answers); on_event:
        called with (t, what) for each state change and fault, on the emulator's thread."""
        self.options = options or DeviceOptions()
        self._on_event = on_event
        self._log_file = None
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._faults = _OutputFaults()
        self._master, self._slave = os.openpty()
        for fd in (self._master, self._slave):
            tty.setraw(fd)                       # no echo, no line editing, 8 bits through
        flags = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._t0 = time.monotonic()
        self._closing = False
        self.unplugged = False
        self.device = Rehastim2Device(self.options, listener=self._on_record)
        self.device.silent = silent
        if record is not None:
            self._log_file = open_log(record, {"kind": "start", "format": LOG_FORMAT, "version": LOG_VERSION,
                                               "wall_clock": datetime.now(timezone.utc).isoformat(),
                                               "port": self.port, "options": asdict(self.options)})
        self._last_flush = 0.0
        # a device never pauses: a garbage collection over its host process's objects (a test
        # process holds millions: a second) would stop its thread past the client's watchdog
        self._heap = ExitStack()
        self._heap.enter_context(frozen_heap(collect=False))
        self._thread = threading.Thread(target=self._run, name="rehastim2-emulator", daemon=True)
        self._thread.start()

    # --- life ---
    def now(self) -> float:
        """The emulator's clock: seconds since it started (monotonic)."""
        return time.monotonic() - self._t0

    def close(self) -> None:
        """Stop the thread, close the pty and the log."""
        with self._lock:
            if self._closing:
                return
            self._closing = True
        self._wake()
        self._thread.join(timeout=5)
        with self._lock:
            self._advance()
            self._close_pty()
            os.close(self._wake_r)
            os.close(self._wake_w)
            if self._log_file is not None:
                self._log_file.close()
                self._log_file = None
        self._heap.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _run(self) -> None:
        while True:
            with self._lock:
                if self._closing or self.unplugged:
                    return
                self._advance()
                wait = min(self.device.next_deadline(self.now()) - self.now(), FLUSH_EVERY)
                master = self._master
            try:
                readable, _, _ = select.select([master, self._wake_r], [], [], max(0.0, wait))
            except (OSError, ValueError):          # the master was closed meanwhile (unplug)
                continue
            if self._wake_r in readable:
                os.read(self._wake_r, 4096)
            if master in readable:
                self._read_master()

    def _read_master(self) -> None:
        with self._lock:
            if self.unplugged or self._closing:
                return
            try:
                data = os.read(self._master, 4096)
            except OSError as exc:         # EIO: no client has the slave open
                if exc.errno not in (errno.EIO, errno.EAGAIN):
                    raise
                return
            self.device.receive(data, self.now())
            self._changed.notify_all()

    def ready_for_a_client(self) -> None:
        """Make the next pyserial open at 460800 8E1 pass (see the module docstring)."""
        with self._lock:
            self._reset_speed()

    def _reset_speed(self) -> None:
        if self._slave is None:
            return
        attrs = termios.tcgetattr(self._slave)
        if attrs[4] != termios.B38400 or attrs[5] != termios.B38400:
            attrs[4] = attrs[5] = termios.B38400
            termios.tcsetattr(self._slave, termios.TCSANOW, attrs)

    def _advance(self) -> None:
        """Run the device up to now and send what is due (the lock held)."""
        self._reset_speed()
        now = self.now()
        for outgoing in self.device.advance(now):
            self._send(outgoing)
        if self._log_file is not None and now - self._last_flush >= FLUSH_EVERY:
            self._log_file.flush()
            self._last_flush = now
        self._changed.notify_all()

    def _send(self, outgoing: Outgoing) -> None:
        wire, problem = self._faults.apply(outgoing.wire)
        if self.unplugged:
            return
        try:
            written = os.write(self._master, wire)
        except BlockingIOError:                    # nobody reads and the pty is full
            written = 0
        if written < len(wire):
            problem = (problem + "; " if problem else "") + f"{len(wire) - written} bytes not sent: nobody reads"
        self.device.sent_frame(self.now(), outgoing, wire, problem)

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def _close_pty(self) -> None:
        for name in ("_master", "_slave"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)

    # --- logs ---
    def _on_record(self, kind: str, record) -> None:
        if self._log_file is not None:
            self._log_file.write(_log_line(kind, record))
        if kind == "event" and self._on_event is not None:
            self._on_event(*record)

    def _read(self, what):
        with self._lock:
            self._advance()
            return what()

    def pulses(self) -> list[Pulse]:
        """Every pulse delivered so far (the device advanced to now first)."""
        return self._read(lambda: list(self.device.pulses))

    def received(self) -> list[PacketRecord]:
        return self._read(lambda: list(self.device.received))

    def sent(self) -> list[PacketRecord]:
        return self._read(lambda: list(self.device.sent))

    def events(self) -> list[tuple[float, str]]:
        return self._read(lambda: list(self.device.events))

    def update_times(self) -> list[float]:
        """When each StartChannelListMode arrived (for the update jitter on the wire)."""
        return self._read(lambda: self.device.times_of(StartChannelListMode))

    def stop_times(self) -> list[float]:
        """When each StopChannelListMode arrived."""
        return self._read(lambda: self.device.times_of(StopChannelListMode))

    def keepalive_gaps(self) -> list[float]:
        """The gaps between valid packets while connected (the first from the InitAck)."""
        return self._read(lambda: list(self.device.keepalive_gaps))

    def watchdog_timeouts(self) -> list[float]:
        return self._read(lambda: list(self.device.watchdog_timeouts))

    @property
    def connected(self) -> bool:
        return self._read(lambda: self.device.connected)

    @property
    def mode(self) -> int:
        """0 start mode, 1 initialized, 2 started."""
        return self._read(lambda: self.device.mode)

    def wait_until(self, condition, timeout: float = 5.0) -> bool:
        """Wait until condition(device) is true (checked whenever the device changes); False on
        timeout."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                self._advance()
                if condition(self.device):
                    return True
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._changed.wait(min(remaining, FLUSH_EVERY))

    # --- faults ---
    def _fault(self, what: str, act) -> None:
        with self._lock:
            self._advance()
            t = self.now()
            self.device.note(t, f"fault: {what}")
            act(t)
            self._advance()
        self._wake()

    def electrode_error(self) -> None:
        """StimulationError −2 (electrode error): the device stops, back to start mode."""
        self._fault("electrode error", lambda t: self.device.stimulation_error(t, ELECTRODE_ERROR))

    def emergency_switch(self) -> None:
        """StimulationError −1 (emergency switch pressed or not connected)."""
        self._fault("emergency switch", lambda t: self.device.stimulation_error(t, EMERGENCY_SWITCH))

    def module_error(self) -> None:
        """StimulationError −3 (stimulation module error)."""
        self._fault("module error", lambda t: self.device.stimulation_error(t, MODULE_ERROR))

    def restart(self) -> None:
        """A spontaneous restart: stimulation stops; disconnected; Init again at once."""
        self._fault("restart", self.device.restart)

    def drop_answers(self, count: float = math.inf) -> None:
        """Send no answer to the next `count` commands (all, by default; 0 answers again). The
        commands are still carried out."""
        self._fault(f"drop answers ({count})", lambda t: setattr(self.device, "drop_answers", count))

    def set_answer_delay(self, seconds: float) -> None:
        """Answer each command `seconds` after it (a command before the previous answer: −8)."""
        def act(t):
            self.device.options = replace(self.device.options, answer_delay=seconds)
        self._fault(f"answer delay {seconds} s", act)

    def go_silent(self, silent: bool = True) -> None:
        """A dead serial side: nothing read, nothing sent (False: alive again)."""
        self._fault("silent" if silent else "not silent", lambda t: setattr(self.device, "silent", silent))

    def send_garbage(self, data: bytes) -> None:
        """Write these bytes to the port now, outside any frame."""
        def act(t):
            os.write(self._master, data)
            self.device.sent_frame(t, Outgoing(t, data, None, None, False), data, "garbage (fault)")
        self._fault(f"garbage {data.hex(' ')}", act)

    def drop_byte(self, index: int | None = None, frames: int = 1) -> None:
        """Leave one byte out of each of the next `frames` frames sent (index: which one; default
        the middle)."""
        self._fault(f"drop a byte in {frames} frames", lambda t: self._faults.add("drop", frames, index))

    def corrupt_checksum(self, frames: int = 1) -> None:
        """Send the next `frames` frames with a wrong checksum."""
        self._fault(f"corrupt the checksum of {frames} frames", lambda t: self._faults.add("crc", frames))

    def garble_output(self, on: bool = True) -> None:
        """Change every byte sent, as a port at the wrong baud rate would read it."""
        self._fault("garble output" if on else "output clear", lambda t: setattr(self._faults, "garble", on))

    def unplug(self) -> None:
        """Close the master end: the port is gone (a client's read raises SerialException)."""
        def act(t):
            self.unplugged = True
            self._close_pty()
        self._fault("unplug", act)


class _OutputFaults:
    """Faults waiting for the next frames the device sends, and the garbling of all of them."""

    def __init__(self):
        self.garble = False
        self._pending: list[list] = []      # [kind, frames still to change, byte index]

    def add(self, kind: str, frames: int, index: int | None = None) -> None:
        self._pending.append([kind, frames, index])

    def apply(self, wire: bytes) -> tuple[bytes, str | None]:
        """The bytes to send for a frame, and what was done to them."""
        done = []
        for fault in self._pending:
            kind, _, index = fault
            fault[1] -= 1
            if kind == "crc":          # the checksum byte stays behind its 81, whatever it becomes
                wire = wire[:2] + bytes([wire[2] ^ 0x01]) + wire[3:]
                done.append("checksum corrupted (fault)")
            else:
                at = len(wire) // 2 if index is None else index
                wire = wire[:at] + wire[at + 1:]
                done.append(f"byte {at} dropped (fault)")
        self._pending = [f for f in self._pending if f[1] > 0]
        if self.garble:
            wire = bytes(b ^ 0xA5 for b in wire)
            done.append("garbled (fault)")
        return wire, "; ".join(done) or None


def _log_line(kind: str, record) -> dict:
    if kind == "pulse":
        return {"kind": kind, **asdict(record)}
    if kind == "event":
        return {"kind": kind, "t": record[0], "what": record[1]}
    return {"kind": kind, "t": record.t, "bytes": record.wire.hex(" "), "number": record.number,
            "packet": None if record.packet is None else repr(record.packet), "problem": record.problem}
