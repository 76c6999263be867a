"""Calibration of the intent coefficient α (paper eq. 17): EMG_0 and EMG_Max for a subject.

    α = (EMG_f − EMG_0) / (EMG_Max − EMG_0)

EMG_0 is the envelope at rest and EMG_Max the envelope in isometric maximum contraction.
`calibrate()` measures both with the subject's graph itself, so the envelope is exactly the one
that `emg_normalize` will see: it runs the graph once per phase and averages the signal that
feeds the graph's `emg_normalize` block, after a settling time. Each phase comes from

- the graph's synthetic subject (`emg_synthetic`): its activation is scripted as one rest or
  one maximum-contraction segment;
- a recording file (.npz, .npy, .csv, EDF/BDF, XDF, OpenSignals .h5): it replaces the input of
  the graph's `emg_source`, which switches to its file backend (`channel` and `stream` pick
  what to read in it, as that backend's parameters do);
- an MCAP recording of a session (pipeline.recording): the recorded output of the graph's
  `emg_source` (or the signal named with `signal=`) is fed in the same way.

A phase can be a time range of its recording (`rest_range`, `max_range`: seconds from the
file's start), so one file holding both a rest and a maximum contraction calibrates alone:
`--rest FILE --rest-range 0:5 --max FILE --max-range 12:18`. The range is cut at the file's own
rate, before any resampling, exactly as if the file had been cut there.

Stimulation is off while measuring (every `stim_intensity_law` gets k1 = k2 = 0), as EMG_0 and
EMG_Max are properties of the subject's EMG, unless `with_stim` is set. The result is refused
when it is not plausible: a NaN, a negative rest, or a maximum not clearly (`min_ratio` times)
above rest. Otherwise EMG_0 and EMG_Max are written into the subject profile in place, as
`emg_rest` and `emg_max`, keeping its comments and every other key.

With `noise` (`--noise`) α's noise in maximum contraction is written too, as `emg_noise`:

    ν = sd(EMG_f) / (EMG_Max − EMG_0)     over the maximum phase (after settling)

the sd of α at α = 1, from which `intent_threshold` sizes its release band (ν·level is α's
noise at its level). It is measured in the maximum phase, not at rest: α's noise comes from the
voluntary EMG, whose envelope's sd is a fraction of its mean (and includes the contraction's
own slow fluctuations), while the noise at rest is the sensor's and the mains' (on the
synthetic subject the envelope's sd/mean is 0.06 at rest against 0.10 in maximum contraction).
"""
from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .errors import Diagnostics, Loc, UserError, one_of
from .graph import FlatGraph, load_graph
from .registry import load_library
from .progress import SampleProgress
from .runtime import Session
from .validation import validate

REST_KEY, MAX_KEY, NOISE_KEY = "emg_rest", "emg_max", "emg_noise"
RECORDING_SUFFIXES = (".npz", ".npy", ".csv", ".edf", ".bdf", ".xdf", ".h5")
RANGE_HELP = "START:END in seconds from the recording's start, e.g. 0:5, or 12: (to its end)"
DAY = 86400.0   # s: the longest recorded phase read


@dataclass
class Phase:
    """One measured phase: the envelope after settling, and its statistics per element."""

    name: str
    source: str
    envelope: np.ndarray          # samples × elements
    rate: float

    @property
    def mean(self) -> np.ndarray:
        return self.envelope.mean(axis=0)

    @property
    def std(self) -> np.ndarray:
        return self.envelope.std(axis=0)

    @property
    def seconds(self) -> float:
        return len(self.envelope) / self.rate


