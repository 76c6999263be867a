"""The control protocol of a session, as one member takes part in it.

- progress: how many windows each member has completed — a producer's credit (it never runs
  more than `credit` windows ahead of its readers) and what the collector may record;
- events: a member's ready, finished, failed, lost, missing (JSON), which keep the membership
  current and go to the member's `on_event`;
- control: `stop` ends the session at a sample (a stop_simulation) or now (a failure, a loss,
  Ctrl-C); `start` is the leader's go in a live run; `estop` stops every stimulator, `arm`
  arms those waiting for the operator.

An emergency stop does not wait for the member's event loop (which a live node runs between
frames): `urgent` is called in zenoh's own thread for an estop and for a member's liveliness
token going, and trips `estop` at once; a stimulator watches it from its own thread.

A member learns a stop from the others exactly as from itself: `stop_session` publishes it and
hands it to this member's own handler. It also learns a stop sample from whoever knew it when
saying how far it got (progress, "finished": pipeline.transport.keys), since a stop message
can be handled after a progress message sent later.
"""
from __future__ import annotations

import json
import threading
import time

from ..signals import EmergencyStop
from . import keys
from .event_loop import Tag
from .membership import MemberState


class Stop(Exception):
    """Ends a participant's run loop: state and exit status of this member."""

    def __init__(self, state: str, status: int, message: str = ""):
        super().__init__(message or state)
        self.state, self.status, self.message = state, status, message


