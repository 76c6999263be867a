"""Channels that Foxglove and other MCAP viewers decode: JSON messages with a JSON schema, one
message per sample.

Those viewers cannot decode a `rehabflow-frame` message (a frame's bytes), and plot a message
field over the message times, so each signal also gets a channel `/<block>/<port>` (message
encoding "json", schema encoding "jsonschema", schema "rehabflow.Sample") whose messages are

    {"timestamp": {"sec": S, "nsec": NS}, "sample": K, "value": X}          (width 1)
    {"timestamp": {"sec": S, "nsec": NS}, "sample": K, "values": [X, …]}    (vectors)

K is the sample index at the signal's rate; a message's log and publish times (and its
timestamp) are the session's start (wall clock, ns since the epoch) plus the sample's time on
the sample clock, so that every signal lies on one time axis. NaN and infinities are written
as null (JSON has no such numbers). `max_rate` keeps one sample in ceil(rate / max_rate), for
long sessions.

`FoxgloveChannels` writes them beside the frames while recording (`run --record --foxglove`);
`export_foxglove` writes them from a recording, streaming its chunks.
"""
from __future__ import annotations

import json
import math
from datetime import datetime
from pathlib import Path

import numpy as np
from mcap.records import Attachment, Channel, Message, Metadata
from mcap.writer import CompressionType, Writer

from ..errors import Loc, UserError
from ..frames import FrameError, decode, parse_signal_key
from .chunks import Scan, records
from .format import MESSAGE_ENCODING as FRAME_ENCODING

SCHEMA_NAME = "rehabflow.Sample"
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"