@dataclass
class Calibration:
    profile: Path
    signal: str                   # the envelope measured: "block.port"
    rest: Phase
    maximum: Phase
    previous: dict = field(default_factory=dict)
    written: bool = False
    with_noise: bool = False      # emg_noise is reported and written too

    @property
    def keys(self) -> tuple:
        return (REST_KEY, MAX_KEY, NOISE_KEY) if self.with_noise else (REST_KEY, MAX_KEY)

    @property
    def emg_rest(self) -> np.ndarray:
        return self.rest.mean

    @property
    def emg_max(self) -> np.ndarray:
        return self.maximum.mean

    @property
    def emg_noise(self) -> np.ndarray:
        """ν: the sd of α in the maximum phase, sd(EMG_f) / (EMG_Max − EMG_0)."""
        return self.maximum.std / (self.emg_max - self.emg_rest)

    def values(self) -> dict:
        """The profile's keys and their values, as written."""
        found = {REST_KEY: self.emg_rest, MAX_KEY: self.emg_max, NOISE_KEY: self.emg_noise}
        return {key: _yaml_value(found[key]) for key in self.keys}

    def render(self) -> str:
        lines = [f"calibration of {self.profile} (envelope {self.signal}, eq. 17)"]
        for phase in (self.rest, self.maximum):
            lines.append(f"  {phase.name:<8} {_fmt(phase.mean)} V  (sd {_fmt(phase.std)} V over "
                         f"{phase.seconds:g} s; {phase.source})")
        ratio = self.emg_max / np.maximum(self.emg_rest, np.finfo(float).tiny)
        lines.append(f"  max/rest {_fmt(ratio)}")
        for key, new in self.values().items():
            old = self.previous.get(key)
            was = f" (was {old})" if old is not None else " (new key)"
            lines.append(f"  {key}: {new}{was}")
        lines.append(f"written to {self.profile}" if self.written else "not written (dry run)")
        return "\n".join(lines)


def calibrate(graph, subject, *, rest=None, maximum=None, fs: float | None = None,
              resample: bool = False, signal: str | None = None, seconds: float = 5.0,
              settle: float = 1.0, min_ratio: float = 3.0, with_stim: bool = False,
              write: bool = True, set_args=None, channel=None, stream: str | None = None,
              rest_range: tuple | None = None, max_range: tuple | None = None,
              noise: bool = False, progress=None) -> Calibration:
    """Measure EMG_0 and EMG_Max with `graph` for the subject profile `subject`, and write them.

    rest / maximum: recordings of the two phases; without them the graph's synthetic subject
    performs them (for `seconds` each). The first `settle` seconds of each phase are discarded.
    channel / stream: what to read in the recordings (emg_source's parameters of those names).
    rest_range / max_range: (start, end) in seconds of the recording (end None: to its end).
    noise: also write emg_noise (ν, α's noise in maximum contraction).
    progress(samples measured so far), if given, is called as the phases run.
    """
    profile = Path(subject)
    if not profile.is_file():
        raise UserError(f"subject profile not found: {profile}", loc=Loc("--subject"),
                        allowed="a subject profile (YAML), e.g. graphs/subjects/subject1.yaml")
    if (rest is None) != (maximum is None):
        raise UserError("give both phases as recordings (--rest FILE --max FILE), or neither "
                        "(the graph's synthetic subject performs them)", loc=Loc("--rest" if rest else "--max"))
    _refuse_recording_options_without_recordings(rest, channel, stream, rest_range, max_range)
    for name, value in (("--seconds", seconds), ("--min-ratio", min_ratio)):
        if not value > 0:
            raise UserError(f"{name} must be positive, got {value}", loc=Loc(name))
    if not settle >= 0:
        raise UserError(f"--settle must be ≥ 0, got {settle}", loc=Loc("--settle"))
    phases = []
    with tempfile.TemporaryDirectory(prefix="rehabflow-calibrate-") as scratch:
        for name, source, level, cut in (("rest", rest, "rest", rest_range),
                                         ("maximum", maximum, "max", max_range)):
            flat = _load(graph, profile, set_args)
            envelope = _envelope_signal(flat)
            flat = _prepare(flat, with_stim)
            if source is None:
                flat, samples, described = _synthetic_phase(flat, level, seconds)
            else:
                flat, samples, described = _recorded_phase(flat, Path(source), fs, resample, signal,
                                                           Path(scratch))
                flat, described = _what_to_read(flat, described, channel, stream, cut, f"--{level}-range")
            phases.append(_measure(flat, envelope, samples, settle, name, described, progress))
    result = Calibration(profile, ".".join(envelope), phases[0], phases[1], with_noise=noise)
    _check_plausible(result, min_ratio)
    result.previous = read_keys(profile, result.keys)
    if write:
        write_keys(profile, result.values())
        result.written = True
    return result


