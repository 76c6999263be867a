"""The emulator's log of everything it did, in one of two files chosen by the name's suffix:

- `.jsonl` — JSON lines: one record a line, flushed at least every 50 ms, so a killed emulator
  loses at most that; any text tool reads it.
- `.mcap` — a recording: each record kind on its own topic (/rehastim2/pulse, /rehastim2/received,
  /rehastim2/sent, /rehastim2/event; the start record as the file's metadata), JSON messages with
  their log time on the wall clock, so Foxglove, the `mcap` tool or any MCAP reader shows the
  pulses beside a session's recording. Chunks are small and flushed with the file: a kill loses
  the chunk being written, and `load_log` reads what came before.

`load_log` reads either back as the same list of records.
"""
from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

KINDS = ("pulse", "received", "sent", "event")
MCAP_PROFILE = "rehabflow.rehastim2-emulator"
MCAP_CHUNK = 16 * 1024        # bytes: small chunks, so little is lost if the process is killed


class JsonLinesLog:
    """Records as JSON lines."""

    def __init__(self, path: Path, start: dict):
        self.file = open(path, "x", encoding="utf-8")
        self.write(start)

    def write(self, record: dict) -> None:
        self.file.write(json.dumps(record, ensure_ascii=False) + "\n")

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()


class McapLog:
    """Records as an MCAP recording, a topic per kind (see the module docstring)."""

    def __init__(self, path: Path, start: dict):
        from mcap.writer import CompressionType, Writer     # here: only an .mcap log needs it
        self.file = open(path, "xb")
        self.writer = Writer(self.file, chunk_size=MCAP_CHUNK, compression=CompressionType.NONE)
        self.writer.start(profile=MCAP_PROFILE, library="rehabflow")
        self.writer.add_metadata("start", {key: json.dumps(value) for key, value in start.items()})
        self.wall_zero_ns = int(datetime.fromisoformat(start["wall_clock"]).timestamp() * 1e9)
        schema = self.writer.register_schema(name="rehastim2.Record", encoding="jsonschema",
                                             data=json.dumps({"type": "object"}).encode())
        self.channels = {kind: self.writer.register_channel(topic=f"/rehastim2/{kind}", message_encoding="json",
                                                            schema_id=schema) for kind in KINDS}
        self.sequence = 0

    def write(self, record: dict) -> None:
        time_ns = self.wall_zero_ns + int(record["t"] * 1e9)
        self.sequence += 1
        self.writer.add_message(self.channels[record["kind"]], log_time=time_ns, publish_time=time_ns,
                                sequence=self.sequence, data=json.dumps(record, ensure_ascii=False).encode())

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.writer.finish()
        self.file.close()


def open_log(path: str | Path, start: dict):
    """A new log at `path` (never overwritten: FileExistsError), by its suffix."""
    path = Path(path)
    return McapLog(path, start) if path.suffix == ".mcap" else JsonLinesLog(path, start)


def load_log(path: str | Path) -> list[dict]:
    """The records of an emulator's log, the start record first (a JSON line cut off by a kill
    is skipped; an MCAP log is read in the order it was written)."""
    path = Path(path)
    if path.suffix == ".mcap":
        return _load_mcap(path)
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return records


def _load_mcap(path: Path) -> list[dict]:
    """Streamed record by record, so that a log cut short by a kill gives what it holds."""
    from mcap.exceptions import McapError                  # here: only an .mcap log needs it
    from mcap.records import Message, Metadata
    from mcap.stream_reader import StreamReader
    start, messages = {}, []
    with open(path, "rb") as file:
        try:
            for record in StreamReader(file).records:
                if isinstance(record, Metadata) and record.name == "start":
                    start = {key: json.loads(value) for key, value in record.metadata.items()}
                elif isinstance(record, Message):
                    messages.append((record.sequence, json.loads(record.data)))
        except McapError:          # cut short: what came before is good
            pass
    return [start] + [record for _, record in sorted(messages, key=lambda item: item[0])]
