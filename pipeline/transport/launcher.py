"""`rehabflow run` over zenoh: one process (or thread) per node, and a collector for results.

The launcher

1. validates the graph, fixes the run plan (windows, hash) and a fresh session id;
2. opens its own zenoh session on a free loopback port and, when results are wanted (--save,
   --tap, --record), subscribes to those signals as the observer 'run' that every node waits
   for (so nothing is published before the collector listens) and gives credit to (so nodes
   never outrun it: a recorded edge is never dropped);
3. starts each node as `python -m pipeline.cli node GRAPH --node NAME …` (a fresh interpreter:
   no fork of a process holding a zenoh session), each listening on its own loopback port and
   connected to the launcher and to every node started before it — a full mesh of direct
   links, so no frame takes two hops and no scouting or gossip is needed; `--threads` runs the
   same node runners in threads of this process, one zenoh session each;
4. writes the session file that `tap` and `status` read;
5. collects, records and assembles the results, and watches the nodes: a node that fails or
   exits stops the session, and its error is shown with its name.

No orphans: children share the launcher's process group (Ctrl-C in a terminal reaches all),
ask the kernel for SIGTERM when the launcher dies (PR_SET_PDEATHSIG, set in the child and
checked against a race with the parent's death), and are terminated, then killed, by the
launcher if they outlive a stop by a few seconds.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np

from ..compiler import Port
from ..frames import FLAG_LAST, encode, signal_key
from ..runtime import Result, RunFailure, ticks
from . import keys, sessions
from .config import free_port
from .node_runner import InputPort
from .participant import FRAME, Participant, Stop, install_signal_handlers
from .plan import LiveOptions, RunPlan

OBSERVER = "run"
STOP_GRACE = 5.0        # s after a stop before the launcher terminates a node, then kills it


def new_session_id(graph_name: str) -> str:
    import re
    import secrets
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", graph_name).strip("-")[:40] or "graph"
    return f"{stem}-{secrets.token_hex(3)}"


class Collector(Participant):
    """The launcher's member: receives the collected signals, records them, assembles results."""

    kind = "observer"
    paces = False         # it only collects: no need for the live go

    def __init__(self, plan: RunPlan, taps, recorder=None, listeners=(), **kw):
        super().__init__(plan, OBSERVER, **kw)
        self.taps = list(taps)
        self.recorder = recorder
        self.listeners = list(listeners)      # runtime Listeners: each frame as it comes in
        self.frames = {sig: [] for sig in self.taps}           # seq order
        self.inputs: list[InputPort] = []
        self.gaps = 0
        self._held_back = {sig: [] for sig in self.taps}       # (frame, bytes) awaiting a stop decision
        self._changes = sorted(plan.changes, key=lambda c: c.sample)
        self.lost_nodes: list = []
        self.failures: list = []

    def declare(self) -> None:
        model, s = self.plan.model, self.session_id
        for i, sig in enumerate(self.taps):
            producer = self.plan.producer[sig]
            width, dtype = model.blocks[sig[0]].out_widths[sig[1]], model.blocks[sig[0]].out_dtypes[sig[1]]
            port = Port(sig, width, dtype, model.ratio(sig[0]), frame_var="", counter=-1)  # no kernel here
            self.inputs.append(InputPort(port, i, f"{sig[0]}.{sig[1]}", producer, model.signal_rate(sig),
                                         np.dtype(dtype), keys.attachment(s, producer)))
            self._sub(signal_key(s, *sig), lambda smp, i=i: self.inbox.put(
                (FRAME, i, smp.payload.to_bytes(), smp.attachment.to_bytes() if smp.attachment is not None else None)))

    # -- frames --
    def handle(self, message) -> None:
        if message[0] == FRAME:
            self._on_frame(message[1], message[2], message[3])
        else:
            super().handle(message)

    def _on_frame(self, i, payload, attachment) -> None:
        inp = self.inputs[i]
        f = self.checked_frame(inp, payload, attachment)
        if f is None:
            return
        if f.seq != inp.last_seq + 1:
            self.gaps += f.seq - inp.last_seq - 1
            self.note(f"gap on {inp.name}: windows {inp.last_seq + 1}…{f.seq - 1} lost")
            if not self.plan.live.live and self.stop_now is None:
                self.stop_session(None, "failed", f"frames of {inp.name} were lost (windows "
                                                  f"{inp.last_seq + 1}…{f.seq - 1})")
        inp.last_seq = f.seq
        self.frames[inp.port.signal].append(f)
        for listener in self.listeners:
            k0, n = self.plan.windows[f.seq] if f.seq < len(self.plan.windows) else (0, 0)
            listener.frame(k0, n, {inp.port.signal: (f.first, f.data)})
        if self.recorder is not None:
            self._record(inp, f, payload)
        self._advance()

    def _advance(self) -> None:
        done = min((inp.last_seq + 1 for inp in self.inputs), default=len(self.plan.windows))
        if done > self.completed:
            self.completed = done
            if self.completed - self._progress_sent >= max(1, self.plan.credit // 4):
                self.flush_progress()
            if self.recorder is not None:
                self._release()

    # -- recording: frame bytes as received; past a stop sample, cut --
    def _record(self, inp, f, payload) -> None:
        if not self.plan.stoppers:
            self._write(inp, f, payload)
        else:
            self._held_back[inp.port.signal].append((inp, f, payload))
            self._release()

    def _safe_windows(self) -> int:
        """Windows that no stop can cut any more (every stopping node got past them)."""
        if not self.plan.stoppers:
            return len(self.plan.windows)
        return min(self.members[("node", n)].progress for n in self.plan.stoppers)

    def _release(self, final: bool = False) -> None:
        safe = self._safe_windows()
        for sig, held in self._held_back.items():
            keep = []
            for inp, f, payload in held:
                if f.seq < safe and not (self.stop_at is not None and self._end_of(f) > self.stop_at):
                    self._write(inp, f, payload)
                elif self.stop_at is not None or final:
                    self._write_cut(inp, f)
                else:
                    keep.append((inp, f, payload))
            self._held_back[sig] = keep
        upto = min(safe, self.completed)
        k0, n = self.plan.windows[upto - 1] if upto else (0, 0)
        while self._changes and self._changes[0].sample < k0 + n:
            self.recorder.param_change(self._changes.pop(0))
        self.recorder.frame(0, k0 + n, {})     # flushes a chunk now and then

    def _end_of(self, f) -> int:
        k0, n = self.plan.windows[f.seq]
        return k0 + n

    def _write(self, inp, f, payload) -> None:
        self.recorder.write_frame(inp.port.signal, payload, f.first, f.rate)

    def _write_cut(self, inp, f) -> None:
        end = self.stop_at if self.stop_at is not None else self.plan.samples
        k0, _ = self.plan.windows[f.seq]
        if k0 >= end:
            return
        rows = ticks(k0, end - k0, inp.port.ratio)
        data = f.data[:rows]
        self.recorder.write_frame(inp.port.signal, encode(f.seq, f.first, f.rate, data, f.flags | FLAG_LAST),
                                  f.first, f.rate)

    # -- members --
    def on_lost(self, member) -> None:
        self.lost_nodes.append(member.name)
        if self.plan.live.live and self.plan.live.reconnect > 0:
            return          # the nodes decide; they stop the session if it does not come back
        super().on_lost(member)

    def on_event(self, member, body) -> None:
        if body.get("kind") == "failed":
            self.failures.append((member.name, body.get("message", "?")))

    def nodes(self):
        return [m for (k, _), m in self.members.items() if k == "node"]

    def collect(self) -> Stop:
        """Until every node has ended and every frame they sent is in."""
        def finished():
            if not all(m.done or m.state == "lost" for m in self.nodes()):
                return False
            return self._all_frames_in()
        self.state = "running"
        self.wait_until(finished)
        self.state = "finished"
        if self.recorder is not None:
            self._release(final=True)
        self.flush_progress()
        self.publish_event("finished", windows=self.completed)
        if self.failures:
            return Stop("failed", 1, self.failures[0][1])
        # a node whose token went counts as lost at once, though on_lost waits LOST_GRACE (a
        # finished node's event may trail its token): the wait above may end before it runs
        lost = self.lost_nodes or [m.name for m in self.nodes() if m.state == "lost"]
        if lost and self.stop_now is not None and self.stop_now.status:
            return Stop("failed", 1, self.stop_now.message)
        if self.stop_now is not None:
            return self.stop_now
        return Stop("stopped" if self.stop_at is not None else "complete", 0)

    def _all_frames_in(self) -> bool:
        if not hasattr(self, "_frames_deadline"):
            self._frames_deadline = time.monotonic() + 2.0
        if time.monotonic() > self._frames_deadline:
            return True
        for inp in self.inputs:
            member = self.members[("node", inp.producer)]
            if member.state != "finished":
                continue
            sent = member.info.get("published", {}).get(inp.name)
            if sent is not None and len(self.frames[inp.port.signal]) < sent:
                return False
        return True

    def end_sample(self) -> int:
        """Where the results end: the stop sample, or where every node got to."""
        if self.stop_at is not None:
            return self.stop_at
        ends = [int(m.info.get("sample", 0)) for m in self.nodes() if m.state == "finished"]
        end = min(ends) if ends else 0
        for inp in self.inputs:        # and no further than what arrived
            frames = self.frames[inp.port.signal]
            k0, n = self.plan.windows[frames[-1].seq] if frames else (0, 0)
            end = min(end, k0 + n) if frames else 0
        return end

    def signals(self, end: int) -> tuple[dict, dict]:
        out, rates = {}, {}
        for inp in self.inputs:
            name, width, np_dtype = inp.name, inp.port.width, inp.dtype
            rows = ticks(0, end, inp.port.ratio)
            frames = self.frames[inp.port.signal]
            if all(f.seq == i for i, f in enumerate(frames)):       # complete: join them
                parts = [f.data for f in frames] or [np.zeros((0, width), np_dtype)]
                data = np.concatenate(parts).astype(np_dtype, copy=False)[:rows]
            else:       # live, frames lost: each where it belongs, NaN (or 0) where none came
                data = np.full((rows, width), np.nan if np_dtype.kind == "f" else 0, np_dtype)
                for f in frames:
                    if f.first < rows:
                        data[f.first:f.first + f.count] = f.data[: rows - f.first]
            out[name] = data[:, 0] if width == 1 else data
            rates[name] = inp.rate
        return out, rates

    def status(self) -> dict:
        out = super().status()
        out.update({"windows": self.completed, "gaps": self.gaps,
                    "collecting": [f"{b}.{p}" for b, p in self.taps]})
        return out


# ------------------------------------------------------------------------------ launcher
class Launcher:
    """Runs a model's nodes over zenoh; `prepare()` starts them, `run()` collects the result.

    Same attributes the CLI reads from an in-process Session: `frame`, `startup`.
    """

    def __init__(self, model, *, graph: str, samples: int, taps=(), recorder=None, speed=None,
                 changes=(), change_texts=(), set_args=(), profile=None, frame_option=None,
                 threads: bool = False, session: str | None = None, live: LiveOptions | None = None,
                 log=None, listeners=()):
        self.model = model
        self.graph = graph
        live = live or LiveOptions()
        live = LiveOptions(speed, live.deadline, live.missing, live.reconnect)
        self.session_id = session or new_session_id(model.name)
        self.plan = RunPlan(model, self.session_id, int(frame_option or model.frame), samples,
                            list(changes), live)
        self.frame = self.plan.frame
        self.taps = list(taps)
        self.recorder = recorder
        self.listeners = list(listeners)
        self.threads = threads
        self.argv_common = _common_args(graph, samples, frame_option, set_args, profile, change_texts, speed)
        self.startup = {"compile_seconds": 0.0, "cached": True}
        self.children: dict = {}       # node -> Popen (processes) or Thread
        self.outcomes: dict = {}       # node -> Stop (threads)
        self.collector: Collector | None = None
        self._session_file = None
        self._log = log or (lambda text: print(f"rehabflow run: {text}", file=sys.stderr, flush=True))
        self._stop_sent_at: float | None = None
        self._terminated = set()
        self._exited: dict = {}
        self._handlers = None
        self.outcome: Stop | None = None

    # -- start --
    def prepare(self) -> None:
        """Open the launcher's session, start every node, wait until all have joined."""
        port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        wait_for = [OBSERVER] if (self.taps or self.recorder or self.listeners) else []
        # nobody waits for (or asks credit of) an observer that collects nothing; it still
        # watches the nodes
        self.collector = Collector(self.plan, self.taps, self.recorder, listeners=self.listeners,
                                   listen=[self.endpoint], log=lambda t: self._log(t), managed=True)
        self.collector.open()
        self.collector.declare()
        if self.recorder is not None:
            self.recorder.session_id = self.session_id
            self.recorder.start(self.plan.frame)
        for listener in self.listeners:
            listener.begin(None)
        self.collector.announce()
        self.node_endpoints = {n: f"tcp/127.0.0.1:{free_port()}" for n in self.model.nodes}
        self._session_file = sessions.write(
            self.session_id, "run", graph=os.path.abspath(self.graph) if self.graph else self.model.name,
            digest=self.plan.hash, nodes=list(self.model.nodes),
            endpoints=[self.endpoint] + list(self.node_endpoints.values()))
        self._handlers = install_signal_handlers(self.collector)
        started = []
        for name in self.model.nodes:
            connect = [self.endpoint] + [self.node_endpoints[n] for n in started]
            self._start_node(name, [self.node_endpoints[name]], connect, wait_for)
            started.append(name)
        self.collector.later(0.05, self._poll_timer)
        self.collector.wait_for_members()
        self.ready_at = time.perf_counter()
        for member in self.collector.nodes():
            info = member.info
            self.startup["compile_seconds"] += float(info.get("compile_seconds", 0.0))
            self.startup["cached"] &= bool(info.get("cached", True))

    def _start_node(self, name, listen, connect, wait_for) -> None:
        if self.threads:
            from .node_runner import NodeRunner, build_node
            node = build_node(self.plan, name)        # compile here: numba is happier in one thread
            runner = NodeRunner(self.plan, name, node=node, listen=listen, connect=connect,
                                wait_for=wait_for, managed=True, connect_timeout=120.0,
                                log=lambda t, n=name: self._log(f"node {n}: {t}"))
            thread = threading.Thread(target=lambda: self.outcomes.__setitem__(name, runner.run()),
                                      name=f"rehabflow-node-{name}", daemon=True)
            thread.start()
            self.children[name] = thread
            return
        argv = [sys.executable, "-m", "pipeline.cli", "node", self.graph, "--node", name,
                "--session", self.session_id, "--managed", "--parent", str(os.getpid()),
                "--connect-timeout", "120"]
        for ep in listen:
            argv += ["--listen", ep]
        for ep in connect:
            argv += ["--connect", ep]
        for obs in wait_for:
            argv += ["--wait-for", obs]
        argv += self.argv_common
        self.children[name] = subprocess.Popen(argv, stdin=subprocess.DEVNULL)

    # -- watching --
    def _poll_timer(self) -> None:
        self._watch()
        if self.collector is not None and self.collector.state != "finished":
            self.collector.later(0.05, self._poll_timer)

    def _watch(self) -> None:
        """A node process (or thread) that ended without saying so stops the session; a stop
        that the nodes do not honour within STOP_GRACE ends them by signal."""
        c = self.collector
        for name, child in self.children.items():
            member = c.members[("node", name)]
            code = _exit_code(child, self.outcomes.get(name))
            if code is None:
                continue
            if member.done:
                continue
            if code in (0, 2):       # ended by a stop: its "finished" may still be on its way
                first = self._exited.setdefault(name, time.monotonic())
                if time.monotonic() - first > 1.0:
                    member.state = "finished"
                continue
            if member.state != "failed":
                member.state = "failed"
                why = _describe_exit(code)
                member.info = {"message": f"node '{name}' {why}"}
                c.failures.append((name, f"node '{name}' {why}"))
                c.note(f"node '{name}' {why}")
                if c.stop_now is None:
                    c.stop_session(None, "failed", f"node '{name}' {why}")
        if c.stop_now is not None or c.state == "finished":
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
        c = self.collector
        start = time.perf_counter()
        outcome = c.collect()
        seconds = time.perf_counter() - start
        end = c.end_sample()
        signals, rates = c.signals(end) if self.taps else ({}, {})
        result = Result(self.model, signals, rates, end, seconds, c.stop_at is not None, dict(self.startup))
        result.session = self.session_id
        result.gaps = c.gaps + sum(int(m.info.get("counters", {}).get("gaps", 0)) for m in c.nodes())
        result.late = sum(int(m.info.get("counters", {}).get("late", 0)) for m in c.nodes())
        result.rejected = c.rejected + sum(int(m.info.get("counters", {}).get("rejected", 0)) for m in c.nodes())
        self.outcome = outcome
        return result

    def close(self, result=None) -> None:
        """Wait for the nodes to leave (terminate / kill the ones that do not), tidy up."""
        c = self.collector
        if c is not None and c.stop_now is None and c.state != "finished":
            try:
                c.stop_session(None, "interrupted", "the launcher is closing")
            except Exception:
                pass
        if self._stop_sent_at is None:
            self._stop_sent_at = time.monotonic()
        deadline = time.monotonic() + STOP_GRACE + 6.0
        while time.monotonic() < deadline:
            if all(_exit_code(ch, self.outcomes.get(n)) is not None for n, ch in self.children.items()):
                break
            if c is not None:
                try:
                    c.wait_until(lambda: False, time.monotonic() + 0.05)
                except Exception:
                    pass
            else:
                time.sleep(0.05)
            self._escalate()
        if self.recorder is not None and self.recorder.started:
            self.recorder.end(result)
        for listener in self.listeners:
            listener.end(result)
        if c is not None:
            c.close()
        sessions.remove(self._session_file)
        if self._handlers is not None:
            for signum, handler in self._handlers.items():
                signal.signal(signum, handler)


def die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent (the launcher) dies, however it
    dies; leave at once if that already happened. The launcher stops its nodes gracefully
    itself (Ctrl-C, SIGTERM); this is for when it cannot (SIGKILL, a crash)."""
    import ctypes
    PR_SET_PDEATHSIG = 1
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):       # not Linux: the launcher's own clean-up remains
        pass
    if os.getppid() != parent:
        os._exit(1)


def _common_args(graph, samples, frame, set_args, profile, change_texts, speed) -> list[str]:
    argv = ["--samples", str(samples)]
    if frame:
        argv += ["--frame", str(frame)]
    for s in set_args or ():
        argv += ["--set", s]
    if profile:
        argv += ["--profile", profile]
    for c in change_texts or ():
        argv += ["--change", c]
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
    except BaseException:
        launcher.close(None)
        raise
    outcome = launcher.outcome
    launcher.close(result if outcome.status == 0 and outcome.state != "interrupted" else None)
    if outcome.state == "interrupted":
        raise KeyboardInterrupt
    if outcome.status != 0:
        raise SessionFailed(outcome.message)
    return result, launcher


class SessionFailed(RunFailure):
    """A node failed or was lost: the session stopped (the message names the node)."""

    def __init__(self, message: str):
        Exception.__init__(self, message)
        self.node, self.block = None, None
