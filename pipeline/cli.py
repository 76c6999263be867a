"""The `rehabflow` command line.

Every user mistake is a `UserError`, printed as file:line:column diagnostics with exit status 1;
a failure inside a running graph names its node and block. No tracebacks for either.
"""
from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path

import click

from .errors import UserError

SET_HELP = ("NAME=VALUE sets a ${NAME} variable; BLOCK.PARAM=VALUE overrides a block parameter "
            "(repeatable; VALUE is YAML: 3, 0.5, [1, 2], text)")


def main(argv=None) -> int:
    try:
        status = cli.main(args=argv, prog_name="rehabflow", standalone_mode=False)
        if isinstance(status, int):   # click returns the code of an Exit raised in a command
            return status
    except UserError as exc:
        click.echo(exc.render(), err=True)
        return 1
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:
        from .runtime import RunFailure
        if isinstance(exc, RunFailure):
            click.echo(f"error: {exc}", err=True)
            return 1
        raise
    return 0


def entry_point():
    sys.exit(main())


@click.group(help="rehabflow: dataflow graphs of EMG, FES and PAM exoskeleton blocks.")
@click.version_option(package_name="rehabflow")
def cli():
    pass


def _graph_options(f):
    f = click.option("--profile", metavar="FILE", help="subject profile (overrides the graph's profile:)")(f)
    f = click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)(f)
    return f


@cli.command(help="Check graph files; print 'ok' or every error found.")
@click.argument("graphs", nargs=-1, required=True, type=click.Path())
@_graph_options
def validate(graphs, set_args, profile):
    from .validation import load_model
    failed = 0
    for graph in graphs:
        try:
            model = load_model(graph, set_args=list(set_args), profile=profile)
        except UserError as exc:
            click.echo(exc.render(), err=True)
            failed += 1
            continue
        nodes = ", ".join(f"{n} ({len(b)})" for n, b in model.nodes.items())
        click.echo(f"ok: {graph}: {len(model.blocks)} blocks, {len(model.connections)} wires, "
                   f"{model.base_rate:g} Hz, frame {model.frame}; nodes: {nodes}")
    if failed:
        raise click.exceptions.Exit(1)


@cli.command(help="Run a graph as fast as possible (or paced with --speed). A graph with several "
                   "nodes runs one process per node over zenoh (loopback only); a single-node graph "
                   "runs in this process unless --zenoh or --threads is given.")
@click.argument("graph", type=click.Path())
@click.option("--duration", type=float, metavar="SECONDS", help="how long to run (default: the graph's duration:)")
@click.option("--frame", type=int, metavar="N", help="samples per frame (results do not depend on it)")
@_graph_options
@click.option("--save", metavar="FILE.npz", type=click.Path(), help="write the tapped signals as arrays named block.port")
@click.option("--tap", "taps", multiple=True, metavar="BLOCK.PORT", help="signals to keep (default: every block output)")
@click.option("--speed", metavar="X", help="pace the run at X times real time (default: max, as fast as possible)")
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
def run(graph, duration, frame, set_args, profile, save, taps, speed, changes, record, record_taps,
        in_process, over_zenoh, threads, view, rrd, view_serve, view_bind, foxglove, quiet):
    from .progress import progress_bar
    from .runner import run as run_graph
    from .view.sinks import Targets
    chosen = [name for name, flag in (("--in-process", in_process), ("--zenoh", over_zenoh),
                                      ("--threads", threads)) if flag]
    if len(chosen) > 1:
        raise UserError(f"{' and '.join(chosen)} exclude each other", allowed="one of them")
    placement = {"--in-process": "in-process", "--zenoh": "processes", "--threads": "threads"}.get(
        chosen[0] if chosen else "", "auto")
    record_set = [t.strip() for t in (record_taps or "").split(",") if t.strip()]
    targets = Targets(spawn=view, rrd=Path(rrd) if rrd else None, serve_port=view_serve, bind=view_bind)
    with progress_bar(f"running {Path(graph).name}", quiet) as advance:
        report = run_graph(graph, duration=duration, frame=frame, set_args=set_args, profile=profile,
                           taps=taps, save=save, speed=parse_speed(speed), changes=changes, record=record,
                           record_taps=record_set, placement=placement, argv=sys.argv[1:], view=targets,
                           foxglove=foxglove, progress=advance)
    if not quiet:
        for line in run_summary(report, show_taps=bool(taps)):
            click.echo(line)


