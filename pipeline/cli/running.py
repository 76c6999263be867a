"""`rehabflow run`: flags into pipeline.runner.run, and the summary it prints."""
from __future__ import annotations

import sys

import click

from ..errors import UserError
from .app import cli
from .options import format_values, graph_options, parse_speed

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


@cli.command(help="Run a graph as fast as possible, or live (--live: paced by the wall clock, frames "
                   "timed, devices driven). A graph with several nodes, or a live run, runs one "
                   "process per node over zenoh (loopback only); a single-node simulation runs in "
                   "this process unless --zenoh or --threads is given.")
@click.argument("graph", type=click.Path())
@click.option("--duration", type=float, metavar="SECONDS", help="how long to run (default: the graph's duration:)")
@click.option("--frame", type=int, metavar="N", help="samples per frame (results do not depend on it)")
@graph_options
@click.option("--save", metavar="FILE.npz", type=click.Path(), help="write the tapped signals as arrays named block.port")
@click.option("--tap", "taps", multiple=True, metavar="BLOCK.PORT", help="signals to keep (default: every block output)")
@click.option("--live", is_flag=True, help="a live run: paced by the wall clock, its frames timed (TET, "
              "overruns), its I/O blocks driving their devices")
@click.option("--speed", metavar="X", help="pace the run at X times real time (default: max, as fast as "
              "possible; with --live: 1)")
@click.option("--arm", is_flag=True, help="live: arm the stimulator as soon as its arming gate opens "
              "(otherwise the operator arms it with A at the terminal, or `rehabflow arm`)")
@click.option("--shadow", is_flag=True, help="live: every actuator disarmed; what it would have sent is recorded")
@click.option("--change", "changes", multiple=True, metavar="T:BLOCK.PARAM=VALUE",
              help="change a parameter at time T seconds of the sample clock (repeatable)")
@click.option("--record", is_flag=False, flag_value="auto", default=None, metavar="[OUT.mcap]",
              help="record the session to MCAP (default recordings/<graph>-<time>.mcap)")
@click.option("--record-taps", metavar="BLOCK.PORT,...", help="record only these signals")
@click.option("--in-process", is_flag=True, help="run every node in this process, without zenoh")
@click.option("--zenoh", "over_zenoh", is_flag=True, help="one process per node over zenoh, even for one node")
@click.option("--threads", is_flag=True, help="over zenoh, but every node in a thread of this process")
@click.option("--view", is_flag=True, help="show the session in a rerun viewer (spawned; its server on 127.0.0.1)")
@click.option("--rrd", type=click.Path(), metavar="FILE.rrd", help="save the same view to a rerun file")
@click.option("--view-serve", type=int, metavar="PORT",
              help="serve the view over gRPC for rerun viewers to connect to (0: a free port)")
@click.option("--view-bind", default="127.0.0.1", show_default=True, metavar="ADDRESS",
              help="where --view-serve listens")
