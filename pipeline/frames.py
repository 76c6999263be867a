"""The frame codec: one frame of one signal as bytes, the same on the wire and in recordings.

A message is a fixed 48-byte little-endian header followed by the raw C-ordered samples
(count × width values of the dtype). No pickle: a foreign or malformed message is rejected by
`decode` with a `FrameError` saying what is wrong, never executed.

    offset size  field
    0      4     magic b"RFfr"
    4      2     format version (FORMAT_VERSION)
    6      2     flags (FLAG_*)
    8      8     sequence number of the frame on its topic (uint64, from 0)
    16     8     sample index of the first sample, at the signal's own rate (int64)
    24     4     sample count
    28     4     width (values per sample)
    32     8     rate of the signal, Hz (float64)
    40     1     dtype code (1 float64, 2 int64, 3 bool)
    41     7     reserved, zero

Key scheme (zenoh topics and MCAP channel topics): `rehabflow/<session>/<block>/<port>` for a
signal, with `<block>` the namespaced block name (`left.env`); see `signal_key`.
"""
from __future__ import annotations

import math
import struct
from typing import NamedTuple

import numpy as np

MAGIC = b"RFfr"
FORMAT_VERSION = 1
HEADER = struct.Struct("<4sHHQqIIdB7x")
HEADER_SIZE = HEADER.size          # 48

FLAG_HELD = 1 << 0        # a missing input was replaced by holding its last value (live mode)
FLAG_ZEROS = 1 << 1       # a missing input was replaced by zeros (live mode)
FLAG_GAP = 1 << 2         # frames were lost before this one (sequence gap)
FLAG_NAN = 1 << 3         # NaN samples were found and replaced
FLAG_LAST = 1 << 4        # the producer's last frame (end of run)

DTYPE_CODES = {"float64": 1, "int64": 2, "bool": 3}
CODE_DTYPES = {v: k for k, v in DTYPE_CODES.items()}
# the same, by numpy dtype (str(dtype) costs microseconds: too much for every frame)
_CODE_OF = {np.dtype(np.float64): 1, np.dtype(np.int64): 2, np.dtype(np.bool_): 3}
_DTYPE_OF = {code: dtype for dtype, code in _CODE_OF.items()}
KEY_PREFIX = "rehabflow"


class FrameError(ValueError):
    """A message that is not a valid rehabflow frame (foreign, truncated, inconsistent)."""


class Frame(NamedTuple):
    """One decoded frame (a named tuple: decoding is on every message's path)."""

    seq: int
    first: int             # sample index of the first sample, at the signal's rate
    rate: float
    data: np.ndarray       # (count, width)
    flags: int = 0

    @property
    def count(self) -> int:
        return self.data.shape[0]

    @property
    def width(self) -> int:
        return self.data.shape[1]

    @property
    def dtype(self) -> str:
        return str(self.data.dtype) if self.data.dtype != np.bool_ else "bool"


def code_of(dtype: np.dtype) -> int:
    """The header's dtype code of a numpy dtype."""
    return _CODE_OF[np.dtype(dtype)]


def encode(seq: int, first: int, rate: float, data: np.ndarray, flags: int = 0) -> bytes:
    """Header + raw samples; `data` is (count, width) (a 1-D array is one column)."""
    data = np.asarray(data)
    if data.ndim == 1:
        data = data[:, None]
    code = _CODE_OF.get(data.dtype)
    if code is None:
        raise TypeError(f"frames carry float64, int64 or bool samples, not {data.dtype}")
    header = HEADER.pack(MAGIC, FORMAT_VERSION, flags, seq, first, data.shape[0], data.shape[1],
                         float(rate), code)
    return header + data.tobytes()          # tobytes() is C order, contiguous or not


def decode(message: bytes | bytearray | memoryview, copy: bool = True) -> Frame:
    """The frame in `message`, or FrameError naming what is wrong."""
    buf = memoryview(message)
    if len(buf) < HEADER_SIZE:
        raise FrameError(f"too short for a frame header ({len(buf)} of {HEADER_SIZE} bytes)")
    magic, version, flags, seq, first, count, width, rate, code = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise FrameError(f"not a rehabflow frame (magic {bytes(magic)!r})")
    if version != FORMAT_VERSION:
        raise FrameError(f"frame format version {version}; this build reads version {FORMAT_VERSION}")
    if code not in CODE_DTYPES:
        raise FrameError(f"unknown dtype code {code}")
    if not (math.isfinite(rate) and rate > 0):
        raise FrameError(f"invalid rate {rate}")
    if width == 0:
        raise FrameError("width 0")
    dtype = _DTYPE_OF[code]
    expected = count * width * dtype.itemsize
    payload = buf[HEADER_SIZE:]
    if len(payload) != expected:
        raise FrameError(f"payload of {len(payload)} bytes; the header announces {count}×{width} "
                         f"{CODE_DTYPES[code]} = {expected} bytes")
    data = np.frombuffer(payload, dtype=dtype).reshape(count, width)
    return Frame(seq, first, rate, data.copy() if copy else data, flags)


def signal_key(session: str, block: str, port: str) -> str:
    """The topic of a signal: rehabflow/<session>/<block>/<port>."""
    return f"{KEY_PREFIX}/{session}/{block}/{port}"


def timing_key(session: str, node: str) -> str:
    """The topic of a node's live frame timing: rehabflow/<session>/@timing/<node>. Its frames
    have one row per frame of the run (first = the frame's index): start lateness [s], task
    execution time [s], overrun (0/1), inputs missing at their deadline; their rate is frames
    per second."""
    return f"{KEY_PREFIX}/{session}/@timing/{node}"


def parse_timing_key(key: str) -> tuple[str, str] | None:
    """(session, node) of a timing topic, or None for any other key."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != KEY_PREFIX or parts[2] != "@timing":
        return None
    return parts[1], parts[3]


def devices_key(session: str, node: str) -> str:
    """The topic of a node's devices' state (JSON: the I/O blocks' status() when it changes)."""
    return f"{KEY_PREFIX}/{session}/@devices/{node}"


#: the columns of a timing frame
TIMING_COLUMNS = ("lateness_s", "tet_s", "overrun", "missed_inputs")


def parse_signal_key(key: str) -> tuple[str, str, str] | None:
    """(session, block, port) of a signal topic, or None for any other key."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != KEY_PREFIX or parts[2].startswith("@"):
        return None
    return parts[1], parts[2], parts[3]
