"""Recordings: sessions in MCAP files, and loading them back as numpy arrays.

Layout of a rehabflow recording (format RECORDING_FORMAT):

- profile "rehabflow"; one schema "rehabflow.Frame" (encoding "rehabflow-frame-layout", its
  data the JSON description of the frame header in pipeline/frames.py);
- one channel per signal, topic `rehabflow/<session>/<block>/<port>`, message encoding
  "rehabflow-frame": every message is one frame's bytes exactly as pipeline.frames.encode gives
  them (as sent on the wire). Channel metadata: block, port, rate, width, dtype. Message
  log_time = wall clock (ns since the epoch), publish_time = sample clock (ns since sample 0),
  sequence = the frame's sequence number (low 32 bits);
- a channel `rehabflow/<session>/@params/changes` (JSON messages): parameter changes, each with
  the sample index at which it took effect;
- metadata "rehabflow.recording" (format version, session id, graph, start time, host,
  run options, seeds, versions of the project, numpy, scipy, numba, llvmlite, python),
  "rehabflow.blocks" (a hash of each block type's code), "rehabflow.parameters" (every block's
  resolved parameters), and "rehabflow.end" (samples run, how the run ended);
- attachments: every graph, subsystem and profile file as written (names relative to their
  common folder; "rehabflow.recording" says which is the graph and which the profile) and
  "resolved.yaml", the graph after expansion and ${} resolution.

Chunks are zstd-compressed: EMG-like signals compress little with either codec, but the slow
and piecewise-constant signals most graphs carry (α, intent, commands, trial phase) compress
many times better with zstd than with lz4, at a write cost that stays small next to the graph.
The recorder closes its chunk at least every `flush_seconds` (0.5 s) of wall time, so a
recorder killed with SIGKILL loses at most that much; `load` reads such a file (warning what it
recovered) and `repair` rewrites it whole, with an index.
"""
from __future__ import annotations

import functools
import json
import math
import os
import platform
import queue
import socket
import struct
import threading
import time
import warnings
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from .errors import Loc, UserError
from .frames import (FORMAT_VERSION, HEADER_SIZE, FrameError, decode, encode, parse_signal_key,
                     signal_key)
from .changes import ParamChange
from .runtime import Listener
from .validation import plain_value, resolved_graph

RECORDING_FORMAT = 1
PROFILE = "rehabflow"
SCHEMA_NAME = "rehabflow.Frame"
SCHEMA_ENCODING = "rehabflow-frame-layout"
MESSAGE_ENCODING = "rehabflow-frame"
PARAMS_TOPIC = "@params/changes"
FRAME_LAYOUT = {
    "header_bytes": HEADER_SIZE, "byte_order": "little", "frame_format": FORMAT_VERSION,
    "fields": [["magic", "4s", "RFfr"], ["version", "u16"], ["flags", "u16"], ["seq", "u64"],
               ["first_sample", "i64"], ["count", "u32"], ["width", "u32"], ["rate_hz", "f64"],
               ["dtype", "u8", {"1": "float64", "2": "int64", "3": "bool"}], ["reserved", "7x"]],
    "payload": "count × width samples of dtype, C order",
}


@functools.lru_cache(maxsize=1)
def versions() -> dict:
    out = {"python": platform.python_version()}
    for dist in ("rehabflow", "numpy", "scipy", "numba", "llvmlite", "mcap"):
        try:
            out[dist] = importlib_metadata.version(dist)
        except importlib_metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def default_path(graph_name: str, folder: str | Path = "recordings") -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = Path(folder) / f"{graph_name}-{stamp}.mcap"
    n = 1
    while path.exists():
        n += 1
        path = Path(folder) / f"{graph_name}-{stamp}-{n}.mcap"
    return path


