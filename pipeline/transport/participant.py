"""What every member of a session does besides computing: health, control, credits, lingering.

A participant (a node, or an observer such as the launcher's collector) owns one zenoh session
and one inbox. zenoh's callbacks only put messages into the inbox (they never block, so a
busy member never stalls zenoh's network threads); the participant's own thread takes them out
and acts on them. That thread is the only one that changes the participant's state.

Health: each participant declares a liveliness token `@<kind>/<name>/<hash>.<nonce>` once its
subscribers exist, and watches everyone else's. A token that disappears before its owner said
"finished" is a lost member: seen at once when its process dies (the TCP link closes), within
the lease (about 1 s) when it hangs or its link is cut. What happens then is the subclass's
decision (`on_lost`): a simulation stops, a live run may wait `reconnect` seconds for it.

The session's hash is in the token: a member that finds others running a different hash (or
its own name already taken) refuses to join; one that sees a newcomer do so warns and carries on.
"""
from __future__ import annotations

import heapq
import json
import os
import queue
import secrets
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass, field

from ..errors import UserError
from ..frames import FLAG_LAST, FrameError, decode
from . import keys
from .config import open_session, zenoh_config
from .plan import RunPlan

FRAME, PROGRESS, EVENT, CONTROL, ALIVE, INTERRUPT = range(6)
LOST_GRACE = 0.05        # s: a "finished" event may trail its owner's token (other callback thread)
IDLE_FLUSH = 0.002       # s: blocked this long, a member publishes its progress
LINGER = 10.0            # s: how long a finished member waits for the others to finish


class Stop(Exception):
    """Ends a participant's run loop: state and exit status of this member."""

    def __init__(self, state: str, status: int, message: str = ""):
        super().__init__(message or state)
        self.state, self.status, self.message = state, status, message


class Refused(UserError):
    """This member may not join the session (another hash, its name taken)."""


@dataclass
class Member:
    kind: str
    name: str
    state: str = "absent"          # absent | present | finished | lost | failed
    token: keys.Token | None = None
    progress: int = 0              # windows it has completed (its credit to producers)
    lost_at: float | None = None
    info: dict = field(default_factory=dict)    # its last "ready"/"finished"/"failed" event

    @property
    def label(self) -> str:
        return keys.label((self.kind, self.name))

    @property
    def done(self) -> bool:
        return self.state in ("finished", "failed")


@dataclass
class Channel:
    sub: object          # zenoh subscriber with a FifoChannel
    wake: object         # a session-local publisher on the same key: rings the channel
    on_frame: object     # fn(payload bytes, attachment bytes | None)


