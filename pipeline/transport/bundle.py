"""Tap bundles: the frames of several windows of one node that observers asked for, in one message.

An observer that collects signals (the launcher's collector: to record, view or return them)
says which ones on its `taps` queryable; every node it waits for asks once, before the run,
and then publishes the frames of those of its signals on its bundle key
`rehabflow/<s>/@bundle/<node>` — one message per up to 0.25 s of windows
(node_runner.BUNDLE_SECONDS) however many signals are tapped. Sent one by one, 16 signals at
100 frames/s were 1,600 messages a second, each a zenoh put, a callback, a wake-up and a
check; bundled, 4. The frames inside are the frames
of the codec (pipeline/frames.py), byte for byte what a signal's own topic would carry, so a
recording made from bundles is the same file. Signals other nodes read still go on their own
topics; a bundle may hold one of them too (then it is sent twice: once for its reader, once for
the observers).

    offset size  field
    0      4     magic b"RFbd"
    4      2     format version (BUNDLE_VERSION)
    6      2     signals in it
    8      8     the first window in it
    then per signal, its frames in window order:
           2     length of the signal's name, bytes
           n     "block.port", UTF-8
           2     frames
           then per frame:
           4     length of the frame, bytes
           m     the frame (pipeline.frames.encode)
"""
from __future__ import annotations

import struct

from ..frames import KEY_PREFIX

MAGIC = b"RFbd"
BUNDLE_VERSION = 1
HEADER = struct.Struct("<4sHHQ")
_COUNT = struct.Struct("<H")       # a name's length, a signal's frames
_LENGTH = struct.Struct("<I")      # a frame's length


class BundleError(ValueError):
    """A message that is not a valid tap bundle (foreign, truncated, inconsistent)."""


def bundle_key(session: str, node: str) -> str:
    """The topic of a node's tap bundles: rehabflow/<session>/@bundle/<node>."""
    return f"{KEY_PREFIX}/{session}/@bundle/{node}"


def entry_prefix(name: str) -> bytes:
    """The constant start of a signal's entry (its name), made once per signal."""
    raw = name.encode()
    return _COUNT.pack(len(raw)) + raw


def encode_bundle(first_window: int, entries: list[tuple[bytes, list[bytes]]]) -> bytes:
    """entries: (entry_prefix(name), its frames in window order) per signal."""
    parts = [HEADER.pack(MAGIC, BUNDLE_VERSION, len(entries), first_window)]
    for prefix, frames in entries:
        parts += (prefix, _COUNT.pack(len(frames)))
        for frame in frames:
            parts += (_LENGTH.pack(len(frame)), frame)
    return b"".join(parts)


def decode_bundle(message: bytes) -> tuple[int, list[tuple[str, list[tuple[int, int]]]]]:
    """(first window, [(signal name, [(offset, length) of each of its frames in `message`])])
    of a bundle, or BundleError naming what is wrong. The frames are not decoded here: each is
    checked against the input that receives it."""
    buf = memoryview(message)
    size = len(buf)
    if size < HEADER.size:
        raise BundleError(f"too short for a bundle header ({size} of {HEADER.size} bytes)")
    magic, version, count, first_window = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise BundleError(f"not a rehabflow tap bundle (magic {bytes(magic)!r})")
    if version != BUNDLE_VERSION:
        raise BundleError(f"bundle format version {version}; this build reads version {BUNDLE_VERSION}")
    at, entries = HEADER.size, []
    for index in range(count):
        if at + _COUNT.size > size:
            raise BundleError(f"signal {index} of {count} is cut off")
        (name_length,) = _COUNT.unpack_from(buf, at)
        name = bytes(buf[at + _COUNT.size:at + _COUNT.size + name_length])
        at += _COUNT.size + name_length
        if at + _COUNT.size > size:
            raise BundleError(f"signal {index} of {count} is cut off")
        (frames,) = _COUNT.unpack_from(buf, at)
        at += _COUNT.size
        spans = []
        for _ in range(frames):
            if at + _LENGTH.size > size:
                raise BundleError(f"a frame of signal {index} of {count} is cut off")
            (length,) = _LENGTH.unpack_from(buf, at)
            at += _LENGTH.size
            if at + length > size:
                raise BundleError(f"a frame of signal {index} announces {length} bytes; {size - at} are left")
            spans.append((at, length))
            at += length
        try:
            entries.append((name.decode(), spans))
        except UnicodeDecodeError:
            raise BundleError(f"signal {index}'s name is not UTF-8: {name[:40]!r}") from None
    if at != size:
        raise BundleError(f"{size - at} bytes after the last of {count} signals")
    return first_window, entries
