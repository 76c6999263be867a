"""Replay: run a recording's source signals through its graph, or through an edited one.

Recorded signals stand in for the graph's acquisition blocks (the simulated or real subject,
sensors: blocks with `acquisition = True`), matched by block and port name, or for any block
named with `--map recorded.port=graph.port`. Everything downstream is computed again, so the
unchanged graph reproduces every recorded output bit for bit and an edited graph changes only
what lies downstream of the edit.

    result = replay("recordings/emg_intent-sample.mcap", set_args=["chain.threshold.level=0.45"])
    result.differing          # the recorded channels the edit changed

`replay` is `plan_replay` (which graph, which sources, how many samples) followed by
`run_replay` (run it, compare every recorded channel byte for byte). A recording cut short by
a crash replays what its sources still hold (`ReplayPlan.recovered_samples`).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import Diagnostics, Loc, UserError, did_you_mean, one_of
from .graph import FlatGraph, load_graph
from .recording import Recording, load
from .recording.writer import Recorder
from .registry import load_library
from .runtime import Result, Session
from .runtime.pacing import LiveOptions
from .validation import Model, simulation_frame, validate


@dataclass
class ReplayPlan:
    """What a replay runs: the graph with recorded sources substituted, for how many samples."""

    model: Model
    substituted: dict        # graph block -> {port: recorded signal}
    samples: int
    graph_label: str
    unchanged: bool
    recovered_samples: int | None = None    # a truncated recording: the base-rate samples its
                                            # substituted sources still hold (samples ≤ this)


@dataclass
class ReplayResult:
    """A replay's run, and how its outputs compare with the recorded channels, bit for bit."""

    plan: ReplayPlan
    run: Result
    compared: list           # recorded channels the replay also computed, in the same shape
    differing: list          # those of them whose bytes differ
    recorded_to: Path | None = None

    @property
    def reproduced(self) -> bool:
        return not self.differing


def replay(recording, graph=None, maps=(), set_args=(), speed: float | None = None,
           frame: int | None = None, record_to=None) -> ReplayResult:
    """Replay a recording (a path) through its graph or the edited `graph`, and compare.

    maps: "RECORDED.PORT=BLOCK.PORT" substitutions beyond the acquisition blocks; set_args:
    --set assignments applied after the recorded ones; speed: times real time (None: as fast as
    possible); record_to: also record the replay to this new MCAP file.
    """
    rec = load(recording)
    plan = plan_replay(rec, graph, maps, set_args)
    return run_replay(plan, rec, speed=speed, frame=frame, record_to=record_to,
                      run_info=replay_run_info(recording, rec, graph, maps, set_args, speed))


def replay_run_info(recording, rec: Recording, graph, maps, set_args, speed) -> dict:
    """The run options a recording of the replay carries (its "rehabflow.recording" run_options)."""
    return {"replay_of": str(recording), "graph": None if graph is None else str(graph),
            "set": rec.run_options.get("set", []) + list(set_args), "map": list(maps), "speed": speed}


def run_replay(plan: ReplayPlan, rec: Recording, speed: float | None = None, frame: int | None = None,
               record_to=None, run_info: dict | None = None, listeners=()) -> ReplayResult:
    """Run a planned replay (with the recorded parameter changes) and compare its outputs with
    the recording. frame: samples per frame (default: the graph's when paced, else the run's
    own, `simulation_frame`; results never depend on it); listeners: more runtime Listeners
    (a progress bar)."""
    model = plan.model
    if frame is None and speed is None:
        frame = simulation_frame(model, plan.samples)
    taps = model.signals()
    recorder = None
    if record_to is not None:
        recorder = Recorder(Path(record_to), model, run_info or {}, taps=taps)
    live = LiveOptions(speed) if speed is not None else None
    result = Session(model, taps=taps, frame=frame).run(plan.samples, live=live, changes=rec.changes,
                                                        listeners=([recorder] if recorder else []) + list(listeners))
    compared, differing = compare_with_recording(rec, result.signals)
    return ReplayResult(plan, result, compared, differing, recorder.path if recorder else None)


def compare_with_recording(rec: Recording, signals: dict) -> tuple[list, list]:
    """(compared, differing): the recorded channels among `signals` in the same shape, and those
    whose bytes differ. Of a truncated recording, the rows both hold are compared."""
    compared, differing = [], []
    for name, data in signals.items():
        if name not in rec:
            continue
        recorded = rec[name].data
        if rec.truncated and recorded.shape[1:] == data.shape[1:]:
            rows = min(len(recorded), len(data))
            recorded, data = recorded[:rows], data[:rows]
        if recorded.shape != data.shape:
            continue
        compared.append(name)
        if recorded.tobytes() != data.tobytes():
            differing.append(name)
    return compared, differing


def extract_graph(rec: Recording, folder: Path) -> tuple[Path, Path | None]:
    """Write the recorded graph files into `folder`; (graph file, profile file or None)."""
    for name, data in rec.attachments.items():
        if name == "resolved.yaml":
            continue
        target = (folder / name).resolve()
        if folder.resolve() not in target.parents:
            continue      # never write outside the folder
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    graph = folder / rec.info.get("graph_file", "graph.yaml")
    profile = rec.info.get("profile_file") or ""
    if not graph.is_file():
        raise UserError(f"{rec.path} does not contain its graph file", loc=Loc(rec.path))
    return graph, (folder / profile if profile else None)