class Participant:
    kind = "node"
    paces = True          # follows the live clock (the leader's go); observers do not

    def __init__(self, plan: RunPlan, name: str, *, listen=(), connect=(), mode: str = "peer",
                 tls=None, connect_timeout: float = 30.0, wait_for=(), log=None, managed: bool = False):
        self.plan, self.name = plan, name
        self.session_id = plan.session
        self.listen, self.connect, self.mode = list(listen), list(connect), mode
        self.tls, self.connect_timeout = tls, connect_timeout
        self.managed = managed
        self.nonce = secrets.token_hex(4)
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.members: dict = {("node", n): Member("node", n) for n in plan.model.nodes}
        for obs in wait_for:
            self.members[("observer", obs)] = Member("observer", obs)
        self.me = (self.kind, self.name)
        self.members.setdefault(self.me, Member(self.kind, self.name))
        self.members[self.me].state = "present"
        self._log = log or _stderr_log(f"{self.kind} {name}")
        self.announced = False
        self.lingering = False
        self.lost_log: list = []        # (member name, monotonic time its token went)
        self.seen_lost: list = []       # what the others said: (who, lost member, when, host)
        self._channels: list = []
        self.waiting_for = None         # the channel whose frame the participant waits for
        self._waiting_on = None         # the channel it sleeps in now (ring it to wake it)
        self._rung = False
        self._alarm_cond = threading.Condition()
        self._alarm_at = None
        self._alarm_sleeps_until = float("inf")
        self._alarm_thread = None
        self._alarm_closed = False
        self.z = None
        self._keep = []             # zenoh objects that must live as long as the session
        self._timers: list = []
        self._timer_seq = 0
        self.stop_at: int | None = None      # the session ends at this sample (stop_simulation)
        self.stop_now: Stop | None = None    # the session ends after the current window
        self.t0: float | None = None         # live: the leader's go
        self.events: list = []              # what happened, for reports: (seconds, text)
        self.started = time.monotonic()
        self.state = "starting"
        self.rejected = 0
        self._reject_logged = 0
        self.completed = 0              # windows completed (what flush_progress announces)
        self._progress_sent = 0

    # ------------------------------------------------------------------ zenoh session
    def open(self) -> None:
        import zenoh
        conf = zenoh_config(self.mode, self.listen, self.connect, tls=self.tls,
                            connect_timeout=self.connect_timeout)
        self.z = open_session(conf, self.listen, self.connect)
        s = self.session_id

        def put(message):        # service traffic: into the inbox, and wake the participant
            self.inbox.put(message)
            self._ring()
        for kind in ("node", "observer"):
            self._sub(keys.members_key(s, kind, "progress"), lambda smp: put((PROGRESS, str(smp.key_expr), smp.payload.to_bytes())))
            self._sub(keys.members_key(s, kind, "event"), lambda smp: put((EVENT, str(smp.key_expr), smp.payload.to_bytes())))
            self._keep.append(self.z.liveliness().declare_subscriber(
                keys.members_key(s, kind), lambda smp: put((ALIVE, str(smp.key_expr), str(smp.kind))),
                history=True))
        self._sub(keys.control_key(s, "*"), lambda smp: put((CONTROL, str(smp.key_expr), smp.payload.to_bytes())))
        # credits, events and control steer the session: like the signals, they are never dropped
        # (zenoh's default congestion control drops under load, and a lost stop or credit
        # leaves a member waiting for ever)
        never_drop = {"congestion_control": zenoh.CongestionControl.BLOCK,
                      "reliability": zenoh.Reliability.RELIABLE}
        self._progress_pub = self.z.declare_publisher(keys.service_key(s, self.kind, self.name, "progress"),
                                                      **never_drop)
        self._event_pub = self.z.declare_publisher(keys.service_key(s, self.kind, self.name, "event"),
                                                   **never_drop)

        self._keep.append(self.z.declare_queryable(keys.service_key(s, self.kind, self.name, "status"),
                                                   self._on_status_query))

    def _sub(self, key, fn):
        sub = self.z.declare_subscriber(key, fn)
        self._keep.append(sub)
        return sub

    def add_channel(self, key: str, on_frame, capacity: int = 256) -> "Channel":
        """Frames of `key` queue in zenoh (no Python callback thread: one wake-up less per
        frame); the participant takes them out itself, blocking on one when it waits for it."""
        import zenoh
        sub = self.z.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))
        wake = self.z.declare_publisher(key, allowed_destination=zenoh.Locality.SESSION_LOCAL)
        channel = Channel(sub, wake, on_frame)
        self._keep += [sub, wake]
        self._channels.append(channel)
        return channel

    def poll_channels(self) -> None:
        for ch in self._channels:
            recv = ch.sub.try_recv
            while True:
                smp = recv()
                if smp is None:
                    break
                self._deliver(ch, smp)

    @staticmethod
    def _deliver(ch, smp) -> None:
        att = smp.attachment
        if att is None and len(smp.payload) == 0:
            return             # a bell: it only woke us
        ch.on_frame(smp.payload.to_bytes(), att.to_bytes() if att is not None else None)

    def _ring(self) -> None:
        """Wake the participant if it sleeps in a channel's recv() (at most one bell per sleep,
        so a bell never fills a channel)."""
        ch = self._waiting_on
        if ch is not None and not self._rung:
            self._rung = True
            try:
                ch.wake.put(b"")
            except Exception:
                pass

    def _on_status_query(self, query) -> None:
        try:
            query.reply(query.key_expr, json.dumps(self.status()).encode())
        except Exception as exc:   # a status query must never disturb the run
            self._log(f"status query failed: {exc}")

    def announce(self) -> None:
        """Declare the liveliness token: everything this member listens to is declared."""
        self._observe_existing()
        token = keys.Token(self.kind, self.name, self.plan.hash, self.nonce)
        self._keep.append(self.z.liveliness().declare_token(keys.token_key(self.session_id, token)))
        self.announced = True

    def _observe_existing(self) -> None:
        """Before joining: which members are there already (their hash, their names)."""
        try:
            for kind in ("node", "observer"):     # `**` never matches the verbatim @ chunks
                for reply in self.z.liveliness().get(keys.members_key(self.session_id, kind), timeout=0.5):
                    if reply.ok is not None:
                        self.inbox.put((ALIVE, str(reply.ok.key_expr), "SampleKind.PUT"))
        except Exception as exc:
            self._log(f"could not list the session's members: {exc}")
        self.drain()

    def close(self) -> None:
        with self._alarm_cond:
            self._alarm_closed = True
            self._alarm_cond.notify()
        if self.z is None:
            return
        self._channels.clear()
        self._keep.clear()
        try:
            self.z.close()
        except Exception:
            pass
        self.z = None

    # ----------------------------------------------------------------------- the inbox
    def drain(self) -> None:
        """Handle everything already in the inbox and the channels, without waiting."""
        if self._channels:
            self.poll_channels()
        while not self.inbox.empty():
            self.handle(self.inbox.get_nowait())
        self._run_timers()

    def wait_until(self, ready, deadline: float | None = None) -> bool:
        """Handle messages until ready() (True) or the monotonic deadline passes (False).

        While it waits for a frame of one channel (`waiting_for`, set by the subclass) it sleeps
        in that channel's recv(); service messages and the alarm ring it awake. Otherwise it
        sleeps on the inbox."""
        # blocked a while, a simulation tells producers where it is (their credit); a live
        # run needs no credit, and a flush timer would only cost a wake-up per frame
        flushed = self.plan.live.live
        flush_at = time.monotonic() + IDLE_FLUSH
        while True:
            self.drain()
            if ready():
                return True
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return False
            if not flushed and now >= flush_at:
                self.flush_progress()        # blocked a while: let producers know where we are
                flushed = True
            wake_at = now + 0.1
            if deadline is not None:
                wake_at = min(wake_at, deadline)
            if self._timers:
                wake_at = min(wake_at, self._timers[0][0])
            if not flushed:
                wake_at = min(wake_at, flush_at)
            ch = self.waiting_for
            if ch is None:
                try:
                    self.handle(self.inbox.get(timeout=max(0.0, wake_at - now)))
                except queue.Empty:
                    pass
                continue
            self._rung = False
            self._waiting_on = ch
            if not self.inbox.empty():       # arrived before we were ringable
                self._waiting_on = None
                continue
            self._alarm(wake_at)
            smp = ch.sub.recv()
            self._waiting_on = None
            self._alarm_at = None        # not needed any more (no notify: it just sleeps on)
            self._deliver(ch, smp)
            if self.inbox.empty() and ready():      # the frame waited for: go on at once
                return True

    def _alarm(self, at: float) -> None:
        """Ring at `at` (monotonic), unless woken before; one thread serves all alarms."""
        with self._alarm_cond:
            self._alarm_at = at
            if self._alarm_thread is None:
                self._alarm_thread = threading.Thread(target=self._alarm_loop, daemon=True,
                                                      name=f"rehabflow-alarm-{self.name}")
                self._alarm_thread.start()
            elif at < self._alarm_sleeps_until:
                self._alarm_cond.notify()

    def _alarm_loop(self) -> None:
        cond = self._alarm_cond
        while True:
            with cond:
                if self._alarm_closed:
                    return
                at = self._alarm_at
                now = time.monotonic()
                if at is None or at > now:
                    self._alarm_sleeps_until = at if at is not None else float("inf")
                    cond.wait(None if at is None else at - now)
                    self._alarm_sleeps_until = float("inf")
                    continue
                self._alarm_at = None
            self._ring()

    def later(self, delay: float, fn) -> None:
        self._timer_seq += 1
        heapq.heappush(self._timers, (time.monotonic() + delay, self._timer_seq, fn))

    def _run_timers(self) -> None:
        now = time.monotonic()
        while self._timers and self._timers[0][0] <= now:
            _, _, fn = heapq.heappop(self._timers)
            fn()

    def handle(self, message) -> None:
        kind = message[0]
        if kind == PROGRESS:
            self._on_progress(message[1], message[2])
        elif kind == EVENT:
            self._on_event(message[1], message[2])
        elif kind == CONTROL:
            self._on_control(message[1], message[2])
        elif kind == ALIVE:
            self._on_alive(message[1], message[2])
        elif kind == INTERRUPT:
            self.interrupt(message[1])

    # ------------------------------------------------------------------ liveliness
    def _on_alive(self, key: str, kind: str) -> None:
        token = keys.parse_token(key)
        if token is None:
            return
        if token.nonce == self.nonce and token.member == self.me:
            return
        member = self.members.get(token.member)
        put = kind.endswith("PUT")
        if put and token.hash != self.plan.hash:
            self._conflict(token, f"{keys.label(token.member)} runs graph hash {token.hash}, "
                                  f"this {self.kind} '{self.name}' has {self.plan.hash}")
            return
        if member is None:
            if put and token.kind == "node":
                self.note(f"a node '{token.name}' that is not in this graph joined; ignored")
            return
        if token.member == self.me:
            if put:
                self._conflict(token, f"{keys.label(self.me)} already runs in session "
                                      f"'{self.session_id}' (another process)")
            return
        if put:
            if member.token is not None and member.token.nonce != token.nonce and member.state == "present":
                self._conflict(token, f"two processes claim {member.label}")
                return
            back = member.state == "lost"
            member.token, member.state = token, "present"
            if back:
                self.note(f"{member.label} is back after {time.monotonic() - member.lost_at:.2f} s")
            return
        if member.token is None or member.token.nonce != token.nonce:
            return          # a refused duplicate leaving
        if member.state in ("finished", "lost"):
            return
        if member.state == "failed":     # known dead already (its process ended): note when seen
            self.lost_log.append((member.name, time.monotonic()))
            self.publish_event("lost", member=member.name, seen_at=self.lost_log[-1][1])
            return
        member.state, member.lost_at = "lost", time.monotonic()
        self.later(LOST_GRACE, lambda m=member: self._lost_settled(m))

    def _lost_settled(self, member: Member) -> None:
        if member.state in ("lost", "failed"):     # not only a "finished" that trailed its token
            ago = (time.monotonic() - member.lost_at) * 1000
            self.note(f"lost {member.label}: its liveliness token went {ago:.0f} ms ago")
            self.lost_log.append((member.name, member.lost_at))
            # when (CLOCK_MONOTONIC of this host) it saw the token go, for whoever watches
            self.publish_event("lost", member=member.name, seen_at=member.lost_at)
            if member.state == "lost":
                self.on_lost(member)

    def _conflict(self, token: keys.Token, what: str) -> None:
        if not self.announced:
            raise Refused(f"{self.kind} '{self.name}' refused: {what}",
                          hint=f"every member of a session runs the same graph hash: "
                               f"{self.plan.describe_hash()}; or give another --session")
        self.note(f"refused a newcomer: {what}")
        # both may have started at once: then the one with the larger nonce leaves
        def recheck(t=token):
            if not self.announced or self.nonce < t.nonce or self.z is None:
                return
            still = [r for r in self.z.liveliness().get(keys.token_key(self.session_id, t), timeout=0.5)
                     if r.ok is not None]
            if still:
                raise Refused(f"{self.kind} '{self.name}' refused: {what} (both started at once)",
                              hint=self.plan.describe_hash())
        self.later(2.0, recheck)

    def on_lost(self, member: Member) -> None:
        """A member vanished before finishing; default: the session stops."""
        if self.lingering:
            return
        self.stop_session(None, "lost", f"{member.label} was lost")

    # ---------------------------------------------------------- progress, events, control
    def _on_progress(self, key: str, payload: bytes) -> None:
        who = keys.member_of(key)
        member = self.members.get(who) if who else None
        if member is None:
            return
        try:
            member.progress = max(member.progress, int(payload))
        except ValueError:
            self.reject(f"progress message on {key} is not a number: {payload[:40]!r}")

    def _on_event(self, key: str, payload: bytes) -> None:
        who = keys.member_of(key)
        member = self.members.get(who) if who else None
        if member is None or who == self.me:
            return
        try:
            body = json.loads(payload)
            kind = body["kind"]
        except (ValueError, KeyError, TypeError):
            self.reject(f"event on {key} is not rehabflow JSON: {payload[:60]!r}")
            return
        if body.get("hash") not in (None, self.plan.hash):
            return
        if kind == "finished":
            member.state, member.info = "finished", body
            member.progress = max(member.progress, int(body.get("windows", 0)))
        elif kind == "failed":
            member.state, member.info = "failed", body
            self.note(f"{member.label} failed: {body.get('message', '?')}", loud=False)
        elif kind == "ready":
            member.info = body
        elif kind == "lost":
            self.seen_lost.append((member.name, body.get("member"), body.get("seen_at"), body.get("host")))
        self.on_event(member, body)

    def on_event(self, member: Member, body: dict) -> None:
        pass

    def _on_control(self, key: str, payload: bytes) -> None:
        what = key.rsplit("/", 1)[-1]
        try:
            body = json.loads(payload)
        except ValueError:
            self.reject(f"control message on {key} is not JSON: {payload[:60]!r}")
            return
        if not isinstance(body, dict) or body.get("hash") not in (None, self.plan.hash):
            self.reject(f"control message on {key} from another graph: {payload[:80]!r}")
            return
        if what == "start":
            if self.t0 is None:
                self.t0 = time.monotonic()
            return
        if what != "stop":
            return
        sample = body.get("sample")
        if sample is not None:
            if isinstance(sample, bool) or not isinstance(sample, int) or sample < 0:
                self.reject(f"stop message with an invalid sample {sample!r}")
                return
            if self.stop_at is None or sample < self.stop_at:
                self.stop_at = sample
                self.note(f"the session stops at sample {sample} ({body.get('by', '?')}: "
                          f"{body.get('reason', '?')})", loud=False)
            return
        if self.stop_now is None:
            reason = body.get("reason", "stop")
            status = 0 if reason == "interrupted" else 2
            message = body.get("message") or f"stopped by {body.get('by', '?')}"
            self.stop_now = Stop("interrupted" if reason == "interrupted" else "stopped", status, message)
            self.note(f"the session stops now: {message}", loud=False)

    def publish_event(self, kind: str, **fields) -> None:
        if self.z is None:
            return
        body = {"kind": kind, "hash": self.plan.hash, "node": self.name, "host": socket.gethostname(),
                **fields}
        try:
            self._event_pub.put(json.dumps(body, default=str).encode())
        except Exception as exc:
            self._log(f"could not publish event {kind}: {exc}")

    def publish_control(self, what: str, **fields) -> None:
        if self.z is None:
            return
        body = {"hash": self.plan.hash, "by": f"{self.kind}:{self.name}", **fields}
        import zenoh
        self.z.put(keys.control_key(self.session_id, what), json.dumps(body).encode(),
                   congestion_control=zenoh.CongestionControl.BLOCK)     # a stop is never dropped

    def stop_session(self, sample: int | None, reason: str, message: str = "") -> None:
        """Tell everyone (and this member) that the session ends."""
        self.publish_control("stop", sample=sample, reason=reason, message=message)
        self._on_control(keys.control_key(self.session_id, "stop"),
                         json.dumps({"sample": sample, "by": f"{self.kind}:{self.name}",
                                     "reason": reason, "message": message}).encode())

    def interrupt(self, why: str = "interrupted") -> None:
        """Ctrl-C / SIGTERM here: stop the whole session cleanly."""
        if self.stop_now is None:
            self.stop_session(None, "interrupted", f"{why} ({self.kind} '{self.name}')")

    def flush_progress(self) -> None:
        """Tell the producers how many windows this member has completed (their credit)."""
        if self.z is not None and self.completed != self._progress_sent:
            self._progress_pub.put(str(self.completed).encode())
            self._progress_sent = self.completed

    # ----------------------------------------------------------------------- barrier
    def expected(self) -> list[Member]:
        return [m for key, m in self.members.items() if key != self.me]

    def wait_for_members(self) -> None:
        """Until every expected member is present (or the session is stopped meanwhile)."""
        self.state = "waiting"
        last_note = time.monotonic()

        def ready():
            if self.stop_now is not None:
                raise self.stop_now
            return all(m.state in ("present", "finished") for m in self.expected())
        while not self.wait_until(ready, time.monotonic() + 5.0):
            missing = ", ".join(m.label for m in self.expected() if m.state not in ("present", "finished"))
            if not self.managed and time.monotonic() - last_note >= 5.0:
                self._log(f"waiting for {missing} to join session '{self.session_id}'")
                last_note = time.monotonic()
        if self.plan.live.live and self.paces:
            if self.kind == "node" and self.name == self.plan.leader():
                self.publish_control("start")
                self.t0 = time.monotonic()
            while self.t0 is None:
                self.wait_until(lambda: self.t0 is not None or self.stop_now is not None, time.monotonic() + 1.0)
                if self.stop_now is not None:
                    raise self.stop_now
        else:
            self.t0 = time.monotonic()

    def linger(self, limit: float = LINGER) -> None:
        """After finishing: keep the session (and its queued frames) alive until every other
        member has finished, is lost, or `limit` seconds pass."""
        end = time.monotonic() + limit
        self.lingering = True
        while time.monotonic() < end:
            try:
                if self.wait_until(lambda: all(m.done or (m.state == "lost" and time.monotonic() - m.lost_at > LOST_GRACE)
                                           for m in self.expected()), end):
                    break
            except Exception:    # nothing that arrives now can change how this member ended
                continue
        try:                     # what was just published (a last event) leaves before the close
            self.wait_until(lambda: False, time.monotonic() + 0.02)
        except Exception:
            pass

    # ------------------------------------------------------------------ reporting
    def note(self, text: str, loud: bool = True) -> None:
        """Remember what happened (status, --report); say it, unless it is only the session's
        ordinary course and the launcher reports it anyway (managed, not loud)."""
        self.events.append((round(time.monotonic() - self.started, 4), text))
        if loud or not self.managed:
            self._log(text)

    def checked_frame(self, inp, payload: bytes, attachment: bytes | None):
        """The frame in a message on input `inp` if it is one this session expects there: from
        its producer, of its signal's width, dtype and rate, for a window of the run after the
        last one received, holding that window's samples. Otherwise None, and the message is
        rejected (counted and logged) — never a crash."""
        if attachment != inp.attachment:
            self.reject(f"a frame on {inp.name} {keys.describe_attachment(attachment)}; "
                        f"this session's node '{inp.producer}' produces it")
            return None
        try:
            f = decode(payload, copy=False)
        except FrameError as exc:
            self.reject(f"a malformed frame on {inp.name}: {exc}")
            return None
        port = inp.port
        if f.width != port.width or f.data.dtype != inp.dtype or f.rate != inp.rate:
            self.reject(f"a frame on {inp.name} of width {f.width}, {f.dtype}, {f.rate:g} Hz; the "
                        f"signal is width {port.width}, {port.dtype}, {inp.rate:g} Hz")
            return None
        windows = self.plan.windows
        if f.seq >= len(windows):
            self.reject(f"a frame on {inp.name} for window {f.seq}; the run has {len(windows)}")
            return None
        if f.seq <= inp.last_seq:
            self.reject(f"a frame on {inp.name} out of order (window {f.seq} after {inp.last_seq})")
            return None
        first, rows = self.plan.window_rows(f.seq, inp.ratio)
        if f.first != first or not (f.count == rows or (f.flags & FLAG_LAST and f.count < rows)):
            self.reject(f"a frame on {inp.name} for window {f.seq} with samples {f.first}…"
                        f"{f.first + f.count - 1}; that window holds {first}…{first + rows - 1}")
            return None
        return f

    def reject(self, text: str) -> None:
        """A message that is not what it should be: counted, logged (not every one), ignored."""
        self.rejected += 1
        if self._reject_logged < 10 or self.rejected % 1000 == 0:
            self._reject_logged += 1
            more = "" if self._reject_logged != 10 else " (further rejections are counted, logged every 1000th)"
            self._log(f"rejected: {text}{more}")

    def status(self) -> dict:
        return {"kind": self.kind, "name": self.name, "session": self.session_id, "hash": self.plan.hash,
                "pid": os.getpid(), "host": socket.gethostname(), "state": self.state,
                "rejected": self.rejected,
                "members": {m.label: m.state for m in self.members.values()}}


def _stderr_log(prefix: str):
    lock = threading.Lock()

    def log(text: str) -> None:
        with lock:
            print(f"rehabflow {prefix}: {text}", file=sys.stderr, flush=True)
    return log


def install_signal_handlers(participant: Participant) -> None:
    """SIGINT/SIGTERM stop the session cleanly; a second one leaves at once. Returns the
    handlers it replaced (none outside the main thread, where Python cannot set any)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    count = [0]

    def handler(signum, _frame):
        count[0] += 1
        if count[0] > 1:
            os._exit(130 if signum == signal.SIGINT else 143)
        participant.inbox.put((INTERRUPT, "interrupted" if signum == signal.SIGINT else "terminated"))
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return previous
