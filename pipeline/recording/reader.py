"""Loading a recording back as numpy arrays: `load`, `load_cached`, `Recording`, `Signal`.

Reading needs numpy and mcap only (not the compiler, the runtime or numba), so a notebook or a
tool that only looks at recordings starts fast.
"""
from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Attachment, Channel, Message, Metadata

from ..changes import ParamChange
from ..errors import Loc, UserError, did_you_mean, one_of
from ..frames import FrameError, decode, parse_signal_key, parse_timing_key
from .chunks import Scan, records
from .format import DEVICES_TOPIC, EVENTS_TOPIC, MESSAGE_ENCODING, PARAMS_TOPIC, RECORDING_FORMAT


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
class Recording(Mapping):
    """A loaded recording: a mapping of signal names ("block.port") to `Signal`s, with the
    session's metadata, attachments and parameter changes beside it.

    `rec["lp.out"]`, `for name in rec`, `"lp.out" in rec`, `len(rec)`, `rec.items()` work as on
    a dict (`rec.signals` is that dict); an unknown name is a UserError naming the closest one.
    """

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
    #: a live run's frame timing per node: a Signal of rows (start lateness s, TET s, overrun)
    #: indexed by frame (its rate: frames per second)
    timing: dict = field(default_factory=dict)
    #: what the I/O blocks reported (limit hits, arming, device errors): dicts with kind, block,
    #: sample, in the order they came
    events: list = field(default_factory=list)
    #: a live run's devices' state per node, each time it changed: {"frame": …, "devices": …}
    devices: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> Signal:
        try:
            return self.signals[name]
        except KeyError:
            raise UserError(f"{self.path} has no signal '{name}'", loc=Loc(self.path),
                            allowed=one_of(self.signals), hint=did_you_mean(name, self.signals)) from None

    def __iter__(self):
        return iter(self.signals)

    def __len__(self) -> int:
        return len(self.signals)

    # Mapping's own `in` and get() expect a KeyError from __getitem__, which raises UserError
    def __contains__(self, name) -> bool:
        return name in self.signals

    def get(self, name, default=None):
        return self.signals.get(name, default)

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
        import yaml      # here: only this property needs it, and reading stays numpy and mcap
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
    rec = read_recording(Path(path))
    if rec.truncated:
        warnings.warn(f"{path}: {rec.recovered}", RuntimeWarning, stacklevel=2)
    return rec


_loaded: dict = {}


def load_cached(path) -> Recording:
    """load(), once per file and process (replay blocks share one copy of the data)."""
    key = str(Path(path).resolve())
    if key not in _loaded:
        _loaded[key] = read_recording(Path(path))
    return _loaded[key]


def read_recording(path: Path) -> Recording:
    """The recording at `path`, without a warning for a damaged file (`truncated` and
    `recovered` say what was met; load() warns, repair reports it itself)."""
    if not path.is_file():
        raise UserError(f"recording not found: {path}", loc=Loc(str(path)))
    scan = Scan()
    contents = _Contents.read(path, scan)
    info = _recording_info(path, contents, scan)
    signals, timing = {}, {}
    for cid, channel in contents.channels.items():
        if channel.message_encoding != MESSAGE_ENCODING:
            continue
        parsed, node = parse_signal_key(channel.topic), parse_timing_key(channel.topic)
        if parsed is not None:
            name = f"{parsed[1]}.{parsed[2]}"
            signals[name] = _assemble(name, channel, contents.frames.get(cid, []))
        elif node is not None:
            timing[node[1]] = _assemble(f"@timing/{node[1]}", channel, contents.frames.get(cid, []))
    rec = Recording(str(path), info.get("session", ""), info, signals, contents.metadata,
                    contents.attachments, sorted(contents.params, key=lambda c: c.sample),
                    scan.damaged, "", contents.messages, scan.chunks, timing, contents.events,
                    contents.devices)
    if scan.damaged:
        kept = ", ".join(f"{n}: {s.index[-1] + 1 if len(s.index) else 0} samples"
                         for n, s in list(signals.items())[:4])
        more = f" (+{len(signals) - 4} more)" if len(signals) > 4 else ""
        rec.recovered = (f"{scan.describe()}; recovered {contents.messages} messages, {rec.duration:.2f} s "
                         f"of sample clock ({kept}{more}); 'rehabflow repair' rewrites it whole")
    if contents.bad_frames:
        rec.recovered += f"; {contents.bad_frames} malformed frames skipped"
    return rec


@dataclass
class _Contents:
    """The records of a file sorted by kind, frames decoded (still per channel)."""

    channels: dict = field(default_factory=dict)       # channel id -> Channel
    metadata: dict = field(default_factory=dict)       # name -> dict
    attachments: dict = field(default_factory=dict)    # name -> bytes
    frames: dict = field(default_factory=dict)         # channel id -> [Frame]
    params: list = field(default_factory=list)         # ParamChange, in file order
    events: list = field(default_factory=list)         # the I/O blocks' events (dicts), in file order
    devices: dict = field(default_factory=dict)        # node -> [its devices' state when it changed]
    messages: int = 0
    bad_frames: int = 0

    @classmethod
    def read(cls, path: Path, scan: Scan) -> _Contents:
        out = cls()
        for record in records(path, scan):
            if isinstance(record, Channel):
                out.channels[record.id] = record
            elif isinstance(record, Message):
                out._add_message(record)
            elif isinstance(record, Metadata):
                out.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                out.attachments[record.name] = bytes(record.data)
        return out

    def _add_message(self, record: Message) -> None:
        self.messages += 1
        channel = self.channels.get(record.channel_id)
        if channel is None:
            return
        if channel.message_encoding == MESSAGE_ENCODING:
            try:
                self.frames.setdefault(record.channel_id, []).append(decode(record.data, copy=False))
            except FrameError:
                self.bad_frames += 1
        elif channel.topic.endswith(PARAMS_TOPIC):
            body = json.loads(record.data)
            self.params.append(ParamChange(int(body["sample"]), body["block"], body["param"], body["value"]))
        elif channel.topic.endswith(EVENTS_TOPIC):
            self.events.append(json.loads(record.data))
        elif DEVICES_TOPIC in channel.topic:
            node = channel.topic.rsplit("/", 1)[-1]
            self.devices.setdefault(node, []).append(json.loads(record.data))


def _recording_info(path: Path, contents: _Contents, scan: Scan) -> dict:
    """The "rehabflow.recording" metadata, or the UserError that says why this file is none."""
    where = Loc(str(path))
    info = contents.metadata.get("rehabflow.recording")
    if info is None:
        if not contents.channels and scan.damaged:
            raise UserError(f"{path}: nothing readable ({scan.describe()})", loc=where)
        raise UserError(f"{path} is an MCAP file but not a rehabflow recording (no rehabflow.recording "
                        "metadata)", loc=where)
    fmt = int(info.get("format", "0"))
    if fmt != RECORDING_FORMAT:
        raise UserError(f"{path} is a recording of format version {fmt}; this build reads version "
                        f"{RECORDING_FORMAT}", loc=where,
                        hint="replay it with the rehabflow version that wrote it (see its metadata)")
    return info


def _assemble(name, channel, frames) -> Signal:
    """One signal from its channel's frames: in sample order, gaps noted, one array."""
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
