"""Writing a session to an MCAP recording: the `Recorder` (a session Listener) and `default_path`.

The layout written is the one pipeline/recording/format.py describes. Encoding, chunking and
compression run on a writer thread; the recorder closes its chunk at least every
`flush_seconds`, so a recorder killed mid-session loses at most that much.
"""
from __future__ import annotations

import json
import os
import queue
import socket
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from ..changes import ParamChange
from ..errors import Loc, UserError
from ..frames import TIMING_COLUMNS, decode, devices_key, encode, signal_key, timing_key
from ..runtime import Listener
from ..runtime.ending import Ending
from ..validation import plain_value, resolved_graph
from .foxglove import FoxgloveChannels
from .format import (EVENTS_TOPIC, FRAME_LAYOUT, MESSAGE_ENCODING, PARAMS_TOPIC, PROFILE,
                     RECORDING_FORMAT, SCHEMA_ENCODING, SCHEMA_NAME, versions)


def default_path(graph_name: str, folder: str | Path = "recordings") -> Path:
    """recordings/<graph>-<date>-<time>.mcap, numbered -2, -3, … when that name is taken."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = Path(folder) / f"{graph_name}-{stamp}.mcap"
    n = 1
    while path.exists():
        n += 1
        path = Path(folder) / f"{graph_name}-{stamp}-{n}.mcap"
    return path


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
                 message_seconds: float = 1.0, chunk_size: int = 1 << 20, foxglove: bool = False):
        """taps: the signals to record ((block, port) pairs); None records every block output;
        foxglove: also write each signal's samples as JSON, which Foxglove and other MCAP viewers
        plot (pipeline/recording/foxglove.py; one message per sample, so it costs the writer
        thread a few µs per sample)."""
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
        self._timing_channels: dict = {}     # node -> channel of its frame timing
        self._events_channel = None          # the I/O blocks' events (registered with the first)
        self._device_channels: dict = {}     # node -> channel of its devices' state
        self._devices: dict = {}             # node -> the state last written
        self._pending: dict = {}
        self._seq: dict = {}
        self._last_flush = time.monotonic()
        self._started = False
        self._queue: queue.Queue = queue.Queue(maxsize=32)
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self.samples = 0
        self.messages = 0
        self.foxglove = foxglove
        self._foxglove = None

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
        self._frame_schema, self.frame_samples = schema, int(frame)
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
        if self.foxglove:
            signals = {f"{b}.{p}": (self.model.signal_rate((b, p)), self.model.blocks[b].out_widths[p])
                       for b, p in taps}
            self._foxglove = FoxgloveChannels(w, signals, time.time_ns())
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
                elif kind == "timing":
                    self._add_timing(*item[1:])
                elif kind == "event":
                    self._add_event(item[1])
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

    def event(self, event: dict) -> None:
        self._send(("event", dict(event)))

    def timing(self, node: str, first_frame: int, rows, devices: dict) -> None:
        self._send(("timing", node, first_frame, np.array(rows, dtype=np.float64), dict(devices)))

    def discard(self) -> None:
        """The run never started: close the file and remove it (it holds nothing)."""
        self._file.close()
        self.path.unlink(missing_ok=True)

    def end(self, result) -> None:
        if not self._started:
            self.discard()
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

    def _add_event(self, event: dict) -> None:
        if self._events_channel is None:
            self._events_channel = self._writer.register_channel(
                topic=f"rehabflow/{self.session_id}/{EVENTS_TOPIC}", message_encoding="json",
                schema_id=0, metadata={})
        sample = int(event.get("sample", 0))
        self._writer.add_message(self._events_channel, log_time=time.time_ns(),
                                 publish_time=int(round(sample / self.model.base_rate * 1e9)),
                                 data=json.dumps(event, default=str).encode(), sequence=0)

    def _add_timing(self, node: str, first_frame: int, rows: np.ndarray, devices: dict) -> None:
        """A node's frame timing, on its own channel (registered when its first rows come), and
        its devices' state when it changed (JSON, on another)."""
        channel = self._timing_channels.get(node)
        frames_per_second = self.model.base_rate / self.frame_samples
        if channel is None:
            channel = self._writer.register_channel(
                topic=timing_key(self.session_id, node), message_encoding=MESSAGE_ENCODING,
                schema_id=self._frame_schema,
                metadata={"node": node, "columns": ",".join(TIMING_COLUMNS), "width": str(len(TIMING_COLUMNS)),
                          "rate": repr(frames_per_second), "dtype": "float64"})
            self._timing_channels[node] = channel
        message = encode(first_frame, first_frame, frames_per_second, rows)
        publish = int(round(first_frame / frames_per_second * 1e9))
        self._writer.add_message(channel, log_time=time.time_ns(), publish_time=publish,
                                 data=message, sequence=first_frame & 0xFFFFFFFF)
        if devices and devices != self._devices.get(node):
            self._devices[node] = devices
            if node not in self._device_channels:
                self._device_channels[node] = self._writer.register_channel(
                    topic=devices_key(self.session_id, node), message_encoding="json",
                    schema_id=0, metadata={"node": node})
            body = {"frame": first_frame + len(rows), "devices": devices}
            self._writer.add_message(self._device_channels[node], log_time=time.time_ns(), publish_time=publish,
                                     data=json.dumps(body, default=str).encode(), sequence=0)

    def _finish(self, result) -> None:
        self._write_pending(force=True)
        # the last chunk reaches the file before the end record: a file cut short never
        # carries an end record claiming more than it holds
        self._writer.flush()
        ending = result.ending if result is not None else Ending("failed", "the session failed")
        self._writer.add_metadata("rehabflow.end", {
            "samples": str(result.samples if result else self.samples),
            "outcome": ending.outcome, "message": ending.message,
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
        if self._foxglove is not None:
            self._foxglove.add(f"{sig[0]}.{sig[1]}", first, decode(message, copy=False).data)


def _common_root(paths: list[str]) -> str:
    """The folder holding every graph file (attachment names are relative to it)."""
    if not paths:
        return "."
    absolute = [os.path.abspath(p) for p in paths]
    return os.path.commonpath([os.path.dirname(p) for p in absolute])