def plan_replay(rec: Recording, graph=None, maps=(), set_args=(), frame=None) -> ReplayPlan:
    """Plan the replay of `rec` through its recorded graph (graph None) or the edited `graph`:
    substitute the recorded sources, check them against the graph, count the samples."""
    # the recorded graph files are read (and the model validated) while they are in a scratch
    # folder; nothing needs them afterwards (the model holds their text)
    with tempfile.TemporaryDirectory(prefix="rehabflow-replay-") as scratch:
        flat, errors = _read_graph(rec, graph, set_args, frame, Path(scratch))
        original = validate(flat, errors)      # the graph as written must be valid before substitution
        substitutions = _substitutions(rec, original, maps)
        _check_compatible(rec, original, substitutions)
        model = validate(_substitute(flat, rec, original, substitutions))
    samples = int(rec.metadata.get("rehabflow.end", {}).get("samples") or round(rec.duration * rec.base_rate))
    recovered = _recovered_samples(rec, model, substitutions) if rec.truncated else None
    if recovered is not None:
        samples = min(samples, recovered)
    label = f"the recorded graph {rec.info.get('graph_file')}" if graph is None else str(graph)
    return ReplayPlan(model, substitutions, samples, label, graph is None, recovered)


def _read_graph(rec: Recording, graph, set_args, frame, scratch: Path) -> tuple[FlatGraph, Diagnostics]:
    """The graph to replay through, read with the recorded run options (--set, --profile,
    --frame; new --set last), and the problems found reading it (validation reports them)."""
    options = rec.run_options
    recorded_graph, recorded_profile = extract_graph(rec, scratch)
    source = recorded_graph if graph is None else Path(graph)
    profile = None
    if options.get("profile"):
        profile = str(recorded_profile) if recorded_profile else options["profile"]
    types = load_library()
    errors = Diagnostics()
    flat = load_graph(source, set_args=list(options.get("set", [])) + list(set_args), profile=profile,
                      is_type=lambda t: t in types, errors=errors)
    if frame is not None:
        flat = flat.with_frame(frame)
    elif options.get("frame"):
        flat = flat.with_frame(options["frame"])
    return flat, errors


def _recovered_samples(rec: Recording, model: Model, subs: dict) -> int | None:
    """The base-rate samples the substituted sources of a truncated recording still cover
    (None when nothing is substituted): a signal at 1/ratio of the base rate covers ratio
    base-rate samples per recorded sample."""
    covered = [len(rec[name].index) * int(round(model.base_rate / rec[name].rate))
               for ports in subs.values() for name in ports.values()]
    return min(covered, default=None)


def _substitutions(rec: Recording, model: Model, maps) -> dict:
    subs: dict = {}
    errors = Diagnostics()
    for item in maps:
        recorded, sep, target = item.partition("=")
        if not sep:
            errors.add(f"--map {item!r}: expected RECORDED.PORT=BLOCK.PORT", Loc("--map"))
            continue
        if recorded not in rec.signals:
            errors.add(f"--map {item}: the recording has no signal '{recorded}'", Loc("--map"),
                       allowed=one_of(rec.signals), hint=did_you_mean(recorded, rec.signals))
            continue
        block, _, port = target.rpartition(".")
        if block not in model.blocks or port not in [o.name for o in model.blocks[block].outputs]:
            names = [f"{b}.{p}" for b, p in model.signals()]
            errors.add(f"--map {item}: the graph has no block output '{target}'", Loc("--map"),
                       allowed=one_of(names), hint=did_you_mean(target, names))
            continue
        subs.setdefault(block, {})[port] = recorded
    errors.raise_if_any()
    for name, info in model.blocks.items():
        if not info.cls.acquisition or name in subs:
            continue
        subs[name] = {}
    for block, ports in subs.items():
        info = model.blocks[block]
        for out in info.outputs:
            if out.name in ports:
                continue
            wanted = f"{block}.{out.name}"
            if wanted in rec.signals:
                ports[out.name] = wanted
            elif model.consumers((block, out.name)):
                errors.add(f"the graph needs '{wanted}' ({info.cls.type}), which the recording lacks",
                           info.flat.loc, block=block, port=out.name,
                           allowed="the recording has: " + one_of(rec.signals, limit=40),
                           hint=f"map one with --map RECORDED.PORT={wanted}")
    errors.raise_if_any()
    return {b: p for b, p in subs.items() if p}


def _check_compatible(rec: Recording, model: Model, subs: dict) -> None:
    errors = Diagnostics()
    for block, ports in subs.items():
        info = model.blocks[block]
        for port, name in ports.items():
            sig = rec.signals[name]
            rate = model.signal_rate((block, port))
            if abs(sig.rate - rate) > 1e-9 * rate:
                errors.add(f"'{name}' was recorded at {sig.rate:g} Hz, but '{block}.{port}' runs at "
                           f"{rate:g} Hz in this graph", info.flat.loc, block=block, port=port,
                           allowed=f"{sig.rate:g} Hz", hint="replay through a graph with the recorded rates")
            width, dtype = info.out_widths[port], info.out_dtypes[port]
            if sig.width != width or sig.dtype != dtype:
                errors.add(f"'{name}' was recorded as width {sig.width} {sig.dtype}, but '{block}.{port}' "
                           f"is width {width} {dtype} here", info.flat.loc, block=block, port=port,
                           allowed=f"width {sig.width} {sig.dtype}")
    errors.raise_if_any()


def _substitute(flat: FlatGraph, rec: Recording, model: Model, subs: dict) -> FlatGraph:
    """The graph with each substituted block replaced by a recorded_signal playing its recorded
    outputs. Its inputs (e.g. the stimulation that made its artifacts) are recorded in those
    outputs already: the wires into it go."""
    for block, ports in subs.items():
        rate = model.blocks[block].rate
        flat = flat.without_inputs(block).with_block_replaced(
            block, "recorded_signal", {"recording": rec.path, "signals": dict(ports)},
            rate if rate is not None else model.base_rate, where=f"replay of {rec.path}")
    return flat
