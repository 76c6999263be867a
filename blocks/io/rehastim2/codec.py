"""ScienceMode2 packets for the Hasomed Rehastim2: every command and answer, their fields and
ranges, and the physical values behind the codes (pure, no I/O).

Follows Hasomed's *ScienceMode2 – Description and Protocol* v1.24 (DOC) wherever the sources
disagree (../shared/reference/rehastim2-sciencemode2.md, "the fact sheet", §4–§8). The frame
around a packet (stuffing, CRC, length) is framing.py's.

- Packet numbers: the PC counts 0–255, wrapping, a new number for each command
  (`PacketCounter`); the device echoes it in the answer. The device numbers the packets it
  sends on its own (Init, StimulationError) with a counter of its own.
- Fields: 16-bit values MSB first; result and error bytes are signed (FF = −1, F8 = −8).

Packets are frozen dataclasses without their packet number (the number belongs to the frame):
`encode(packet, number)` gives the frame's bytes; `framing.FrameDecoder` turns a byte stream
into `RawPacket`s (number, command, data), `BadFrame`s and `Garbage`; `parse(raw)` gives the
typed packet and `decode(frame)` both at once. Constructing a packet checks every field: a value
outside the protocol's range raises a `FieldError` naming the field and its allowed range, so an
out-of-range value can never be encoded, and a device answer with one is reported instead of
being half-read.
"""
from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar, NamedTuple

from .framing import CodecError, FrameDecoder, RawPacket, frame

# field ranges (fact sheet §5)
CHANNELS = range(1, 9)        # 1–4 on module A, 5–8 on module B
MAX_CURRENT_MA = 130
MAX_WIDTH_US = 500
MAX_MAIN_CODE = 2048          # t1 = 1 + 0.5·c ms; c = 0 selects one-shot mode
MAX_INTER_PULSE_CODE = 255    # t2 = 1.5 + 0.5·c ms
MAX_LOW_FREQUENCY_FACTOR = 7
FIRMWARE_MIN_MAIN_CODE = 14          # 8 ms: DOC's firmware minimum for t1 (when c > 0)
FIRMWARE_MIN_INTER_PULSE_CODE = 13   # 8 ms: DOC's firmware minimum for t2
PROTOCOL_VERSION = 1

# stimulation modes (GetStimulationModeAck)
START_MODE, INITIALIZED, STARTED = 0, 1, 2
STIMULATION_MODES = {START_MODE: "start mode", INITIALIZED: "stimulation initialized",
                     STARTED: "stimulation started"}
# pulse modes of a channel entry: pulses per group
SINGLE, DOUBLET, TRIPLET = 0, 1, 2
PULSE_MODES = {SINGLE: "single", DOUBLET: "doublet", TRIPLET: "triplet"}

# result codes of the acks (fact sheet §8)
OK, TRANSFER_ERROR, PARAMETER_ERROR, WRONG_MODE, INCOMPATIBLE_VERSION, BUSY = 0, -1, -2, -3, -5, -8
RESULTS = {0: "ok", -1: "transfer error (checksum or length)", -2: "parameter error",
           -3: "wrong mode for this command", -4: "MOTOmed connection error",
           -5: "incompatible protocol version", -6: "invalid MOTOmed trainer", -7: "MOTOmed busy",
           -8: "busy (the previous command is still being processed)"}
# error codes of StimulationError
EMERGENCY_SWITCH, ELECTRODE_ERROR, MODULE_ERROR = -1, -2, -3
STIMULATION_ERRORS = {EMERGENCY_SWITCH: "emergency switch pressed or not connected",
                      ELECTRODE_ERROR: "electrode error", MODULE_ERROR: "stimulation module error"}


# --- errors ---------------------------------------------------------------------------------

class FieldError(CodecError):
    """A field outside its range (a device answers it with −2, parameter error)."""

    def __init__(self, name: str, value, allowed: str, problem: str = "is out of range"):
        self.field, self.value, self.allowed = name, value, allowed
        super().__init__(f"{name} = {value!r} {problem}: allowed {allowed}")


