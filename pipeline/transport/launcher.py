"""`rehabflow run` over zenoh: one process (or thread) per node, and a collector for results.

The launcher

1. validates the graph, fixes the run plan (windows, hash) and a fresh session id;
2. opens its own zenoh session on a free loopback port and, when results are wanted (--save,
   --tap, --record), subscribes to those signals as the observer 'run' that every node waits
   for (so nothing is published before the collector listens) and gives credit to (so nodes
   never outrun it: a recorded edge is never dropped);
3. starts each node as `python -m pipeline.cli node GRAPH --node NAME …` would, forked from its
   zygote (pipeline/transport/zygote.py: a fresh interpreter that imported the engine once, so a
   node starts in milliseconds; never a fork of a process holding a zenoh session), each
   listening on its own loopback port and connected to the launcher and to every node started
   before it — a full mesh of direct links, so no frame takes two hops and no scouting or gossip
   is needed; `--threads` runs the same node runners in threads of this process, one zenoh
   session each;
4. writes the session file that `tap` and `status` read;
5. collects, records and assembles the results, and watches the nodes: a node that fails or
   exits stops the session, and its error is shown with its name.

No orphans: nodes share the launcher's process group (Ctrl-C in a terminal reaches all), ask
the kernel for SIGKILL when their parent dies (PR_SET_PDEATHSIG, set in the child and checked
against a race with the parent's death: the zygote dies with the launcher, the nodes with the
zygote), and are terminated, then killed, by the launcher if they outlive a stop by a few
seconds.
"""
from __future__ import annotations

import dataclasses
import os
import re
import secrets
import signal
import subprocess
import sys
import threading
import time

from ..runtime import Result, RunFailure
from ..runtime.ending import Ending, ending_of
from ..runtime.pacing import LiveOptions
from ..signals import Terminated
from . import sessions
from .collector import OBSERVER, Collector
from ..loopback import free_port
from .control import Stop
from .membership import MemberState
from .node_runner import NodeRunner, build_node
from .participant import install_signal_handlers
from .plan import RunPlan
from .zygote import NODE_COMMAND, Zygote, available as zygote_available

STOP_GRACE = 5.0        # s after a stop before the launcher terminates a node, then kills it
POLL_CHILDREN = 0.05    # s: how often the launcher looks at its nodes' processes
EXIT_GRACE = 1.0        # s: a node that exited after a stop may still have its "finished" on the way


