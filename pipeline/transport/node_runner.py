"""One node of a session on zenoh: its compiled kernel between subscribers and publishers.

Per window of the schedule (pipeline.transport.plan: its index, its first base-rate sample
`start` and its `length`), a node

1. applies the parameter changes due at `start` to its own blocks (`--change`, and those tuned
   while it runs: pipeline/transport/tuning.py);
2. in a simulation, waits for credit: every node that reads its outputs (and every observer
   it was told to wait for) has completed the window 64 before this one or later. A producer
   therefore never runs more than 64 windows ahead, so no queue grows without bound and
   nothing is dropped: back-pressure, not loss (zenoh's own congestion control is BLOCK on
   every signal);
3. in a live run, a node with no input from another node's current frames (a source node, or
   one fed only frames sent ahead) waits until the window is released — when its last sample is
   due, from the session's one start instant (pipeline/transport/timing.py) — the others are
   paced by their inputs' arrival; every window is timed (TET, lateness, overruns under the
   graph's overrun policy) and the timing goes out on @timing/<node>;
4. joins its remote inputs by sample index: the frame of each input signal whose sequence
   number is the window's index, which must start at the window's first sample at that
   signal's rate. A simulation waits for as long as it takes; a live run waits until the
   deadline (one frame by default) and then applies the graph's policy to what is missing —
   hold the last sample received (of the newest frame, late ones included) or feed zeros —
   counting it and flagging every output frame of the window (FLAG_HELD / FLAG_ZEROS). A frame
   that arrives after its window is counted late and dropped;
5. runs the kernel for the window;
6. publishes the window's frames of every output another node reads, and of any other output
   while someone subscribes to it (a tap); the frames of the outputs an observer it waits for
   collects go in a tap bundle of up to BUNDLE_SECONDS of windows (pipeline/transport/bundle.py:
   asked for once, before the run; sent before a simulation waits for anything); the flags of
   its inputs (held, zeros, gap) carry over to its outputs, FLAG_LAST marks the last window;
7. publishes ahead: a delay of at least a frame feeding another node knows its next window from
   its state, so its frame for the next window goes out right after this one (and window 0's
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
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass

import numpy as np
import zenoh

from ..compiler import plan_node
from ..compiler.parallel import helpers_available, load_kernels
from ..errors import UserError
from ..frames import FLAG_GAP, FLAG_HELD, FLAG_LAST, FLAG_NAN, FLAG_ZEROS, HEADER_SIZE, encode, signal_key
from ..heap import frozen_heap
from ..block import RunContext
from ..runtime import Node, RunFailure, ticks
from ..runtime.lab import LabModel
from ..runtime.pacing import Overrun, pacing_priority
from . import keys
from .bundle import bundle_key, encode_bundle, entry_prefix
from .checks import EntryCheck
from .control import Stop
from .event_loop import Tag
from .membership import MemberState, Refused
from .observe import json_replies
from .participant import Participant
from .ports import InputPort, OutputPort
from .timing import NodeTiming
from .tuning import TuningService

CARRIED_FLAGS = FLAG_HELD | FLAG_ZEROS | FLAG_GAP | FLAG_NAN
MISSING_NOTE_EVERY = 1.0      # s: how often a live node says an input was missing at its deadline
TAPS_TIMEOUT = 5.0            # s: how long an observer that joined may take to say what it collects
#: a tap bundle holds the windows of up to this much sample-clock time (and a simulation sends
#: it before it waits for anything): fewer, larger messages for the observers — their cost is
#: mostly per message (a wake-up on a cold cache: 0.05 s bundles cost a live view twice the CPU
#: in the collector); a live view or recording gets its frames up to this much later. As long
#: as the viewer's gather (pipeline/view/worker.py GATHER_SECONDS): a live view is drawn as
#: often, and a bundle is drawn when it comes
BUNDLE_SECONDS = 0.25


@dataclass
class Counters:
    """What a node did, for `status`, its report and its "finished" event."""

    windows: int = 0          # windows computed
    frames_in: int = 0
    frames_out: int = 0
    gaps: int = 0             # frames lost on inputs (sequence gaps)
    late: int = 0             # input frames that came after their window was computed
    held: int = 0             # input frames replaced by holding (live)
    zeros: int = 0            # input frames replaced by zeros (live)
    tet_sum: float = 0.0      # the kernel's time (a live run's full TET: NodeTiming), s
    tet_max: float = 0.0


class NodeRunner(Participant):
    """A node of the graph as a member of a session: builds its kernel, subscribes to its
    remote inputs, publishes its outputs, and runs every window of the plan (`run`)."""

    kind = "node"

    def __init__(self, plan, name, *, node: Node | None = None, trace: bool = False, **options):
        super().__init__(plan, name, **options)
        self.node = node
        self.counters = Counters()
        self.inputs: list[InputPort] = []
        self.outputs: list[OutputPort] = []
        self.window = 0                  # the window being (or next to be) computed
        self.end_sample = 0
        self.trace = trace
        members = self.membership.members
        self.credit_from = [members[("node", reader)] for reader in sorted(plan.downstream(name))] + \
                           [member for (kind, _), member in members.items() if kind == "observer"]
        #: its blocks' parameter changes not applied yet, in sample order (--change, and tuned
        #: ones inserted by `tuning`); a change takes effect at the first sample of a window
        self.pending_changes = sorted((change for change in plan.changes
                                       if plan.model.blocks[change.block].node == name), key=lambda c: c.sample)
        #: the first window whose changes are not applied yet: where a tuned change goes
        self.open_window = 0
        self.run_context: RunContext | None = None
        self.tuning = TuningService(self)
        self._missing_noted_at = {}
        self._inputs_fresh_at: float | None = None   # live: when every input last came by its deadline
        self._credit_limit = plan.credit      # windows below it need no credit check
        self._ahead_ports = []
        self._bundle_publisher = None     # its tap bundles' (_ask_for_taps), if an observer collects any
        self._bundled: list = []          # the outputs in its tap bundles
        self._bundle_first: int | None = None     # the first window of the bundle held, if any
        self._bundle_windows = 1          # windows a bundle holds at most (_ask_for_taps)
        self.timing: NodeTiming | None = None     # a live run's frame timing (declare())
        self._window_rows: dict = {}      # (window, ratio) -> its rows, for the inputs' checks (EntryCheck)

    # ---------------------------------------------------------------------- set-up
    def build(self) -> None:
        """Compile (or load from the cache) the node's kernel: every output of the node is
        framed, so any of them can be tapped without recompiling."""
        if self.node is not None:
            return
        self.node = build_node(self.plan, self.name)

    def declare(self) -> None:
        plan, node, session_id = self.plan, self.node, self.session_id
        model = plan.model
        for index, port in enumerate(node.remote_inputs):
            sig = port.signal
            producer = plan.producer[sig]
            inp = InputPort(port, index, f"{sig[0]}.{sig[1]}", producer, model.signal_rate(sig),
                            np.dtype(port.dtype), keys.attachment(session_id, producer),
                            target=node.input_frame(port))
            inp.check = EntryCheck(plan, inp, self._window_rows)
            self.inputs.append(inp)
            inp.channel = self.add_channel(
                signal_key(session_id, *sig),
                lambda payload, attachment, index=index: self._on_frame(index, payload, attachment),
                capacity=2 * plan.credit + 16)
        self._attachment = keys.attachment(session_id, self.name)
        ahead = {port.signal for port in node.plan.ahead}
        for port in node.outputs:
            sig = port.signal
            if plan.producer.get(sig) != self.name:
                continue      # an input passed through for a local sink
            # never dropped (BLOCK, reliable); live: sent at once (express), a simulation lets
            # zenoh batch frames for throughput
            publisher = self.connection.declare_publisher(signal_key(session_id, *sig),
                                                          congestion_control=zenoh.CongestionControl.BLOCK,
                                                          reliability=zenoh.Reliability.RELIABLE,
                                                          express=plan.live.live)
            matched = [False]
            self.connection.keep(publisher.declare_matching_listener(
                lambda matching_status, matched=matched: matched.__setitem__(0, matching_status.matching)))
            self.outputs.append(OutputPort(port, f"{sig[0]}.{sig[1]}", publisher, model.signal_rate(sig),
                                           sig in ahead, matched, sig in plan.consumers))
        output_of = {output.port.signal: output for output in self.outputs}
        self._ahead_ports = [(port, output_of[port.signal]) for port in node.plan.ahead]
        # live: a node fed by another node's current frames is paced by their arrival; one with
        # none (a source node, or one fed only frames sent ahead) follows the wall clock itself
        self.paced = plan.live.live and not any(inp.port.signal not in plan.ahead for inp in self.inputs)
        if plan.live.live:
            self.timing = NodeTiming(plan, self.name, self.connection, node, warn=self.journal.note)
        self.tuning.declare()

    # ----------------------------------------------------------------------- running
    def run(self) -> Stop:
        """The whole life of the node: returns how it ended (state, exit status, message)."""
        outcome = None
        heap = ExitStack()
        try:
            self.open()
            try:
                self.build()
                for change in self.pending_changes:
                    self.node.check_param(change.block, change.param, change.value)
                if self.plan.live.live:
                    self.node.live_check()       # before anything of the world is opened
                self.control.estop.on_trip(self._tell_the_session)
                self.run_context = RunContext(live=self.plan.live.live, session=self.session_id, frame=self.plan.frame,
                                              arming=self.plan.live.arming, shadow=self.plan.live.shadow,
                                              emit=self._emit, lab_model=LabModel,
                                              operator_armed=self.control.operator_armed,
                                              estop=self.control.estop, inputs_age=self._inputs_age)
                self.node.open(self.run_context)
                if self.plan.live.live:
                    self.node.warm_up()          # every kernel has run once before anything arms
                    self.tuning.warm_up()        # and every tunable parameter's change path
                    heap.enter_context(frozen_heap())    # collected before it says it is ready
            except Exception as exc:
                raise _failure(self.name, exc) from exc
            self.declare()
            self.membership.announce()
            self.connection.publish_event("ready", pid=os.getpid(), compile_seconds=self.node.kernel.seconds,
                                          cached=self.node.kernel.cached)
            self.wait_for_members()
            self._ask_for_taps()
            self._check_routes()
            self.state = "running"
            try:
                with pacing_priority(self.plan.live.priority if self.timing else "normal") as (spin, _):
                    if self.timing is not None:
                        self.timing.pacer.spin = spin
                    self._loop()
                outcome = Stop("complete", 0) if self.control.stop_at is None else Stop("stopped", 0)
            except Stop as stop:
                outcome = stop
            except Overrun as exc:         # the overrun policy `stop`: the whole session ends
                message = f"node '{self.name}': {exc}"
                outcome = Stop("overrun", 1, message)
                self.control.stop_session(None, "overrun", message)
            except RunFailure as exc:
                raise _failure(self.name, exc) from exc
            finally:
                if self.timing is not None:
                    self.timing.flush()
                self._send_bundle()           # the windows computed, however the loop ended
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
            heap.close()
            self.close_node()
        if outcome.state != "failed":
            self.state = outcome.state if outcome.state != "complete" else "finished"
            self.control.flush_progress()
            timing = {"timing": self.timing.summary()} if self.timing is not None else {}
            self.control.publish_finished(state=outcome.state, sample=self.end_sample, counters=self._counters(),
                                          published={output.name: output.published for output in self.outputs},
                                          bundled={output.name: output.bundled for output in self.outputs
                                                   if output.bundle_prefix is not None},
                                          **timing)
        limit = 2.0 if outcome.state == "failed" else max(10.0, 2 * self.plan.live.reconnect)
        waited_for = self.barrier.linger(limit)
        if waited_for:
            self.journal.note(f"left after {limit:g} s without the end of "
                              + ", ".join(member.label for member in waited_for), loud=False)
        self.close()
        return outcome

    def _tell_the_session(self, reason: str) -> None:
        """This node's emergency stop tripped (a device error, a member lost, an estop heard):
        every other member's stimulators stop too. From a thread of its own: the trip may come
        from within a zenoh callback."""
        def publish():
            try:
                self.connection.publish_control("estop", reason=reason)
            except Exception as exc:          # the session may be closing
                self.journal.log(f"could not pass the emergency stop on: {exc}")
        threading.Thread(target=publish, name="rehabflow-estop", daemon=True).start()

    def _inputs_age(self) -> float:
        """RunContext.inputs_age: seconds since every input from another node last arrived by
        its deadline (0 before the first frame, and for a node with no such input)."""
        if self._inputs_fresh_at is None:
            return 0.0
        return time.monotonic() - self._inputs_fresh_at

    def _emit(self, kind: str, **fields) -> None:
        """An I/O block's event (RunContext.emit): to the session (the collector records it)."""
        self.connection.publish_event("block", event={"kind": kind, "node": self.name, **fields})

    def handle(self, message) -> None:
        if message[0] is Tag.TUNE:
            self.tuning.answer(message[1])
        else:
            super().handle(message)

    def close_node(self) -> None:
        if self.node is not None:
            self.node.close()

    def _loop(self) -> None:
        plan, node, control = self.plan, self.node, self.control
        windows = plan.windows
        last_window = len(windows) - 1
        deadline_seconds = plan.live.deadline_for(plan.frame_seconds)
        timing = self.timing
        if timing is not None:
            timing.start(control.go_at)
            if self.inputs:        # their age counts from the start: inputs that never come are stale
                self._inputs_fresh_at = time.monotonic()
            node.start(control.go_at)
        changes = self.pending_changes
        if node.plan.ahead:
            node.step(0, 0)                # window 0 of each delay sent ahead: its initial state
            self._publish_ahead(0)
        trace = self._trace_arrays(len(windows)) if self.trace else None
        inbox, counters, clock = self.loop.inbox, self.counters, time.perf_counter
        progress_every = max(1, plan.credit // 4)
        run_frame = node.stepper()
        for window, (start, length) in enumerate(windows):
            self.window = window
            if not inbox.empty():
                self.loop.drain()
            if control.stop_now is not None:
                raise control.stop_now
            if control.stop_at is not None:
                if start >= control.stop_at:
                    return
                length = min(length, control.stop_at - start)
            while changes and changes[0].sample <= start:
                change = changes.pop(0)
                node.set_param(change.block, change.param, change.value)
            self.open_window = window + 1
            if timing is not None:
                # released when its last sample is due (pipeline/runtime/pacing.py); inputs from
                # other nodes may be late by the deadline, then the missing-input policy applies
                if self.paced:
                    self.loop.wait_until(lambda: control.stop_now is not None,
                                         timing.pacer.due(start + length) - timing.pacer.spin)
                    lateness = timing.pacer.release(start + length)
                missed_before = counters.held + counters.zeros
                deadline = timing.pacer.due(start + length) + deadline_seconds
            else:
                deadline = None
                if window >= self._credit_limit:
                    self._wait_credit(window)
            flags = self._gather(window, start, length, deadline) if self.inputs else 0
            if timing is not None and counters.held + counters.zeros == missed_before and \
                    any(ticks(start, length, inp.ratio) for inp in self.inputs):    # (a frame of none tells nothing)
                self._inputs_fresh_at = time.monotonic()
            if control.stop_at is not None:        # it may have arrived while waiting
                if start >= control.stop_at:
                    return
                length = min(length, control.stop_at - start)
            if timing is not None and not self.paced:
                lateness = timing.pacer.begin(start + length)
            if trace is not None:
                trace[0][window] = time.monotonic_ns()
            began = clock()
            try:
                done = run_frame(start, length)
            except (RunFailure, UserError):
                raise
            except Exception as exc:        # a block raised inside the kernel
                raise node.failure(exc) from exc
            tet = clock() - began
            ended = time.monotonic() if timing is not None else 0.0
            if trace is not None:
                trace[1][window] = time.monotonic_ns()
            counters.windows += 1
            counters.tet_sum += tet
            if tet > counters.tet_max:
                counters.tet_max = tet
            stopped = done < length or node.stop_requested
            last = stopped or window == last_window or \
                (control.stop_at is not None and start + done >= control.stop_at)
            if last:
                flags |= FLAG_LAST
            self._publish(window, start, flags)
            self.end_sample = start + done
            control.completed = window + 1
            if timing is not None:
                # timed after publishing (its consumers wait for the frame, not for its
                # timing), as ending when its work ended: publishing is part of the next lead
                following = windows[window + 1] if not last else (start + length, plan.frame)
                timing.done(window, following[0] + following[1], lateness,
                            counters.held + counters.zeros - missed_before, ended)
            if stopped:
                control.stop_session(start + done, "stop_simulation",
                                     f"a stop_simulation block in node '{self.name}' at sample {start + done - 1}")
                return
            if last:
                return
            if self._ahead_ports:
                self._publish_ahead(window + 1)
            control.flush_progress(at_least=progress_every)

    def _ask_for_taps(self) -> None:
        """Ask every observer this node waits for which of its signals it collects: their frames
        go out in tap bundles of up to BUNDLE_SECONDS of windows. An observer that joined
        answers: its `taps` queryable is declared before its liveliness token."""
        wanted = set()
        mine = {output.name for output in self.outputs}
        for (kind, name), member in self.membership.members.items():
            if kind != "observer":
                continue
            key = keys.service_key(self.session_id, kind, name, "taps")
            replies = json_replies(self.connection.zenoh_session, key, timeout=TAPS_TIMEOUT)
            if not replies:
                raise _Failed(f"node '{self.name}': observer '{name}' did not say which signals it collects "
                              f"(no answer on {key} within {TAPS_TIMEOUT:g} s)")
            collects = {str(signal) for body in replies for signal in body.get("signals", ())} & mine
            if not collects:      # it gets no frame of this node, so it cannot fall behind on them
                self.credit_from.remove(member)
            wanted |= collects
        bundled = [output for output in self.outputs if output.name in wanted]
        if not bundled:
            return
        for output in bundled:
            output.bundle_prefix = entry_prefix(output.name)
        self._bundled = bundled
        # (a quarter of the credit at most: a held bundle never keeps the observer from giving it)
        self._bundle_windows = max(1, min(self.plan.credit // 4,
                                          int(BUNDLE_SECONDS * self.plan.model.base_rate / self.plan.frame)))
        self._bundle_publisher = self.connection.declare_publisher(
            bundle_key(self.session_id, self.name), congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE, express=self.plan.live.live)

    def _check_routes(self) -> None:
        """Every member is there, so every subscriber is known: read the matching state now
        (listener callbacks may trail) and make sure each signal another node reads has a route,
        and the tap bundle too."""
        end = time.monotonic() + 5.0
        if self._bundle_publisher is not None:
            self._wait_for_route(self._bundle_publisher, end, "the observers of its tap bundle")
        for output in self.outputs:
            if output.consumed:
                readers = ", ".join(sorted(self.plan.consumers[output.port.signal]))
                self._wait_for_route(output.publisher, end, f"the readers of {output.name} ({readers})")
            output.matched[0] = output.publisher.matching_status.matching

    def _wait_for_route(self, publisher, end: float, to_whom: str) -> None:
        """Until zenoh has a route from `publisher` to a subscriber (those who joined), or a
        failure after the monotonic instant `end`."""
        while not publisher.matching_status.matching:
            if time.monotonic() > end:
                raise _Failed(f"node '{self.name}': no route to {to_whom} although they joined")
            self.loop.wait_until(lambda: False, time.monotonic() + 0.001)

    def _wait_credit(self, window: int) -> None:
        """Until every reader has completed window `window` − credit (so it is below the credit limit)."""
        control = self.control

        def has_credit():
            if control.stop_now is not None:
                raise control.stop_now
            if control.stop_at is not None and self.plan.windows[window][0] >= control.stop_at:
                return True     # the session ends before this window: no credit will come for it
            self._credit_limit = min((member.progress + self.plan.credit for member in self.credit_from
                                      if not (member.done or member.state == MemberState.LOST)),
                                     default=1 << 62)
            return window < self._credit_limit
        if not has_credit():
            self._send_bundle()
            self.loop.wait_until(has_credit)

    # ------------------------------------------------------------------- inputs
    def _on_frame(self, index: int, payload: bytes, attachment: bytes | None) -> None:
        inp = self.inputs[index]
        frame = inp.check.arrived(payload, attachment, self.rejections)
        if frame is None:
            return
        seq = frame.seq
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
        if frame.count:
            inp.last_frame = frame
        if seq < self.control.completed:      # live: its window was computed without it
            if frame.count:
                self.counters.late += 1
            return
        inp.frames[seq] = frame

    def _gather(self, window: int, start: int, length: int, deadline: float | None) -> int:
        """Fill the input frames of `window` (`length` samples); returns the flags its outputs carry."""
        self.loop.poll_channels()
        for inp in self.inputs:         # the usual case: everything is there already
            frame = inp.frames.get(window)
            if frame is None or frame.count < ticks(start, length, inp.ratio):
                if frame is None and ticks(start, length, inp.ratio) == 0:
                    continue              # nothing to wait for (its empty frame, if late, is dropped)
                if deadline is None:
                    self._send_bundle()
                self.loop.wait_until(lambda: self._ready(window, start), deadline)
                self.loop.waiting_for = None
                break
        stop_at = self.control.stop_at
        needed = length if stop_at is None else max(0, min(length, stop_at - start))
        flags = 0
        for inp in self.inputs:
            rows = ticks(start, needed, inp.ratio)
            frame = inp.frames.pop(window, None)
            if frame is not None and frame.count >= rows:
                if rows:
                    size = rows * inp.row_bytes
                    inp.target_bytes[:size] = memoryview(frame.payload)[HEADER_SIZE:HEADER_SIZE + size]
                flags |= frame.flags & CARRIED_FLAGS
            elif rows:
                flags |= self._substitute(inp, inp.target, rows, window)
            if inp.gap:
                flags |= FLAG_GAP
                inp.gap = False
        self._window_rows.clear()          # (the windows of frames queued ahead are worked out again)
        return flags

    def _ready(self, window: int, start: int) -> bool:
        control = self.control
        if control.stop_now is not None:
            raise control.stop_now
        length = self.plan.windows[window][1]
        if control.stop_at is not None:
            length = max(0, min(length, control.stop_at - start))     # past the stop sample nothing is needed
        live = self.plan.live.live
        for inp in self.inputs:
            rows = ticks(start, length, inp.ratio)
            frame = inp.frames.get(window)
            if frame is None:
                if rows == 0 or (live and inp.last_seq > window):
                    continue      # nothing needed, or lost in a gap: the policy applies at once
                self.loop.waiting_for = inp.channel
                return False
            if frame.count < rows:
                self.loop.waiting_for = None
                return False      # a shortened last frame: the stop sample is on its way
        self.loop.waiting_for = None
        return True

    def _substitute(self, inp: InputPort, target: np.ndarray, rows: int, window: int) -> int:
        """Live: an input frame missing at its deadline, replaced by the declared policy."""
        policy = self.plan.live.missing
        counters = self.counters
        if policy == "hold" and inp.last_frame is not None:
            target[:rows] = inp.last_frame.last_row(inp)
            counters.held += 1
            flag = FLAG_HELD
        else:
            target[:rows] = 0
            if policy == "hold":
                counters.held += 1
                flag = FLAG_HELD
            else:
                counters.zeros += 1
                flag = FLAG_ZEROS
        now = time.monotonic()
        if now - self._missing_noted_at.get(inp.name, -1e9) >= MISSING_NOTE_EVERY:
            self._missing_noted_at[inp.name] = now
            self.journal.note(f"{inp.name} missing at its deadline (window {window}): {policy} "
                              f"({counters.held} held, {counters.zeros} zeros so far)")
            self.connection.publish_event("missing", signal=inp.name, window=window, policy=policy,
                                          held=counters.held, zeros=counters.zeros)
        return flag

    # ------------------------------------------------------------------- outputs
    def _publish(self, window: int, start: int, flags: int) -> None:
        output_frame, attachment = self.node.output_frame, self._attachment
        sent = 0
        if self._bundled and self._bundle_first is None:
            self._bundle_first = window
        for output in self.outputs:
            bundled = output.bundle_prefix is not None
            if output.ahead:            # sent a window ahead (_publish_ahead)
                if bundled and window in output.sent_ahead:
                    output.held.append(output.sent_ahead.pop(window))
                continue
            to_topic = output.consumed or output.matched[0]
            if not (to_topic or bundled):
                continue
            ratio = output.port.ratio
            first = start if ratio == 1 else -(-start // ratio)
            payload = encode(window, first, output.rate, output_frame(output.port), flags)
            if to_topic:
                output.publisher.put(payload, attachment=attachment)
                output.published += 1
                sent += 1
            if bundled:
                output.held.append(payload)
        if self._bundled and (flags & FLAG_LAST or window + 1 - self._bundle_first >= self._bundle_windows):
            self._send_bundle()
        self.counters.frames_out += sent

    def _send_bundle(self) -> None:
        """The tap bundle held so far, to the observers (before a simulation waits for anything:
        an observer may need its frames to give the credit waited for)."""
        if self._bundle_first is None:
            return
        entries = [(output.bundle_prefix, output.held) for output in self._bundled if output.held]
        if entries:
            self._bundle_publisher.put(encode_bundle(self._bundle_first, entries), attachment=self._attachment)
        for output in self._bundled:
            output.bundled += len(output.held)
            output.held = []
        self._bundle_first = None

    def _publish_ahead(self, window: int) -> None:
        stop_at = self.control.stop_at
        if window >= len(self.plan.windows):
            return
        if stop_at is not None and self.plan.windows[window][0] >= stop_at:
            return
        for port, output in self._ahead_ports:
            to_topic, bundled = output.consumed or output.matched[0], output.bundle_prefix is not None
            if not (to_topic or bundled):
                continue
            first, rows = self.plan.window_rows(window, port.ratio)
            data = self.node.ahead_frame(port, rows)
            last = FLAG_LAST if window == len(self.plan.windows) - 1 else 0
            payload = encode(window, first, output.rate, data, last)
            if bundled:
                output.sent_ahead[window] = payload
            if to_topic:
                output.publisher.put(payload, attachment=self._attachment)
                output.published += 1
                self.counters.frames_out += 1

    # ------------------------------------------------------------------- health
    def on_lost(self, member) -> None:
        live = self.plan.live
        if live.live and live.reconnect > 0:
            self.journal.note(f"carrying on without {member.label} for up to {live.reconnect:g} s "
                              f"(inputs from it: {live.missing})")
            self.loop.later(live.reconnect, lambda: self._gave_up(member))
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
        counters = self.counters
        return {"windows": counters.windows, "frames_in": counters.frames_in, "frames_out": counters.frames_out,
                "gaps": counters.gaps, "late": counters.late, "held": counters.held, "zeros": counters.zeros,
                "rejected": self.rejected,
                "overruns": self.timing.pacer.stats.overruns if self.timing is not None else 0,
                "tet_us_mean": round(counters.tet_sum / counters.windows * 1e6, 1) if counters.windows else 0.0,
                "tet_us_max": round(counters.tet_max * 1e6, 1)}

    def status(self) -> dict:
        out = super().status()
        model = self.plan.model
        out.update(self._counters())
        out.update({"window": self.window, "windows_total": len(self.plan.windows),
                    "sample": self.end_sample, "samples": self.plan.samples,
                    "signals": {f"{sig[0]}.{sig[1]}": {"rate": model.signal_rate(sig),
                                                       "width": model.blocks[sig[0]].out_widths[sig[1]],
                                                       "dtype": model.blocks[sig[0]].out_dtypes[sig[1]]}
                                for sig in self.plan.node_signals(self.name)},
                    "bundled": [output.name for output in self.outputs if output.bundle_prefix is not None],
                    "events": self.journal.events[-20:]})
        if self.timing is not None:
            out["timing"] = self.timing.summary()
        return out

    # ------------------------------------------------------------------- tracing
    def _trace_arrays(self, count: int):
        self.trace_ns = (np.zeros(count, np.int64), np.zeros(count, np.int64))
        return self.trace_ns


class _Failed(Exception):
    """The node cannot go on: its message says why (and names the node)."""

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
    outputs = plan.node_signals(name)
    ahead = [sig for sig in outputs if sig in plan.ahead]
    node_plan = plan_node(plan.model, name, outputs, plan.frame, ahead)
    # the session's other nodes compile beside this one: they share the CPUs
    kernel, = load_kernels([node_plan], helpers=helpers_available(sharing=len(plan.model.nodes)))
    return Node(node_plan, kernel)
