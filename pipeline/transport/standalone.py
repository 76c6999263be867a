"""One node of a session, run by itself: what `rehabflow node` does, as a library call.

`run_node(...)` validates the graph, fixes the run plan every member must agree on, opens the
node's zenoh session (listening, for `tap` and `status` on this machine, on a loopback port of
its own unless it is managed by a launcher or uses TLS), writes the session file that `tap` and
`status` read, runs the node until the session ends and returns how it ended with its runner
(counters, events, status) for whoever prints or saves them.
"""
from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError, did_you_mean, one_of
from ..signals import SignalWatch
from ..validation import load_model, parse_change
from . import sessions
from ..loopback import free_port
from .keys import SESSION_ID
from .node_runner import NodeRunner
from .control import Stop
from .participant import install_signal_handlers
from ..runtime.pacing import LiveOptions
from .plan import RunPlan


@dataclass
class NodeRun:
    """How a node's run ended (`outcome`) and its runner (counters, events, status)."""

    outcome: Stop
    runner: NodeRunner
    listen: list

    def report(self) -> dict:
        """What `--report FILE.json` holds."""
        runner, outcome = self.runner, self.outcome
        return {"outcome": {"state": outcome.state, "status": outcome.status, "message": outcome.message},
                "status": runner.status(), "events": runner.events, "lost": runner.lost_log}

    def write_report(self, path) -> None:
        Path(path).write_text(json.dumps(self.report(), indent=2, default=str), encoding="utf-8")


def run_node(graph, node_name: str, *, session: str | None = None, connect=(), listen=(),
             mode: str = "peer", connect_timeout: float = 30.0, duration: float | None = None,
             frame: int | None = None, set_args=(), profile: str | None = None,
             speed: float | None = None, arming: str = "never", shadow: bool = False, changes=(),
             samples: int | None = None, wait_for=(),
             managed: bool = False, tls=None, announce=None) -> NodeRun:
    """Run node `node_name` of `graph` in session `session` (default: the graph's name).

    announce(text) is told, before the session starts, where the node listens and connects.
    """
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
    plan = RunPlan(model, session, int(frame or model.frame), samples,
                   [parse_change(text, model) for text in changes],
                   dataclasses.replace(LiveOptions.from_graph(model.flat.live, speed), arming=arming, shadow=shadow))
    listen = list(listen)
    if mode == "peer" and not managed and tls is None:   # for `tap` and `status` on this machine
        listen.append(f"tcp/127.0.0.1:{free_port()}")      # (with TLS, no plain-text listener)
    runner = NodeRunner(plan, node_name, listen=listen, connect=connect, mode=mode, tls=tls,
                        connect_timeout=connect_timeout, wait_for=wait_for, managed=managed)
    install_signal_handlers(runner)
    path = None if managed else sessions.write(session, f"node-{node_name}", graph=os.path.abspath(graph),
                                               digest=plan.hash, nodes=list(model.nodes), endpoints=listen)
    try:
        if announce is not None:
            announce(f"node {node_name} of {model.name} (graph hash {plan.hash}), session {session}: "
                     f"listening on {', '.join(listen) or 'nothing'}"
                     + (f", connecting to {', '.join(connect)}" if connect else ""))
        with SignalWatch(runner.control.estop):     # Ctrl-C or SIGTERM: actuators stop at once
            outcome = runner.run()
    finally:
        sessions.remove(path)
    return NodeRun(outcome, runner, listen)
