"""Commands about sessions over zenoh: node, router, status, tap."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click

from ..errors import UserError
from .app import cli
from .options import graph_options, observer_options, parse_speed, tls_options, zenoh_options

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


def _live_options(model, speed):
    from ..transport.plan import LiveOptions
    return LiveOptions.from_graph(getattr(model.flat, "live", None), speed)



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
@click.option("--change", "changes", multiple=True, metavar="T:BLOCK.PARAM=VALUE")
@click.option("--report", type=click.Path(), metavar="FILE.json", help="write the node's counters and events when it ends")
@zenoh_options
@click.option("--samples", type=int, hidden=True)
@click.option("--wait-for", "wait_for", multiple=True, hidden=True)
@click.option("--managed", is_flag=True, hidden=True)
@click.option("--parent", type=int, hidden=True)
def node(graph, node_name, session, connect, listen, mode, connect_timeout, duration, frame, set_args,
         profile, speed, changes, report, tls_root_ca, tls_certificate, tls_key, tls_mtls,
         tls_no_verify_name, samples, wait_for, managed, parent):
    if parent is not None:
        from ..transport.launcher import die_with_parent
        die_with_parent(parent)
    from ..errors import did_you_mean, one_of
    from ..validation import load_model
    from ..transport import sessions
    from ..transport.config import free_port
    from ..transport.keys import SESSION_ID
    from ..transport.node_runner import NodeRunner
    from ..transport.participant import install_signal_handlers
    from ..transport.plan import RunPlan
    from ..runner import parse_change
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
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
