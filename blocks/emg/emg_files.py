"""EMG recordings on disk, for the file backend of emg_source (and, through it, calibration).

    .npz   `signal` (samples × channels, or 1-D for one channel) and `fs` (Hz), as np.savez writes
    .npy   one array (samples × channels, or 1-D); its rate is given separately
    .csv   one column per channel, one row per sample, comma-separated; an optional first row of
           column names (the channels' names)
    .edf   EDF or EDF+C (16 bit) and BDF or BDF+C (BioSemi, 24 bit), read with edfio: each signal
    .bdf   is a channel named by its label, at its own rate, in its physical dimension
    .xdf   a Lab Streaming Layer recording (LabRecorder), read with pyxdf: one of its streams, its
           channels named by the <label>s of the stream's channel metadata, at the stream's
           nominal rate (the time stamps are not used: samples play in the order recorded)
    .h5    an OpenSignals (PLUX) HDF5 file, read with h5py: a group per device (its MAC address)
           with `raw/channel_N` datasets of ADC counts and the device's `sampling rate` and
           `resolution` attributes; a channel is named `channel_N` or by its `label`

Units: the samples come out in volts. .npz, .npy and .csv hold volts. EDF/BDF: the signal's
physical dimension (V, mV, uV or µV, nV). XDF: each channel's <unit> (volts, millivolts,
microvolts, nanovolts or their symbols); a channel whose metadata gives no unit is taken to be
in microvolts, the unit XDF's metadata conventions prefer for EEG-like (ExG) streams (if such
a stream is in fact in volts, gain: 1e6 undoes the assumption). OpenSignals:
EMG sensor channels of PLUX biosignalsplux devices, mV = raw · 3.0 / 2^bits − 1.5 (the EMG
sensor's transfer function: VCC 3 V, gain 1000), bits from the device's `resolution`.

Choosing: `channel` is a channel's name or its 1-based index in the file (in the stream, for
XDF; in the device, for OpenSignals), or a list of these; without it every channel is read, and
they must share one rate. `stream` is an XDF stream's name or type, or an OpenSignals device's
MAC address (its group's name); it is needed only when the file holds several.

Every problem is a ParamError naming the file and what is wrong: missing, unreadable or truncated,
the wrong keys or shape, non-numeric cells, NaN or infinite samples, no rate, a rate that differs
from the block's (unless resampling was asked for, with scipy.signal.resample_poly at load time),
a channel or stream that is not there (the error lists those that are), a unit that cannot be
converted to volts, an optional reader package that is not installed (the error names the extra).
"""
from __future__ import annotations

import csv
import importlib
import logging
import math
import warnings
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable

import numpy as np

from pipeline.block import ParamError

FORMATS = (".npz", ".npy", ".csv", ".edf", ".bdf", ".xdf", ".h5")
EXTRA = "emg-files"          # the pyproject extra with the optional readers
READERS = {".edf": "edfio", ".bdf": "edfio", ".xdf": "pyxdf", ".h5": "h5py"}

VOLTS_PER_UNIT = {
    "v": 1.0, "volt": 1.0, "volts": 1.0,
    "mv": 1e-3, "millivolt": 1e-3, "millivolts": 1e-3,
    "uv": 1e-6, "µv": 1e-6, "μv": 1e-6, "microvolt": 1e-6, "microvolts": 1e-6,
    "nv": 1e-9, "nanovolt": 1e-9, "nanovolts": 1e-9,
}
UNITS_ALLOWED = "a voltage: V, mV, uV (µV), nV, or volts, millivolts, microvolts, nanovolts"
XDF_ASSUMED_UNIT = "microvolts"
LISTED = 16                   # channels or streams shown in an error, at most


@dataclass
class Channel:
    """One channel of a recording file, as the file describes it.

    `samples` are as stored; `to_volts` converts them, or is None when the file's unit cannot be
    converted (`unit_problem` then says why)."""

    name: str                 # what `channel:` matches ("" for a file that names no channels)
    rate: float | None        # Hz; None: the file holds no rate
    unit: str                 # the unit as the file gives it, for messages
    samples: np.ndarray
    to_volts: Callable[[np.ndarray], np.ndarray] | None
    label: str = ""           # a second name that `channel:` matches (OpenSignals' label)
    unit_problem: str = ""

    def shown(self, index: int) -> str:
        names = " / ".join(repr(n) for n in (self.name, self.label) if n)
        rate = f", {self.rate:g} Hz" if self.rate else ""
        return f"{index} {names}".rstrip() + f" ({self.unit or 'no unit'}{rate})"