def new_session_id(graph_name: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", graph_name).strip("-")[:40] or "graph"
    return f"{stem}-{secrets.token_hex(3)}"


# ------------------------------------------------------------------------------ launcher
class Launcher:
    """Runs a model's nodes over zenoh; `prepare()` starts them, `run()` collects the result.

    Same attributes the CLI reads from an in-process Session: `frame`, `startup`.
    """

    def __init__(self, model, *, graph: str, samples: int, taps=(), recorder=None, speed=None,
                 changes=(), change_texts=(), set_args=(), profile=None, frame_option=None,
                 threads: bool = False, session: str | None = None, live: LiveOptions | None = None,
                 log=None, listeners=(), controls=None, keep: bool = True, zygote: Zygote | None = None):
        """keep: the result holds the collected signals (taps); without it they are only
        recorded and handed to the listeners. zygote: one started already (the launcher closes
        it), else prepare() starts one."""
        self.model = model
        self.graph = graph
        live = live or LiveOptions()
        live = dataclasses.replace(live, speed=speed)
        self.session_id = session or new_session_id(model.name)
        self.plan = RunPlan(model, self.session_id, int(frame_option or model.frame), samples,
                            list(changes), live)
        self.frame = self.plan.frame
        self.taps = list(taps)
        self.keep = keep
        self.recorder = recorder
        self.listeners = list(listeners)     # runtime Listeners: frames, timing, events (a viewer, a display)
        self.controls = controls             # a RunContext whose arm / estop the operator sets
        self.threads = threads
        self.argv_common = _common_args(graph, samples, frame_option, set_args, profile, change_texts, speed)
        self.argv_common += ["--arming", live.arming] + (["--shadow"] if live.shadow else [])
        self.startup = {"compile_seconds": 0.0, "cached": True}
        self.children: dict = {}       # node -> Popen (processes) or Thread
        self.outcomes: dict = {}       # node -> Stop (threads)
        self.runners: dict = {}        # node -> NodeRunner (threads)
        self.collector: Collector | None = None
        self._session_file = None
        self._log = log or (lambda text: print(f"rehabflow run: {text}", file=sys.stderr, flush=True))
        self._stop_sent_at: float | None = None
        self._terminated = set()
        self._exited: dict = {}
        self._handlers = None
        self.outcome: Stop | None = None
        self.zygote = zygote                 # forks the node processes (pipeline/transport/zygote.py)

    # -- start --
    def prepare(self) -> None:
        """Open the launcher's session, start every node, wait until all have joined."""
        if self.zygote is None and not self.threads and zygote_available():
            self.zygote = Zygote()           # first: it warms up while this process sets up
        port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        wait_for = [OBSERVER] if (self.taps or self.recorder or self.listeners) else []
        # nobody waits for (or asks credit of) an observer that collects nothing; it still
        # watches the nodes
        self.collector = Collector(self.plan, self.taps, self.recorder, self.listeners, keep=self.keep,
                                   listen=[self.endpoint],
                                   log=lambda text: self._log(text), managed=True)
        for listener in self.listeners:
            listener.begin(self)
        if self.controls is not None:
            for what, event in (("estop", self.controls.estop), ("arm", self.controls.operator_armed)):
                threading.Thread(target=self._relay, args=(what, event), daemon=True,
                                 name=f"rehabflow-{what}").start()
        self.collector.open()
        self.collector.declare()
        if self.recorder is not None:
            self.recorder.session_id = self.session_id
            self.recorder.start(self.plan.frame)
        self.collector.membership.announce()
        self.node_endpoints = {name: f"tcp/127.0.0.1:{free_port()}" for name in self.model.nodes}
        self._session_file = sessions.write(
            self.session_id, "run", graph=os.path.abspath(self.graph) if self.graph else self.model.name,
            digest=self.plan.hash, nodes=list(self.model.nodes),
            endpoints=[self.endpoint] + list(self.node_endpoints.values()))
        self._handlers = install_signal_handlers(self.collector)
        started = []
        for name in self.model.nodes:
            connect = [self.endpoint] + [self.node_endpoints[earlier] for earlier in started]
            self._start_node(name, [self.node_endpoints[name]], connect, wait_for)
            started.append(name)
        self.collector.loop.later(POLL_CHILDREN, self._poll_timer)
        self.collector.wait_for_members()
        self.ready_at = time.perf_counter()
        for member in self.collector.nodes():
            info = member.info
            self.startup["compile_seconds"] += float(info.get("compile_seconds", 0.0))
            self.startup["cached"] &= bool(info.get("cached", True))

    def _relay(self, what: str, event) -> None:
        """The operator's arm or emergency stop, to every node the moment it is given."""
        event.wait()
        collector = self.collector
        if collector is not None and collector.connection.is_open:
            collector.connection.publish_control(what, reason=getattr(event, "reason", "") or "the operator")

    def _start_node(self, name, listen, connect, wait_for) -> None:
        if self.threads:
            node = build_node(self.plan, name)        # compile here: numba is happier in one thread
            runner = NodeRunner(self.plan, name, node=node, listen=listen, connect=connect,
                                wait_for=wait_for, managed=True, connect_timeout=120.0,
                                log=lambda text: self._log(f"node {name}: {text}"))
            self.runners[name] = runner
            thread = threading.Thread(target=lambda: self.outcomes.__setitem__(name, runner.run()),
                                      name=f"rehabflow-node-{name}", daemon=True)
            thread.start()
            self.children[name] = thread
            return
        argv = ["node", self.graph, "--node", name, "--session", self.session_id, "--managed",
                "--connect-timeout", "120"]
        for endpoint in listen:
            argv += ["--listen", endpoint]
        for endpoint in connect:
            argv += ["--connect", endpoint]
        for observer in wait_for:
            argv += ["--wait-for", observer]
        argv += self.argv_common
        if self.zygote is not None:          # forked warm (it dies with the zygote, the zygote with us)
            self.children[name] = self.zygote.start(argv)
        else:
            self.children[name] = subprocess.Popen(
                [sys.executable, "-m", NODE_COMMAND, *argv, "--parent", str(os.getpid())],
                stdin=subprocess.DEVNULL)

    # -- watching --
    def _poll_timer(self) -> None:
        self._watch()
        if self.collector is not None and self.collector.state != "finished":
            self.collector.loop.later(POLL_CHILDREN, self._poll_timer)

    def _watch(self) -> None:
        """A node process (or thread) that ended without saying so stops the session; a stop
        that the nodes do not honour within STOP_GRACE ends them by signal."""
        collector = self.collector
        for name, child in self.children.items():
            member = collector.members[("node", name)]
            code = _exit_code(child, self.outcomes.get(name))
            if code is None:
                continue
            if member.done:
                continue
            if code in (0, 2):       # ended by a stop: its "finished" may still be on its way
                first = self._exited.setdefault(name, time.monotonic())
                if time.monotonic() - first > EXIT_GRACE:
                    member.state = MemberState.FINISHED
                continue
            if member.state != MemberState.FAILED:
                member.state = MemberState.FAILED
                why = _describe_exit(code)
                member.info = {"message": f"node '{name}' {why}"}
                collector.failures.append((name, f"node '{name}' {why}"))
                collector.journal.note(f"node '{name}' {why}")
                if self.plan.live.live:      # stimulation stops now, saying why, before the stop below ends the run
                    collector.connection.publish_control("estop", reason=f"node '{name}' {why}")
                if collector.control.stop_now is None:
                    collector.control.stop_session(None, "failed", f"node '{name}' {why}")
        if collector.control.stop_now is not None or collector.state == "finished":
            if self._stop_sent_at is None:
                self._stop_sent_at = time.monotonic()
            self._escalate()

    def _escalate(self) -> None:
        if self.threads or self._stop_sent_at is None:
            return
        late = time.monotonic() - self._stop_sent_at
        for name, child in self.children.items():
            if child.poll() is not None:
                continue
            if late > STOP_GRACE + 3.0:
                child.kill()
            elif late > STOP_GRACE and name not in self._terminated:
                child.terminate()
                self._terminated.add(name)

    # -- run --
    def run(self) -> Result:
        collector = self.collector
        start = time.perf_counter()
        outcome = collector.collect()
        seconds = time.perf_counter() - start
        end = collector.end_sample()
        signals, rates = collector.signals(end) if self.taps and self.keep else ({}, {})
        timing = {member.name: member.info["timing"] for member in collector.nodes() if "timing" in member.info}
        result = Result(self.model, signals, rates, end, seconds, collector.control.stop_at is not None,
                        dict(self.startup), ending_of_session(outcome, collector.control.stop_at), timing)
        result.session = self.session_id
        result.gaps = collector.gaps + self._nodes_counted("gaps")
        result.late = self._nodes_counted("late")
        result.rejected = collector.rejected + self._nodes_counted("rejected")
        self.outcome = outcome
        return result

    def _nodes_counted(self, counter: str) -> int:
        """The sum of one counter of every node (from its "finished" event)."""
        return sum(int(member.info.get("counters", {}).get(counter, 0)) for member in self.collector.nodes())

    def close(self, result=None) -> None:
        """Wait for the nodes to leave (terminate / kill the ones that do not), tidy up."""
        collector = self.collector
        if collector is not None and collector.control.stop_now is None and collector.state != "finished":
            try:
                collector.control.stop_session(None, "interrupted", "the launcher is closing")
            except Exception:
                pass
        if self._stop_sent_at is None:
            self._stop_sent_at = time.monotonic()
        deadline = time.monotonic() + STOP_GRACE + 6.0
        while time.monotonic() < deadline:
            if all(_exit_code(child, self.outcomes.get(name)) is not None
                   for name, child in self.children.items()):
                break
            if collector is not None:
                try:
                    collector.finish_if_ended()       # the nodes linger until it says so
                except Exception:                     # its session may be closing
                    pass
                try:
                    collector.loop.wait_until(lambda: False, time.monotonic() + POLL_CHILDREN)
                except Exception:
                    pass
            else:
                time.sleep(POLL_CHILDREN)
            self._escalate()
        if self.zygote is not None:
            self.zygote.close()
        if self.recorder is not None and self.recorder.started:
            self.recorder.end(result)
        for listener in self.listeners:
            listener.end(result)
        if collector is not None:
            collector.close()
        sessions.remove(self._session_file)
        if self._handlers is not None:
            for signum, handler in self._handlers.items():
                signal.signal(signum, handler)


def _common_args(graph, samples, frame, set_args, profile, change_texts, speed) -> list[str]:
    argv = ["--samples", str(samples)]
    if frame:
        argv += ["--frame", str(frame)]
    for assignment in set_args or ():
        argv += ["--set", assignment]
    if profile:
        argv += ["--profile", profile]
    for change in change_texts or ():
        argv += ["--change", change]
    if speed is not None:
        argv += ["--speed", repr(float(speed))]
    return argv


def _exit_code(child, outcome):
    if isinstance(child, threading.Thread):
        if child.is_alive():
            return None
        return outcome.status if outcome is not None else 1
    return child.poll()


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"died ({name})"
    return f"exited with status {code}"


def run_over_zenoh(model, **kw):
    """Start, run and close a launcher: (Result, Launcher). Raises KeyboardInterrupt after a
    clean shutdown if the session was interrupted, and UserError-like failures with the node."""
    launcher = Launcher(model, **kw)
    result = None
    try:
        launcher.prepare()
        result = launcher.run()
    except Stop as stop:               # stopped before the nodes had all joined
        launcher.outcome = stop
    except BaseException as exc:
        launcher.close(_nothing_ran(launcher, ending_of(exc)))
        raise
    outcome = launcher.outcome
    launcher.close(result if result is not None else _nothing_ran(launcher, ending_of_session(outcome, None)))
    if outcome.state == "interrupted":
        raise KeyboardInterrupt
    if outcome.state == "terminated":
        raise Terminated()
    if outcome.status != 0:
        raise SessionFailed(outcome.message)
    return result, launcher


def ending_of_session(outcome: Stop, stop_at) -> Ending:
    """How a session over zenoh ended, said as an in-process run says it."""
    if outcome.state == "complete":
        return Ending("stopped" if stop_at is not None else "complete")
    if outcome.state in ("interrupted", "terminated", "overrun"):
        return Ending(outcome.state, outcome.message)
    if outcome.state == "stopped" and outcome.status == 0:
        return Ending("stopped")
    return Ending("failed", outcome.message)


def _nothing_ran(launcher, ending: Ending) -> Result:
    """The result of a session that ended before it ran (its listeners still end)."""
    return Result(launcher.model, {}, {}, 0, 0.0, False, dict(launcher.startup), ending)


class SessionFailed(RunFailure):
    """A node failed or was lost: the session stopped (the message names the node)."""

    def __init__(self, message: str):
        Exception.__init__(self, message)
        self.node, self.block = None, None