class DataLengthError(CodecError):
    """A command with the wrong number of data bytes (a device answers it with −2)."""

    def __init__(self, command: int, got: int, expected: str):
        self.command, self.got, self.expected = command, got, expected
        super().__init__(f"command {command} ({_name_of(command)}) has {got} data bytes: expected {expected}")


class UnknownCommandError(CodecError):
    """A command number this codec does not know (a device answers it with UnknownCommand)."""

    def __init__(self, command: int):
        self.command = command
        super().__init__(f"unknown command number {command}")


def _integer(name: str, value, low: int, high: int, unit: str = "") -> int:
    """value as an int if it is an integer within [low, high]; a FieldError otherwise (a float,
    even 5.0, is refused: nothing is rounded on its way to the stimulator)."""
    allowed = f"{low}–{high}{unit}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FieldError(name, value, f"an integer {allowed}", "is not an integer")
    if not low <= value <= high:
        raise FieldError(name, value, allowed)
    return int(value)


def _result(name: str, value) -> int:
    return _integer(name, value, -128, 127, " (a signed byte)")


def _signed(byte: int) -> int:
    return byte - 256 if byte >= 128 else byte


def _channel_set(name: str, channels) -> tuple[int, ...]:
    """Channel numbers 1–8, no repeats, as an increasing tuple."""
    if isinstance(channels, (str, bytes)) or not hasattr(channels, "__iter__"):
        raise FieldError(name, channels, "a collection of channel numbers 1–8", "is not a collection")
    out = sorted(_integer(f"{name} channel", c, CHANNELS.start, CHANNELS.stop - 1) for c in channels)
    if len(set(out)) != len(out):
        raise FieldError(name, tuple(channels), "each channel 1–8 at most once", "repeats a channel")
    return tuple(out)


def channel_mask(channels) -> int:
    """The bit mask of channel numbers: bit k = channel k + 1."""
    return sum(1 << (c - 1) for c in channels)


def channels_of_mask(mask: int) -> tuple[int, ...]:
    """The channel numbers of a bit mask, increasing."""
    return tuple(c for c in CHANNELS if mask >> (c - 1) & 1)


# --- physical values and codes ----------------------------------------------------------------

def main_interval_ms(code: int) -> float:
    """t1 = 1 + 0.5·c ms for a main-interval code c of 1–2048 (c = 0 is one-shot mode: no t1)."""
    _integer("main_code", code, 1, MAX_MAIN_CODE, " (0 is one-shot mode, which has no interval)")
    return 1.0 + 0.5 * code


def inter_pulse_interval_ms(code: int) -> float:
    """t2 = 1.5 + 0.5·c ms for an inter-pulse code c of 0–255."""
    _integer("inter_pulse_code", code, 0, MAX_INTER_PULSE_CODE)
    return 1.5 + 0.5 * code


def frequency_of_main_code(code: int) -> float:
    """The stimulation frequency 1000 / t1 Hz of a main-interval code of 1–2048."""
    return 1000.0 / main_interval_ms(code)