@dataclass
class Stream:
    """A group of channels recorded together: an XDF stream, an OpenSignals device, or the
    whole file for the formats that hold one group."""

    name: str
    kind: str                 # XDF's stream type; "" where there is none
    channels: list[Channel]
    problem: str = ""         # why this stream cannot be played (a marker stream, no rate, …)

    def shown(self) -> str:
        kind = f", type {self.kind!r}" if self.kind else ""
        rates = sorted({c.rate for c in self.channels if c.rate})
        rate = f", {', '.join(f'{r:g}' for r in rates)} Hz" if rates else ""
        count = f"{len(self.channels)} channel{'s' if len(self.channels) != 1 else ''}"
        return f"{self.name!r} ({count}{kind}{rate})"


def read_recording(file: str, fs: float = 0.0, param: str = "file", channel=None,
                   stream: str = "") -> tuple[np.ndarray, float | None]:
    """(signal in volts as samples × channels float64, its rate in Hz or None if the file has none)."""
    if not file:
        raise ParamError(param, "no file given", "a recording: " + ", ".join(FORMATS))
    path = Path(file)
    shown = str(path) if path.is_absolute() else f"{file} (in {Path.cwd()})"
    if path.suffix.lower() not in FORMATS:
        raise ParamError(param, f"{file}: unknown recording format '{path.suffix}'",
                         "a recording: " + ", ".join(FORMATS))
    if not path.is_file():
        raise ParamError(param, f"{shown}: no such file", "an existing recording file")
    streams = _read_streams(path, path.suffix.lower(), param)
    chosen = _pick_channels(_pick_stream(streams, stream, path), channel, path)
    signal, file_fs = _in_volts(chosen, path)
    _refuse_nonfinite(signal, path, param)
    if file_fs is not None and fs and not math.isclose(fs, file_fs, rel_tol=1e-12):
        raise ParamError("fs", f"{path}: the file says fs = {file_fs:g} Hz, the block says {fs:g} Hz",
                         f"fs: 0 (use the file's), or fs: {file_fs:g}")
    return signal, (file_fs if file_fs is not None else (fs or None))


def segment(signal: np.ndarray, file_fs: float | None, start: float, end: float, file: str) -> np.ndarray:
    """Samples round(start·fs) … round(end·fs) − 1 of the recording (end 0: to its last sample)."""
    if not (start or end):
        return signal
    rate = _rate_of(file_fs, file)
    n = len(signal)
    seconds = n / rate
    first, last = int(round(start * rate)), (int(round(end * rate)) if end else n)
    if first >= n:
        raise ParamError("start", f"{file}: start {start:g} s is past the recording's end ({seconds:g} s)",
                         f"start < {seconds:g} s")
    if last > n:
        raise ParamError("end", f"{file}: end {end:g} s is past the recording's end ({seconds:g} s)",
                         f"end ≤ {seconds:g} s, or end: 0 (to the end)")
    if last <= first:
        raise ParamError("end", f"{file}: end {end:g} s is not after start {start:g} s",
                         f"end > {start:g} s, or end: 0 (to the end)")
    return np.ascontiguousarray(signal[first:last])


def resample_ratio(file_fs: float, rate: float) -> tuple[int, int] | None:
    """(up, down) with rate = file_fs · up / down exactly, or None if there is no small ratio."""
    ratio = Fraction(rate).limit_denominator(100_000) / Fraction(file_fs).limit_denominator(100_000)
    if ratio.numerator > 100_000 or ratio.denominator > 100_000:
        return None
    if not math.isclose(file_fs * ratio.numerator / ratio.denominator, rate, rel_tol=1e-12):
        return None
    return ratio.numerator, ratio.denominator