# ------------------------------------------------------------------------ the graph, per phase
def _load(graph, profile: Path, set_args) -> FlatGraph:
    types = load_library()
    errors = Diagnostics()
    # a profile without emg_noise yet (older, or about to get it from --noise) leaves the
    # graph's ${emg_noise} unresolved: 0 stands in (intent_threshold is not measured, see _prepare)
    missing = [f"{NOISE_KEY}=0"] if read_keys(profile, (NOISE_KEY,))[NOISE_KEY] is None else []
    flat = load_graph(graph, profile=str(profile), set_args=missing + list(set_args or ()),
                      is_type=lambda t: t in types, errors=errors)
    errors.raise_if_any()
    return flat


def _of_type(flat: FlatGraph, type_name: str) -> list[str]:
    return [name for name, block in flat.blocks.items() if block.type == type_name]


def _only(flat: FlatGraph, type_name: str, why: str) -> str:
    found = _of_type(flat, type_name)
    if len(found) != 1:
        what = "no" if not found else f"{len(found)} ({', '.join(found)})"
        raise UserError(f"{flat.file}: calibration needs exactly one {type_name} block ({why}); "
                        f"the graph has {what}", loc=Loc(flat.file))
    return found[0]


def _envelope_signal(flat: FlatGraph) -> tuple[str, str]:
    """The signal feeding the graph's emg_normalize block: the envelope EMG_f of eq. 17."""
    normalize = _only(flat, "emg_normalize", "its input is the envelope EMG_f to measure")
    for wire in flat.wires:
        if wire.dst.block == normalize:
            return wire.src.block, wire.src.port or "out"
    raise UserError(f"{flat.file}: '{normalize}' has no input wired", loc=Loc(flat.file))


def _prepare(flat: FlatGraph, with_stim: bool) -> FlatGraph:
    # α itself is not measured: neutral values keep a profile with bad old values loadable
    flat = flat.with_params(_only(flat, "emg_normalize", "its input is the envelope"), "calibration",
                            rest=0.0, max=1.0)
    for threshold in _of_type(flat, "intent_threshold"):
        flat = flat.with_params(threshold, "calibration", noise=0.0)
    if not with_stim:
        for law in _of_type(flat, "stim_intensity_law"):
            flat = flat.with_params(law, "calibration", k1=0.0, k2=0.0)
    return flat


def _synthetic_phase(flat: FlatGraph, level: str, seconds: float) -> tuple[FlatGraph, int, str]:
    subjects = _of_type(flat, "emg_synthetic")
    if len(subjects) != 1:
        raise UserError(f"{flat.file}: without recordings the graph's synthetic subject performs the "
                        f"phases, but the graph has {len(subjects) or 'no'} emg_synthetic blocks",
                        loc=Loc(flat.file), hint="give the phases as recordings: --rest FILE --max FILE")
    flat = flat.with_params(subjects[0], "calibration", activation=[{level: float(seconds)}], repeat=False)
    what = "at rest" if level == "rest" else "in maximum contraction"
    return flat, int(round(seconds * flat.rate)), f"synthetic subject '{subjects[0]}' {what}"