def _code_for(name: str, shown, value_ms: float, offset_ms: float, low: int, high: int, describe) -> int:
    """The code c with offset + 0.5·c = value (ms), if value is one of those steps (shown: the
    value as the caller gave it, for the message)."""
    if isinstance(value_ms, bool) or not isinstance(value_ms, numbers.Real) or value_ms != value_ms:
        raise FieldError(name, shown, "a number", "is not a number")
    exact = (Fraction(value_ms) - Fraction(offset_ms)) * 2
    code = round(exact)
    # a float such as 1000/33 stands for its exact value within rounding error
    if abs(exact - code) > Fraction(1, 10**9) * max(1, abs(code)) or not low <= code <= high:
        below = int(exact // 1)
        lo, hi = max(low, min(high, below)), max(low, min(high, below + 1))
        nearest = describe(lo) if lo == hi else f"{describe(lo)} or {describe(hi)}"
        raise FieldError(name, shown, f"{describe(low)} to {describe(high)}, in 0.5 ms steps of the "
                         f"interval (nearest: {nearest})", "is not representable")
    return code


def main_code_for_interval(t1_ms: float) -> int:
    """The main-interval code of t1 ms: t1 must be 1.5–1025 ms in 0.5 ms steps."""
    return _code_for("main_interval_ms", t1_ms, t1_ms, 1.0, 1, MAX_MAIN_CODE,
                     lambda c: f"{1 + 0.5 * c:g} ms (code {c})")


def inter_pulse_code_for_interval(t2_ms: float) -> int:
    """The inter-pulse code of t2 ms: t2 must be 1.5–129 ms in 0.5 ms steps."""
    return _code_for("inter_pulse_interval_ms", t2_ms, t2_ms, 1.5, 0, MAX_INTER_PULSE_CODE,
                     lambda c: f"{1.5 + 0.5 * c:g} ms (code {c})")


def main_code_for_frequency(hz: float) -> int:
    """The main-interval code of a stimulation frequency. Representable: exactly the frequencies
    1000 / (1 + 0.5·c) Hz for an integer c of 1–2048 (666.7 Hz down to 0.976 Hz), so that
    t1 = 1000/f ms is a whole number of 0.5 ms steps above 1 ms: 20 Hz → 50 ms → 98, 40 Hz → 48,
    50 Hz → 38; 30 Hz (33.3 ms) is not representable. DOC's firmware also wants t1 ≥ 8 ms
    (c ≥ FIRMWARE_MIN_MAIN_CODE, f ≤ 125 Hz); that is the caller's limit to apply."""
    if isinstance(hz, bool) or not isinstance(hz, numbers.Real) or not hz > 0 or hz == float("inf"):
        raise FieldError("frequency_hz", hz, "a frequency > 0 Hz", "is not a frequency")
    return _code_for("frequency_hz", hz, 1000.0 / hz, 1.0, 1, MAX_MAIN_CODE,
                     lambda c: f"{1000 / (1 + 0.5 * c):.6g} Hz (code {c})")


# --- packets ------------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class _OneByte:
    """A packet whose data is one byte, the field named FIELD (signed when SIGNED)."""

    COMMAND: ClassVar[int]
    FIELD: ClassVar[str]
    SIGNED: ClassVar[bool] = False

    def __post_init__(self):
        value = getattr(self, self.FIELD)
        if self.SIGNED:
            _result(self.FIELD, value)
        else:
            _integer(self.FIELD, value, 0, 255)

    def data(self) -> bytes:
        return bytes([getattr(self, self.FIELD) & 0xFF])

    @classmethod
    def from_data(cls, data: bytes):
        _expect(cls, data, 1)
        return cls(**{cls.FIELD: _signed(data[0]) if cls.SIGNED else data[0]})


@dataclass(frozen=True, kw_only=True)
class Init(_OneByte):
    """Device → PC, repeated every 500 ms until answered: [version] (the protocol version, 1)."""

    COMMAND: ClassVar[int] = 1
    FIELD: ClassVar[str] = "version"
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True, kw_only=True)
class _Result(_OneByte):
    """An answer carrying one signed result byte (0 = ok; RESULTS names the codes)."""

    FIELD: ClassVar[str] = "result"
    SIGNED: ClassVar[bool] = True
    result: int = OK

    @property
    def ok(self) -> bool:
        return self.result == OK


@dataclass(frozen=True, kw_only=True)
class InitAck(_Result):
    """PC → device, answering an Init with the Init's packet number: result 0 = accepted,
    −5 = incompatible version."""

    COMMAND: ClassVar[int] = 2


@dataclass(frozen=True, kw_only=True)
class UnknownCommand(_OneByte):
    """Device → PC, answering a command number it does not know: [that command byte]."""

    COMMAND: ClassVar[int] = 3
    FIELD: ClassVar[str] = "command"
    command: int


@dataclass(frozen=True, kw_only=True)
class _NoData:
    """A packet with no data bytes."""

    COMMAND: ClassVar[int]

    def data(self) -> bytes:
        return b""

    @classmethod
    def from_data(cls, data: bytes):
        _expect(cls, data, 0)
        return cls()