# --------------------------------------------------------------------------- the recorder
class Recorder(Listener):
    """Writes the tapped signals of a session to an MCAP file, frame by frame.

    In-process, consecutive frames of a signal are gathered into messages of up to
    `message_seconds` of samples (a frame is any run of consecutive samples, so this changes
    nothing for a reader) and everything is written out at least every `flush_seconds`.
    Encoding, chunking and compression run on a writer thread, so they overlap the kernels
    (which release the GIL); the session hands it copies through a bounded queue, which slows
    the session down rather than drop anything if the disk falls behind.
    """

    def __init__(self, path, model, run_info: dict | None = None, taps=None, session_id: str = "local",
                 compression: str = "zstd", flush_seconds: float = 0.5,
                 message_seconds: float = 1.0, chunk_size: int = 1 << 20):
        """taps: the signals to record ((block, port) pairs); None records every block output."""
        from mcap.writer import CompressionType, Writer
        self.path = Path(path)
        self.model = model
        self.taps = list(taps) if taps is not None else model.signals()
        self.session_id = session_id
        self.run_info = dict(run_info or {})
        self.flush_seconds = flush_seconds
        self.message_seconds = message_seconds
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._file = open(self.path, "xb")       # never overwrite an existing recording
        except FileExistsError:
            raise UserError(f"{self.path} exists; a recording is never overwritten",
                            loc=Loc(str(self.path)), hint="choose another name with --record OUT") from None
        except OSError as exc:
            raise UserError(f"cannot create {self.path}: {exc.strerror}", loc=Loc(str(self.path))) from None
        codec = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                 "none": CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=codec)
        self._channels: dict = {}
        self._pending: dict = {}
        self._seq: dict = {}
        self._last_flush = time.monotonic()
        self._started = False
        self._queue: queue.Queue = queue.Queue(maxsize=32)
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self.samples = 0
        self.messages = 0

    # -- Listener --
    def begin(self, session) -> None:
        missing = [s for s in self.taps if s not in session.taps]
        if missing:
            raise AssertionError(f"the session does not tap {missing}")
        self.start(session.frame)

    @property
    def started(self) -> bool:
        return self._started

    def start(self, frame: int) -> None:
        """Write the header, channels and metadata (a Session calls it through begin(); a
        recorder fed from the wire calls it itself)."""
        taps = self.taps
        w = self._writer
        w.start(profile=PROFILE, library=f"rehabflow {versions()['rehabflow']}")
        schema = w.register_schema(SCHEMA_NAME, SCHEMA_ENCODING, json.dumps(FRAME_LAYOUT).encode())
        for sig in taps:
            info = self.model.blocks[sig[0]]
            meta = {"block": sig[0], "port": sig[1], "rate": repr(self.model.signal_rate(sig)),
                    "width": str(info.out_widths[sig[1]]), "dtype": info.out_dtypes[sig[1]],
                    "type": info.cls.type}
            self._channels[sig] = w.register_channel(
                topic=signal_key(self.session_id, *sig), message_encoding=MESSAGE_ENCODING,
                schema_id=schema, metadata=meta)
            self._pending[sig] = []
            self._seq[sig] = 0
        params_schema = w.register_schema("rehabflow.ParamChange", "jsonschema", json.dumps({
            "type": "object", "properties": {"sample": {"type": "integer"}, "block": {"type": "string"},
                                             "param": {"type": "string"}, "value": {}}}).encode())
        self._params_channel = w.register_channel(
            topic=f"rehabflow/{self.session_id}/{PARAMS_TOPIC}", message_encoding="json",
            schema_id=params_schema, metadata={})
        self._write_metadata(frame)
        self._started = True
        self._thread = threading.Thread(target=self._write_loop, name="rehabflow-recorder", daemon=True)
        self._thread.start()

    def _send(self, item) -> None:
        if self._failure is not None:
            raise UserError(f"recording to {self.path} failed: {self._failure}", loc=Loc(str(self.path)))
        self._queue.put(item)

    def _write_loop(self) -> None:
        """The writer thread: everything that touches the MCAP writer after the start."""
        while True:
            item = self._queue.get()
            try:
                kind = item[0]
                if kind == "frames":
                    for sig, first, data in item[1]:
                        self._pending[sig].append((first, data))
                    self._write_pending(force=False)
                elif kind == "raw":
                    self._add_raw(*item[1:])
                elif kind == "param":
                    self._add_param(item[1])
                elif kind == "end":
                    self._finish(item[1])
                    return
                now = time.monotonic()
                if now - self._last_flush >= self.flush_seconds:
                    self._write_pending(force=True)
                    self._writer.flush()
                    self._last_flush = now
            except BaseException as exc:      # reported to the session on its next frame
                self._failure = exc
                if item[0] == "end":
                    return

    def _write_metadata(self, frame) -> None:
        model, w = self.model, self._writer
        files = dict(model.flat.files)
        root = _common_root([f for f in files if f != "<graph>"])
        names = {f: (os.path.relpath(f, root) if f != "<graph>" else "graph.yaml") for f in files}
        seeds = {f"{b}.{p.name}": str(getattr(i.inst.p, p.name)) for b, i in model.blocks.items()
                 for p in i.cls.params if "seed" in p.name}
        info = {
            "format": str(RECORDING_FORMAT), "session": self.session_id, "graph": model.name,
            "graph_file": names.get(model.file, "graph.yaml"),
            "profile_file": names.get(model.flat.profile_file, "") if model.flat.profile_file else "",
            "start_time": datetime.now(timezone.utc).isoformat(), "host": socket.gethostname(),
            "base_rate": repr(model.base_rate), "frame": str(frame),
            "run_options": json.dumps(self.run_info), "seeds": json.dumps(seeds),
            "versions": json.dumps(versions()),
        }
        w.add_metadata("rehabflow.recording", info)
        w.add_metadata("rehabflow.blocks", {i.cls.type: i.cls.source_hash() for i in model.blocks.values()})
        w.add_metadata("rehabflow.parameters", {b: json.dumps(v["params"])
                                               for b, v in resolved_graph(model)["blocks"].items()})
        now = time.time_ns()
        for path, text in files.items():
            w.add_attachment(now, now, names[path], "application/yaml", text.encode())
        import yaml
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
        w.add_attachment(now, now, "resolved.yaml", "application/yaml",
                         yaml.dump(resolved_graph(model), Dumper=dumper, sort_keys=False).encode())

    def frame(self, k0: int, n: int, frames: dict) -> None:
        copies = [(sig, first, data.copy()) for sig, (first, data) in frames.items()
                  if sig in self._pending and len(data)]
        self.samples = k0 + n
        self._send(("frames", copies))

    def param_change(self, change: ParamChange) -> None:
        self._send(("param", change))

    def end(self, result) -> None:
        if not self._started:
            self._file.close()
            return
        self._queue.put(("end", result))
        self._thread.join()
        self._file.close()
        if self._failure is not None:
            raise UserError(f"recording to {self.path} failed: {self._failure}", loc=Loc(str(self.path)))

    def _add_param(self, change: ParamChange) -> None:
        t = int(round(change.sample / self.model.base_rate * 1e9))
        body = {"sample": change.sample, "block": change.block, "param": change.param,
                "value": plain_value(change.value)}
        self._writer.add_message(self._params_channel, log_time=time.time_ns(), publish_time=t,
                                 data=json.dumps(body).encode(), sequence=0)

    def _finish(self, result) -> None:
        self._write_pending(force=True)
        self._writer.add_metadata("rehabflow.end", {
            "samples": str(result.samples if result else self.samples),
            "outcome": "complete" if result is not None else "failed",
            "stopped_by_graph": str(bool(result and result.stopped_early)).lower()})
        self._writer.finish()

    # -- writing --
    def _write_pending(self, force: bool) -> None:
        for sig, parts in self._pending.items():
            if not parts:
                continue
            rate = self.model.signal_rate(sig)
            count = sum(len(d) for _, d in parts)
            if not force and count < max(1, self.message_seconds * rate):
                continue
            first = parts[0][0]
            data = parts[0][1] if len(parts) == 1 else np.concatenate([d for _, d in parts])
            self._add_raw(sig, encode(self._seq[sig], first, rate, data), first, rate)
            self._seq[sig] += 1
            parts.clear()

    def write_frame(self, sig, message: bytes, first: int, rate: float, log_time: int | None = None):
        """Record one frame's bytes (as received from the wire) on its signal's channel."""
        self._send(("raw", sig, bytes(message), first, rate, log_time or time.time_ns()))

    def _add_raw(self, sig, message: bytes, first: int, rate: float, log_time: int | None = None):
        seq = int.from_bytes(message[8:16], "little")
        self._writer.add_message(self._channels[sig], log_time=log_time or time.time_ns(),
                                 publish_time=int(round(first / rate * 1e9)), data=message,
                                 sequence=seq & 0xFFFFFFFF)
        self.messages += 1


