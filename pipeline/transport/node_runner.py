"""One node of a session on zenoh: its compiled kernel between subscribers and publishers.

Per window w = (k0, n) of the schedule (pipeline.transport.plan), a node

1. applies the parameter changes due at k0 to its own blocks;
2. in a simulation, waits for credit: every node that reads its outputs (and every observer
   it was told to wait for) has completed window w − 64 or later. A producer therefore never
   runs more than 64 windows ahead, so no queue grows without bound and nothing is dropped:
   back-pressure, not loss (zenoh's own congestion control is BLOCK on every signal);
3. in a live run, a node with no input from another node's current frames (a source node, or
   one fed only frames sent ahead) waits until the window is due on the wall clock
   (t0 + k0 / rate / speed); the others are paced by their inputs' arrival;
4. joins its remote inputs by sample index: the frame with sequence number w of each input
   signal, which must start at the window's first sample at that signal's rate. A simulation
   waits for as long as it takes; a live run waits until the deadline (one frame by default)
   and then applies the graph's policy to what is missing — hold the last sample received
   (of the newest frame, late ones included) or feed zeros — counting it and flagging every
   output frame of the window (FLAG_HELD / FLAG_ZEROS). A frame that arrives after its window
   is counted late and dropped;
5. runs the kernel for the window;
6. publishes the window's frames (sequence number w) of every output another node reads, and
   of any other output while someone subscribes to it (a tap); the flags of its inputs
   (held, zeros, gap) carry over to its outputs, FLAG_LAST marks the last window;
7. publishes ahead: a delay of at least a frame feeding another node knows its next window from
   its state, so its frame for window w + 1 goes out right after window w (and window 0's
   before the run). That is what lets feedback cross nodes without the transport adding delay.

Sequence gaps on an input (frames lost while a link was down) are counted and flagged
(FLAG_GAP); in a simulation they are an error, since the lost samples can never be recomputed.
Frames that are malformed, from another session or from the wrong producer, or of the wrong
shape are rejected: counted and logged, never fatal.

A stop_simulation in a node ends the whole session at the same sample: the node publishes its
last (shortened) frames with FLAG_LAST and the stop sample on `@control/stop`; every other node
runs up to exactly that sample (shortening the window that contains it) and ends. A node that
had already computed past it (only possible for one not downstream of the stopping node) just
ends; results beyond the stop sample are discarded by whoever collects them.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from ..errors import UserError
from ..frames import FLAG_GAP, FLAG_HELD, FLAG_LAST, FLAG_NAN, FLAG_ZEROS, encode, signal_key
from ..runtime import Node, RunFailure, ticks
from . import keys
from .checks import checked_frame
from .control import Stop
from .membership import MemberState, Refused
from .participant import Participant

CARRIED_FLAGS = FLAG_HELD | FLAG_ZEROS | FLAG_GAP | FLAG_NAN


@dataclass
class InputPort:
    port: object              # compiler.Port
    index: int
    name: str                 # "block.port"
    producer: str             # node name
    rate: float
    dtype: np.dtype
    attachment: bytes         # what its producer's frames carry
    frames: dict = field(default_factory=dict)   # seq -> Frame (not yet used)
    last_seq: int = -1        # highest sequence number received
    last_row: np.ndarray | None = None           # the last sample received (hold policy)
    gap: bool = False         # a gap seen since the last window computed
    target: np.ndarray | None = None             # the kernel's input frame (a view)
    channel: object = None                       # participant.Channel

    @property
    def ratio(self) -> int:
        return self.port.ratio


@dataclass
class OutputPort:
    port: object
    name: str
    publisher: object
    rate: float
    ahead: bool
    matched: list             # [bool], kept current by a matching listener
    consumed: bool            # another node reads it
    published: int = 0


@dataclass
class Counters:
    windows: int = 0          # windows computed
    frames_in: int = 0
    frames_out: int = 0
    gaps: int = 0             # frames lost on inputs (sequence gaps)
    late: int = 0             # input frames that came after their window was computed
    held: int = 0             # input frames replaced by holding (live)
    zeros: int = 0            # input frames replaced by zeros (live)
    overruns: int = 0         # live: windows that ended after the next one was due
    tet_sum: float = 0.0      # task execution time (kernel), s
    tet_max: float = 0.0


class NodeRunner(Participant):
    kind = "node"

    def __init__(self, plan, name, *, node: Node | None = None, trace: bool = False, **kw):
        super().__init__(plan, name, **kw)
        self.node = node
        self.counters = Counters()
        self.inputs: list[InputPort] = []
        self.outputs: list[OutputPort] = []
        self.window = 0                  # the window being (or next to be) computed
        self.end_sample = 0
        self.trace = trace
        model = plan.model
        self.credit_from = [self.members[("node", n)] for n in sorted(plan.downstream(name))] + \
                           [m for (k, _), m in self.members.items() if k == "observer"]
        self._own_changes = [c for c in plan.changes if model.blocks[c.block].node == name]
        self._missing_note = {}
        self._credit_limit = plan.credit      # windows below it need no credit check
        self._ahead_ports = []

    # ---------------------------------------------------------------------- set-up
    def build(self) -> None:
        """Compile (or load from the cache) the node's kernel: every output of the node is
        framed, so any of them can be tapped without recompiling."""
        if self.node is not None:
            return
        self.node = build_node(self.plan, self.name)

    def declare(self) -> None:
        plan, node, s = self.plan, self.node, self.session_id
        model = plan.model
        for i, port in enumerate(node.remote_inputs):
            sig = port.signal
            producer = plan.producer[sig]
            dtype = np.dtype(port.dtype)
            inp = InputPort(port, i, f"{sig[0]}.{sig[1]}", producer, model.signal_rate(sig), dtype,
                            keys.attachment(s, producer), target=node.input_frame(port))
            self.inputs.append(inp)
            inp.channel = self.add_channel(signal_key(s, *sig),
                                           lambda payload, att, i=i: self._on_frame(i, payload, att),
                                           capacity=2 * plan.credit + 16)
        self._attachment = keys.attachment(s, self.name)
        ahead = {p.signal for p in node.plan.ahead}
        for port in node.outputs:
            sig = port.signal
            if plan.producer.get(sig) != self.name:
                continue      # an input passed through for a local sink
            # never dropped (BLOCK, reliable); live: sent at once (express), a simulation lets
            # zenoh batch frames for throughput
            pub = self.connection.declare_publisher(signal_key(s, *sig),
                                           congestion_control=zenoh.CongestionControl.BLOCK,
                                           reliability=zenoh.Reliability.RELIABLE,
                                           express=plan.live.live)
            matched = [False]
            listener = pub.declare_matching_listener(lambda st, m=matched: m.__setitem__(0, st.matching))
            self.connection.keep(listener)
            self.outputs.append(OutputPort(port, f"{sig[0]}.{sig[1]}", pub, model.signal_rate(sig),
                                           sig in ahead, matched, sig in plan.consumers))
        self._ahead_ports = [(p, next(o for o in self.outputs if o.port.signal == p.signal))
                             for p in node.plan.ahead]
        # live: a node fed by another node's current frames is paced by their arrival; one with
        # none (a source node, or one fed only frames sent ahead) follows the wall clock itself
        self.paced = plan.live.live and not any(i.port.signal not in plan.ahead for i in self.inputs)

    # ----------------------------------------------------------------------- running
    def run(self) -> Stop:
        """The whole life of the node: returns how it ended (state, exit status, message)."""
        outcome = None
        try:
            self.open()
            try:
                self.build()
                for change in self._own_changes:
                    self.node.check_param(change.block, change.param, change.value)
                self.node.open()
            except Exception as exc:
                raise _failure(self.name, exc) from exc
            self.declare()
            self.membership.announce()
            self.connection.publish_event("ready", pid=os.getpid(),
                               compile_seconds=self.node.kernel.seconds, cached=self.node.kernel.cached)
            self.wait_for_members()
            self._check_routes()
            self.state = "running"
            try:
                self._loop()
                outcome = Stop("complete", 0) if self.control.stop_at is None else Stop("stopped", 0)
            except Stop as stop:
                outcome = stop
            except RunFailure as exc:
                raise _failure(self.name, exc) from exc
        except Refused as exc:
            outcome = Stop("refused", 1, exc.render())
            self.state = "refused"
            self.close()
            return outcome
        except _Failed as exc:
            outcome = Stop("failed", 1, exc.message)
            self.state = "failed"
            self.connection.publish_event("failed", message=exc.message, sample=self.end_sample)
            self.control.stop_session(None, "failed", exc.message)
        except Stop as stop:      # stopped while waiting for the others to join
            outcome = stop
        finally:
            self.close_node()
        if outcome.state != "failed":
            self.state = outcome.state if outcome.state != "complete" else "finished"
            self.control.flush_progress()
            self.connection.publish_event("finished", state=outcome.state, sample=self.end_sample,
                               windows=self.control.completed, counters=self._counters(),
                               published={o.name: o.published for o in self.outputs})
        self.barrier.linger(2.0 if outcome.state == "failed" else max(10.0, 2 * self.plan.live.reconnect))
        self.close()
        return outcome

    def close_node(self) -> None:
        if self.node is not None:
            self.node.close()

    def _loop(self) -> None:
        plan, node = self.plan, self.node
        windows, rate = plan.windows, plan.model.base_rate
        last_w = len(windows) - 1
        speed = plan.live.speed
        deadline_s = plan.live.deadline_for(plan.frame_seconds)
        changes = list(self._own_changes)
        if node.plan.ahead:
            node.step(0, 0)                # window 0 of each delay sent ahead: its initial state
            self._publish_ahead(0)
        trace = self._trace_arrays(len(windows)) if self.trace else None
        inbox, c, clock = self.loop.inbox, self.counters, time.perf_counter
        step_progress = max(1, plan.credit // 4)
        run_frame = node.stepper()
        for w, (k0, n) in enumerate(windows):
            self.window = w
            if not inbox.empty():
                self.loop.drain()
            if self.control.stop_now is not None:
                raise self.control.stop_now
            if self.control.stop_at is not None:
                if k0 >= self.control.stop_at:
                    return
                n = min(n, self.control.stop_at - k0)
            while changes and changes[0].sample <= k0:
                change = changes.pop(0)
                node.set_param(change.block, change.param, change.value)
            if speed is not None:
                due = self.control.go_at + k0 / rate / speed
                if self.paced:
                    self.loop.wait_until(lambda: self.control.stop_now is not None, due)
                deadline = due + deadline_s
            else:
                deadline = None
                if w >= self._credit_limit:
                    self._wait_credit(w)
            flags = self._gather(w, k0, n, deadline) if self.inputs else 0
            if self.control.stop_at is not None:        # it may have arrived while waiting
                if k0 >= self.control.stop_at:
                    return
                n = min(n, self.control.stop_at - k0)
            if trace is not None:
                trace[0][w] = time.monotonic_ns()
            start = clock()
            try:
                done = run_frame(k0, n)
            except (RunFailure, UserError):
                raise
            except Exception as exc:        # a block raised inside the kernel
                raise node.failure(exc) from exc
            tet = clock() - start
            if trace is not None:
                trace[1][w] = time.monotonic_ns()
            c.windows += 1
            c.tet_sum += tet
            if tet > c.tet_max:
                c.tet_max = tet
            stopped = done < n or node.stop_requested
            last = stopped or w == last_w or (self.control.stop_at is not None and k0 + done >= self.control.stop_at)
            if last:
                flags |= FLAG_LAST
            self._publish(w, k0, flags)
            self.end_sample = k0 + done
            self.control.completed = w + 1
            if stopped:
                self.control.stop_session(k0 + done, "stop_simulation",
                                  f"a stop_simulation block in node '{self.name}' at sample {k0 + done - 1}")
                return
            if last:
                return
            if self._ahead_ports:
                self._publish_ahead(w + 1)
            self.control.flush_progress(at_least=step_progress)
            if speed is not None and time.monotonic() > self.control.go_at + windows[w + 1][0] / rate / speed:
                c.overruns += 1

    def _check_routes(self) -> None:
        """Every member is there, so every subscriber is known: read the matching state now
        (listener callbacks may trail) and make sure each signal another node reads has a route."""
        end = time.monotonic() + 5.0
        for out in self.outputs:
            out.matched[0] = out.publisher.matching_status.matching
            while out.consumed and not out.matched[0]:
                if time.monotonic() > end:
                    raise _Failed(f"node '{self.name}': no route to the readers of {out.name} "
                                  f"({', '.join(sorted(self.plan.consumers[out.port.signal]))}) "
                                  "although they joined")
                self.loop.wait_until(lambda: False, time.monotonic() + 0.001)
                out.matched[0] = out.publisher.matching_status.matching

    def _wait_credit(self, w: int) -> None:
        """Until every reader has completed window w − credit (so w < the credit limit)."""
        def ok():
            if self.control.stop_now is not None:
                raise self.control.stop_now
            if self.control.stop_at is not None and self.plan.windows[w][0] >= self.control.stop_at:
                return True     # the session ends before window w: no credit will come for it
            self._credit_limit = min((m.progress + self.plan.credit for m in self.credit_from
                                      if not (m.done or m.state == MemberState.LOST)), default=1 << 62)
            return w < self._credit_limit
        if not ok():
            self.loop.wait_until(ok)

    # ------------------------------------------------------------------- inputs
    def _on_frame(self, i: int, payload: bytes, attachment: bytes | None) -> None:
        inp = self.inputs[i]
        f = checked_frame(self.plan, inp, payload, attachment, self.rejections)
        if f is None:
            return
        seq = f.seq
        if seq > inp.last_seq + 1:
            lost = seq - inp.last_seq - 1
            self.counters.gaps += lost
            inp.gap = True
            self.journal.note(f"gap on {inp.name}: {lost} frame(s) lost (windows {inp.last_seq + 1}…{seq - 1})")
            if not self.plan.live.live:
                raise _Failed(f"node '{self.name}': {lost} frame(s) of {inp.name} from node '{inp.producer}' were lost "
                              f"(windows {inp.last_seq + 1}…{seq - 1}); a simulation cannot go on "
                              "without them")
        inp.last_seq = seq
        self.counters.frames_in += 1
        if f.count:
            inp.last_row = f.data[-1]
        if seq < self.control.completed:      # live: its window was computed without it
            if f.count:
                self.counters.late += 1
            return
        inp.frames[seq] = f

    def _gather(self, w: int, k0: int, n: int, deadline: float | None) -> int:
        """Fill the input frames of window w (n samples); returns the flags its outputs carry."""
        self.loop.poll_channels()
        for inp in self.inputs:         # the usual case: everything is there already
            f = inp.frames.get(w)
            if f is None or f.count < ticks(k0, n, inp.ratio):
                if f is None and ticks(k0, n, inp.ratio) == 0:
                    continue              # nothing to wait for (its empty frame, if late, is dropped)
                self.loop.wait_until(lambda: self._ready(w, k0), deadline)
                self.loop.waiting_for = None
                break
        m = n if self.control.stop_at is None else max(0, min(n, self.control.stop_at - k0))
        flags = 0
        for inp in self.inputs:
            rows = ticks(k0, m, inp.ratio)
            f = inp.frames.pop(w, None)
            if f is not None and f.count >= rows:
                if rows:
                    inp.target[:rows] = f.data[:rows]
                flags |= f.flags & CARRIED_FLAGS
            elif rows:
                flags |= self._substitute(inp, inp.target, rows, w)
            if inp.gap:
                flags |= FLAG_GAP
                inp.gap = False
        return flags

    def _ready(self, w: int, k0: int) -> bool:
        if self.control.stop_now is not None:
            raise self.control.stop_now
        n = self.plan.windows[w][1]
        if self.control.stop_at is not None:
            n = max(0, min(n, self.control.stop_at - k0))     # past the stop sample nothing is needed
        live = self.plan.live.live
        for inp in self.inputs:
            rows = ticks(k0, n, inp.ratio)
            f = inp.frames.get(w)
            if f is None:
                if rows == 0 or (live and inp.last_seq > w):
                    continue      # nothing needed, or lost in a gap: the policy applies at once
                self.loop.waiting_for = inp.channel
                return False
            if f.count < rows:
                self.loop.waiting_for = None
                return False      # a shortened last frame: the stop sample is on its way
        self.loop.waiting_for = None
        return True

    def _substitute(self, inp: InputPort, target: np.ndarray, rows: int, w: int) -> int:
        """Live: an input frame missing at its deadline, replaced by the declared policy."""
        policy = self.plan.live.missing
        if policy == "hold" and inp.last_row is not None:
            target[:rows] = inp.last_row
            self.counters.held += 1
            flag = FLAG_HELD
        else:
            target[:rows] = 0
            if policy == "hold":
                self.counters.held += 1
                flag = FLAG_HELD
            else:
                self.counters.zeros += 1
                flag = FLAG_ZEROS
        now = time.monotonic()
        if now - self._missing_note.get(inp.name, -1e9) >= 1.0:
            self._missing_note[inp.name] = now
            self.journal.note(f"{inp.name} missing at its deadline (window {w}): {policy} "
                      f"({self.counters.held} held, {self.counters.zeros} zeros so far)")
            self.connection.publish_event("missing", signal=inp.name, window=w, policy=policy,
                               held=self.counters.held, zeros=self.counters.zeros)
        return flag

    # ------------------------------------------------------------------- outputs
    def _publish(self, w: int, k0: int, flags: int) -> None:
        output_frame, att = self.node.output_frame, self._attachment
        sent = 0
        for out in self.outputs:
            if out.ahead or not (out.consumed or out.matched[0]):
                continue
            ratio = out.port.ratio
            first = k0 if ratio == 1 else -(-k0 // ratio)
            out.publisher.put(encode(w, first, out.rate, output_frame(out.port), flags), attachment=att)
            out.published += 1
            sent += 1
        self.counters.frames_out += sent

    def _publish_ahead(self, w: int) -> None:
        if w >= len(self.plan.windows) or (self.control.stop_at is not None and self.plan.windows[w][0] >= self.control.stop_at):
            return
        for port, out in self._ahead_ports:
            if not (out.consumed or out.matched[0]):
                continue
            first, rows = self.plan.window_rows(w, port.ratio)
            data = self.node.ahead_frame(port, rows)
            last = FLAG_LAST if w == len(self.plan.windows) - 1 else 0
            out.publisher.put(encode(w, first, out.rate, data, last), attachment=self._attachment)
            out.published += 1
            self.counters.frames_out += 1

    # ------------------------------------------------------------------- health
    def on_lost(self, member) -> None:
        live = self.plan.live
        if live.live and live.reconnect > 0:
            self.journal.note(f"carrying on without {member.label} for up to {live.reconnect:g} s "
                      f"(inputs from it: {live.missing})")
            self.loop.later(live.reconnect, lambda m=member: self._gave_up(m))
            return
        super().on_lost(member)

    def _gave_up(self, member) -> None:
        if member.state == MemberState.LOST:
            self.control.stop_session(None, "lost", f"{member.label} was lost and did not come back within "
                                            f"{self.plan.live.reconnect:g} s")

    def on_event(self, member, body) -> None:
        if body.get("kind") == "failed" and self.control.stop_now is None:
            self.control.stop_now = Stop("stopped", 2, f"{member.label} failed: {body.get('message', '?')}")

    def _counters(self) -> dict:
        c = self.counters
        return {"windows": c.windows, "frames_in": c.frames_in, "frames_out": c.frames_out,
                "gaps": c.gaps, "late": c.late, "held": c.held, "zeros": c.zeros,
                "rejected": self.rejected, "overruns": c.overruns,
                "tet_us_mean": round(c.tet_sum / c.windows * 1e6, 1) if c.windows else 0.0,
                "tet_us_max": round(c.tet_max * 1e6, 1)}

    def status(self) -> dict:
        out = super().status()
        model = self.plan.model
        out.update(self._counters())
        out.update({"window": self.window, "windows_total": len(self.plan.windows),
                    "sample": self.end_sample, "samples": self.plan.samples,
                    "signals": {f"{s[0]}.{s[1]}": {"rate": model.signal_rate(s),
                                                   "width": model.blocks[s[0]].out_widths[s[1]],
                                                   "dtype": model.blocks[s[0]].out_dtypes[s[1]]}
                                for s in self.plan.node_signals(self.name)},
                    "events": self.events[-20:]})
        return out

    # ------------------------------------------------------------------- tracing
    def _trace_arrays(self, count: int):
        self.trace_ns = (np.zeros(count, np.int64), np.zeros(count, np.int64))
        return self.trace_ns


class _Failed(Exception):
    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


def _failure(node: str, exc: BaseException) -> _Failed:
    if isinstance(exc, UserError):
        return _Failed(f"node '{node}': {exc.render().removeprefix('error: ')}")
    if isinstance(exc, RunFailure):
        return _Failed(str(exc))
    return _Failed(f"node '{node}' failed: {type(exc).__name__}: {exc}")


def build_node(plan, name: str) -> Node:
    """The node's kernel with every one of its outputs framed (so any can be tapped)."""
    from ..compiler import load_kernel, plan_node
    model = plan.model
    outputs = plan.node_signals(name)
    ahead = [s for s in outputs if s in plan.ahead]
    node_plan = plan_node(model, name, outputs, plan.frame, ahead)
    return Node(node_plan, load_kernel(node_plan.source))