def _recorded_phase(flat, path: Path, fs, resample, signal, scratch: Path) -> tuple[FlatGraph, int, str]:
    source = _only(flat, "emg_source", "the recording replaces its EMG")
    described = f"recording {path}"
    if path.suffix.lower() == ".mcap":
        path, fs = _from_mcap(source, path, signal, scratch), None
    elif path.suffix.lower() not in RECORDING_SUFFIXES:
        raise UserError(f"{path}: unknown recording format '{path.suffix}'", loc=Loc(str(path)),
                        allowed=one_of(RECORDING_SUFFIXES + (".mcap",)))
    params = {"backend": "file", "file": str(path), "after_end": "stop", "resample": bool(resample)}
    if fs:
        params["fs"] = float(fs)
    flat = flat.with_params(source, "calibration", **params).without_inputs(source)  # its analogue input goes
    # the file backend ends the run at the recording's last sample: run "up to a day"
    return flat, int(DAY * flat.rate), described


def _what_to_read(flat: FlatGraph, described: str, channel, stream, cut, range_option: str):
    """The recorded phase's channel, stream and time range, as emg_source parameters; each is
    set by its option, which an error about its value then names."""
    source = _only(flat, "emg_source", "the recording replaces its EMG")
    if cut is not None:
        start, end = cut
        flat = flat.with_params(source, range_option, start=float(start), end=float(end or 0.0))
        described += f" from {start:g} s to " + (f"{end:g} s" if end else "its end")
    if channel is not None:
        flat = flat.with_params(source, "--channel", channel=channel)
        described += f", channel {channel}"
    if stream:
        flat = flat.with_params(source, "--stream", stream=stream)
        described += f", stream {stream}"
    return flat, described


def _refuse_recording_options_without_recordings(rest, channel, stream, rest_range, max_range) -> None:
    given = [name for name, value in (("--channel", channel), ("--stream", stream),
                                      ("--rest-range", rest_range), ("--max-range", max_range))
             if value not in (None, "")]
    if given and rest is None:
        raise UserError(f"{given[0]} reads from a recording, but the synthetic subject performs the phases",
                        loc=Loc(given[0]), allowed="with --rest FILE --max FILE")


def parse_range(text: str, option: str) -> tuple[float, float | None]:
    """'START:END' (seconds; either may be left out: ':5', '12:') as (start, end or None)."""
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        start = float(parts[0]) if parts[0].strip() else 0.0
        end = float(parts[1]) if parts[1].strip() else None
    except ValueError:
        raise UserError(f"{option} {text!r}: not a time range", loc=Loc(option), allowed=RANGE_HELP) from None
    bad_start = not (math.isfinite(start) and start >= 0)
    bad_end = end is not None and not (math.isfinite(end) and end > start)
    if bad_start or bad_end:
        raise UserError(f"{option} {text!r}: the range must start at 0 s or later and end after it starts",
                        loc=Loc(option), allowed=RANGE_HELP)
    return start, end


def parse_channel(text: str):
    """A channel option: a name, a 1-based index, or several of either separated by commas."""
    items = [item.strip() for item in text.split(",")]
    picks = [int(item) if item.isdigit() else item for item in items]
    return picks[0] if len(picks) == 1 else picks


def _from_mcap(source: str, path: Path, signal, scratch: Path) -> Path:
    """The recorded EMG of an MCAP session, as an .npz (in `scratch`) the file backend reads."""
    from .recording import load     # here: mcap loads only when a phase is an MCAP recording
    sig = load(path)[signal or f"{source}.out"]
    out = scratch / f"{path.stem}-{len(list(scratch.iterdir()))}.npz"
    np.savez(out, signal=np.asarray(sig.data, dtype=np.float64), fs=float(sig.rate))
    return out


def _measure(flat: FlatGraph, envelope, samples: int, settle: float, name: str, described: str,
             progress=None) -> Phase:
    model = validate(flat)
    listeners = [SampleProgress(progress)] if progress else []
    result = Session(model, taps=[envelope]).run(samples, listeners=listeners)
    data = result.signals[".".join(envelope)]
    rate = result.rates[".".join(envelope)]
    data = data.reshape(len(data), -1)
    skip = int(round(settle * rate))
    if len(data) - skip < max(1, int(round(0.5 * rate))):
        raise UserError(f"the {name} phase ({described}) gives {len(data) / rate:g} s of envelope; "
                        f"after the {settle:g} s settling time less than 0.5 s is left",
                        loc=Loc("--settle"), hint="record longer phases, or lower --settle")
    return Phase(name, described, data[skip:], rate)