@dataclass(frozen=True, kw_only=True)
class Watchdog(_NoData):
    """PC → device, keep-alive; no answer. Some valid packet must reach the device at least every
    1.2 s, or it stops stimulating and drops the connection."""

    COMMAND: ClassVar[int] = 4


@dataclass(frozen=True, kw_only=True)
class GetStimulationMode(_NoData):
    """PC → device: asks for the stimulation mode."""

    COMMAND: ClassVar[int] = 10


@dataclass(frozen=True, kw_only=True)
class GetStimulationModeAck:
    """Device → PC: [result, mode]; the mode byte (0 start mode, 1 initialized, 2 started) comes
    only with result 0 (here: `mode` is None when the byte is absent)."""

    COMMAND: ClassVar[int] = 11
    result: int = OK
    mode: int | None = None

    def __post_init__(self):
        _result("result", self.result)
        if self.mode is not None:
            _integer("mode", self.mode, 0, 2, " (0 start mode, 1 initialized, 2 started)")
        elif self.result == OK:
            raise FieldError("mode", None, "0–2 with result 0", "is missing")

    @property
    def ok(self) -> bool:
        return self.result == OK

    def data(self) -> bytes:
        return bytes([self.result & 0xFF] + ([] if self.mode is None else [self.mode]))

    @classmethod
    def from_data(cls, data: bytes):
        if len(data) not in (1, 2):
            raise DataLengthError(cls.COMMAND, len(data), "1 (result) or 2 (result, mode)")
        return cls(result=_signed(data[0]), mode=data[1] if len(data) == 2 else None)


@dataclass(frozen=True, kw_only=True)
class InitChannelListMode:
    """PC → device: sets up the channel list. 7 data bytes:

        [n, active mask, low-frequency mask, t2 code, t1 code MSB, t1 code LSB, channel execution]

    n: low-frequency factor 0–7 (a low-frequency channel fires once every n+1 main periods);
    masks: bit k = channel k+1; t2 = 1.5 + 0.5·inter_pulse_code ms (doublet/triplet spacing);
    t1 = 1 + 0.5·main_code ms (main_code 0 = one-shot mode); channel execution 0 = 1.5 ms slot
    per channel, 1 = as fast as possible (DOC: not yet implemented). The masks are given here as
    channel numbers (1–8). The codec checks the protocol's ranges only; the firmware's 8 ms
    minimum for t1 and t2 and t1 ≥ pulses per group · t2 are the caller's rules.
    """

    COMMAND: ClassVar[int] = 30
    active_channels: tuple[int, ...]
    main_code: int
    inter_pulse_code: int = 0
    low_frequency_channels: tuple[int, ...] = ()
    low_frequency_factor: int = 0
    channel_execution: int = 0

    def __post_init__(self):
        object.__setattr__(self, "active_channels", _channel_set("active_channels", self.active_channels))
        object.__setattr__(self, "low_frequency_channels",
                           _channel_set("low_frequency_channels", self.low_frequency_channels))
        _integer("low_frequency_factor", self.low_frequency_factor, 0, MAX_LOW_FREQUENCY_FACTOR)
        _integer("inter_pulse_code", self.inter_pulse_code, 0, MAX_INTER_PULSE_CODE)
        _integer("main_code", self.main_code, 0, MAX_MAIN_CODE, " (0 = one-shot mode)")
        _integer("channel_execution", self.channel_execution, 0, 1)

    @property
    def one_shot(self) -> bool:
        return self.main_code == 0

    def data(self) -> bytes:
        return bytes([self.low_frequency_factor, channel_mask(self.active_channels),
                      channel_mask(self.low_frequency_channels), self.inter_pulse_code,
                      self.main_code >> 8, self.main_code & 0xFF, self.channel_execution])

    @classmethod
    def from_data(cls, data: bytes):
        _expect(cls, data, 7)
        return cls(low_frequency_factor=data[0], active_channels=channels_of_mask(data[1]),
                   low_frequency_channels=channels_of_mask(data[2]), inter_pulse_code=data[3],
                   main_code=data[4] << 8 | data[5], channel_execution=data[6])