def sample_schema(width: int) -> dict:
    """The JSON schema of one sample of a signal of this width."""
    number = {"type": ["number", "null"]}
    stamp = {"type": "object", "required": ["sec", "nsec"],
             "properties": {"sec": {"type": "integer", "minimum": 0},
                            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
    props = {"timestamp": stamp, "sample": {"type": "integer", "minimum": 0}}
    if width == 1:
        props["value"] = number
        required = ["timestamp", "sample", "value"]
    else:
        props["values"] = {"type": "array", "items": number, "minItems": width, "maxItems": width}
        required = ["timestamp", "sample", "values"]
    return {"title": SCHEMA_NAME, "type": "object", "properties": props, "required": required,
            "additionalProperties": False}


def topic(signal: str) -> str:
    """"block.port" -> "/block/port" (a subsystem's "emg.env.out" -> "/emg.env/out")."""
    block, port = signal.rsplit(".", 1)
    return f"/{block}/{port}"


class FoxgloveChannels:
    """Writes the JSON channels of some signals into an open mcap Writer."""

    def __init__(self, writer, signals: dict, start_ns: int, max_rate: float | None = None):
        """signals: "block.port" -> (rate, width); start_ns: the session's start, ns since the epoch."""
        self.writer = writer
        self.start_ns = int(start_ns)
        self.max_rate = max_rate
        self.channels, self.widths, self.rates, self._next, self._schemas = {}, {}, {}, {}, {}
        self.messages = 0
        for name, (rate, width) in signals.items():
            self.register(name, rate, width)

    def register(self, name: str, rate: float, width: int) -> None:
        """A channel for one more signal."""
        if width not in self._schemas:
            self._schemas[width] = self.writer.register_schema(SCHEMA_NAME, SCHEMA_ENCODING,
                                                               json.dumps(sample_schema(width)).encode())
        self.channels[name] = self.writer.register_channel(
            topic=topic(name), message_encoding=MESSAGE_ENCODING, schema_id=self._schemas[width],
            metadata={"signal": name, "rate": repr(rate)})
        self.widths[name], self.rates[name] = width, rate
        self._next[name] = 0

    def step(self, name: str) -> int:
        """Every how many samples a message is written (1: every sample)."""
        rate = self.rates[name]
        return 1 if not self.max_rate or rate <= self.max_rate else int(math.ceil(rate / self.max_rate))

    def add(self, name: str, first: int, data: np.ndarray) -> None:
        """The samples first, first+1, … of one signal (rows × width), in sample order."""
        if name not in self.channels or not len(data):
            return
        step = self.step(name)
        index = first + np.arange(len(data))
        keep = index >= self._next[name]
        keep &= (index % step) == 0
        if not keep.any():
            return
        rows = np.asarray(data).reshape(len(data), -1)[keep].astype(np.float64)
        index = index[keep]
        self._next[name] = int(index[-1]) + 1
        times = self.start_ns + np.round(index / self.rates[name] * 1e9).astype(np.int64)
        channel, width = self.channels[name], self.widths[name]
        add = self.writer.add_message
        for k, t, row in zip(index.tolist(), times.tolist(), rows.tolist()):
            sec, nsec = divmod(t, 1_000_000_000)
            if width == 1:
                body = f'{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"sample":{k},"value":{_number(row[0])}}}'
            else:
                body = (f'{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"sample":{k},"values":['
                        + ",".join(_number(v) for v in row) + "]}")
            add(channel, log_time=t, publish_time=t, data=body.encode(), sequence=k & 0xFFFFFFFF)
        self.messages += len(index)


def _number(value: float) -> str:
    return repr(value) if math.isfinite(value) else "null"


def start_ns(info: dict) -> int:
    """A recording's start ("rehabflow.recording" metadata) in ns since the epoch (0 if unknown)."""
    try:
        return int(datetime.fromisoformat(info["start_time"]).timestamp() * 1e9)
    except (KeyError, ValueError, TypeError):
        return 0


def export_foxglove(recording, out, names=(), max_rate: float | None = None, progress=None):
    """Write the Foxglove channels of a recording's signals (default: all) to a new MCAP file
    `out`, reading the recording chunk by chunk (a damaged one as far as it goes):
    (messages written, the Scan of the recording: what damage it met). The recording's metadata
    (named "source:…") and attachments are copied, so the file says where it comes from.
    progress(fraction of the file read) is called now and then."""
    path, out = Path(recording), Path(out)
    if not path.is_file():
        raise UserError(f"recording not found: {path}", loc=Loc(str(path)))
    if out.exists():
        raise UserError(f"{out} exists; choose another name with -o", loc=Loc(str(out)))
    wanted, signals, scan = set(names), {}, Scan()
    with open(out, "xb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library="rehabflow export --format foxglove")
        channels = FoxgloveChannels(writer, {}, 0, max_rate)
        for record in records(path, scan, progress):
            if isinstance(record, Metadata):     # kept as the source's, so no reader takes
                writer.add_metadata(f"source:{record.name}", dict(record.metadata))   # it for one
                if record.name == "rehabflow.recording":
                    channels.start_ns = start_ns(record.metadata)
            elif isinstance(record, Attachment):
                writer.add_attachment(record.log_time, record.create_time, record.name, record.media_type,
                                      bytes(record.data))
            elif isinstance(record, Channel):
                parsed = parse_signal_key(record.topic)
                name = f"{parsed[1]}.{parsed[2]}" if parsed else None
                if parsed and record.message_encoding == FRAME_ENCODING and (not wanted or name in wanted):
                    signals[record.id] = name
                    channels.register(name, float(record.metadata.get("rate", "nan")),
                                      int(record.metadata.get("width", "1")))
            elif isinstance(record, Message) and record.channel_id in signals:
                try:
                    frame = decode(record.data, copy=False)
                except FrameError:
                    continue
                channels.add(signals[record.channel_id], frame.first, frame.data)
        writer.finish()
    missing = wanted - set(signals.values())
    if missing:
        out.unlink()
        raise UserError(f"{recording} has no signal '{sorted(missing)[0]}'", loc=Loc(str(recording)))
    return channels.messages, scan