def at_rate(signal: np.ndarray, file_fs: float | None, rate: float, resample: bool, file: str,
            param: str = "file") -> np.ndarray:
    """The signal at `rate`: as it is if the rates agree; resampled (polyphase) if asked."""
    file_fs = _rate_of(file_fs, file)
    if math.isclose(file_fs, rate, rel_tol=1e-12):
        return signal
    if not resample:
        raise ParamError(param, f"{file} is sampled at {file_fs:g} Hz but this block runs at {rate:g} Hz",
                         f"resample: true (resampled at load time), or a block rate of {file_fs:g} Hz")
    ratio = resample_ratio(file_fs, rate)
    if ratio is None:
        raise ParamError("resample", f"{file}: {file_fs:g} Hz → {rate:g} Hz is not a ratio of small integers",
                         "rates with a rational ratio, e.g. 1000 → 2000 Hz")
    from scipy.signal import resample_poly  # lazily: scipy.signal takes ~1 s to import
    up, down = ratio
    return np.ascontiguousarray(resample_poly(signal, up, down, axis=0))


def _rate_of(file_fs: float | None, file: str) -> float:
    if file_fs is None:
        raise ParamError("fs", f"{file}: this format holds no sample rate", "fs: the file's rate in Hz")
    return file_fs


# ------------------------------------------------------------------ picking streams and channels
def _pick_stream(streams: list[Stream], wanted: str, path: Path) -> Stream:
    """The stream named (by name or type) by `wanted`, or the file's only one."""
    listed = _listing([s.shown() for s in streams])
    if not wanted:
        if len(streams) > 1:
            if path.suffix.lower() == ".h5":
                raise ParamError("stream", f"{path} holds {len(streams)} devices: {listed}",
                                 "stream: the MAC address of one of them")
            raise ParamError("stream", f"{path} holds {len(streams)} streams: {listed}",
                             "stream: the name or type of one of them")
        chosen = streams[0]
    elif path.suffix.lower() not in (".xdf", ".h5"):
        raise ParamError("stream", f"{path}: a {path.suffix} file has no streams to choose from",
                         "no stream (only .xdf and OpenSignals .h5 files have streams)")
    else:
        chosen = _one_stream(streams, wanted, path, listed)
    if chosen.problem:
        raise ParamError("stream", f"{path}: stream {chosen.name!r} {chosen.problem}",
                         f"a stream of regularly sampled numbers: {listed}")
    return chosen


def _one_stream(streams: list[Stream], wanted: str, path: Path, listed: str) -> Stream:
    for field in ("name", "kind"):
        found = [s for s in streams if getattr(s, field) == wanted]
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            what = "name" if field == "name" else "type"
            raise ParamError("stream", f"{path}: {len(found)} streams have the {what} {wanted!r}: "
                             f"{_listing([s.shown() for s in found])}", "a name that only one stream has")
    if path.suffix.lower() == ".h5":
        raise ParamError("stream", f"{path} has no device {wanted!r}; it holds {listed}",
                         "stream: the MAC address of one of them")
    raise ParamError("stream", f"{path} has no stream named {wanted!r} (or of that type); it holds {listed}",
                     "stream: the name or type of one of them")


def _pick_channels(stream: Stream, wanted, path: Path) -> list[tuple[int, Channel]]:
    """(1-based index, channel) of each channel asked for; every channel if none is."""
    channels = stream.channels
    if not channels:
        raise ParamError("file", f"{path}: no channels", "a recording with at least one channel")
    if wanted is None:
        return list(enumerate(channels, start=1))
    items = list(wanted) if isinstance(wanted, (list, tuple)) else [wanted]
    if not items or not all(_is_pick(item) for item in items):
        raise ParamError("channel", f"expected a channel's name or 1-based index (or a list of them), "
                         f"got {wanted!r}", "a name (text), an index (1, 2, …), or a list of them")
    return [_one_channel(channels, item, path) for item in items]


def _is_pick(item) -> bool:
    if isinstance(item, str):
        return bool(item)
    return isinstance(item, (int, np.integer)) and not isinstance(item, (bool, np.bool_))


def _one_channel(channels: list[Channel], wanted, path: Path) -> tuple[int, Channel]:
    listed = _listing([c.shown(i) for i, c in enumerate(channels, start=1)])
    if not isinstance(wanted, str):
        if not 1 <= wanted <= len(channels):
            raise ParamError("channel", f"{path} has no channel {wanted}: it has {len(channels)} "
                             f"({listed})", f"an index 1 … {len(channels)}, or a channel's name")
        return int(wanted), channels[wanted - 1]
    found = [(i, c) for i, c in enumerate(channels, start=1) if wanted in (c.name, c.label)]
    if not found:
        raise ParamError("channel", f"{path} has no channel named {wanted!r}; its channels: {listed}",
                         "a channel's name or its 1-based index, as listed")
    if len(found) > 1:
        raise ParamError("channel", f"{path}: channels {', '.join(str(i) for i, _ in found)} are all "
                         f"named {wanted!r}", "the channel's 1-based index")
    return found[0]


