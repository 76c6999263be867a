"""Checking what arrives: a message that is not what it should be is rejected — counted,
logged (not every one), ignored — never a crash. `checked_frame` is the check of a signal's
frame against the input that receives it; the control protocol rejects its own bad messages."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..frames import FLAG_LAST, FORMAT_VERSION, HEADER, HEADER_SIZE, MAGIC, Frame, FrameError, code_of, decode
from . import keys

LOGGED_FIRST = 10          # rejections logged one by one; after them, every LOG_EVERY-th
LOG_EVERY = 1000


class Rejections:
    """The messages a member rejected: how many, and a log that a flood cannot fill."""

    def __init__(self, log):
        self.log = log
        self.count = 0
        self._logged = 0

    def reject(self, text: str) -> None:
        """A message that is not what it should be: counted, logged (not every one), ignored."""
        self.count += 1
        if self._logged < LOGGED_FIRST or self.count % LOG_EVERY == 0:
            self._logged += 1
            more = "" if self._logged != LOGGED_FIRST else \
                f" (further rejections are counted, logged every {LOG_EVERY}th)"
            self.log(f"rejected: {text}{more}")


def checked_frame(plan, inp, payload: bytes, attachment: bytes | None, rejections: Rejections):
    """The frame in a message on input `inp` if it is one this session expects there: from
    its producer, of its signal's width, dtype and rate, for a window of the run after the
    last one received, holding that window's samples. Otherwise None, and the message is
    rejected (counted and logged) — never a crash."""
    reject = rejections.reject
    if attachment != inp.attachment:
        reject(f"a frame on {inp.name} {keys.describe_attachment(attachment)}; "
               f"this session's node '{inp.producer}' produces it")
        return None
    try:
        frame = decode(payload, copy=False)
    except FrameError as exc:
        reject(f"a malformed frame on {inp.name}: {exc}")
        return None
    port = inp.port
    if frame.width != port.width or frame.data.dtype != inp.dtype or frame.rate != inp.rate:
        reject(f"a frame on {inp.name} of width {frame.width}, {frame.dtype}, {frame.rate:g} Hz; the "
               f"signal is width {port.width}, {port.dtype}, {inp.rate:g} Hz")
        return None
    windows = plan.windows
    if frame.seq >= len(windows):
        reject(f"a frame on {inp.name} for window {frame.seq}; the run has {len(windows)}")
        return None
    if frame.seq <= inp.last_seq:
        reject(f"a frame on {inp.name} out of order (window {frame.seq} after {inp.last_seq})")
        return None
    first, rows = plan.window_rows(frame.seq, inp.ratio)
    if frame.first != first or not (frame.count == rows or (frame.flags & FLAG_LAST and frame.count < rows)):
        reject(f"a frame on {inp.name} for window {frame.seq} with samples {frame.first}…"
               f"{frame.first + frame.count - 1}; that window holds {first}…{first + rows - 1}")
        return None
    return frame


class FrameRun(NamedTuple):
    """A signal's frames of consecutive windows taken at once from a tap bundle (EntryCheck.run)."""

    seq: int                 # its first window
    windows: int
    first: int               # the first row's sample index, at the signal's rate
    rows: int                # rows per frame (all alike)
    data: np.ndarray         # (windows × rows, width), a copy
    flags: list              # each frame's flags

    def frame(self, i: int, rate: float) -> Frame:
        """The run's i-th frame, as `checked_frame` would give it (a view of `data`)."""
        return Frame(self.seq + i, self.first + i * self.rows, rate,
                     self.data[i * self.rows:(i + 1) * self.rows], self.flags[i])


class Arrived(NamedTuple):
    """A frame a node's input received (EntryCheck.arrived): its header's fields, and the message,
    whose samples follow the header. Copied from there as bytes into the kernel's input frame:
    a numpy view per frame and the copy through it took a fifth of the consumer's side of a live
    hop (that code runs on a cold cache, right after the wake-up)."""

    seq: int
    first: int
    count: int
    flags: int
    payload: bytes

    def last_row(self, inp) -> np.ndarray:
        """Its last sample (a copy), as input `inp` receives it."""
        return np.frombuffer(self.payload, inp.dtype, inp.port.width,
                             HEADER_SIZE + (self.count - 1) * inp.row_bytes).copy()


