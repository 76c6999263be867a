"""ScienceMode2 framing: start and stop bytes, byte stuffing, CRC-8 and length (pure, no I/O).

One frame on the wire (Hasomed's *ScienceMode2 – Description and Protocol* v1.24, DOC; the fact
sheet ../shared/reference/rehastim2-sciencemode2.md §3 and §9):

    offset  content
    0       F0                       start byte
    1, 2    81, CRC ^ 55             checksum, always behind the escape byte
    3, 4    81, length ^ 55          length, always behind the escape byte
    5 …     stuffed(packet number, command, data…)
    last    0F                       stop byte

- Stuffing (encoding): from the packet number to the end of the data, each byte equal to F0, 0F
  or 81 becomes 81, byte ^ 55 (F0 → 81 A5, 0F → 81 5A, 81 → 81 D4). Nothing else is escaped.
- Un-stuffing (decoding): the byte after any 81 is XORed with 55, whatever it is (pysciencemode
  also escapes 55 and 0A; a decoder that reads them costs nothing).
- Length: the number of stuffed bytes (after escaping). CRC: CRC-8, polynomial 0x07, initial
  value 0, no reflection, no final XOR (CRC-8/SMBUS) over the same stuffed bytes; the byte on
  the wire is CRC ^ 55 (the 55 applied once).

The packets inside the frames are codec.py's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

START = 0xF0
STOP = 0x0F
ESCAPE = 0x81
KEY = 0x55
SPECIAL = (START, STOP, ESCAPE)     # the bytes DOC escapes

MIN_FRAME = 8                 # start, 81 crc, 81 length, number, command, stop
MAX_STUFFED = 255             # the most stuffed bytes a length byte can announce


class CodecError(ValueError):
    """Bytes that are not a ScienceMode2 frame or packet, or a packet that cannot be encoded."""


def crc8(data: bytes) -> int:
    """CRC-8, polynomial x⁸+x²+x+1 (0x07), initial value 0, MSB first, no final XOR (SMBUS)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Escape F0, 0F and 81 as 81, byte ^ 55 (DOC: nothing else)."""
    out = bytearray()
    for byte in payload:
        if byte in SPECIAL:
            out += bytes([ESCAPE, byte ^ KEY])
        else:
            out.append(byte)
    return bytes(out)


def unstuff(stuffed: bytes, strict: bool = True) -> bytes:
    """Drop each 81 and XOR the byte after it with 55, whatever that byte is (strict: a CodecError
    for a trailing 81 with no byte after it; otherwise that 81 is dropped)."""
    out = bytearray()
    escaped = False
    for byte in stuffed:
        if escaped:
            out.append(byte ^ KEY)
            escaped = False
        elif byte == ESCAPE:
            escaped = True
        else:
            out.append(byte)
    if escaped and strict:
        raise CodecError("stuffed bytes end with the escape byte 81")
    return bytes(out)


def frame(payload: bytes) -> bytes:
    """The frame of a payload (packet number, command, data): stuffed, with CRC and length of
    the stuffed bytes, each behind an escape byte, between the start and stop bytes."""
    stuffed = stuff(payload)
    if len(stuffed) > MAX_STUFFED:
        raise CodecError(f"a payload of {len(stuffed)} stuffed bytes does not fit a frame (at most {MAX_STUFFED})")
    return bytes([START, ESCAPE, crc8(stuffed) ^ KEY, ESCAPE, len(stuffed) ^ KEY]) + stuffed + bytes([STOP])


@dataclass(frozen=True)
class RawPacket:
    """A frame whose header, length and checksum are right: the packet number, the command byte
    and the data (all un-stuffed), and the frame as it came."""

    number: int
    command: int
    data: bytes
    frame: bytes = field(repr=False, default=b"")


@dataclass(frozen=True)
class BadFrame:
    """A frame that was started but is wrong (bad header, length or checksum, too short, cut off by
    a second start byte or never stopped). number and command are read from its first stuffed
    bytes where they can be (a device answers the command's ack with −1 and that number)."""

    reason: str
    frame: bytes = field(repr=False)
    number: int | None = None
    command: int | None = None


@dataclass(frozen=True)
class Garbage:
    """Bytes outside any frame, dropped (wrong serial settings give little else)."""

    data: bytes


class FrameDecoder:
    """Finds frames in a byte stream fed as it comes, and checks them (fact sheet §9.1–2).

    Between frames every byte but F0 is garbage. Inside a frame the byte after any 81 is data,
    never a delimiter (the checksum and length bytes included); a bare F0 drops the partial frame
    and starts a new one there (DOC §5.2); a bare 0F ends the frame. A frame longer than a length
    byte can announce is dropped. `feed` returns, in stream order, a `RawPacket` for each good
    frame, a `BadFrame` for each bad one and a `Garbage` for the bytes dropped between frames;
    together they are the bytes fed, in order, but for the frame still open (`pending`).

    One step beyond DOC: when a frame turns out bad and holds an F0 that followed an 81 (a frame
    whose start byte came right after garbage ending in 81, which made it look escaped), the
    search starts again from that F0, so that the frame is not lost. Stuffed bytes never hold an
    F0, so inside a real frame an F0 can only be its checksum or length byte, and a search from
    there finds a frame only by the chance of a matching length and checksum.
    """

    def __init__(self):
        self._frame: bytearray | None = None   # the bytes after a start byte; None between frames
        self._escaped = False
        self._garbage = bytearray()

    @property
    def pending(self) -> bool:
        """True while a frame has started and not yet ended."""
        return self._frame is not None

    def feed(self, data: bytes) -> list[RawPacket | BadFrame | Garbage]:
        out: list = []
        stream = bytearray(data)
        pos = 0
        while pos < len(stream):
            byte = stream[pos]
            pos += 1
            body = self._frame
            if body is None:
                if byte == START:
                    self._flush_garbage(out)
                    self._frame, self._escaped = bytearray(), False
                else:
                    self._garbage.append(byte)
            elif self._escaped:
                body.append(byte)
                self._escaped = False
            elif byte == START:
                out.append(_bad("start byte inside a frame", bytes(body), stopped=False))
                self._frame = bytearray()
            elif byte == STOP:
                checked = _check(bytes(body))
                self._frame = None
                if isinstance(checked, RawPacket) or START not in body:
                    out.append(checked)
                else:                    # look again from a start byte that followed an 81
                    again = body.index(START)
                    out.append(_bad(checked.reason, bytes(body[:again]), stopped=False))
                    stream[pos:pos] = body[again:] + bytes([STOP])
            else:
                body.append(byte)
                self._escaped = byte == ESCAPE
                if len(body) > 4 + MAX_STUFFED:
                    self._frame = None
                    reason = f"no stop byte within {4 + MAX_STUFFED} bytes"
                    again = body.find(START)
                    out.append(_bad(reason, bytes(body if again < 0 else body[:again]), stopped=False))
                    if again >= 0:
                        stream[pos:pos] = body[again:]
        self._flush_garbage(out)
        return out

    def _flush_garbage(self, out: list) -> None:
        if self._garbage:
            out.append(Garbage(bytes(self._garbage)))
            self._garbage.clear()


def _check(body: bytes) -> RawPacket | BadFrame:
    """Check the bytes between a start and a stop byte (fact sheet §9.2)."""
    if len(body) < 4 or body[0] != ESCAPE or body[2] != ESCAPE:
        return _bad("bad header: the checksum and the length must each follow an 81", body)
    stuffed = body[4:]
    length = body[3] ^ KEY
    if length != len(stuffed):
        return _bad(f"bad length: the frame says {length} bytes, {len(stuffed)} came", body)
    if body[1] ^ KEY != crc8(stuffed):
        return _bad(f"bad checksum: the frame says {body[1] ^ KEY:#04x}, the bytes give "
                    f"{crc8(stuffed):#04x}", body)
    payload = unstuff(stuffed)       # cannot end in an escape: that would have taken the stop byte
    if len(payload) < 2:
        return _bad("too short: no packet number and command", body)
    return RawPacket(payload[0], payload[1], payload[2:], bytes([START]) + body + bytes([STOP]))


def _bad(reason: str, body: bytes, stopped: bool = True) -> BadFrame:
    whole = bytes([START]) + body + (bytes([STOP]) if stopped else b"")
    number = command = None
    if len(body) >= 4 and body[0] == ESCAPE and body[2] == ESCAPE:
        head = unstuff(body[4:], strict=False)
        number = head[0] if len(head) > 0 else None
        command = head[1] if len(head) > 1 else None
    return BadFrame(reason, whole, number, command)