def _in_volts(chosen: list[tuple[int, Channel]], path: Path) -> tuple[np.ndarray, float | None]:
    """The chosen channels side by side in volts, and their common rate."""
    rates = {c.rate for _, c in chosen}
    if len(rates) > 1:
        raise ParamError("channel", f"{path}: the channels have different rates: "
                         f"{_listing([c.shown(i) for i, c in chosen])}",
                         "channel: channels of one rate (a name, an index or a list)")
    lengths = {len(c.samples) for _, c in chosen}
    if len(lengths) > 1:
        raise ParamError("channel", f"{path}: the channels have different lengths ({sorted(lengths)} samples)",
                         "channels recorded together")
    columns = []
    for index, ch in chosen:
        if ch.to_volts is None:
            raise ParamError("channel", f"{path}: channel {ch.shown(index)}: {ch.unit_problem}", UNITS_ALLOWED)
        columns.append(np.asarray(ch.to_volts(ch.samples), dtype=np.float64))
    signal = np.ascontiguousarray(np.column_stack(columns))
    if signal.shape[0] == 0:
        raise ParamError("file", f"{path}: no samples (shape {signal.shape})", "at least one sample")
    return signal, rates.pop()


def _listing(items: list[str]) -> str:
    more = f", … ({len(items) - LISTED} more)" if len(items) > LISTED else ""
    return ", ".join(items[:LISTED]) + more


def _scale(unit: str, problem: str = "") -> tuple[Callable | None, str]:
    """(samples → volts, or None) and why not, for a unit as text."""
    factor = VOLTS_PER_UNIT.get(unit.strip().lower())
    if factor is None:
        return None, problem or (f"the unit {unit!r} is not a voltage" if unit.strip()
                                 else "the file gives no unit")
    return (lambda x: np.asarray(x, dtype=np.float64) * factor), ""   # float32 samples: no float32 product


# ------------------------------------------------------------------------------ the formats
def _read_streams(path: Path, suffix: str, param: str) -> list[Stream]:
    if suffix in (".npz", ".npy", ".csv"):
        return [_array_stream(path, suffix, param)]
    module = _optional(READERS[suffix], suffix)
    if suffix in (".edf", ".bdf"):
        return [_read_edf(module, path, suffix == ".bdf", param)]
    if suffix == ".xdf":
        return _read_xdf(module, path, param)
    return _read_opensignals(module, path, param)


def _optional(name: str, suffix: str):
    """An optional reader package, imported when a file of its format is read."""
    try:
        return importlib.import_module(name)
    except ImportError:
        raise ParamError("file", f"reading {suffix} files needs the '{name}' package, which is not installed",
                         f"pip install 'rehabflow[{EXTRA}]' (edfio, pyxdf and h5py)") from None


def _array_stream(path: Path, suffix: str, param: str) -> Stream:
    names: list[str] = []
    if suffix == ".npz":
        signal, file_fs = _read_npz(path, param)
    elif suffix == ".npy":
        signal, file_fs = _read_npy(path, param), None
    else:
        (signal, names), file_fs = _read_csv(path, param), None
    signal = _as_samples(signal, path, param)
    names = names if len(names) == signal.shape[1] else [""] * signal.shape[1]
    return Stream("", "", [Channel(name.strip(), file_fs, "V", signal[:, j], lambda x: x)
                           for j, name in enumerate(names)])


def _read_npz(path: Path, param: str):
    try:
        with np.load(path, allow_pickle=False) as archive:
            keys = list(archive.files)
            missing = [k for k in ("signal", "fs") if k not in keys]
            if missing:
                raise ParamError(param, f"{path}: no {' and no '.join(repr(m) for m in missing)} in the "
                                 f"archive (it holds {', '.join(map(repr, keys)) or 'nothing'})",
                                 "an .npz with 'signal' (samples × channels) and 'fs' (Hz)")
            signal, fs = archive["signal"], archive["fs"]
    except ParamError:
        raise
    except Exception as exc:
        raise ParamError(param, f"{path}: not a readable .npz archive ({type(exc).__name__}: {exc})",
                         "an .npz written by numpy.savez") from None
    if fs.size != 1 or fs.dtype.kind not in "iuf":
        raise ParamError(param, f"{path}: 'fs' must be one number (Hz), got an array of shape {fs.shape} "
                         f"and dtype {fs.dtype}", "fs: a positive number")
    fs = float(fs.reshape(()))
    if not (math.isfinite(fs) and fs > 0):
        raise ParamError(param, f"{path}: 'fs' = {fs:g} is not a positive rate", "fs: a positive number")
    return signal, fs