def run_summary(report, show_taps: bool) -> list[str]:
    """The lines `rehabflow run` prints about a finished run."""
    model, result = report.model, report.result
    kernels = report.kernels
    kernel = "from cache" if kernels["cached"] else f"compiled in {kernels['compile_seconds']:.1f} s"
    lines = [f"{model.name}: {result.samples} samples ({report.simulated_seconds:g} s at {model.base_rate:g} Hz, "
             f"frame {report.frame}) in {result.seconds:.3f} s = {report.speed:,.0f}× real time; "
             f"start-up {report.startup_seconds:.2f} s, kernels {kernel}"]
    if report.session:
        how = "threads of this process" if report.placement == "threads" else "processes"
        lines.append(f"over zenoh: {report.nodes} node(s) in {how}, session {report.session}; "
                     f"gaps {result.gaps}, late frames {result.late}, rejected messages {result.rejected}")
    if result.stopped_early:
        lines.append(f"stopped by the graph at sample {result.samples}")
    if show_taps:
        for name, data in result.signals.items():
            if data.size and tuple(name.rsplit(".", 1)) in report.saved:
                lines.append(f"  {name}: {len(data)} samples @ {result.rates[name]:g} Hz, last {_fmt(data[-1])}, "
                             f"min {_fmt(data.min(axis=0))}, max {_fmt(data.max(axis=0))}")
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


def parse_speed(text) -> float | None:
    """--speed: "max" (or nothing) = as fast as possible, else a positive multiple of real time."""
    if text is None or str(text).lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise UserError(f"--speed {text}: expected a positive number or 'max'", allowed="max, 1, 0.5, 10, …")
    return value


def _fmt(x) -> str:
    import numpy as np
    arr = np.atleast_1d(x)
    text = ", ".join(f"{v:.6g}" for v in arr[:8]) + (", …" if arr.size > 8 else "")
    return text if arr.size == 1 else f"[{text}]"


# ------------------------------------------------------------------------- recordings
# (each command imports its module when it runs: the CLI starts without mcap, numpy or numba)
def _load_recording(path):
    from .recording import load
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = load(path)
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    return rec


