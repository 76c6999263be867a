"""The PC's end of a Rehastim2 serial link (pyserial): open the port, handshake, send a command and
wait for its answer, read what the device sends unasked, close.

    link = Rehastim2Link.open("/dev/ttyUSB0")      # 460800 8E1, no flow control, exclusive
    mode = link.connect()                          # waits for the device's Init, answers InitAck
    ack = link.request(InitChannelListMode(active_channels=(1, 2), main_code=98))
    ack = link.request(StartChannelListMode(entries=...))
    link.keep_alive()                              # a Watchdog (no answer)
    for number, packet in link.unsolicited(): ...  # StimulationError, Init (the device dropped us)
    link.close()

No thread of its own, and in particular none that sends keep-alives: the device stops
stimulating by itself when no valid packet reaches it for 1.2 s, and that is a safety net only
if the keep-alives stop when the control loop stops. The caller sends them (`keep_alive`, or any
command) from its control loop, only while the loop meets its deadlines, so that a hung loop
lets the device's watchdog end stimulation. Nothing is sent before the handshake.

User mistakes are `UserError`s, raised before anything is sent: a port that does not exist, is
busy (another process holds it: the port is opened exclusively), is no serial port or refuses
the settings (a UART without even parity); a device
that never sends Init; bytes that are not ScienceMode2 frames (wrong serial settings, or not a
Rehastim2); a channel the device lacks (`check_channels`). Faults of a running link are
`LinkError`s: no answer within the response time, the port gone (`PortLost`, e.g. unplugged),
the device starting over (`DeviceDisconnected`), an answer of the wrong kind.
"""
from __future__ import annotations

import errno
import termios
import time

import serial

from pipeline.errors import UserError

from .codec import (ACK_OF, CHANNELS, GetStimulationMode, Init, InitAck, INCOMPATIBLE_VERSION,
                    Numbered, OK, PROTOCOL_VERSION, PacketCounter, StimulationError,
                    UnknownCommand, Watchdog, encode, parse, CodecError)
from .framing import BadFrame, FrameDecoder, Garbage, RawPacket

BAUD_RATE = 460_800
SERIAL_SETTINGS = {"baudrate": BAUD_RATE, "bytesize": serial.EIGHTBITS, "parity": serial.PARITY_EVEN,
                   "stopbits": serial.STOPBITS_ONE, "rtscts": False, "xonxoff": False, "dsrdtr": False}
SETTINGS_TEXT = "460800 baud, 8 data bits, even parity, 1 stop bit (8E1), no flow control"
RESPONSE_TIME = 0.1        # s: DOC's longest time to an answer
CONNECT_TIMEOUT = 2.0      # s: the device sends Init every 0.5 s while disconnected
READ_POLL = 0.01           # s: the serial read timeout, the granularity of every wait here


class LinkError(Exception):
    """A fault of a running link (not a user mistake)."""


class NoAnswer(LinkError):
    """No answer to a command within the response time."""


class PortLost(LinkError):
    """The serial port went away (unplugged, or the device's end closed)."""


class DeviceDisconnected(LinkError):
    """The device sent Init: it has dropped the connection (its watchdog ran out or it
    restarted) and stopped stimulating; a new `connect()` is needed."""


class UnexpectedAnswer(LinkError):
    """The device answered a command with something else (UnknownCommand, say)."""


def check_channels(channels) -> tuple[int, ...]:
    """The channel numbers as an increasing tuple, or a UserError for one the Rehastim2 lacks."""
    out = []
    for channel in channels:
        if isinstance(channel, bool) or not isinstance(channel, int) or channel not in CHANNELS:
            raise UserError(f"channel {channel!r}: the Rehastim2 has no such channel",
                            allowed="1–8 (1–4 on module A, 5–8 on module B)")
        if channel in out:
            raise UserError(f"channel {channel} is named twice", allowed="each channel 1–8 once")
        out.append(channel)
    return tuple(sorted(out))