def _read_npy(path: Path, param: str):
    try:
        return np.load(path, allow_pickle=False)
    except Exception as exc:
        raise ParamError(param, f"{path}: not a readable .npy array ({type(exc).__name__}: {exc})",
                         "an .npy written by numpy.save") from None


def _read_csv(path: Path, param: str) -> tuple[np.ndarray, list[str]]:
    """(values, the column names of a header row, or [])."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamError(param, f"{path}: cannot read it as text ({exc})", "a UTF-8 CSV file") from None
    rows = [(n, row) for n, row in enumerate(csv.reader(text.splitlines()), start=1)
            if row and any(cell.strip() for cell in row)]
    names = []
    if rows and not _numeric(rows[0][1][0]):
        names, rows = rows[0][1], rows[1:]    # a header of column names
    if not rows:
        raise ParamError(param, f"{path}: no samples", "one row per sample, one column per channel")
    width = len(rows[0][1])
    values = np.empty((len(rows), width))
    for i, (line, row) in enumerate(rows):
        if len(row) != width:
            raise ParamError(param, f"{path}:{line}: {len(row)} columns, but the first row has {width}",
                             "the same number of columns (channels) on every row")
        for j, cell in enumerate(row):
            try:
                values[i, j] = float(cell)
            except ValueError:
                raise ParamError(param, f"{path}:{line}: column {j + 1} is {cell.strip()!r}, not a number",
                                 "numbers, one column per channel") from None
    return values, names


def _numeric(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def _read_edf(edfio, path: Path, bdf: bool, param: str) -> Stream:
    """EDF/BDF: edfio's physical values, in each signal's physical dimension."""
    kind, a_kind = ("BDF", "a BDF") if bdf else ("EDF", "an EDF")
    with open(path, "rb") as f:
        header = f.read(256)
    expected = b"\xffBIOSEMI" if bdf else b"0       "
    if header[:8] != expected:
        raise ParamError(param, f"{path}: not {a_kind} file (its header does not start as {a_kind} "
                         f"header does)", f"{a_kind} file, or the suffix of its real format")
    if header[192:197] in (b"EDF+D", b"BDF+D"):
        raise ParamError(param, f"{path}: a discontinuous recording ({kind}+D): its data records are "
                         "not contiguous in time", f"a continuous {kind} or {kind}+C file")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # latin-1: a µ in a physical dimension ("µV") is not ASCII
            edf = (edfio.read_bdf if bdf else edfio.read_edf)(path, header_encoding="latin-1")
            signals = [(s.label.strip(), float(s.sampling_frequency), s.physical_dimension.strip(),
                        _edf_physical(s)) for s in edf.signals]
        except Exception as exc:
            raise ParamError(param, f"{path}: not a readable {kind} file ({type(exc).__name__}: {exc})",
                             f"a complete {kind} file") from None
    # edfio warns, and reads on, when the file is shorter (or longer) than its header says
    damaged = [w for w in caught if issubclass(w.category, UserWarning)]
    if damaged:
        raise ParamError(param, f"{path}: truncated or damaged ({damaged[0].message})", f"a complete {kind} file")
    channels = []
    for label, rate, dimension, (physical, problem) in signals:
        to_volts, why = _scale(dimension, problem)
        channels.append(Channel(label, rate, dimension, physical, to_volts, unit_problem=why))
    return Stream("", "", channels)


def _edf_physical(signal) -> tuple[np.ndarray, str]:
    """A signal's physical values, or (digital values, why they are not calibrated)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        physical = np.array(signal.data, dtype=np.float64)
    return physical, (f"not calibrated ({caught[0].message})" if caught else "")