def _common_root(paths: list[str]) -> str:
    if not paths:
        return "."
    absolute = [os.path.abspath(p) for p in paths]
    return os.path.commonpath([os.path.dirname(p) for p in absolute])


# ------------------------------------------------------------------------------ reading
@dataclass
class Signal:
    """One recorded signal: samples (rows) with their sample indices at the signal's rate."""

    name: str
    rate: float
    data: np.ndarray          # (samples,) for width 1, else (samples, width)
    index: np.ndarray         # int64 sample index of each row
    width: int
    dtype: str
    gaps: list = field(default_factory=list)    # (expected first index, got first index)
    frames: int = 0

    @property
    def t(self) -> np.ndarray:
        """Sample-clock time of each row, seconds."""
        return self.index / self.rate

    @property
    def block(self) -> str:
        return self.name.rsplit(".", 1)[0]

    @property
    def port(self) -> str:
        return self.name.rsplit(".", 1)[1]


@dataclass
class Recording:
    path: str
    session: str
    info: dict                       # metadata "rehabflow.recording"
    signals: dict                    # "block.port" -> Signal
    metadata: dict                   # every metadata record: name -> dict
    attachments: dict                # name -> bytes
    changes: list                    # ParamChange, in sample order
    truncated: bool = False
    recovered: str = ""              # what a truncated file still gave
    messages: int = 0
    chunks: int = 0

    def __getitem__(self, name: str) -> Signal:
        try:
            return self.signals[name]
        except KeyError:
            from .errors import did_you_mean, one_of
            raise UserError(f"{self.path} has no signal '{name}'", loc=Loc(self.path),
                            allowed=one_of(self.signals), hint=did_you_mean(name, self.signals)) from None

    @property
    def graph_name(self) -> str:
        return self.info.get("graph", "?")

    @property
    def base_rate(self) -> float:
        return float(self.info.get("base_rate", "nan"))

    @property
    def run_options(self) -> dict:
        return json.loads(self.info.get("run_options") or "{}")

    @property
    def resolved(self) -> dict:
        import yaml
        return yaml.safe_load(self.attachments.get("resolved.yaml", b"{}")) or {}

    @property
    def duration(self) -> float:
        ends = [(s.index[-1] + 1) / s.rate for s in self.signals.values() if len(s.index)]
        return max(ends, default=0.0)


