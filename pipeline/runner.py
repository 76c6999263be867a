"""Running a graph the way `rehabflow run` does, as a library call a notebook can make.

`run(graph, ...)` validates the graph, sets up what the run should keep (taps, an .npz, an
MCAP recording, a rerun view), places its nodes (one process per node over zenoh, threads, or
all in this process) and runs it; the `RunReport` it returns holds the result and what the
command prints. `listeners` see every tapped frame as it comes (a progress bar, say).
"""
from __future__ import annotations

import dataclasses
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UserError, one_of
from .progress import SampleProgress
from .recording.writer import Recorder, default_path
from .runtime import Result, Session, resolve_signal
from .transport.launcher import run_over_zenoh
from .transport.zygote import EarlyZygote
from .block import RunContext
from .signals import SignalWatch, terminate_on_sigterm
from .runtime.pacing import LiveOptions
from .validation import Model, load_model, parse_change, simulation_frame, validate

#: where the nodes of a run go: "auto" = a process per node if the graph has several nodes or
#: the run is live (so that `rehabflow status`, `tap`, `estop` and `arm` reach it from another
#: terminal), else this process; "in-process" (no zenoh), "processes" (even for one node), "threads"
PLACEMENTS = ("auto", "in-process", "processes", "threads")


@dataclass
class RunReport:
    """What a run did: its result, how it started, where its outputs went."""

    model: Model
    result: Result
    frame: int                        # samples per frame the run used
    startup_seconds: float            # from the call to the first sample
    kernels: dict                     # compile_seconds, cached (every kernel from the cache)
    placement: str                    # "in-process", "processes" or "threads"
    saved: list = field(default_factory=list)        # signals written to save (block, port)
    save_path: Path | None = None
    recorder: Recorder | None = None
    session: str | None = None        # the zenoh session id (None in-process)
    nodes: int = 1
    speed_factor: float | None = None  # live: the pacing, × real time (None: as fast as possible)
    viewer: object | None = None      # the ViewListener of --view / --rrd

    @property
    def simulated_seconds(self) -> float:
        return self.result.samples / self.model.base_rate

    @property
    def speed(self) -> float:
        """Sample-clock seconds per wall second of the run loop."""
        return self.simulated_seconds / self.result.seconds if self.result.seconds > 0 else float("inf")


