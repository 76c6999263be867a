"""A recording shown in rerun (`rehabflow view`, `rehabflow export --format rrd`), converted on
the fly with the layout its graph gets when it runs.

The recording is never loaded whole: its MCAP records are read in file order, chunk by chunk
(pipeline/recording/chunks.py), and each frame is logged as it is decoded, so memory does not
grow with the recording's length. The metadata and attachments a recorder writes before its
first chunk (the resolved graph, the graph file) and the channels in that chunk give the
layout before the first sample, so the first picture comes after one chunk.

Long recordings are shown as an overview: when the layout's line signals hold more than
`max_points` scalars in all, each is decimated to min/max pairs over buckets of equal length
(pipeline/view/decimate.py), the bucket chosen so that the whole recording fits `max_points`;
a signal slower than two samples per bucket is left as it is. Events, text and per-trial
points are found in the full-rate samples whatever the overview (they are few). `start`/`end`
show a stretch at full resolution. A recording cut short is shown as far as it goes, with a
warning.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata

from ..errors import Loc, UserError
from ..frames import FrameError, decode, parse_signal_key
from ..recording.chunks import Scan, records
from ..recording.format import MESSAGE_ENCODING, RECORDING_FORMAT
from .blueprint import blueprint
from .decimate import MinMaxDecimator
from .facts import GraphFacts, facts_of_recording
from .layout import layout_for
from .logger import FrameLogger
from .sinks import Targets, open_stream

#: the scalars of line signals a view sends at most, unless --full: ~16 bytes each in the viewer
MAX_POINTS = 10_000_000
#: rows of one signal gathered before they are sent (a frame over zenoh can be 20 samples)
SEND_ROWS = 8192
#: compressed bytes per recorded scalar, to guess the length of a recording without an index
BYTES_PER_SCALAR = 4.0


@dataclass
class Conversion:
    """What a conversion did."""

    facts: GraphFacts | None = None
    layout: object = None
    url: str | None = None              # the gRPC url viewers connect to (serve targets)
    first_sent: float | None = None     # s from the start to the first data handed to rerun
    bucket_seconds: float | None = None   # the overview's bucket (None: full resolution)
    frames: int = 0
    scalars: int = 0                    # scalars sent
    duration: float = 0.0               # s of sample clock read
    warning: str = ""                   # a damaged recording: what was met
    stream: object = None

    def close(self) -> None:
        """Disconnect the sinks (an .rrd gets its footer; a gRPC server stops)."""
        if self.stream is not None:
            self.stream.disconnect()
            self.stream = None


def convert(path, targets: Targets, *, start: float | None = None, end: float | None = None,
            max_points: int = MAX_POINTS, full: bool = False, progress=None, clock=None) -> Conversion:
    """Stream a recording into rerun (targets: a spawned viewer, a gRPC server, an .rrd)."""
    clock = clock or time.perf_counter
    begun = clock()
    path = Path(path)
    if not path.is_file():
        raise UserError(f"recording not found: {path}", loc=Loc(str(path)))
    if start is not None and end is not None and not end > start:
        raise UserError(f"--to {end:g} must be after --from {start:g}")
    out = Conversion()
    scan = Scan()
    head = _Head()
    state = None
    for record in records(path, scan, progress):
        if state is None:
            if isinstance(record, Message):
                state = _Streaming(head.facts(path), path, targets, start, end, max_points, full, out)
                for channel in head.channels.values():
                    state.channel(channel)
            else:
                head.add(record)
                continue
        if isinstance(record, Channel):
            state.channel(record)
        elif isinstance(record, Message):
            state.message(record)
            if out.first_sent is None and state.sent:
                out.first_sent = clock() - begun
    if state is None:
        if not head.info:
            raise UserError(f"{path}: {'nothing readable (' + scan.describe() + ')' if scan.damaged else 'not a rehabflow recording'}",
                            loc=Loc(str(path)))
        state = _Streaming(head.facts(path), path, targets, start, end, max_points, full, out)
    state.finish()
    if scan.damaged:
        out.warning = (f"{path}: {scan.describe()}; shown as far as it goes ({out.duration:.2f} s of sample "
                       "clock); 'rehabflow repair' rewrites it whole")
    return out


class _Head:
    """What comes before the first message: metadata, attachments, channels."""

    def __init__(self):
        self.info: dict = {}
        self.attachments: dict = {}
        self.channels: dict = {}

    def add(self, record) -> None:
        if isinstance(record, Metadata) and record.name == "rehabflow.recording":
            self.info = dict(record.metadata)
        elif isinstance(record, Attachment):
            self.attachments[record.name] = bytes(record.data)
        elif isinstance(record, Channel):
            self.channels[record.id] = record

    def facts(self, path: Path) -> GraphFacts:
        info = self.info
        if not info:
            raise UserError(f"{path} is an MCAP file but not a rehabflow recording (no rehabflow.recording "
                            "metadata before its first message)", loc=Loc(str(path)))
        if int(info.get("format", "0")) != RECORDING_FORMAT:
            raise UserError(f"{path} is a recording of format version {info.get('format')}; this build reads "
                            f"version {RECORDING_FORMAT}", loc=Loc(str(path)))
        graph_file = info.get("graph_file", "graph.yaml")
        text = self.attachments.get(graph_file)
        channels = [_meta(c) for c in self.channels.values() if _meta(c)]
        return facts_of_recording(info.get("graph", "?"), float(info.get("base_rate", "nan")),
                                  self.attachments.get("resolved.yaml"), channels,
                                  text.decode(errors="replace") if text else None, graph_file)


class _Streaming:
    """The conversion once the layout is known: frames decoded, decimated, sent."""

    def __init__(self, facts: GraphFacts, path: Path, targets: Targets, start, end, max_points, full, out):
        self.facts, self.out = facts, out
        self.layout = layout_for(facts)
        out.facts, out.layout = facts, self.layout
        recording_id = f"{facts.name}:{path.stem}"
        out.stream, out.url = open_stream(targets, "rehabflow", recording_id, blueprint(self.layout))
        self.logger = FrameLogger(out.stream, self.layout, facts)
        self.logger.begin()
        self.start, self.end = start, end
        self.names: dict = {}              # channel id -> "block.port" shown
        self.decimators = self._decimators(path, max_points, full)
        self.pending: dict = {}            # signal -> [(times, rows)]
        self.sent = False

    def _decimators(self, path: Path, max_points: int, full: bool) -> dict:
        lines = [n for n in self.layout.signals() if {"lines", "trials"} & set(self.logger.roles.get(n, ()))]
        per_second = sum(self.facts.signals[n].rate * self.facts.signals[n].width for n in lines)
        seconds = _duration(path, self.facts, self.start, self.end)
        if full or not per_second or per_second * seconds <= max_points:
            return {}
        bucket = 2.0 * seconds * sum(self.facts.signals[n].width for n in lines) / max_points
        self.out.bucket_seconds = bucket
        out = {}
        for name in lines:
            rows = int(round(bucket * self.facts.signals[name].rate))
            if rows > 2:
                out[name] = MinMaxDecimator(rows, self.facts.signals[name].rate)
        return out

    def channel(self, record: Channel) -> None:
        meta = _meta(record)
        if meta:
            self.names[record.id] = f"{meta['block']}.{meta['port']}"

    def message(self, record: Message) -> None:
        name = self.names.get(record.channel_id)
        if name not in self.logger.roles:
            return
        try:
            frame = decode(record.data, copy=False)
        except FrameError:
            return
        rate, first, rows = frame.rate, frame.first, frame.data
        lo = 0 if self.start is None else max(0, int(math.ceil(self.start * rate)) - first)
        hi = len(rows) if self.end is None else max(0, min(len(rows), int(math.ceil(self.end * rate)) - first))
        if hi <= lo:
            return
        first, rows = first + lo, rows[lo:hi]
        self.out.frames += 1
        self.out.duration = max(self.out.duration, (first + len(rows)) / rate)
        self.logger.changes(name, first, rows)
        decimator = self.decimators.get(name)
        if decimator is not None:
            times, rows = decimator.add(first, rows)
        else:
            times = (first + np.arange(len(rows))) / rate
        self._queue(name, times, rows)

    def _queue(self, name: str, times, rows) -> None:
        if not len(times):
            return
        parts = self.pending.setdefault(name, [])
        parts.append((times, np.asarray(rows).reshape(len(rows), -1)))
        if sum(len(t) for t, _ in parts) >= SEND_ROWS or not self.sent:
            self._send(name)

    def _send(self, name: str) -> None:
        parts = self.pending.pop(name, [])
        if not parts:
            return
        times = np.concatenate([t for t, _ in parts])
        rows = np.vstack([r for _, r in parts])
        self.logger.scalars(name, times, rows)
        self.out.scalars += rows.size
        self.sent = True

    def finish(self) -> None:
        for name, decimator in self.decimators.items():
            times, rows = decimator.flush()
            self._queue(name, times, rows)
        for name in list(self.pending):
            self._send(name)
        first = self.start or 0.0
        if self.out.duration > first:
            self.logger.threshold_lines(first, self.out.duration)
        self.out.stream.flush()


def _meta(channel: Channel) -> dict | None:
    """A signal channel's metadata (block, port, rate, width, dtype), or None."""
    parsed = parse_signal_key(channel.topic)
    if parsed is None or channel.message_encoding != MESSAGE_ENCODING:
        return None
    meta = dict(channel.metadata)
    meta.setdefault("block", parsed[1])
    meta.setdefault("port", parsed[2])
    return meta


def _duration(path: Path, facts: GraphFacts, start, end) -> float:
    """Seconds of sample clock to show: from the recording's index if it has one (its
    rehabflow.end metadata), else guessed from the file's size."""
    seconds = None
    try:
        with open(path, "rb") as f:
            for record in make_reader(f).iter_metadata():
                if record.name == "rehabflow.end":
                    seconds = int(record.metadata.get("samples", "0")) / facts.base_rate
    except Exception:     # no summary (cut short): guess below
        seconds = None
    if seconds is None:
        per_second = sum(s.rate * s.width for s in facts.signals.values()) or 1.0
        seconds = path.stat().st_size / (per_second * BYTES_PER_SCALAR)
    stop = seconds if end is None else min(seconds, end)
    return max(stop - (start or 0.0), 1e-9)