def load(path) -> Recording:
    """Every signal of a recording as numpy arrays with its sample clock (for notebooks).

    Reads complete files and files cut short by a crash (then `truncated` is set and a warning
    says what was recovered). Raises UserError for a file that is not a rehabflow recording.
    """
    rec = _read(Path(path))
    if rec.truncated:
        warnings.warn(f"{path}: {rec.recovered}", RuntimeWarning, stacklevel=2)
    return rec


_loaded: dict = {}


@dataclass
class _Scan:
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


_MESSAGE_HEAD = struct.Struct("<HIQQ")      # channel id, sequence, log time, publish time


def _chunk_records(chunk) -> list:
    """The records of a chunk, checked against its CRC. Messages are unpacked directly (the
    mcap package's record-by-record stream reads dominate loading otherwise); schemas and
    channels go through the mcap package."""
    from io import BytesIO
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import CRCValidationError
    if chunk.compression == "zstd":
        import zstandard
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r}")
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


def _records(path: Path, scan: _Scan):
    """Every record of an MCAP file in order, chunks opened, damaged chunks skipped; stops
    quietly (noting why in `scan`) where a truncated file ends."""
    from mcap.exceptions import EndOfFile, InvalidMagic, McapError
    from mcap.records import Chunk
    from mcap.stream_reader import CRCValidationError, StreamReader
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if not isinstance(record, Chunk):
                    yield record
                    continue
                scan.chunks += 1
                try:
                    inner = _chunk_records(record)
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