@cli.command(help="Summarise a recording: duration, channels, metadata, the graph.")
@click.argument("recording", type=click.Path())
@click.option("--no-graph", is_flag=True, help="do not print the graph file")
def inspect(recording, no_graph):
    rec = _load_recording(recording)
    info = rec.info
    state = "truncated" if rec.truncated else rec.metadata.get("rehabflow.end", {}).get("outcome", "complete")
    click.echo(f"{rec.path}  (rehabflow recording, format {info.get('format')}, {state})")
    click.echo(f"graph: {rec.graph_name} ({info.get('graph_file')}), session {rec.session}, "
               f"started {info.get('start_time')} on {info.get('host')}")
    click.echo(f"duration: {rec.duration:.3f} s of sample clock at base rate {rec.base_rate:g} Hz; "
               f"{len(rec.signals)} channels, {rec.messages} messages, {rec.chunks} chunks")
    opts = rec.run_options
    shown = {k: v for k, v in opts.items() if v not in (None, [], "") and k != "argv"}
    click.echo(f"run options: {json.dumps(shown)}")
    if info.get("profile_file"):
        click.echo(f"profile: {info['profile_file']}")
    seeds = json.loads(info.get("seeds") or "{}")
    if seeds:
        click.echo("seeds: " + ", ".join(f"{k}={v}" for k, v in seeds.items()))
    vers = json.loads(info.get("versions") or "{}")
    click.echo("versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()))
    if rec.changes:
        click.echo(f"parameter changes: {len(rec.changes)}")
        for c in rec.changes:
            click.echo(f"  {c.sample / rec.base_rate:.3f} s (sample {c.sample}): {c.block}.{c.param} = {c.value!r}")
    click.echo(f"{'channel':<28} {'rate Hz':>9} {'width':>5} {'dtype':>7} {'samples':>9} {'frames':>7} {'gaps':>5}")
    for name, sig in rec.signals.items():
        click.echo(f"{name:<28} {sig.rate:>9g} {sig.width:>5} {sig.dtype:>7} {len(sig.index):>9} "
                   f"{sig.frames:>7} {len(sig.gaps):>5}")
    graph_file = info.get("graph_file")
    if not no_graph and graph_file in rec.attachments:
        click.echo(f"\n--- {graph_file} ---")
        click.echo(rec.attachments[graph_file].decode().rstrip())


@cli.command(help="Export a recording's signals as .npz or CSV files, as an MCAP file of channels "
                   "Foxglove and other MCAP viewers plot (foxglove), or as a rerun file (rrd).")
@click.argument("recording", type=click.Path())
@click.option("--format", "fmt", type=click.Choice(["npz", "csv", "foxglove", "rrd"]), default="npz",
              show_default=True)
@click.option("--tap", "taps", multiple=True, metavar="BLOCK.PORT", help="only these signals")
@click.option("-o", "--output", type=click.Path(), help="output file (npz, foxglove, rrd) or folder (csv)")
@click.option("--max-rate", type=float, metavar="HZ", help="foxglove: at most this many samples per second per signal")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def export(recording, fmt, taps, output, max_rate, quiet):
    from .recording.export import default_output, selected, write_csv, write_npz
    if fmt in ("foxglove", "rrd"):
        _export_streamed(recording, fmt, taps, output, max_rate, quiet)
        return
    rec = _load_recording(recording)
    names = selected(rec, taps)
    out = Path(output) if output else default_output(recording, fmt)
    if out.exists() and fmt == "npz":
        raise UserError(f"{out} exists; choose another name with -o")
    if fmt == "npz":
        write_npz(rec, out, names)
        click.echo(f"wrote {len(names)} signals to {out}")
        return
    write_csv(rec, out, names)
    click.echo(f"wrote {len(names)} CSV files to {out}/")


def _export_streamed(recording, fmt, taps, output, max_rate, quiet):
    """export --format foxglove / rrd: the recording read chunk by chunk, never whole."""
    from .progress import progress_bar
    stem = Path(recording).with_suffix("")
    out = Path(output) if output else Path(f"{stem}-foxglove.mcap" if fmt == "foxglove" else f"{stem}.rrd")
    with progress_bar(f"exporting {Path(recording).name}", quiet) as advance:
        if fmt == "foxglove":
            from .recording.foxglove import export_foxglove
            messages, scan = export_foxglove(recording, out, taps, max_rate=max_rate, progress=advance)
            warning = f"{recording}: {scan.describe()}; exported as far as it goes" if scan.damaged else ""
            what = f"{messages} JSON messages (one per sample)"
        else:
            if taps or max_rate:
                raise UserError("--format rrd writes the recording's layout; --tap and --max-rate are for "
                                "the other formats", hint="rehabflow view REC.mcap --rrd FILE --from S --to S")
            from .view.convert import convert
            from .view.sinks import Targets
            done = convert(recording, Targets(rrd=out), full=True, progress=advance)
            done.close()
            warning = done.warning
            what = f"{len(done.layout.signals())} signals in {len(done.layout.panels)} panels"
    if warning:
        click.echo(f"warning: {warning}", err=True)
    click.echo(f"wrote {what} to {out}")


@cli.command(help="Show a recording in rerun with the layout of its graph: the native viewer (spawned, "
                   "its server on 127.0.0.1), or --web: the web viewer served on 127.0.0.1 for a "
                   "browser. Long recordings are shown as a min/max overview (see --max-points).")
@click.argument("recording", type=click.Path())
@click.option("--web", is_flag=True, help="serve the web viewer and print its address (until Ctrl-C)")
@click.option("--web-port", type=int, default=9090, show_default=True, help="the web viewer's port (0: a free one)")
@click.option("--port", "grpc_port", type=int, default=0, help="the gRPC server's port for --web (default: a free one)")
@click.option("--bind", default="127.0.0.1", show_default=True, metavar="ADDRESS",
              help="where the web viewer and its gRPC server listen")
@click.option("--rrd", type=click.Path(), metavar="FILE.rrd",
              help="save what is shown to a rerun file instead of opening a viewer (with --web: as well)")
@click.option("--from", "start", type=float, metavar="S", help="from this time of the sample clock, s")
@click.option("--to", "end", type=float, metavar="S", help="up to this time, s")
@click.option("--max-points", type=int, default=10_000_000, show_default=True,
              help="above this many scalars, show a min/max overview")
@click.option("--full", is_flag=True, help="every sample, however long the recording")
@click.option("--serve-seconds", type=float, hidden=True)
@click.option("-q", "--quiet", is_flag=True, help="print only errors and warnings")
def view(recording, web, web_port, grpc_port, bind, rrd, start, end, max_points, full, serve_seconds, quiet):
    from .progress import progress_bar
    from .view.convert import convert
    from .view.sinks import Targets, grpc_url
    viewer = None
    if web:
        from .view.webviewer import WebViewer
        viewer = WebViewer(bind, web_port)
    targets = Targets(spawn=not web and not rrd, rrd=Path(rrd) if rrd else None,
                      serve_port=grpc_port if web else None, bind=bind)
    with progress_bar(f"converting {Path(recording).name}", quiet) as advance:
        if viewer is not None:   # the address first: the page can load while the data comes
            targets.serve_port = grpc_port or _free_port()
            click.echo(f"open {viewer.url(grpc_url(targets))}")
            sys.stdout.flush()
        done = convert(recording, targets, start=start, end=end, max_points=max_points, full=full,
                       progress=advance)
    if done.warning:
        click.echo(f"warning: {done.warning}", err=True)
    if not quiet:
        how = (f"overview: min/max over {done.bucket_seconds * 1000:.3g} ms buckets" if done.bucket_seconds
               else "every sample")
        click.echo(f"{recording}: {len(done.layout.signals())} signals in {len(done.layout.panels)} panels, "
                   f"{done.duration:.2f} s of sample clock ({how}); first data after {done.first_sent or 0:.2f} s")
    if viewer is None:
        done.close()
        return
    try:
        _serve_until_interrupted(serve_seconds)
    finally:
        done.close()
        viewer.close()


def _free_port() -> int:
    from .transport.config import free_port
    return free_port()


def _serve_until_interrupted(seconds) -> None:
    """Keep serving until Ctrl-C or SIGTERM (or for `seconds`, in tests)."""
    import signal
    import threading
    import time
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        deadline = None if seconds is None else time.monotonic() + seconds
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            stop.wait(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)


@cli.command(help="Write the figures of a reach-to-grasp training session (tracking error and RMS per "
                   "trial, angle vs desired, stimulation with α and the grasp) as PNG, and index.html "
                   "showing them with the session's provenance. Needs the report extra (matplotlib).")
@click.argument("recording", type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(), metavar="DIR")
@click.option("--trials", metavar="N,M,…", help="trials whose angles are drawn (default: first, middle, last)")
def report(recording, output, trials):
    from .report import write_report
    try:
        chosen = [int(t) for t in trials.split(",")] if trials else None
    except ValueError:
        raise UserError(f"--trials {trials}: expected trial numbers, e.g. 1,4,9") from None
    done = write_report(recording, output, chosen)
    rms = ", ".join(f"{j.label} {j.rms()[-1]:.2f}°" for j in done.session.joints)
    click.echo(f"{done.session.trials} trials; last RMS {rms} (target {done.session.target:g}°)")
    click.echo(f"wrote {len(done.figures)} figures and {done.page}")


@cli.command(help="Rewrite a recording cut short by a crash, whole and with an index.")
@click.argument("recording", type=click.Path())
@click.option("-o", "--output", type=click.Path(), help="output file (default: NAME-repaired.mcap)")
def repair(recording, output):
    from .recording.repair import repair as repair_file
    out, rec = repair_file(recording, output)
    what = rec.recovered or "the file was complete"
    click.echo(f"{recording}: {what}")
    click.echo(f"wrote {out} ({len(rec.signals)} channels, {rec.duration:.3f} s)")


@cli.command(help="Compare two recordings channel by channel and trace where they diverge.")
@click.argument("a", type=click.Path())
@click.argument("b", type=click.Path())
@click.option("--tolerance", type=float, default=0.0, show_default=True, help="absolute tolerance")
def diff(a, b, tolerance):
    from .recording.diff import diff as diff_recordings
    ra, rb = _load_recording(a), _load_recording(b)
    rows, origin = diff_recordings(ra, rb, tolerance)
    same = sum(r.status == "same" for r in rows)
    for r in rows:
        if r.status == "same":
            continue
        if r.status == "differs":
            click.echo(f"{r.name:<28} differs from sample {r.first_sample} (t = {r.first_time:.4f} s), "
                       f"{r.count} samples, max |Δ| {r.max_abs:.6g}")
        else:
            click.echo(f"{r.name:<28} {r.status}")
    click.echo(f"{same} of {len(rows)} channels agree" + ("" if tolerance == 0 else f" within {tolerance:g}"))
    if origin:
        block = origin.rsplit(".", 1)[0]
        click.echo(f"divergence starts in block {block} (at {origin}: the earliest and furthest "
                   "upstream difference)")
        raise click.exceptions.Exit(1)


@cli.command(help="Re-run a recording's source signals through its graph, or an edited GRAPH.")
@click.argument("recording", type=click.Path())
@click.argument("graph", required=False, type=click.Path())
@click.option("--map", "maps", multiple=True, metavar="RECORDED.PORT=BLOCK.PORT",
              help="feed a recorded signal into this block output (repeatable)")
@click.option("--speed", metavar="X|max", default="max", show_default=True, help="pacing, times real time")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
@click.option("--record", is_flag=False, flag_value="auto", default=None, metavar="[OUT.mcap]",
              help="record the replay too")
@click.option("--frame", type=int, metavar="N",
              help="samples per frame (default: the recorded one; at --speed max on one node, 0.5 s)")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def replay(recording, graph, maps, speed, set_args, record, frame, quiet):
    from .progress import SampleProgress, progress_bar
    from .recording.writer import default_path
    from .replay import plan_replay, replay_run_info, run_replay
    pace = parse_speed(speed)
    rec = _load_recording(recording)
    plan = plan_replay(rec, graph, maps, set_args)
    model = plan.model
    if frame is not None and frame < 1:
        raise UserError(f"--frame must be ≥ 1, got {frame}")
    for block, ports in plan.substituted.items():
        click.echo(f"source {block}: " + ", ".join(f"{p} <- {n}" for p, n in ports.items()))
    if plan.recovered_samples is not None:
        click.echo(f"the recording ends at sample {plan.samples} ({plan.samples / model.base_rate:g} s of "
                   "sample clock): replaying what was recovered")
    path = None
    if record is not None:
        path = default_path(model.name) if record == "auto" else Path(record)
    with progress_bar(f"replaying {Path(recording).name}", quiet, total=plan.samples) as advance:
        outcome = run_replay(plan, rec, speed=pace, frame=frame, record_to=path,
                             run_info=replay_run_info(recording, rec, graph, maps, set_args, speed),
                             listeners=[SampleProgress(advance)])
    result = outcome.run
    sim = result.samples / model.base_rate
    click.echo(f"replayed {result.samples} samples ({sim:g} s) through {plan.graph_label} in "
               f"{result.seconds:.3f} s = {sim / max(result.seconds, 1e-9):,.0f}× real time")
    for name in outcome.differing:
        click.echo(f"  {name}: differs from the recording")
    click.echo(f"{len(outcome.compared) - len(outcome.differing)} of {len(outcome.compared)} recorded channels "
               "reproduced bit for bit")
    if outcome.recorded_to:
        click.echo(f"recorded the replay to {outcome.recorded_to}")


@cli.group(invoke_without_command=True, help="List block types by domain; 'blocks show TYPE' documents one.")
@click.option("--domain", help="only this domain")
@click.pass_context
def blocks(ctx, domain):
    if ctx.invoked_subcommand is not None:
        return
    from .registry import by_domain
    groups = by_domain()
    if domain and domain not in groups:
        from .errors import did_you_mean, one_of
        raise UserError(f"unknown domain '{domain}'", allowed=one_of(groups), hint=did_you_mean(domain, groups))
    for name, classes in groups.items():
        if domain and name != domain:
            continue
        click.echo(f"{name}:")
        for cls in classes:
            click.echo(f"  {cls.type:<22} {cls.summary()}")


@blocks.command("show", help="Print one block type's documentation.")
@click.argument("type_name", metavar="TYPE")
def blocks_show(type_name):
    from .block.docs import render_documentation
    from .registry import block_types
    types = block_types()
    if type_name not in types:
        from .errors import did_you_mean, one_of
        raise UserError(f"unknown block type '{type_name}'", allowed=one_of(types),
                        hint=did_you_mean(type_name, types))
    click.echo(render_documentation(types[type_name]))


@cli.command(help="Draw a graph as a picture like the paper's block diagrams (SVG or PNG): blocks with "
                   "their ports, wires, subsystems (--expand to open them), rates by colour, nodes as "
                   "bands, zenoh hops dashed, algebraic loops and errors in red.")
@click.argument("graph", type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(), metavar="FILE.svg|FILE.png")
@click.option("--expand", multiple=True, metavar="INSTANCE|all", help="draw this subsystem instance opened (repeatable)")
@_graph_options
def draw(graph, output, expand, set_args, profile):
    from .draw import draw as draw_graph
    diagram = draw_graph(graph, output, expand=expand, set_args=set_args, profile=profile)
    click.echo(f"drew {diagram.name} to {output}" + (f" with {len(diagram.errors)} error(s) highlighted"
                                                    if diagram.errors else ""))
    if diagram.errors:
        raise UserError(diagram.errors)


@cli.command(help="Print the JSON Schema of graph files (for editor completion).")
@click.option("-o", "--output", type=click.Path(), help="write to this file instead of stdout")
def schema(output):
    from .schema import graph_schema
    text = json.dumps(graph_schema(), indent=2)
    if output:
        Path(output).write_text(text + "\n", encoding="utf-8")
    else:
        click.echo(text)


@cli.command(help="Calibrate α (eq. 17): measure the EMG envelope at rest and in maximum "
                   "contraction with GRAPH, and write EMG_0 and EMG_Max (emg_rest, emg_max) into "
                   "the subject profile. Without --rest/--max the graph's synthetic subject "
                   "performs the two phases.")
@click.argument("graph", type=click.Path())
@click.option("--subject", required=True, metavar="PROFILE", type=click.Path(),
              help="the subject profile to calibrate (also the graph's profile)")
@click.option("--rest", metavar="FILE", help="recording of the rest phase (.npz, .npy, .csv, .mcap)")
@click.option("--max", "maximum", metavar="FILE", help="recording of the maximum-contraction phase")
@click.option("--fs", type=float, metavar="HZ", help="sample rate of .npy/.csv recordings")
@click.option("--resample", is_flag=True, help="resample recordings to the graph's EMG rate")
@click.option("--signal", metavar="BLOCK.PORT", help="the EMG signal in an .mcap recording")
@click.option("--seconds", type=float, default=5.0, show_default=True, help="length of each simulated phase")
@click.option("--settle", type=float, default=1.0, show_default=True, help="seconds discarded at the start of each phase")
@click.option("--min-ratio", type=float, default=3.0, show_default=True, help="refuse unless EMG_Max ≥ ratio × EMG_0")
@click.option("--with-stim", is_flag=True, help="keep the graph's stimulation on while measuring")
@click.option("--dry-run", is_flag=True, help="show the measurement; do not write the profile")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def calibrate(graph, subject, rest, maximum, fs, resample, signal, seconds, settle, min_ratio,
              with_stim, dry_run, set_args, quiet):
    from .calibration import calibrate as measure
    from .progress import progress_bar
    with progress_bar("calibrating (rest, then maximum)", quiet, total=None) as advance:
        result = measure(graph, subject, rest=rest, maximum=maximum, fs=fs, resample=resample,
                         signal=signal, seconds=seconds, settle=settle, min_ratio=min_ratio,
                         with_stim=with_stim, write=not dry_run, set_args=list(set_args),
                         progress=advance)
    click.echo(result.render())


# ------------------------------------------------------------------ nodes over zenoh
def _live_options(model, speed):
    from .transport.plan import LiveOptions
    return LiveOptions.from_graph(getattr(model.flat, "live", None), speed)


def _zenoh_options(f):
    f = click.option("--tls-no-verify-name", is_flag=True,
                     help="accept a certificate that does not name the host (tests with IP endpoints)")(f)
    f = click.option("--tls-mtls", is_flag=True, help="require client certificates (mutual TLS)")(f)
    f = click.option("--tls-key", metavar="PEM", help="this side's private key")(f)
    f = click.option("--tls-certificate", metavar="PEM", help="this side's certificate")(f)
    f = click.option("--tls-root-ca", metavar="PEM", help="CA certificate for tls/ endpoints")(f)
    return f


def _tls(root_ca, certificate, key, mtls, no_verify):
    if not (root_ca or certificate or key):
        return None
    from .transport.config import TlsOptions
    if not root_ca:
        raise UserError("TLS needs --tls-root-ca (the CA that signed the certificates)", loc=None)
    return TlsOptions(root_ca, certificate, key, mtls, not no_verify)


@cli.command(help="Run one node of a graph over zenoh: on each machine of a multi-host session, "
                   "or by hand beside others. Nodes find each other only through the endpoints given.")
@click.argument("graph", type=click.Path())
@click.option("--node", "node_name", required=True, metavar="NAME", help="the node (a key of the graph's nodes:)")
@click.option("--session", metavar="ID", help="session id, the same on every host (default: the graph's name)")
@click.option("--connect", multiple=True, metavar="ENDPOINT", help="tcp/HOST:PORT (or tls/…) of another node or a router (repeatable)")
@click.option("--listen", multiple=True, metavar="ENDPOINT", help="where other nodes connect to this one (repeatable)")
@click.option("--mode", type=click.Choice(["peer", "client"]), default="peer", show_default=True,
              help="client: through a `rehabflow router` given with --connect")
@click.option("--connect-timeout", type=float, default=30.0, show_default=True, metavar="SECONDS",
              help="how long to retry --connect endpoints (every 0.1 s, backing off to 2 s)")
@click.option("--duration", type=float, metavar="SECONDS")
@click.option("--frame", type=int, metavar="N")
@_graph_options
@click.option("--speed", metavar="X", help="live: pace at X times real time (the same on every node)")
@click.option("--change", "changes", multiple=True, metavar="T:BLOCK.PARAM=VALUE")
@click.option("--report", type=click.Path(), metavar="FILE.json", help="write the node's counters and events when it ends")
@_zenoh_options
@click.option("--samples", type=int, hidden=True)
@click.option("--wait-for", "wait_for", multiple=True, hidden=True)
@click.option("--managed", is_flag=True, hidden=True)
@click.option("--parent", type=int, hidden=True)
def node(graph, node_name, session, connect, listen, mode, connect_timeout, duration, frame, set_args,
         profile, speed, changes, report, tls_root_ca, tls_certificate, tls_key, tls_mtls,
         tls_no_verify_name, samples, wait_for, managed, parent):
    if parent is not None:
        from .transport.launcher import die_with_parent
        die_with_parent(parent)
    from .errors import did_you_mean, one_of
    from .validation import load_model
    from .transport import sessions
    from .transport.config import free_port
    from .transport.keys import SESSION_ID
    from .transport.node_runner import NodeRunner
    from .transport.participant import install_signal_handlers
    from .transport.plan import RunPlan
    from .runner import parse_change
    tls = _tls(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    model = load_model(graph, set_args=list(set_args), profile=profile, frame=frame)
    if node_name not in model.nodes:
        raise UserError(f"graph {model.name} has no node '{node_name}'", loc=None,
                        allowed=one_of(model.nodes), hint=did_you_mean(node_name, model.nodes))
    if samples is None:
        seconds = duration if duration is not None else model.duration
        if seconds is None:
            raise UserError(f"{graph}: no duration; give --duration SECONDS or 'duration:' in the graph")
        samples = int(round(seconds * model.base_rate))
    session = session or model.name
    if not SESSION_ID.match(session):
        raise UserError(f"--session {session!r}: not a session id", allowed="letters, digits, _ . - (≤ 64)")
    pace = parse_speed(speed)
    plan = RunPlan(model, session, int(frame or model.frame), samples,
                   [parse_change(t, model) for t in changes], _live_options(model, pace))
    listen = list(listen)
    if mode == "peer" and not managed and tls is None:   # for `tap` and `status` on this machine
        listen.append(f"tcp/127.0.0.1:{free_port()}")      # (with TLS, no plain-text listener)
    runner = NodeRunner(plan, node_name, listen=listen, connect=connect, mode=mode, tls=tls,
                        connect_timeout=connect_timeout, wait_for=wait_for, managed=managed)
    install_signal_handlers(runner)
    path = None if managed else sessions.write(session, f"node-{node_name}", graph=os.path.abspath(graph),
                                               digest=plan.hash, nodes=list(model.nodes), endpoints=listen)
    try:
        if not managed:
            click.echo(f"node {node_name} of {model.name} (graph hash {plan.hash}), session {session}: "
                       f"listening on {', '.join(listen) or 'nothing'}"
                       + (f", connecting to {', '.join(connect)}" if connect else ""), err=True)
        outcome = runner.run()
    finally:
        sessions.remove(path)
    if report:
        Path(report).write_text(json.dumps({"outcome": {"state": outcome.state, "status": outcome.status,
                                                       "message": outcome.message},
                                           "status": runner.status(), "events": runner.events,
                                           "lost": runner.lost_log},
                                          indent=2, default=str), encoding="utf-8")
    if not managed or outcome.state == "refused":
        c = runner.counters
        if outcome.state in ("failed", "refused") or outcome.status:
            text = outcome.message if outcome.message.startswith("error:") else f"error: {outcome.message}"
            click.echo(text, err=True)
        if not managed:
            click.echo(f"node {node_name}: {outcome.state}, {c.windows} windows to sample {runner.end_sample}; "
                       f"frames in {c.frames_in}, out {c.frames_out}; gaps {c.gaps}, late {c.late}, "
                       f"held {c.held}, zeros {c.zeros}, rejected {runner.rejected}", err=True)
    if outcome.status:
        raise click.exceptions.Exit(outcome.status)


@cli.command(help="Run a zenoh router in this process (for nodes on several machines: "
                   "they join with --mode client --connect ENDPOINT).")
@click.option("--listen", multiple=True, metavar="ENDPOINT", help="default tcp/127.0.0.1:7447 (loopback only)")
@click.option("--connect", multiple=True, metavar="ENDPOINT", help="another router to join")
@_zenoh_options
def router(listen, connect, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from .transport.observe import router as run_router
    tls = _tls(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_router(listen, connect, tls=tls, echo=lambda t: click.echo(t, err=True))


def _observer_options(f):
    f = _zenoh_options(f)
    f = click.option("--mode", type=click.Choice(["peer", "client"]), default="peer", show_default=True)(f)
    f = click.option("--connect", multiple=True, metavar="ENDPOINT",
                     help="a node or router of a session elsewhere (then --session is needed)")(f)
    f = click.option("--session", metavar="ID", help="which session (default: the newest on this machine)")(f)
    return f


@cli.command(help="Show the nodes of a running session: health, frames processed, gaps, late frames.")
@_observer_options
@click.option("--json", "as_json", is_flag=True, help="machine-readable")
def status(session, connect, mode, as_json, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from .transport.observe import status as show_status
    tls = _tls(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    show_status(session, connect, as_json=as_json, tls=tls, mode=mode,
                echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


@cli.command(help="Watch a block output of a running session: values, a sparkline, the rate.")
@click.argument("signal", metavar="BLOCK.PORT")
@_observer_options
@click.option("--frames", type=int, metavar="N", help="stop after N frames")
@click.option("--seconds", type=float, metavar="S", help="stop after S seconds")
@click.option("--interval", type=float, default=0.5, show_default=True, help="seconds between summary lines")
@click.option("--values", is_flag=True, help="print every sample (time, value) instead of summaries")
def tap(signal, session, connect, mode, frames, seconds, interval, values, tls_root_ca, tls_certificate,
        tls_key, tls_mtls, tls_no_verify_name):
    from .transport.observe import tap as run_tap
    tls = _tls(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_tap(signal, session, connect, frames=frames, seconds=seconds, interval=interval, values=values,
            tls=tls, mode=mode, echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


if __name__ == "__main__":
    entry_point()