class _Errors(logging.Handler):
    """Collects the errors pyxdf logs (it logs a damaged chunk, and reads on)."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def _read_xdf(pyxdf, path: Path, param: str) -> list[Stream]:
    data = path.read_bytes()
    if data[:4] != b"XDF:":
        raise ParamError(param, f"{path}: not a readable XDF file (it does not start with 'XDF:')",
                         "an XDF file (LabRecorder)")
    cut = _xdf_cut_at(data)
    if cut is not None:
        raise ParamError(param, f"{path}: truncated or damaged: the chunk at byte {cut} runs past the end "
                         "of the file", "a complete XDF file (LabRecorder stopped normally)")
    errors = _Errors()
    logger = logging.getLogger("pyxdf.pyxdf")
    logger.addHandler(errors)
    try:       # the time stamps are not used: no clock synchronisation, no dejittering
        streams, _ = pyxdf.load_xdf(str(path), synchronize_clocks=False, dejitter_timestamps=False)
    except Exception as exc:
        raise ParamError(param, f"{path}: not a readable XDF file ({type(exc).__name__}: {exc})",
                         "an XDF file (LabRecorder)") from None
    finally:
        logger.removeHandler(errors)
    if errors.messages:
        raise ParamError(param, f"{path}: damaged ({errors.messages[0]})", "a complete XDF file")
    if not streams:
        raise ParamError(param, f"{path}: no streams", "an XDF file with a stream of EMG")
    return [_xdf_stream(s, path, param) for s in streams]


def _xdf_cut_at(data: bytes) -> int | None:
    """The offset of a chunk that runs past the end of the file (it was cut), or None.
    Layout (XDF 1.0): "XDF:", then chunks of [NumLengthBytes 1|4|8][Length][Tag, Content]."""
    pos = 4
    while pos < len(data):
        width = data[pos]
        end = pos + 1 + width
        if width not in (1, 4, 8) or end > len(data):
            return pos
        end += int.from_bytes(data[pos + 1:end], "little")
        if end > len(data):
            return pos
        pos = end
    return None


def _xdf_stream(stream: dict, path: Path, param: str) -> Stream:
    info = stream["info"]
    name, kind = _xml_text(info, "name"), _xml_text(info, "type")
    rate = float(_xml_text(info, "nominal_srate") or 0.0)
    values = stream["time_series"]
    footer = (stream.get("footer") or {}).get("info") or {}
    recorded = _xml_text(footer, "sample_count")
    if recorded and int(recorded) != len(values):
        raise ParamError(param, f"{path}: stream {name!r} holds {len(values)} samples but its footer says "
                         f"{recorded} were recorded (truncated?)", "a complete XDF file")
    if _xml_text(info, "channel_format") == "string":
        return Stream(name, kind, [], "holds text (markers), not samples")
    metadata = _xdf_channel_metadata(info)
    channels = []
    for j in range(values.shape[1]):
        meta = metadata[j] if j < len(metadata) else {}
        unit = _xml_text(meta, "unit") or XDF_ASSUMED_UNIT
        shown = _xml_text(meta, "unit") or f"no unit: {XDF_ASSUMED_UNIT} assumed"
        to_volts, why = _scale(unit)
        channels.append(Channel(_xml_text(meta, "label"), rate or None, shown, values[:, j], to_volts,
                                unit_problem=why))
    return Stream(name, kind, channels, "" if rate > 0 else "has an irregular rate (nominal_srate 0)")


def _xdf_channel_metadata(info: dict) -> list[dict]:
    """<desc><channels><channel>… of a stream header, as pyxdf parses it ([] if absent)."""
    try:
        return list(info["desc"][0]["channels"][0]["channel"])
    except (KeyError, IndexError, TypeError):
        return []


def _xml_text(node: dict, key: str) -> str:
    """The text of a leaf element as pyxdf parses XML ({tag: [text]}), or ""."""
    items = node.get(key) if isinstance(node, dict) else None
    text = items[0] if items else None
    return text.strip() if isinstance(text, str) else ""


def _read_opensignals(h5py, path: Path, param: str) -> list[Stream]:
    try:
        with h5py.File(path, "r") as f:
            devices = [_opensignals_device(name, group, path, param)
                       for name, group in f.items() if isinstance(group, h5py.Group) and "raw" in group]
    except ParamError:
        raise
    except Exception as exc:
        raise ParamError(param, f"{path}: not a readable HDF5 file, or truncated ({type(exc).__name__}: {exc})",
                         "an OpenSignals .h5 file") from None
    if not devices:
        raise ParamError(param, f"{path}: not an OpenSignals file (no device group with raw/channel_N)",
                         "an OpenSignals .h5 file")
    return devices


def _opensignals_device(mac: str, group, path: Path, param: str) -> Stream:
    attrs = group.attrs
    missing = [key for key in ("sampling rate", "resolution") if key not in attrs]
    if missing:
        raise ParamError(param, f"{path}: device {mac} has no {' and no '.join(map(repr, missing))} "
                         "attribute", "an OpenSignals .h5 file")
    rate = float(attrs["sampling rate"])
    numbers = [int(n) for n in np.atleast_1d(attrs.get("channels", []))]
    resolutions = [int(b) for b in np.atleast_1d(attrs["resolution"])]
    device = str(attrs.get("device", ""))
    expected = int(attrs["nsamples"]) if "nsamples" in attrs else None
    channels = []
    for key in sorted((k for k in group["raw"] if k.startswith("channel_")), key=lambda k: int(k[8:])):
        dataset = group["raw"][key]
        raw = np.asarray(dataset[()]).reshape(-1)
        if expected is not None and len(raw) != expected:
            raise ParamError(param, f"{path}: {mac}/raw/{key} holds {len(raw)} samples but the device says "
                             f"nsamples = {expected} (truncated?)", "a complete OpenSignals file")
        number = int(key[8:])
        # `resolution` lists the bits of each channel in `channels`, or one value for all
        paired = len(resolutions) == len(numbers) and number in numbers
        bits = resolutions[numbers.index(number)] if paired else resolutions[0]
        sensor = str(dataset.attrs.get("sensor", ""))
        to_volts, why = _opensignals_emg(sensor, device, bits)
        channels.append(Channel(key, rate, f"ADC counts, {bits} bit, sensor {sensor or '?'}", raw, to_volts,
                                label=str(dataset.attrs.get("label", "")), unit_problem=why))
    return Stream(mac, "", channels)


def _opensignals_emg(sensor: str, device: str, bits: int) -> tuple[Callable | None, str]:
    """The biosignalsplux EMG sensor's transfer function, mV = raw · 3.0 / 2^bits − 1.5, in volts."""
    if sensor.upper() != "EMG":
        return None, (f"a {sensor or 'unnamed'} sensor: only EMG sensor channels are converted "
                      "(mV = raw · 3.0 / 2^bits − 1.5)")
    if "bitalino" in device.lower():
        return None, ("a BITalino EMG sensor has another transfer function (VCC 3.3 V, gain 1009), "
                      "not converted here")
    return (lambda raw: (np.asarray(raw, dtype=np.float64) * 3.0 / 2.0 ** bits - 1.5) / 1000.0), ""


