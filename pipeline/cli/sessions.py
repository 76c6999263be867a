"""Commands about sessions over zenoh: node, router, status, tap."""
from __future__ import annotations

import sys

import click

from .app import cli
from .options import graph_options, observer_options, parse_speed, tls_options, zenoh_options

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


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
@graph_options
@click.option("--speed", metavar="X", help="live: pace at X times real time (the same on every node)")
@click.option("--arming", type=click.Choice(["never", "auto", "operator"]), default="never", show_default=True,
              help="live: may a stimulator arm (auto: when its gate opens; operator: when told, e.g. "
                   "`rehabflow arm`)")
@click.option("--shadow", is_flag=True, help="live: every actuator disarmed; what it would send is recorded")
@click.option("--change", "changes", multiple=True, metavar="T:BLOCK.PARAM=VALUE")
@click.option("--report", type=click.Path(), metavar="FILE.json", help="write the node's counters and events when it ends")
@zenoh_options
@click.option("--samples", type=int, hidden=True)
@click.option("--wait-for", "wait_for", multiple=True, hidden=True)
@click.option("--managed", is_flag=True, hidden=True)
@click.option("--parent", type=int, hidden=True)
def node(graph, node_name, session, connect, listen, mode, connect_timeout, duration, frame, set_args,
         profile, speed, arming, shadow, changes, report, tls_root_ca, tls_certificate, tls_key, tls_mtls,
         tls_no_verify_name, samples, wait_for, managed, parent):
    if parent is not None:
        from ..signals import die_with_parent
        die_with_parent(parent)
    from ..transport.standalone import run_node
    done = run_node(graph, node_name, session=session, connect=connect, listen=listen, mode=mode,
                    connect_timeout=connect_timeout, duration=duration, frame=frame, set_args=set_args,
                    profile=profile, speed=parse_speed(speed), arming=arming, shadow=shadow,
                    changes=changes, samples=samples,
                    wait_for=wait_for, managed=managed,
                    tls=tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name),
                    announce=None if managed else lambda text: click.echo(text, err=True))
    if report:
        done.write_report(report)
    outcome, runner = done.outcome, done.runner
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
@zenoh_options
def router(listen, connect, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from ..transport.observe import router as run_router
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_router(listen, connect, tls=tls, echo=lambda t: click.echo(t, err=True))



@cli.command(help="Show the nodes of a running session: health, frames processed, gaps, late frames.")
@observer_options
@click.option("--json", "as_json", is_flag=True, help="machine-readable")
def status(session, connect, mode, as_json, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from ..transport.observe import status as show_status
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    show_status(session, connect, as_json=as_json, tls=tls, mode=mode,
                echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


@cli.command(help="Watch a block output of a running session: values, a sparkline, the rate.")
@click.argument("signal", metavar="BLOCK.PORT")
@observer_options
@click.option("--frames", type=int, metavar="N", help="stop after N frames")
@click.option("--seconds", type=float, metavar="S", help="stop after S seconds")
@click.option("--interval", type=float, default=0.5, show_default=True, help="seconds between summary lines")
@click.option("--values", is_flag=True, help="print every sample (time, value) instead of summaries")
def tap(signal, session, connect, mode, frames, seconds, interval, values, tls_root_ca, tls_certificate,
        tls_key, tls_mtls, tls_no_verify_name):
    from ..transport.observe import tap as run_tap
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_tap(signal, session, connect, frames=frames, seconds=seconds, interval=interval, values=values,
            tls=tls, mode=mode, echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


@cli.command(help="Emergency stop: every stimulator of a running session stops at once (the run "
                   "ends with the actuators safe).")
@observer_options
@click.option("--reason", default="", help="said in the session's journal and the recording")
def estop(session, connect, mode, reason, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from ..transport.observe import send_control
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    send_control("estop", session, connect, tls=tls, mode=mode, reason=reason,
                 echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


@cli.command(help="Arm the stimulators of a running session that wait for the operator (a live run "
                   "without --arm): stimulation may start once each one's arming gate is open.")
@observer_options
def arm(session, connect, mode, tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name):
    from ..transport.observe import send_control
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    send_control("arm", session, connect, tls=tls, mode=mode,
                 echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))