class EntryCheck:
    """The check of a collected signal's frames inside tap bundles, made once per input: an
    even run of frames is checked in one pass and its samples read as one array (`run`); a
    single frame whose header is exactly what its window needs is taken as it is (a header
    compare, no copy); any other is checked by `checked_frame`, which names what is wrong (or
    accepts a shortened last frame)."""

    def __init__(self, plan, inp, rows: dict):
        """rows: (window, ratio) -> (first, rows) of the windows seen lately, shared by the
        inputs (the window_rows of a window, worked out once for all its signals)."""
        self.plan, self.inp, self.rows = plan, inp, rows
        self.expected = (MAGIC, FORMAT_VERSION, inp.port.width, float(inp.rate), code_of(inp.dtype))

    def frame(self, buffer, offset: int, length: int, attachment, rejections) -> Frame | None:
        """The frame at buffer[offset:offset + length], or None (rejected)."""
        header = self._fitting_header(buffer, offset, length, attachment)
        if header is None:
            return checked_frame(self.plan, self.inp, memoryview(buffer)[offset:offset + length], attachment,
                                 rejections)
        flags, seq, first, count, width, rate = header
        data = np.frombuffer(buffer, self.inp.dtype, count * width, offset + HEADER_SIZE).reshape(count, width)
        return Frame(seq, first, rate, data, flags)

    def arrived(self, payload: bytes, attachment, rejections) -> "Arrived | None":
        """The frame in a message as a node's input takes it (Arrived: its samples left in the
        message until they are copied into the kernel's frame), or None (rejected)."""
        header = self._fitting_header(payload, 0, len(payload), attachment)
        if header is not None:
            flags, seq, first, count, _, _ = header
            return Arrived(seq, first, count, flags, payload)
        frame = checked_frame(self.plan, self.inp, payload, attachment, rejections)
        return None if frame is None else Arrived(frame.seq, frame.first, frame.count, frame.flags, payload)

    def _fitting_header(self, buffer, offset: int, length: int, attachment) -> tuple | None:
        """(flags, seq, first, count, width, rate) of the frame at buffer[offset:offset + length]
        if its header is exactly what the window after the last received needs, else None."""
        if length < HEADER_SIZE:
            return None
        inp = self.inp
        magic, version, flags, seq, first, count, width, rate, code = HEADER.unpack_from(buffer, offset)
        if (magic, version, width, rate, code) == self.expected and inp.last_seq < seq < len(self.plan.windows) \
                and (first, count) == self._window_rows(seq) \
                and length == HEADER_SIZE + count * inp.row_bytes and attachment == inp.attachment:
            return flags, seq, first, count, width, rate
        return None

    def run(self, buffer, spans: list, attachment) -> "FrameRun | None":
        """The frames at `spans` (offset, length) taken at once when they are an even run: one
        length, the windows right after the last received, every header exactly what its window
        needs; their samples read as one strided array. Else None, and each is checked on its
        own (`frame`), which names what is wrong."""
        inp, count = self.inp, len(spans)
        offset, length = spans[0]
        rows, rest = divmod(length - HEADER_SIZE, inp.row_bytes)
        if count < 2 or rows <= 0 or rest or attachment != inp.attachment:
            return None
        seq, expected, unpack = inp.last_seq + 1, self.expected, HEADER.unpack_from
        if seq + count > len(self.plan.windows):
            return None
        flags = []
        for at, size in spans:
            magic, version, flag, got_seq, first, got_rows, width, rate, code = unpack(buffer, at)
            if size != length or got_seq != seq + len(flags) or (magic, version, width, rate, code) != expected \
                    or (first, got_rows) != self._window_rows(got_seq):
                return None     # not an even run in order (a shortened last frame, say)
            flags.append(flag)
        stride = spans[1][0] - offset
        data = np.ndarray((count, rows * inp.port.width), inp.dtype, buffer, offset + HEADER_SIZE,
                          (stride, inp.dtype.itemsize))
        return FrameRun(seq, count, self._window_rows(seq)[0], rows,
                        data.reshape(count * rows, inp.port.width), flags)

    def _window_rows(self, window: int) -> tuple[int, int]:
        key = (window, self.inp.ratio)
        found = self.rows.get(key)
        if found is None:
            found = self.rows[key] = self.plan.window_rows(window, self.inp.ratio)
        return found