@dataclass(frozen=True, kw_only=True)
class InitChannelListModeAck(_Result):
    """Device → PC: 0 = initialized, −1 transfer, −2 parameter, −3 wrong mode, −8 busy."""

    COMMAND: ClassVar[int] = 31


@dataclass(frozen=True, kw_only=True)
class ChannelEntry:
    """One active channel's settings in a StartChannelListMode: [mode, width MSB, width LSB, current]."""

    mode: int = SINGLE
    width_us: int = 0
    current_ma: int = 0

    def __post_init__(self):
        _integer("mode", self.mode, 0, 2, " (0 single, 1 doublet, 2 triplet)")
        _integer("width_us", self.width_us, 0, MAX_WIDTH_US, " µs")
        _integer("current_ma", self.current_ma, 0, MAX_CURRENT_MA, " mA")

    @property
    def pulses_per_group(self) -> int:
        return self.mode + 1

    def data(self) -> bytes:
        return bytes([self.mode, self.width_us >> 8, self.width_us & 0xFF, self.current_ma])

    @classmethod
    def from_data(cls, data: bytes):
        return cls(mode=data[0], width_us=data[1] << 8 | data[2], current_ma=data[3])


@dataclass(frozen=True, kw_only=True)
class StartChannelListMode:
    """PC → device: starts the initialized channel list, and later updates it. One 4-byte
    `ChannelEntry` per active channel, in increasing channel number (the channel numbers are
    not sent: they are the active mask of the InitChannelListMode)."""

    COMMAND: ClassVar[int] = 32
    entries: tuple[ChannelEntry, ...]

    def __post_init__(self):
        entries = tuple(self.entries)
        if len(entries) > len(CHANNELS) or not all(isinstance(e, ChannelEntry) for e in entries):
            raise FieldError("entries", self.entries, "0–8 ChannelEntry values, one per active channel",
                             "is not a list of channel entries")
        object.__setattr__(self, "entries", entries)

    @classmethod
    def for_channels(cls, settings: Mapping[int, ChannelEntry]) -> "StartChannelListMode":
        """The update for {channel: entry}: the entries in increasing channel order."""
        channels = _channel_set("channels", settings.keys())
        return cls(entries=tuple(settings[c] for c in channels))

    def data(self) -> bytes:
        return b"".join(e.data() for e in self.entries)

    @classmethod
    def from_data(cls, data: bytes):
        if len(data) % 4 or len(data) > 4 * len(CHANNELS):
            raise DataLengthError(cls.COMMAND, len(data), "4 per active channel (0–32)")
        return cls(entries=tuple(ChannelEntry.from_data(data[i:i + 4]) for i in range(0, len(data), 4)))


@dataclass(frozen=True, kw_only=True)
class StartChannelListModeAck(_Result):
    """Device → PC: 0 = parameters sent to the stimulation modules, −1, −2, −3, −8."""

    COMMAND: ClassVar[int] = 33


@dataclass(frozen=True, kw_only=True)
class StopChannelListMode(_NoData):
    """PC → device: stops stimulation; the device returns to start mode."""

    COMMAND: ClassVar[int] = 34


@dataclass(frozen=True, kw_only=True)
class StopChannelListModeAck(_Result):
    """Device → PC: 0 = stopped, −1 transfer error."""

    COMMAND: ClassVar[int] = 35


@dataclass(frozen=True, kw_only=True)
class SinglePulse:
    """PC → device, in start mode only: one pulse. [channel − 1 (0–7), width MSB, width LSB,
    current]; `channel` here is the channel number 1–8."""

    COMMAND: ClassVar[int] = 36
    channel: int
    width_us: int
    current_ma: int

    def __post_init__(self):
        _integer("channel", self.channel, CHANNELS.start, CHANNELS.stop - 1, " (sent as 0–7)")
        _integer("width_us", self.width_us, 0, MAX_WIDTH_US, " µs")
        _integer("current_ma", self.current_ma, 0, MAX_CURRENT_MA, " mA")

    def data(self) -> bytes:
        return bytes([self.channel - 1, self.width_us >> 8, self.width_us & 0xFF, self.current_ma])

    @classmethod
    def from_data(cls, data: bytes):
        _expect(cls, data, 4)
        if data[0] > 7:
            raise FieldError("channel byte", data[0], "0–7 (channels 1–8)")
        return cls(channel=data[0] + 1, width_us=data[1] << 8 | data[2], current_ma=data[3])