class Rehastim2Link:
    """An open serial port to a Rehastim2 (see the module docstring). Not thread-safe: one
    control loop owns it."""

    def __init__(self, port: serial.Serial):
        """Use `Rehastim2Link.open(name)`; this wraps a port already open with SERIAL_SETTINGS."""
        self.serial = port
        self.name = port.port
        self.connected = False
        self.counter = PacketCounter()
        self._decoder = FrameDecoder()
        self._unsolicited: list[Numbered] = []
        self.bad_frames = 0          # frames with a bad checksum or length, since opening
        self.garbage_bytes = 0       # bytes outside any frame
        self.stale_answers = 0       # answers to commands no longer waited for

    @classmethod
    def open(cls, name: str) -> "Rehastim2Link":
        """Open the port with the Rehastim2's settings, exclusively."""
        try:
            port = serial.Serial(name, timeout=READ_POLL, write_timeout=1.0, exclusive=True, **SERIAL_SETTINGS)
        except serial.SerialException as exc:
            raise _open_error(name, exc) from None
        except termios.error as exc:           # pyserial lets the port's refusal of a setting through
            raise UserError(f"serial port {name} refuses {SETTINGS_TEXT}: {exc.args[-1]}",
                            hint="the Rehastim2 needs even parity: a UART without parity (a Raspberry "
                                 "Pi's mini UART, say) cannot drive it") from None
        return cls(port)

    def close(self) -> None:
        """Close the port (this stops nothing by itself: send StopChannelListMode first)."""
        self.connected = False
        try:
            self.serial.close()
        except (OSError, serial.SerialException):
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # --- the handshake ---
    def connect(self, timeout: float = CONNECT_TIMEOUT) -> int:
        """Wait for the device's Init, answer InitAck (its packet number echoed), and confirm
        with GetStimulationMode; returns the stimulation mode (0 after a fresh connection)."""
        self.connected = False
        deadline = time.monotonic() + timeout
        frames_seen = 0
        garbage_before, bad_before = self.garbage_bytes, self.bad_frames
        while time.monotonic() < deadline:
            init = self._take_init()
            if init is None:
                frames_seen += sum(isinstance(i, Numbered) for i in self._poll())
                continue
            frames_seen += 1
            if init.packet.version != PROTOCOL_VERSION:
                self._write(encode(InitAck(result=INCOMPATIBLE_VERSION), init.number))
                raise UserError(f"the device on {self.name} speaks ScienceMode2 version "
                                f"{init.packet.version}", allowed=f"version {PROTOCOL_VERSION}")
            self._write(encode(InitAck(result=OK), init.number))
            self.connected = True
            try:
                answer = self.request(GetStimulationMode(), timeout=RESPONSE_TIME)
            except (NoAnswer, DeviceDisconnected):
                self.connected = False            # not taken: wait for its next Init
                continue
            return answer.mode
        junk = (self.garbage_bytes - garbage_before, self.bad_frames - bad_before)
        if not frames_seen and any(junk):
            raise UserError(f"bytes arrive on {self.name}, but no ScienceMode2 frame: {junk[0]} bytes "
                            f"outside frames and {junk[1]} bad frames in {timeout:g} s",
                            hint=f"the Rehastim2 talks at {SETTINGS_TEXT}: is this the stimulator's "
                                 "port, and does its adapter run at those settings?")
        raise UserError(f"no Rehastim2 answers on {self.name}: no Init within {timeout:g} s",
                        hint="is the stimulator switched on and in ScienceMode (it sends Init every "
                             "0.5 s until a PC answers), and is this its port?")

    def _take_init(self) -> Numbered | None:
        for item in self._unsolicited:
            if isinstance(item.packet, Init):
                self._unsolicited = [u for u in self._unsolicited if u is not item and not isinstance(u.packet, Init)]
                return item
        return None

    # --- commands ---
    def send(self, packet) -> int:
        """Send a packet with the next packet number, without waiting; returns the number."""
        if not self.connected:
            raise LinkError(f"not connected to the Rehastim2 on {self.name}: connect() first")
        number = self.counter.take()
        self._write(encode(packet, number))
        return number

    def keep_alive(self) -> int:
        """A Watchdog packet (the device answers none)."""
        return self.send(Watchdog())

    def request(self, packet, timeout: float = RESPONSE_TIME):
        """Send a command and return its answer (an ack: check its `result`; codec.RESULTS names
        the codes)."""
        answer_type = ACK_OF.get(type(packet))
        if answer_type is None:
            raise LinkError(f"{type(packet).__name__} has no answer: use send()")
        return self.wait_answer(self.send(packet), answer_type, timeout)

    def wait_answer(self, number: int, answer_type, timeout: float = RESPONSE_TIME):
        """The answer of type answer_type with this packet number, within timeout."""
        deadline = time.monotonic() + timeout
        while True:
            for item in self._poll():
                if not isinstance(item, Numbered) or item.number != number:
                    if isinstance(item, Numbered):
                        self.stale_answers += 1
                    continue
                if isinstance(item.packet, answer_type):
                    return item.packet
                if isinstance(item.packet, UnknownCommand):
                    raise UnexpectedAnswer(f"the Rehastim2 does not know command {item.packet.command}")
                raise UnexpectedAnswer(f"expected {answer_type.__name__} to packet {number}, got {item.packet}")
            if not self.connected:
                raise DeviceDisconnected(f"the Rehastim2 on {self.name} sent Init while packet {number} "
                                         "was waiting for its answer: it dropped the connection")
            if time.monotonic() >= deadline:
                raise NoAnswer(f"no {answer_type.__name__} to packet {number} within {timeout:g} s")

    def unsolicited(self) -> list[Numbered]:
        """What the device sent unasked since the last call (StimulationError; Init, after which
        `connected` is False), reading what is waiting first."""
        try:
            waiting = self.serial.in_waiting
        except (OSError, serial.SerialException) as exc:
            self.connected = False
            raise PortLost(f"the serial port {self.name} is gone: {exc}") from exc
        if waiting:
            self._poll()
        out, self._unsolicited = self._unsolicited, []
        return out

    # --- bytes ---
    def _write(self, data: bytes) -> None:
        try:
            self.serial.write(data)
        except (OSError, serial.SerialException) as exc:
            self.connected = False
            raise PortLost(f"the serial port {self.name} is gone: {exc}") from exc

    def _poll(self) -> list:
        """Read what has arrived (waiting up to READ_POLL for the first byte) and decode it:
        answers are returned, unsolicited packets kept, bad frames and garbage counted."""
        try:
            data = self.serial.read(max(1, self.serial.in_waiting))
        except (OSError, serial.SerialException) as exc:
            self.connected = False
            raise PortLost(f"the serial port {self.name} is gone: {exc}") from exc
        answers = []
        for item in self._decoder.feed(data):
            if isinstance(item, Garbage):
                self.garbage_bytes += len(item.data)
            elif isinstance(item, BadFrame):
                self.bad_frames += 1
            elif isinstance(item, RawPacket):
                try:
                    numbered = Numbered(item.number, parse(item))
                except CodecError:
                    self.bad_frames += 1
                    continue
                if isinstance(numbered.packet, (Init, StimulationError)):
                    if isinstance(numbered.packet, Init):
                        self.connected = False
                    self._unsolicited.append(numbered)
                else:
                    answers.append(numbered)
        return answers


def _open_error(name: str, exc: serial.SerialException) -> UserError:
    """The UserError for a port that cannot be opened."""
    code = exc.errno
    if code == errno.ENOENT:
        return UserError(f"serial port {name} does not exist",
                         hint="is the Rehastim2 plugged in (its USB adapter appears as a ttyUSB port)? "
                              "Without one: `rehabflow emulate rehastim2` prints an emulator's port")
    if code in (errno.EAGAIN, errno.EBUSY):
        return UserError(f"serial port {name} is busy: another process holds it",
                         hint="close the other program using it (another run, a serial terminal)")
    if code == errno.EACCES:
        return UserError(f"no permission to open serial port {name}",
                         hint="add the user to the group that owns the port (dialout, usually)")
    if "configure port" in str(exc) or code in (errno.ENOTTY, errno.EISDIR):
        return UserError(f"{name} is not a serial port", hint="name the Rehastim2's port (a ttyUSB port)")
    return UserError(f"cannot open serial port {name}: {exc}")