def load_cached(path) -> Recording:
    """load(), once per file and process (replay blocks share one copy of the data)."""
    key = str(Path(path).resolve())
    if key not in _loaded:
        _loaded[key] = _read(Path(path))
    return _loaded[key]


def _read(path: Path) -> Recording:
    from mcap.records import Attachment, Channel, Message, Metadata
    where = Loc(str(path))
    if not path.is_file():
        raise UserError(f"recording not found: {path}", loc=where)
    channels, metadata, attachments, frames, params = {}, {}, {}, {}, []
    messages = bad_frames = 0
    scan = _Scan()
    for record in _records(path, scan):
        if isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            messages += 1
            channel = channels.get(record.channel_id)
            if channel is None:
                continue
            if channel.message_encoding == MESSAGE_ENCODING:
                try:
                    frames.setdefault(record.channel_id, []).append(decode(record.data, copy=False))
                except FrameError:
                    bad_frames += 1
            elif channel.topic.endswith(PARAMS_TOPIC):
                body = json.loads(record.data)
                params.append(ParamChange(int(body["sample"]), body["block"], body["param"], body["value"]))
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            attachments[record.name] = bytes(record.data)
    truncated, problem, chunks = scan.damaged, scan.describe(), scan.chunks
    info = metadata.get("rehabflow.recording")
    if info is None:
        if not channels and truncated:
            raise UserError(f"{path}: nothing readable ({problem})", loc=where)
        raise UserError(f"{path} is an MCAP file but not a rehabflow recording (no rehabflow.recording "
                        "metadata)", loc=where)
    fmt = int(info.get("format", "0"))
    if fmt != RECORDING_FORMAT:
        raise UserError(f"{path} is a recording of format version {fmt}; this build reads version "
                        f"{RECORDING_FORMAT}", loc=where,
                        hint="replay it with the rehabflow version that wrote it (see its metadata)")
    signals = {}
    for cid, channel in channels.items():
        parsed = parse_signal_key(channel.topic)
        if parsed is None or channel.message_encoding != MESSAGE_ENCODING:
            continue
        signals[f"{parsed[1]}.{parsed[2]}"] = _assemble(f"{parsed[1]}.{parsed[2]}", channel,
                                                        frames.get(cid, []))
    rec = Recording(str(path), info.get("session", ""), info, signals, metadata, attachments,
                    sorted(params, key=lambda c: c.sample), truncated, "", messages, chunks)
    if truncated:
        kept = ", ".join(f"{n}: {s.index[-1] + 1 if len(s.index) else 0} samples"
                         for n, s in list(signals.items())[:4])
        more = f" (+{len(signals) - 4} more)" if len(signals) > 4 else ""
        rec.recovered = (f"{problem}; recovered {messages} messages, {rec.duration:.2f} s of sample "
                         f"clock ({kept}{more}); 'rehabflow repair' rewrites it whole")
    if bad_frames:
        rec.recovered += f"; {bad_frames} malformed frames skipped"
    return rec


def _assemble(name, channel, frames) -> Signal:
    meta = channel.metadata
    width = int(meta.get("width", "1"))
    dtype = meta.get("dtype", "float64")
    rate = float(meta.get("rate", "nan"))
    frames = sorted(frames, key=lambda f: f.first)
    gaps, expected = [], None
    for f in frames:
        if expected is not None and f.first != expected:
            gaps.append((expected, f.first))
        expected = f.first + f.count
    np_dtype = np.bool_ if dtype == "bool" else np.dtype(dtype)
    if frames:
        data = np.concatenate([f.data for f in frames]).astype(np_dtype, copy=False)
        if gaps:
            index = np.concatenate([np.arange(f.first, f.first + f.count, dtype=np.int64) for f in frames])
        else:
            index = np.arange(frames[0].first, frames[0].first + len(data), dtype=np.int64)
        rate = frames[0].rate
    else:
        data = np.zeros((0, width), np_dtype)
        index = np.zeros(0, np.int64)
    return Signal(name, rate, data[:, 0] if width == 1 else data, index, width, dtype, gaps, len(frames))


