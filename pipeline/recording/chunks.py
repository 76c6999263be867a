"""Reading an MCAP file record by record, chunks opened and checked, damage skipped.

A recording cut short (a crash, a full disk) or with a damaged chunk is still read: the records
before the damage are yielded, corrupt chunks are skipped, and a `Scan` tells what was met.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from ..errors import Loc, UserError

_MESSAGE_HEAD = struct.Struct("<HIQQ")      # channel id, sequence, log time, publish time


@dataclass
class Scan:
    """What reading a file sequentially met: chunks, damage, where it stopped."""

    chunks: int = 0
    corrupt_chunks: int = 0
    problem: str = ""

    @property
    def damaged(self) -> bool:
        return bool(self.problem or self.corrupt_chunks)

    def describe(self) -> str:
        parts = [self.problem] if self.problem else []
        if self.corrupt_chunks:
            parts.append(f"{self.corrupt_chunks} corrupt chunk(s) skipped")
        return "; ".join(parts)


def chunk_records(chunk: Chunk) -> list:
    """The records of a chunk, checked against its CRC. Messages are unpacked directly (the
    mcap package's record-by-record stream reads dominate loading otherwise); schemas and
    channels go through the mcap package."""
    data = _decompressed(chunk)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(chunk.uncompressed_crc, zlib.crc32(data), chunk)
    view, pos, out = memoryview(data), 0, []
    while pos < len(data):
        opcode, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        body = pos + 9
        end = body + length
        if end > len(data):
            raise ValueError("a record runs past the end of its chunk")
        if opcode == Opcode.MESSAGE:
            channel, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(view, body)
            out.append(Message(channel, log_time, bytes(view[body + 22:end]), publish_time, sequence))
        elif opcode == Opcode.CHANNEL:
            out.append(Channel.read(ReadDataStream(BytesIO(view[body:end]))))
        elif opcode == Opcode.SCHEMA:
            out.append(Schema.read(ReadDataStream(BytesIO(view[body:end]))))
        pos = end
    return out


def _decompressed(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        return zstandard.decompress(chunk.data, chunk.uncompressed_size)
    if chunk.compression == "lz4":
        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return bytes(chunk.data)
    raise ValueError(f"unknown chunk compression {chunk.compression!r}")


def records(path: Path, scan: Scan, progress=None):
    """Every record of an MCAP file in order, chunks opened, damaged chunks skipped; stops
    quietly (noting why in `scan`) where a truncated file ends. progress(fraction of the file
    read so far), if given, is called after each chunk."""
    with open(path, "rb") as f:
        size = max(f.seek(0, 2), 1)
        f.seek(0)
        reader = StreamReader(f, emit_chunks=True, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if not isinstance(record, Chunk):
                    yield record
                    continue
                scan.chunks += 1
                if progress is not None:
                    progress(f.tell() / size)
                try:
                    inner = chunk_records(record)
                except (CRCValidationError, McapError, ValueError, struct.error):
                    scan.corrupt_chunks += 1
                    continue
                yield from inner
        except InvalidMagic:
            raise UserError(f"{path} is not an MCAP file", loc=Loc(str(path)),
                            hint="recordings are MCAP files written by rehabflow run --record") from None
        except EndOfFile:
            scan.problem = "the file ends early (the recorder was stopped)"
        except (McapError, ValueError, OSError, EOFError) as exc:
            scan.problem = f"unreadable after some point ({type(exc).__name__}: {exc})"
