"""The launcher's member of a session: it collects the signals asked for, records them, and
assembles the run's results.

It is the observer 'run' that every node waits for (so nothing is published before it
listens) and gives credit to (so nodes never outrun it: a recorded edge is never dropped). It
says on its `taps` queryable which signals it collects; each node sends their frames in tap
bundles of up to 0.25 s of windows (pipeline/transport/bundle.py), which it takes apart here:
the frames are checked, recorded and handed to the listeners one bundle at a time. Frames are
recorded as their bytes arrived, except where a stop cuts them: while a node that can stop the
session (a stopper) has not got past a window, frames of that window are held back; once it
has, they are written whole, or cut at the stop sample. A parameter tuned while the session runs (`rehabflow set`) reaches it as its node's
param_change event, and is recorded as the same param_change record a `--change` gets.
"""
from __future__ import annotations

import json
from collections import Counter
import time

import numpy as np

from ..changes import ParamChange
from ..compiler import Port
from ..frames import FLAG_LAST, FrameError, decode, devices_key, encode, timing_key
from ..runtime import ticks
from . import keys
from .bundle import BundleError, bundle_key, decode_bundle
from .checks import EntryCheck
from .control import Stop
from .event_loop import Tag
from .membership import MemberState
from .participant import Participant
from .plan import RunPlan
from .ports import InputPort

OBSERVER = "run"
FRAMES_GRACE = 2.0      # s: once every node has ended, how long the frames they sent may trail


