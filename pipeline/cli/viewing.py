"""Commands that show sessions: view (a recording in rerun), report (a training session's figures)."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from ..errors import UserError
from ..loopback import free_port
from .app import cli

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba, mcap nor rerun.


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
    from ..progress import progress_bar
    from ..view.convert import convert
    from ..view.sinks import Targets, grpc_url
    viewer = None
    if web:
        from ..view.webviewer import WebViewer
        viewer = WebViewer(bind, web_port)
    targets = Targets(spawn=not web and not rrd, rrd=Path(rrd) if rrd else None,
                      serve_port=grpc_port if web else None, bind=bind)
    with progress_bar(f"converting {Path(recording).name}", quiet) as advance:
        if viewer is not None:   # the address first: the page can load while the data comes
            targets.serve_port = grpc_port or free_port()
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
    from ..report import write_report
    try:
        chosen = [int(t) for t in trials.split(",")] if trials else None
    except ValueError:
        raise UserError(f"--trials {trials}: expected trial numbers, e.g. 1,4,9") from None
    done = write_report(recording, output, chosen)
    rms = ", ".join(f"{j.label} {j.rms()[-1]:.2f}°" for j in done.session.joints)
    click.echo(f"{done.session.trials} trials; last RMS {rms} (target {done.session.target:g}°)")
    click.echo(f"wrote {len(done.figures)} figures and {done.page}")