@click.option("--foxglove", is_flag=True, help="with --record: also write channels Foxglove and other MCAP viewers plot")
@click.option("-q", "--quiet", is_flag=True, help="print only errors")
def run(graph, duration, frame, set_args, profile, save, taps, live, speed, arm, shadow, changes, record,
        record_taps, in_process, over_zenoh, threads, view, rrd, view_serve, view_bind, foxglove, quiet):
    from pathlib import Path

    from ..transport.zygote import EarlyZygote
    chosen = [name for name, flag in (("--in-process", in_process), ("--zenoh", over_zenoh),
                                      ("--threads", threads)) if flag]
    if len(chosen) > 1:
        raise UserError(f"{' and '.join(chosen)} exclude each other", allowed="one of them")
    placement = {"--in-process": "in-process", "--zenoh": "processes", "--threads": "threads"}.get(
        chosen[0] if chosen else "", "auto")
    record_set = [t.strip() for t in (record_taps or "").split(",") if t.strip()]
    pace = parse_speed(speed)
    paced = live or pace is not None
    if (arm or shadow) and not paced:
        raise UserError("--arm and --shadow are for live runs", hint="add --live")
    if arm and shadow:
        raise UserError("--arm and --shadow exclude each other", allowed="one of them")
    # a run over zenoh forks its nodes from a zygote: it warms up while this process imports the engine
    zygote = EarlyZygote(placement, live)
    zygote.read(graph, set_args, profile)

    from ..block import RunContext
    from ..progress import progress_bar
    from ..runner import run as run_graph
    from ..view.sinks import Targets
    from .live_display import LiveDisplay
    controls = RunContext()
    arming = "never" if shadow else "auto" if arm else "operator" if sys.stdin.isatty() else "never"
    display = [LiveDisplay(pace or 1.0, controls=controls)] if paced and not quiet else []
    targets = Targets(spawn=view, rrd=Path(rrd) if rrd else None, serve_port=view_serve, bind=view_bind)
    # a paced run shows its live display on the terminal; a simulation, a progress bar
    with progress_bar(f"running {Path(graph).name}", quiet or paced) as advance:
        report = run_graph(graph, duration=duration, frame=frame, set_args=set_args, profile=profile, taps=taps,
                           save=save, speed=pace, live=live, arming=arming, shadow=shadow, changes=changes,
                           record=record, record_taps=record_set, placement=placement, argv=sys.argv[1:],
                           view=targets, listeners=display, foxglove=foxglove, progress=advance,
                           warn=None if quiet else lambda text: click.echo(f"warning: {text}", err=True),
                           run_context=controls, zygote=zygote)
    if not quiet:
        for line in run_summary(report, show_taps=bool(taps)):
            click.echo(line)


def run_summary(report, show_taps: bool) -> list[str]:
    """The lines `rehabflow run` prints about a finished run."""
    model, result = report.model, report.result
    kernels = report.kernels
    kernel = "from cache" if kernels["cached"] else f"compiled in {kernels['compile_seconds']:.1f} s"
    frame = f"frame {report.frame}"
    if report.frame != model.frame:
        frame += f", the simulation's own (the graph's: {model.frame}; --frame sets it)"
    lines = [f"{model.name}: {result.samples} samples ({report.simulated_seconds:g} s at {model.base_rate:g} Hz, "
             f"{frame}) in {result.seconds:.3f} s = {report.speed:,.0f}× real time; "
             f"start-up {report.startup_seconds:.2f} s, kernels {kernel}"]
    if report.session:
        how = "threads of this process" if report.placement == "threads" else "processes"
        lines.append(f"over zenoh: {report.nodes} node(s) in {how}, session {report.session}; "
                     f"gaps {result.gaps}, late frames {result.late}, rejected messages {result.rejected}")
    if result.stopped_early:
        lines.append(f"stopped by the graph at sample {result.samples}")
    if result.timing:
        from .live_display import deadline_lines
        frame_seconds = report.frame / model.base_rate / (report.speed_factor or 1.0)
        lines += deadline_lines(result.timing, frame_seconds)
    if show_taps:
        for name, data in result.signals.items():
            if data.size and tuple(name.rsplit(".", 1)) in report.saved:
                lines.append(f"  {name}: {len(data)} samples @ {result.rates[name]:g} Hz, last {format_values(data[-1])}, "
                             f"min {format_values(data.min(axis=0))}, max {format_values(data.max(axis=0))}")
    if report.save_path:
        lines.append(f"saved {len(report.saved)} signals to {report.save_path}")
    if report.recorder:
        path = report.recorder.path
        lines.append(f"recorded {len(report.recorder.taps)} signals to {path} ({path.stat().st_size / 1e6:.2f} MB)")
    if report.viewer:
        lines.append(view_summary(report.viewer))
    return lines


def view_summary(viewer) -> str:
    """The line `rehabflow run` prints about --view / --rrd / --view-serve."""
    where = [w for w, on in (("a viewer", viewer.targets.spawn), (f"{viewer.url}", viewer.url),
                             (f"{viewer.targets.rrd}", viewer.targets.rrd)) if on]
    text = (f"viewed {len(viewer.layout.signals())} signals in {len(viewer.layout.panels)} panels "
            f"({', '.join(where)})")
    if viewer.dropped:
        text += f"; the viewer fell behind: {viewer.dropped} batches were not shown"
    if viewer.failure is not None:
        text += f"; viewing stopped: {viewer.failure}"
    return text