# ------------------------------------------------------------------------- the samples' checks
def _as_samples(signal, path: Path, param: str) -> np.ndarray:
    signal = np.asarray(signal)
    if signal.dtype.kind not in "iuf":
        raise ParamError(param, f"{path}: samples of dtype {signal.dtype}, not numbers",
                         "a numeric array, samples × channels")
    if signal.ndim == 1:
        signal = signal[:, None]
    if signal.ndim != 2:
        raise ParamError(param, f"{path}: an array of shape {signal.shape}; expected samples × channels",
                         "a 1-D array (one channel) or 2-D (samples × channels)")
    if signal.shape[0] == 0 or signal.shape[1] == 0:
        raise ParamError(param, f"{path}: no samples (shape {signal.shape})", "at least one sample")
    if signal.shape[1] > signal.shape[0]:
        raise ParamError(param, f"{path}: shape {signal.shape} has more channels than samples; "
                         "is it channels × samples?", "samples × channels (transpose it)")
    return np.ascontiguousarray(signal, dtype=np.float64)


def _refuse_nonfinite(signal: np.ndarray, path: Path, param: str) -> None:
    bad = ~np.isfinite(signal)
    if bad.any():
        nan = int(np.isnan(signal).sum())
        inf = int(bad.sum()) - nan
        first = np.argwhere(bad)[0]
        what = " and ".join(x for x in (f"{nan} NaN" if nan else "", f"{inf} infinite" if inf else "") if x)
        raise ParamError(param, f"{path}: {what} sample(s), the first at sample {first[0]}, "
                         f"channel {first[1]}",
                         "finite samples only: clean or cut the recording first")