# ------------------------------------------------------------------------------- repair
def repair(path, out=None) -> tuple[Path, Recording]:
    """Rewrite a (truncated) recording whole, with chunk and message indexes and a summary."""
    from mcap.records import Attachment, Channel, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer
    path = Path(path)
    rec = _read(path)        # validates that it is a rehabflow recording
    out = Path(out) if out else path.with_name(path.stem + "-repaired.mcap")
    try:
        target = open(out, "xb")
    except FileExistsError:
        raise UserError(f"{out} exists; a recording is never overwritten", loc=Loc(str(out)),
                        hint="give another output with -o") from None
    with target:
        writer = Writer(target, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=f"rehabflow {versions()['rehabflow']} (repaired)")
        schema_ids, channel_ids = {}, {}
        for record in _records(path, _Scan()):    # everything before the damage is kept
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
        if rec.truncated and "rehabflow.end" not in rec.metadata:
            writer.add_metadata("rehabflow.end", {"samples": str(int(round(rec.duration * rec.base_rate))),
                                                  "outcome": "repaired after a crash",
                                                  "stopped_by_graph": "false"})
        writer.finish()
    return out, rec
# --------------------------------------------------------------------------------- diff
@dataclass
class ChannelDiff:
    name: str
    status: str                 # "same", "differs", "only in A", "only in B", "shape"
    first_sample: int | None = None     # index (at the signal's rate) of the first difference
    first_time: float | None = None
    max_abs: float = 0.0
    count: int = 0              # differing samples


def diff(a: Recording, b: Recording, tolerance: float = 0.0) -> tuple[list[ChannelDiff], str | None]:
    """Compare two recordings channel by channel; also name where the divergence starts.

    The origin is the differing channel whose first difference comes earliest in sample-clock
    time; ties go to the block earliest in the recorded sorted order (upstream first), so a
    change that propagates down a chain is traced to the block that changed.
    """
    out = []
    for name in sorted(set(a.signals) | set(b.signals)):
        if name not in b.signals:
            out.append(ChannelDiff(name, "only in A"))
            continue
        if name not in a.signals:
            out.append(ChannelDiff(name, "only in B"))
            continue
        sa, sb = a.signals[name], b.signals[name]
        n = min(len(sa.data), len(sb.data))
        da = sa.data[:n].reshape(n, -1).astype(np.float64)
        db = sb.data[:n].reshape(n, -1).astype(np.float64)
        if da.shape[1] != db.shape[1] or sa.rate != sb.rate:
            out.append(ChannelDiff(name, "shape", 0, 0.0))
            continue
        delta = np.abs(da - db)
        bad = ~((delta <= tolerance) | (np.isnan(da) & np.isnan(db)))
        rows = np.flatnonzero(bad.any(axis=1))
        if len(sa.data) != len(sb.data) and not rows.size:
            rows = np.array([n])
        if rows.size:
            first = int(rows[0])
            idx = int(sa.index[first]) if first < len(sa.index) else int(sb.index[first])
            finite = delta[np.isfinite(delta)]
            out.append(ChannelDiff(name, "differs", idx, idx / sa.rate,
                                   float(finite.max()) if finite.size else math.inf, int(rows.size)))
        else:
            out.append(ChannelDiff(name, "same"))
    order = {blk: i for i, blk in enumerate(a.resolved.get("order", []))}
    differing = [d for d in out if d.status == "differs"]
    origin = None
    if differing:
        first = min(differing, key=lambda d: (d.first_time, order.get(d.name.rsplit(".", 1)[0], 1 << 30)))
        origin = first.name
    return out, origin