@dataclass(frozen=True, kw_only=True)
class SinglePulseAck(_Result):
    """Device → PC: 0, −1, −2, −3, −8."""

    COMMAND: ClassVar[int] = 37


@dataclass(frozen=True, kw_only=True)
class StimulationError(_OneByte):
    """Device → PC, unsolicited (the device's own packet number): stimulation has stopped and the
    device is back in start mode. error: −1 emergency switch, −2 electrode, −3 module. Any
    signed byte is read (an unexpected code is still an error the PC must act on)."""

    COMMAND: ClassVar[int] = 38
    FIELD: ClassVar[str] = "error"
    SIGNED: ClassVar[bool] = True
    error: int

    @property
    def description(self) -> str:
        return STIMULATION_ERRORS.get(self.error, f"unknown stimulation error {self.error}")


PACKET_TYPES = (Init, InitAck, UnknownCommand, Watchdog, GetStimulationMode, GetStimulationModeAck,
                InitChannelListMode, InitChannelListModeAck, StartChannelListMode,
                StartChannelListModeAck, StopChannelListMode, StopChannelListModeAck, SinglePulse,
                SinglePulseAck, StimulationError)
BY_COMMAND = {cls.COMMAND: cls for cls in PACKET_TYPES}
Packet = (Init | InitAck | UnknownCommand | Watchdog | GetStimulationMode | GetStimulationModeAck
          | InitChannelListMode | InitChannelListModeAck | StartChannelListMode
          | StartChannelListModeAck | StopChannelListMode | StopChannelListModeAck | SinglePulse
          | SinglePulseAck | StimulationError)
# the answer to each command that has one: the command's number + 1
ACK_OF = {GetStimulationMode: GetStimulationModeAck, InitChannelListMode: InitChannelListModeAck,
          StartChannelListMode: StartChannelListModeAck, StopChannelListMode: StopChannelListModeAck,
          SinglePulse: SinglePulseAck}


def _name_of(command: int) -> str:
    cls = BY_COMMAND.get(command)
    return cls.__name__ if cls is not None else "unknown"


def _expect(cls, data: bytes, count: int) -> None:
    if len(data) != count:
        raise DataLengthError(cls.COMMAND, len(data), str(count))


def encode(packet: Packet, number: int) -> bytes:
    """The frame of a packet with its packet number (0–255)."""
    number = _integer("packet number", number, 0, 255)
    return frame(bytes([number, packet.COMMAND]) + packet.data())


class PacketCounter:
    """Packet numbers 0, 1, …, 255, 0, …: the PC takes a new one for each command it sends (and
    the device one of its own for the packets it sends unasked)."""

    def __init__(self, first: int = 0):
        self._next = _integer("first packet number", first, 0, 255)

    def take(self) -> int:
        number = self._next
        self._next = (number + 1) % 256
        return number


# --- decoding -----------------------------------------------------------------------------------

class Numbered(NamedTuple):
    """A decoded packet and its packet number."""

    number: int
    packet: Packet


def parse(raw: RawPacket) -> Packet:
    """The typed packet of a raw one: UnknownCommandError, DataLengthError or FieldError when its
    command or data are not a valid ScienceMode2 packet."""
    cls = BY_COMMAND.get(raw.command)
    if cls is None:
        raise UnknownCommandError(raw.command)
    return cls.from_data(raw.data)


def decode(data: bytes) -> Numbered:
    """The one packet of one complete frame (strict: a CodecError for anything else)."""
    decoder = FrameDecoder()
    items = decoder.feed(data)
    if len(items) != 1 or not isinstance(items[0], RawPacket) or decoder.pending:
        raise CodecError(f"not exactly one valid frame: {items}")
    raw = items[0]
    return Numbered(raw.number, parse(raw))