def run(graph: str | Path | dict | Model, *, duration: float | None = None, frame: int | None = None,
        set_args=(), profile: str | None = None, taps=(), save: str | Path | None = None,
        speed: float | None = None, live: bool = False, arming: str = "never", shadow: bool = False,
        changes=(), record: str | Path | None = None, record_taps=(), placement: str = "auto", argv=(),
        view=None, listeners=(), foxglove: bool = False, progress=None, warn=None,
        run_context=None, zygote: EarlyZygote | None = None) -> RunReport:
    """Run a graph (a file, an in-memory mapping, or a validated Model).

    duration: seconds of sample clock (default: the graph's `duration:`); frame: samples per
    frame (results never depend on it); taps: the signals to keep ("block.port"; default: all
    when saving); save: an .npz to write them to; speed: pace at this multiple of real time
    (None: as fast as possible); live: a live run, paced by the wall clock (speed 1 unless
    given), its I/O blocks checked for it, its frames timed (pipeline/runtime/pacing.py);
    changes: "T:BLOCK.PARAM=VALUE" texts; record: an MCAP path, or "auto" for
    recordings/<graph>-<time>.mcap; record_taps: the signals to record (default: all);
    placement: one of PLACEMENTS; argv: the command line, kept in the recording;
    view: a pipeline.view.sinks.Targets (a spawned viewer, a gRPC server, an .rrd) to show the
    graph's layout in rerun; listeners: more runtime Listeners, given every tapped frame (a
    display); foxglove: the recording also gets channels Foxglove and other MCAP viewers decode;
    progress: called with the fraction of the run done, now and then (a progress bar);
    warn(text): hears of overruns. arming: may a stimulator arm — never, auto (when its gate
    opens), operator (when run_context.operator_armed is set); shadow: every actuator disarmed,
    recording what it would have sent; run_context: the pipeline.block.RunContext whose events
    the operator sets (arm, emergency stop), in this process or, over zenoh, published to every
    node; zygote: a transport.zygote.EarlyZygote its caller made (the command line reads the
    graph file and starts it before importing the engine), else the run makes its own.

    SIGTERM ends the run like Ctrl-C (I/O blocks safe, then the recording closed with an end
    record saying so) and raises runtime.ending.Terminated.
    """
    previous = terminate_on_sigterm()      # from the start: a SIGTERM while compiling ends cleanly too
    run_context = run_context or RunContext()
    zygote = zygote or EarlyZygote(placement, live)
    try:
        with SignalWatch(run_context.estop):  # Ctrl-C or SIGTERM: actuators stop at once
            return _run(graph, duration, frame, set_args, profile, taps, save, speed, live, arming, shadow,
                        changes, record, record_taps, placement, argv, view, listeners, foxglove,
                        progress, warn, run_context, zygote)
    finally:
        zygote.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(graph, duration, frame, set_args, profile, taps, save, speed, live, arming, shadow, changes,
         record, record_taps, placement, argv, view, listeners, foxglove, progress, warn,
         run_context, zygote: EarlyZygote) -> RunReport:
    if placement not in PLACEMENTS:
        raise UserError(f"placement {placement!r}", allowed=one_of(PLACEMENTS))
    if duration is not None and not duration > 0:
        raise UserError(f"--duration must be positive, got {duration}")
    t0 = time.perf_counter()
    from_file = isinstance(graph, (str, Path))        # only a graph file's nodes can run as processes
    model = graph if isinstance(graph, Model) else load_model(graph, set_args=list(set_args), profile=profile,
                                                                frame=frame, read=zygote.flat,
                                                                on_graph=zygote.graph_read if from_file else None)
    seconds = duration if duration is not None else model.duration
    if seconds is None:
        raise UserError(f"{_label(graph, model)}: no duration; give --duration SECONDS or 'duration:' "
                        "in the graph")
    samples = int(round(seconds * model.base_rate))
    if live and speed is None:
        speed = 1.0
    options = dataclasses.replace(LiveOptions.from_graph(model.flat.live, speed), arming=arming, shadow=shadow)
    scheduled = [parse_change(text, model) for text in changes]
    all_signals = model.signals()
    saved = [resolve_signal(model, t, "--tap") for t in taps] if taps else (all_signals if save else [])
    recorder = None
    if record is not None:
        recorded = [resolve_signal(model, t, "--record-taps") for t in record_taps] or all_signals
        path = default_path(model.name) if record == "auto" else Path(record)
        run_info = {"set": list(set_args), "profile": profile, "frame": frame, "duration": seconds,
                    "speed": speed, "live": options.live, "changes": list(changes), "argv": list(argv)}
        recorder = Recorder(path, model, run_info, taps=recorded, foxglove=foxglove)
    elif record_taps or foxglove:
        raise UserError(f"{'--record-taps' if record_taps else '--foxglove'} needs --record")
    viewer = _viewer(model, view, speed)
    wanted = set(saved) | set(recorder.taps if recorder else []) | set(viewer.taps if viewer else [])
    kept = [s for s in all_signals if s in wanted]
    where = _placement(model, placement, options.live)
    # a simulation runs in a frame of its own (no result depends on it); a live run in the graph's
    run_frame = frame or (model.frame if options.live else simulation_frame(model, samples))
    ticker = SampleProgress(lambda done: progress(done / samples)) if progress and samples else None
    others = [listener for listener in (viewer, ticker, *listeners) if listener is not None]
    if where == "in-process":
        try:
            session = Session(model, taps=kept, frame=run_frame)
        except BaseException:         # nothing ran: an empty recording file is no recording
            if recorder is not None:
                recorder.discard()
            raise
        startup = time.perf_counter() - t0
        result = session.run(samples, changes=scheduled, keep=bool(save or taps), live=options, warn=warn,
                             listeners=([recorder] if recorder else []) + others, run=run_context)
        report = RunReport(model, result, session.frame, startup, dict(session.startup), where)
    else:
        if isinstance(graph, (dict, Model)):
            raise UserError("a graph given in memory runs in this process only: its nodes' processes "
                            "read the graph file", hint="write it to a file, or use placement='in-process'")
        # the nodes load the graph with --frame: the launcher's model must be the one they hash
        framed = model if run_frame == model.frame else validate(model.flat.with_frame(run_frame))
        result, launcher = run_over_zenoh(
            framed, graph=str(graph), samples=samples, taps=kept, recorder=recorder, speed=speed,
            changes=scheduled, change_texts=list(changes), set_args=list(set_args), profile=profile,
            frame_option=run_frame, threads=where == "threads", live=options, listeners=others,
            controls=run_context, keep=bool(save or taps), zygote=zygote.zygote)
        report = RunReport(model, result, launcher.frame, launcher.ready_at - t0, dict(launcher.startup),
                           where, session=result.session, nodes=len(model.nodes))
    report.saved, report.recorder, report.viewer = saved, recorder, viewer
    report.speed_factor = options.speed
    if save:
        report.save_path = Path(save)
        report.save_path.parent.mkdir(parents=True, exist_ok=True)
        result.save(report.save_path, names={f"{b}.{p}" for b, p in saved})
    return report


def _viewer(model: Model, view, speed):
    """The listener that shows the run in rerun, if asked (rerun loads only then)."""
    if view is None or not view.any:
        return None
    from .view.listener import ViewListener      # here: it imports rerun (~0.5 s)
    return ViewListener(model, view, paced=speed is not None)


def _placement(model: Model, placement: str, live: bool) -> str:
    """Several nodes, or a live run, over zenoh (a process per node); else in this process."""
    if placement != "auto":
        return placement
    return "processes" if len(model.nodes) > 1 or live else "in-process"


def _label(graph, model: Model) -> str:
    return str(graph) if isinstance(graph, (str, Path)) else model.name


__all__ = ["PLACEMENTS", "RunReport", "run"]