class Control:
    """What this member knows of the session's course — where it stops (`stop_at`, `stop_now`),
    when it started (`go_at`), how far this member got (`completed`) — kept from the progress,
    events and control messages of every member, and told to the others.

    `on_event(member, body)` is the member's hook for another member's event."""

    def __init__(self, plan, kind: str, name: str, *, connection, membership, journal, rejections, on_event):
        self.plan, self.kind, self.name = plan, kind, name
        self.stop_at: int | None = None      # the session ends at this sample (stop_simulation)
        self.stop_now: Stop | None = None    # the session ends after the current window
        self.go_at: float | None = None      # monotonic: live, the leader's go; else this member's start
        self.estop = EmergencyStop()         # stimulation must stop now (@control/estop, a member lost)
        self.operator_armed = threading.Event()    # the operator said arm (@control/arm)
        self.completed = 0                   # windows completed (what flush_progress announces)
        self._progress_sent = 0              # what it last told the others
        self._stop_noted: int | None = None  # the lowest stop sample of a stop message noted
        self._connection, self._membership = connection, membership
        self._journal, self._reject = journal, rejections.reject
        self._on_event = on_event

    # ------------------------------------------------------------------ progress
    def flush_progress(self, at_least: int = 1) -> None:
        """Tell the producers how many windows this member has completed (their credit), if
        that is `at_least` more than it last told them."""
        if self._connection.is_open and self.completed - self._progress_sent >= at_least:
            self._connection.publish_progress(keys.progress_payload(self.completed, self.stop_at))
            self._progress_sent = self.completed

    def publish_finished(self, **fields) -> None:
        """Say that this member finished, how far it got (`windows`) and, if it knows, where the
        session stops (`stop`)."""
        stop = {} if self.stop_at is None else {"stop": self.stop_at}
        self._connection.publish_event("finished", **fields, windows=self.completed, **stop)

    def on_progress(self, key: str, payload: bytes) -> None:
        member = self._membership.member_of_key(key)
        if member is None:
            return
        try:
            windows, stop_at = keys.parse_progress(payload)
        except ValueError:
            self._reject(f"progress message on {key} is not a number: {payload[:40]!r}")
            return
        if stop_at is not None and not self._learn_stop(stop_at):
            self._reject(f"progress message on {key} with an invalid stop sample: {payload[:40]!r}")
            return
        member.progress = max(member.progress, windows)

    # ------------------------------------------------------------------ events
    def on_event(self, key: str, payload: bytes) -> None:
        member = self._membership.member_of_key(key)
        if member is None or (member.kind, member.name) == (self.kind, self.name):
            return
        try:
            body = json.loads(payload)
            kind = body["kind"]
        except (ValueError, KeyError, TypeError):
            self._reject(f"event on {key} is not rehabflow JSON: {payload[:60]!r}")
            return
        if body.get("hash") not in (None, self.plan.hash):
            return
        if kind == "finished":
            if "stop" in body and not self._learn_stop(body["stop"]):
                self._reject(f"event on {key} with an invalid stop sample {body['stop']!r}")
                return
            member.state, member.info = MemberState.FINISHED, body
            member.progress = max(member.progress, int(body.get("windows", 0)))
        elif kind == "failed":
            member.state, member.info = MemberState.FAILED, body
            self._journal.note(f"{member.label} failed: {body.get('message', '?')}", loud=False)
        elif kind == "ready":
            member.info = body
        elif kind == "lost":
            self._membership.heard_lost(member, body)
        self._on_event(member, body)

    # ------------------------------------------------------------------ control
    def on_control(self, key: str, payload: bytes) -> None:
        what = key.rsplit("/", 1)[-1]
        try:
            body = json.loads(payload)
        except ValueError:
            self._reject(f"control message on {key} is not JSON: {payload[:60]!r}")
            return
        if not isinstance(body, dict) or body.get("hash") not in (None, self.plan.hash):
            self._reject(f"control message on {key} from another graph: {payload[:80]!r}")
            return
        if what == "start":
            if self.go_at is None:
                self.go_at = start_instant(body.get("at"))
            return
        if what == "stop":
            self._on_stop(body)
        elif what == "estop":        # tripped already by urgent(); said here, in the loop's thread
            self._journal.note(f"emergency stop by {body.get('by', '?')}: {body.get('reason', '')}")
        elif what == "arm":
            self.operator_armed.set()
            self._journal.note(f"the operator armed the actuators ({body.get('by', '?')})", loud=False)

    def urgent(self, tag, key: str, detail) -> None:
        """In zenoh's thread, before the message reaches the event loop: an estop (detail: its
        payload), or a liveliness token that went (detail: the sample kind). Either trips
        `estop` now. A token goes at the end of a member's run only after its "finished" event
        and a linger of seconds, so a member still counted as running has died or hung up."""
        if tag is Tag.CONTROL:
            try:
                body = json.loads(detail)
            except ValueError:
                body = {}
            body = body if isinstance(body, dict) else {}
            self.estop.trip(f"emergency stop by {body.get('by', '?')}: {body.get('reason', '')}".rstrip(": "))
            return
        token = keys.parse_token(key)
        if token is None or str(detail).endswith("PUT"):
            return
        member = self._membership.members.get(token.member)
        if member is None or token.member == self._membership.own_key or member.token is None \
                or member.token.nonce != token.nonce:
            return
        if member.state in (MemberState.FINISHED, MemberState.FAILED):
            return
        self.estop.trip(f"{member.label} left the session (its liveliness token went)")

    def _on_stop(self, body: dict) -> None:
        sample = body.get("sample")
        if sample is not None:
            if not self._learn_stop(sample):
                self._reject(f"stop message with an invalid sample {sample!r}")
                return
            if self._stop_noted is None or sample < self._stop_noted:    # said once, with who and why
                self._stop_noted = sample
                self._journal.note(f"the session stops at sample {sample} ({body.get('by', '?')}: "
                                   f"{body.get('reason', '?')})", loud=False)
            return
        if self.stop_now is None:
            reason = body.get("reason", "stop")
            message = body.get("message") or f"stopped by {body.get('by', '?')}"
            if reason in ("interrupted", "terminated"):      # Ctrl-C or SIGTERM somewhere: a clean stop
                self.stop_now = Stop(reason, 0, message)
            elif reason == "overrun":                        # a node's overrun policy ended it
                self.stop_now = Stop("overrun", 2, message)
            else:
                self.stop_now = Stop("stopped", 2, message)
            self._journal.note(f"the session stops now: {message}", loud=False)

    def _learn_stop(self, sample) -> bool:
        """The session stops at `sample` (the earliest stop counts); False if it is no sample."""
        if isinstance(sample, bool) or not isinstance(sample, int) or sample < 0:
            return False
        if self.stop_at is None or sample < self.stop_at:
            self.stop_at = sample
        return True

    def stop_session(self, sample: int | None, reason: str, message: str = "") -> None:
        """Tell everyone (and this member) that the session ends: at `sample`, or now (None)."""
        self._connection.publish_control("stop", sample=sample, reason=reason, message=message)
        self.on_control(keys.control_key(self.plan.session, "stop"),
                        json.dumps({"sample": sample, "by": f"{self.kind}:{self.name}",
                                    "reason": reason, "message": message}).encode())

    def interrupt(self, why: str = "interrupted") -> None:
        """Ctrl-C ("interrupted") or SIGTERM ("terminated") here: stop the whole session cleanly."""
        if self.stop_now is None:
            self.stop_session(None, why, f"{why} ({self.kind} '{self.name}')")


START_MARGIN = 0.2    # s: the leader's go names an instant this far ahead (the message must reach all)


def start_instant(at_wall) -> float:
    """A session's start instant on this host's monotonic clock, from the wall-clock instant the
    leader chose (`time.time()` seconds; every host of a session keeps its wall clock in step,
    as NTP or PTP does). Missing: now."""
    if isinstance(at_wall, bool) or not isinstance(at_wall, (int, float)):
        return time.monotonic()
    return time.monotonic() + (float(at_wall) - time.time())