def _check_plausible(result: Calibration, min_ratio: float) -> None:
    rest, top = result.emg_rest, result.emg_max
    shown = f"rest {_fmt(rest)} V, maximum {_fmt(top)} V"
    if not (np.all(np.isfinite(rest)) and np.all(np.isfinite(top))):
        raise UserError(f"implausible calibration: the envelope is not finite ({shown})",
                        loc=Loc(str(result.profile)), hint="the EMG has NaN samples: check the sensor or recording")
    if np.any(rest < 0):
        raise UserError(f"implausible calibration: a negative rest envelope ({shown})",
                        loc=Loc(str(result.profile)), hint="an envelope is a rectified signal; check the graph")
    low = top < min_ratio * rest
    if np.any(low) or np.any(top <= rest):
        ratio = top / np.maximum(rest, np.finfo(float).tiny)
        raise UserError(f"implausible calibration: the maximum contraction is not clearly above rest "
                        f"({shown}, ratio {_fmt(ratio)})", loc=Loc(str(result.profile)),
                        allowed=f"EMG_Max ≥ {min_ratio:g} × EMG_0 (--min-ratio)",
                        hint="check the electrode and that the subject contracted fully; nothing was written")


# ----------------------------------------------------------------------- the profile, in place
_KEY_LINE = r"^(?P<head>{key}[ \t]*:[ \t]*)(?P<value>[^#\n]*?)(?P<tail>[ \t]*(#.*)?)$"


def read_keys(profile: Path, keys) -> dict:
    """The text of top-level `key: value` lines (None when absent)."""
    text = Path(profile).read_text(encoding="utf-8")
    out = {}
    for key in keys:
        m = re.search(_KEY_LINE.format(key=re.escape(key)), text, flags=re.M)
        out[key] = m.group("value").strip() if m else None
    return out


def write_keys(profile: Path, values: dict) -> None:
    """Set top-level keys in a YAML profile in place: the value text on the key's line changes,
    comments, order and every other line stay; an absent key is appended at the end."""
    path = Path(profile)
    text = path.read_text(encoding="utf-8")
    for key, value in values.items():
        pattern = re.compile(_KEY_LINE.format(key=re.escape(key)), flags=re.M)
        matches = list(pattern.finditer(text))
        if len(matches) > 1:
            raise UserError(f"{path}: '{key}' is set {len(matches)} times", loc=Loc(str(path)))
        if matches:
            m = matches[0]
            tail = m.group("tail")
            if tail.strip():     # keep the comment in its column (at least one space before it)
                column = m.end("value") + len(tail) - len(tail.lstrip()) - m.start("value")
                tail = " " * max(1, column - len(value)) + tail.lstrip()
            text = text[:m.start("value")] + value + tail + text[m.end("tail"):]
        else:
            text = text + ("" if text.endswith("\n") or not text else "\n") + f"{key}: {value}\n"
    _check_profile(text, path, values)
    tmp = path.with_name(f".{path.name}.calibrating")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def _check_profile(text: str, path: Path, values: dict) -> None:
    """The edited profile must still parse and hold the new values (never write a broken file)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: the profile would not parse after the edit ({exc})", loc=Loc(str(path))) from None
    for key, value in values.items():
        if not isinstance(data, dict) or data.get(key) != yaml.safe_load(value):
            raise UserError(f"{path}: could not set '{key}' in place (is it a top-level key?)", loc=Loc(str(path)))


def _yaml_value(values: np.ndarray) -> str:
    values = np.atleast_1d(values)
    items = [f"{float(v):.6g}" for v in values]
    return items[0] if len(items) == 1 else "[" + ", ".join(items) + "]"


def _fmt(values) -> str:
    values = np.atleast_1d(values)
    text = ", ".join(f"{float(v):.4g}" for v in values)
    return text if values.size == 1 else f"[{text}]"