class Collector(Participant):
    """The launcher's member: receives the collected signals, records them, assembles results."""

    kind = "observer"
    paces = False         # it only collects: no need for the live go

    def __init__(self, plan: RunPlan, taps, recorder=None, listeners=(), keep: bool = True, **options):
        """keep: hold every collected frame for the run's result (`signals`); without it the
        frames go to the recorder and the listeners only, so that a long session viewed live
        does not grow in memory."""
        super().__init__(plan, OBSERVER, **options)
        self.taps = list(taps)
        self.keep = keep
        self.recorder = recorder
        self.listeners = list(listeners)      # runtime Listeners: each frame as it comes in
        #: who hears of a live run's frame timing and devices (the recorder, a display)
        self.timing_listeners = ([recorder] if recorder is not None else []) + list(listeners)
        self.devices: dict = {}           # node -> its devices' state last heard
        self.frames = {sig: [] for sig in self.taps}           # seq order (if kept)
        self.received: Counter = Counter()                     # signal -> frames received
        self.inputs: list[InputPort] = []
        self.gaps = 0
        self._reached: Counter = Counter()     # window -> inputs that reached it (received, or lost in a gap)
        self._held_back = {sig: [] for sig in self.taps}       # (input, frame, bytes) awaiting a stop decision
        self._changes = sorted(plan.changes, key=lambda change: change.sample)
        self._frames_deadline: float | None = None
        self.lost_nodes: list = []
        self.failures: list = []
        self._said_finished = False

    def declare(self) -> None:
        model, session_id = self.plan.model, self.session_id
        for index, sig in enumerate(self.taps):
            producer = self.plan.producer[sig]
            block = model.blocks[sig[0]]
            width, dtype = block.out_widths[sig[1]], block.out_dtypes[sig[1]]
            port = Port(sig, width, dtype, model.ratio(sig[0]), frame_var="", counter=-1)  # no kernel here
            self.inputs.append(InputPort(port, index, f"{sig[0]}.{sig[1]}", producer, model.signal_rate(sig),
                                         np.dtype(dtype), keys.attachment(session_id, producer)))
        self._window_rows: dict = {}       # the windows of the bundle being taken in (EntryCheck)
        self._input_of = {inp.name: (inp, EntryCheck(self.plan, inp, self._window_rows)) for inp in self.inputs}
        for node in sorted({inp.producer for inp in self.inputs}):
            self.connection.subscribe(bundle_key(session_id, node),
                                      lambda sample, node=node: self.loop.inbox.put(_bundle_message(node, sample)))
        taps = json.dumps({"signals": [inp.name for inp in self.inputs]}).encode()
        self.connection.keep(self.connection.zenoh_session.declare_queryable(
            keys.service_key(session_id, self.kind, self.name, "taps"),
            lambda query: query.reply(query.key_expr, taps)))
        if self.plan.live.live and self.timing_listeners:
            for tag, key in ((Tag.TIMING, timing_key(session_id, "*")), (Tag.DEVICES, devices_key(session_id, "*"))):
                self.connection.subscribe(key, lambda sample, tag=tag: self.loop.inbox.put(
                    (tag, str(sample.key_expr), sample.payload.to_bytes())))

    def nodes(self):
        return [member for (kind, _), member in self.membership.members.items() if kind == "node"]

    # ------------------------------------------------------------------ frames
    def handle(self, message) -> None:
        if message[0] is Tag.BUNDLE:
            self._on_bundle(message[1], message[2], message[3])
        elif message[0] is Tag.TIMING:
            self._on_timing(message[1], message[2])
        elif message[0] is Tag.DEVICES:
            self._on_devices(message[1], message[2])
        else:
            super().handle(message)

    def _on_timing(self, key: str, payload: bytes) -> None:
        node = key.rsplit("/", 1)[-1]
        if ("node", node) not in self.membership.members:
            self.rejections.reject(f"frame timing on {key} from a node that is not in this graph")
            return
        try:
            frame = decode(payload)
        except FrameError as exc:
            self.rejections.reject(f"malformed frame timing on {key}: {exc}")
            return
        for listener in self.timing_listeners:
            listener.timing(node, frame.first, frame.data, self.devices.get(node, {}))

    def _on_devices(self, key: str, payload: bytes) -> None:
        try:
            self.devices[key.rsplit("/", 1)[-1]] = json.loads(payload)
        except ValueError:
            self.rejections.reject(f"devices' state on {key} is not JSON: {payload[:60]!r}")

    def _on_bundle(self, node: str, payload: bytes, attachment: bytes | None) -> None:
        """A node's tap bundle: each signal's frames in it taken in (an even run at once, any
        other frame by frame), then the bundle's windows handed to the listeners in one batch."""
        try:
            _, entries = decode_bundle(payload)
        except BundleError as exc:
            self.rejections.reject(f"a malformed tap bundle from node '{node}': {exc}")
            return
        self._window_rows.clear()
        pieces: dict = {}           # signal -> [(first window, windows, first row, rows)] taken in
        reached: Counter = Counter()    # window -> inputs that reached it with this bundle
        for name, spans in entries:
            found = self._input_of.get(name)
            if found is None:
                continue            # collected by another observer
            inp, check = found
            run = check.run(payload, spans, attachment)
            if run is not None:
                self._on_run(inp, run, payload, spans, reached)
                pieces[inp.port.signal] = [(run.seq, run.windows, run.first, run.data)]
                continue
            taken = []
            for offset, length in spans:
                frame = check.frame(payload, offset, length, attachment, self.rejections)
                if frame is not None:
                    self._on_frame(inp, frame, payload[offset:offset + length], reached)
                    taken.append((frame.seq, 1, frame.first, frame.data))
            if taken:
                pieces[inp.port.signal] = taken
        if reached:
            self._advance(reached)
        if pieces and self.listeners:
            self._hand_out(pieces)

    def _hand_out(self, pieces: dict) -> None:
        """The frames of a bundle to the listeners, each signal's windows joined (piece by
        piece if one was rejected or lost in between)."""
        windows = self.plan.windows
        if any(parts[-1][0] + parts[-1][1] - parts[0][0] != sum(part[1] for part in parts)
               for parts in pieces.values()):
            for sig, parts in pieces.items():
                for seq, count, first, data in parts:
                    k0, end = windows[seq][0], sum(windows[seq + count - 1])
                    for listener in self.listeners:
                        listener.frame(k0, end - k0, {sig: (first, data)})
            return
        first_window = min(parts[0][0] for parts in pieces.values())
        last_window = max(parts[-1][0] + parts[-1][1] - 1 for parts in pieces.values())
        k0, end = windows[first_window][0], sum(windows[last_window])
        batch = {sig: (parts[0][2], parts[0][3] if len(parts) == 1 else
                       np.concatenate([part[3] for part in parts]))
                 for sig, parts in pieces.items()}
        for listener in self.listeners:
            listener.frame(k0, end - k0, batch)

    def _on_run(self, inp, run, payload: bytes, spans: list, reached: Counter) -> None:
        """An even run of collected frames (checked at once, following on the last received):
        kept, recorded, counted in `reached`."""
        if self.keep or self.recorder is not None:
            for i, (offset, length) in enumerate(spans):
                frame = run.frame(i, inp.rate)
                if self.keep:
                    self.frames[inp.port.signal].append(frame)
                if self.recorder is not None:
                    self._record(inp, frame, payload[offset:offset + length])
        inp.last_seq = run.seq + run.windows - 1
        self.received[inp.port.signal] += run.windows
        for window in range(run.seq, run.seq + run.windows):
            reached[window] += 1

    def _on_frame(self, inp, frame, payload: bytes, reached: Counter) -> None:
        """One collected frame (checked) of a bundle: kept, recorded, counted in `reached`
        (with the windows before it lost in a gap)."""
        if frame.seq != inp.last_seq + 1:
            self.gaps += frame.seq - inp.last_seq - 1
            self.journal.note(f"gap on {inp.name}: windows {inp.last_seq + 1}…{frame.seq - 1} lost")
            if not self.plan.live.live and self.control.stop_now is None:
                self.control.stop_session(None, "failed", f"frames of {inp.name} were lost (windows "
                                                          f"{inp.last_seq + 1}…{frame.seq - 1})")
        previous, inp.last_seq = inp.last_seq, frame.seq
        self.received[inp.port.signal] += 1
        if self.keep:
            self.frames[inp.port.signal].append(frame)
        if self.recorder is not None:
            self._record(inp, frame, payload)
        for window in range(previous + 1, frame.seq + 1):
            reached[window] += 1

    def _advance(self, reached: Counter) -> None:
        """Inputs reached these windows (received, or lost in a gap): the windows every input
        has reached are complete. Counted per window, so that a frame costs the same however
        many signals are collected."""
        self._reached.update(reached)
        done = self.control.completed
        while self._reached.get(done, 0) == len(self.inputs):
            del self._reached[done]
            done += 1
        if done > self.control.completed:
            self.control.completed = done
            self.control.flush_progress(at_least=max(1, self.plan.credit // 4))
            if self.recorder is not None:
                self._release()

    # ------------------------------------------------------------------ recording
    def _record(self, inp, frame, payload) -> None:
        """Frame bytes as received; past a stop sample, cut."""
        if not self.plan.stoppers:
            self._write(inp, frame, payload)
        else:
            self._held_back[inp.port.signal].append((inp, frame, payload))
            self._release()

    def _safe_windows(self) -> int:
        """Windows that no stop can cut any more (every stopping node got past them)."""
        if not self.plan.stoppers:
            return len(self.plan.windows)
        return min(self.membership.members[("node", stopper)].progress for stopper in self.plan.stoppers)

    def _release(self, final: bool = False) -> None:
        """Write the held-back frames that no stop can cut any more (whole) or that a stop cut
        (cut); at the end (`final`), all of them."""
        safe = self._safe_windows()
        stop_at = self.control.stop_at
        for sig, held in self._held_back.items():
            keep = []
            for inp, frame, payload in held:
                if frame.seq < safe and not (stop_at is not None and self._end_of(frame) > stop_at):
                    self._write(inp, frame, payload)
                elif stop_at is not None or final:
                    self._write_cut(inp, frame)
                else:
                    keep.append((inp, frame, payload))
            self._held_back[sig] = keep
        upto = min(safe, self.control.completed)
        start, length = self.plan.windows[upto - 1] if upto else (0, 0)
        while self._changes and self._changes[0].sample < start + length:
            self.recorder.param_change(self._changes.pop(0))
        self.recorder.frame(0, start + length, {})     # flushes a chunk now and then

    def _end_of(self, frame) -> int:
        start, length = self.plan.windows[frame.seq]
        return start + length

    def _write(self, inp, frame, payload) -> None:
        self.recorder.write_frame(inp.port.signal, payload, frame.first, frame.rate)

    def _write_cut(self, inp, frame) -> None:
        end = self.control.stop_at if self.control.stop_at is not None else self.plan.samples
        start, _ = self.plan.windows[frame.seq]
        if start >= end:
            return
        rows = ticks(start, end - start, inp.port.ratio)
        data = frame.data[:rows]
        self.recorder.write_frame(inp.port.signal,
                                  encode(frame.seq, frame.first, frame.rate, data, frame.flags | FLAG_LAST),
                                  frame.first, frame.rate)

    # ------------------------------------------------------------------ members
    def on_lost(self, member) -> None:
        self.lost_nodes.append(member.name)
        if self.plan.live.live and self.plan.live.reconnect > 0:
            return          # the nodes decide; they stop the session if it does not come back
        super().on_lost(member)

    def on_event(self, member, body) -> None:
        if body.get("kind") == "failed":
            self.failures.append((member.name, body.get("message", "?")))
        elif body.get("kind") == "block" and isinstance(body.get("event"), dict):
            for listener in self.timing_listeners:      # an I/O block's event: recorded, shown
                listener.event(body["event"])
        elif body.get("kind") == "param_change":
            self._on_tuned(member, body)

    def _on_tuned(self, member, body: dict) -> None:
        """A change a node accepted while running: recorded (and shown) with its sample."""
        try:
            change = ParamChange(int(body["sample"]), str(body["block"]), str(body["param"]), body["value"])
        except (KeyError, TypeError, ValueError):
            self.rejections.reject(f"param_change event of {member.label} without sample, block, param, value")
            return
        if self.plan.model.blocks.get(change.block) is None or \
                self.plan.model.blocks[change.block].node != member.name:
            self.rejections.reject(f"param_change event of {member.label} for a block it does not run: "
                                   f"{change.block}")
            return
        self.journal.note(f"{change.describe()} (t = {change.sample / self.plan.model.base_rate:.3f} s), "
                          f"set by {body.get('by', '?')}")
        if self.recorder is not None:
            self.recorder.param_change(change)
        for listener in self.listeners:
            listener.param_change(change)

    # ------------------------------------------------------------------ the end
    def collect(self) -> Stop:
        """Until every node has ended and every frame they sent is in."""
        control = self.control
        self.state = "running"
        self.loop.wait_until(self.ended)
        self.state = "finished"
        if self.recorder is not None:
            self._release(final=True)
        self._say_finished()
        if self.failures:
            return Stop("failed", 1, self.failures[0][1])
        # a node whose token went counts as lost at once, though on_lost waits LOST_GRACE (a
        # finished node's event may trail its token): the wait above may end before it runs
        lost = self.lost_nodes or [member.name for member in self.nodes() if member.state == MemberState.LOST]
        if lost and control.stop_now is not None and control.stop_now.status:
            return Stop("failed", 1, control.stop_now.message)
        if control.stop_now is not None:
            return control.stop_now
        return Stop("stopped" if control.stop_at is not None else "complete", 0)

    def ended(self) -> bool:
        """Every node has ended (finished, failed or lost) and every frame they sent is in."""
        if not all(member.done or member.state == MemberState.LOST for member in self.nodes()):
            return False
        return self._all_frames_in()

    def finish_if_ended(self) -> None:
        """Say "finished" once the session has ended, for a launcher closing a run that never
        got to collect() (a node refused its device before it): the nodes linger until this
        observer says so (barrier.linger)."""
        if self.ended():
            self._say_finished()

    def _say_finished(self) -> None:
        """Tell the session this observer finished (once): the nodes' credit, then "finished"."""
        if self._said_finished:
            return
        self._said_finished = True
        self.control.flush_progress()
        self.control.publish_finished()

    def _all_frames_in(self) -> bool:
        if self._frames_deadline is None:
            self._frames_deadline = time.monotonic() + FRAMES_GRACE
        if time.monotonic() > self._frames_deadline:
            return True
        for inp in self.inputs:
            member = self.membership.members[("node", inp.producer)]
            if member.state != MemberState.FINISHED:
                continue
            sent = member.info.get("bundled", {}).get(inp.name)
            if sent is not None and self.received[inp.port.signal] < sent:
                return False
        return True

    def end_sample(self) -> int:
        """Where the results end: the stop sample, or where every node got to."""
        if self.control.stop_at is not None:
            return self.control.stop_at
        ends = [int(member.info.get("sample", 0)) for member in self.nodes()
                if member.state == MemberState.FINISHED]
        end = min(ends) if ends else 0
        for inp in self.inputs:        # and no further than what arrived
            if inp.last_seq < 0:
                return 0
            start, length = self.plan.windows[inp.last_seq]
            end = min(end, start + length)
        return end

    def signals(self, end: int) -> tuple[dict, dict]:
        """name -> samples up to `end` of every collected signal, and name -> rate."""
        out, rates = {}, {}
        for inp in self.inputs:
            name, width, np_dtype = inp.name, inp.port.width, inp.dtype
            rows = ticks(0, end, inp.port.ratio)
            frames = self.frames[inp.port.signal]
            if all(frame.seq == index for index, frame in enumerate(frames)):       # complete: join them
                parts = [frame.data for frame in frames] or [np.zeros((0, width), np_dtype)]
                data = np.concatenate(parts).astype(np_dtype, copy=False)[:rows]
            else:       # live, frames lost: each where it belongs, NaN (or 0) where none came
                data = np.full((rows, width), np.nan if np_dtype.kind == "f" else 0, np_dtype)
                for frame in frames:
                    if frame.first < rows:
                        data[frame.first:frame.first + frame.count] = frame.data[: rows - frame.first]
            out[name] = data[:, 0] if width == 1 else data
            rates[name] = inp.rate
        return out, rates

    def status(self) -> dict:
        out = super().status()
        out.update({"windows": self.control.completed, "gaps": self.gaps,
                    "collecting": [f"{block}.{port}" for block, port in self.taps]})
        return out


def _bundle_message(node: str, sample) -> tuple:
    attachment = sample.attachment
    return (Tag.BUNDLE, node, sample.payload.to_bytes(), attachment.to_bytes() if attachment is not None else None)
