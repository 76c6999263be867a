"""Repair: rewrite a recording cut short by a crash whole, with its chunk and message indexes.

Everything before the damage is copied record for record; a file that never got its
"rehabflow.end" metadata gets one saying how many samples it holds.
"""
from __future__ import annotations

from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from ..errors import Loc, UserError
from .chunks import Scan, records
from .format import PROFILE, versions
from .reader import Recording, read_recording


def repair(path, out=None) -> tuple[Path, Recording]:
    """Rewrite a (truncated) recording whole, with chunk and message indexes and a summary."""
    path = Path(path)
    rec = read_recording(path)        # validates that it is a rehabflow recording
    out = Path(out) if out else path.with_name(path.stem + "-repaired.mcap")
    try:
        target = open(out, "xb")
    except FileExistsError:
        raise UserError(f"{out} exists; a recording is never overwritten", loc=Loc(str(out)),
                        hint="give another output with -o") from None
    with target:
        writer = Writer(target, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=f"rehabflow {versions()['rehabflow']} (repaired)")
        _copy_records(path, writer)
        if rec.truncated and "rehabflow.end" not in rec.metadata:
            writer.add_metadata("rehabflow.end", {"samples": str(int(round(rec.duration * rec.base_rate))),
                                                  "outcome": "repaired after a crash",
                                                  "stopped_by_graph": "false"})
        writer.finish()
    return out, rec


def _copy_records(path: Path, writer: Writer) -> None:
    """Every readable record of `path` into `writer`; everything before the damage is kept."""
    schema_ids, channel_ids = {}, {}
    for record in records(path, Scan()):
        if isinstance(record, Schema):
            schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            channel_ids[record.id] = writer.register_channel(
                record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0),
                dict(record.metadata))
        elif isinstance(record, Message) and record.channel_id in channel_ids:
            writer.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                               record.publish_time, record.sequence)
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name,
                                  record.media_type, record.data)
