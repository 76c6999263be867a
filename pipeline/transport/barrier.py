"""Where a member's run begins and ends together with the others'.

Before: every expected member is present (nothing is published before its readers listen),
and in a live run the leader has given the go (one t0 for every node's wall clock). After: a
finished member lingers, keeping its session (and the frames still queued in it) alive until
every other member has finished or is lost.
"""
from __future__ import annotations

import time

from .control import START_MARGIN, start_instant
from .membership import LOST_GRACE, MemberState

LINGER = 10.0            # s: how long a finished member waits for the others to finish
WAITING_NOTE = 5.0       # s: how often an unmanaged member says whom it still waits for
LAST_MESSAGES = 0.02     # s: what a member just published leaves before it closes
JOINED = (MemberState.PRESENT, MemberState.FINISHED)     # a member that finished early did join


class Barrier:
    """The start barrier (`wait_for_members`) and the end barrier (`linger`) of one member.

    `paces`: this member follows the live clock (nodes do; observers do not)."""

    def __init__(self, plan, kind: str, name: str, *, paces: bool, managed: bool, loop, membership,
                 control, connection, journal):
        self.plan, self.kind, self.name = plan, kind, name
        self.paces, self.managed = paces, managed
        self.lingering = False
        self._loop, self._membership, self._control = loop, membership, control
        self._connection, self._journal = connection, journal

    def wait_for_members(self) -> None:
        """Until every expected member is present (or the session is stopped meanwhile)."""
        control, membership = self._control, self._membership
        last_note = time.monotonic()

        def ready():
            if control.stop_now is not None:
                raise control.stop_now
            return all(member.state in JOINED for member in membership.expected())
        while not self._loop.wait_until(ready, time.monotonic() + WAITING_NOTE):
            missing = ", ".join(member.label for member in membership.expected() if member.state not in JOINED)
            if not self.managed and time.monotonic() - last_note >= WAITING_NOTE:
                self._journal.log(f"waiting for {missing} to join session '{self.plan.session}'")
                last_note = time.monotonic()
        if self.plan.live.live and self.paces:
            self._wait_for_go()
        else:
            control.go_at = time.monotonic()

    def _wait_for_go(self) -> None:
        control = self._control
        if self.kind == "node" and self.name == self.plan.leader():
            # one start instant for every node, a little ahead: each converts it to its own
            # monotonic clock, and every frame's release follows from it (no free-running loops)
            at = time.time() + START_MARGIN
            self._connection.publish_control("start", at=at)
            control.go_at = start_instant(at)
        while control.go_at is None:
            self._loop.wait_until(lambda: control.go_at is not None or control.stop_now is not None,
                                  time.monotonic() + 1.0)
            if control.stop_now is not None:
                raise control.stop_now

    def linger(self, limit: float = LINGER) -> list:
        """After finishing: keep the session (and its queued frames) alive until every other
        member has finished, is lost, or `limit` seconds pass; the members it stopped waiting
        for then (none if every other member ended)."""
        end = time.monotonic() + limit
        self.lingering = True

        def ended(member):
            return member.done or (member.state == MemberState.LOST and time.monotonic() - member.lost_at > LOST_GRACE)

        def all_ended():
            return all(ended(member) for member in self._membership.expected())
        while time.monotonic() < end:
            try:
                if self._loop.wait_until(all_ended, end):
                    break
            except Exception:    # nothing that arrives now can change how this member ended
                continue
        try:                     # what was just published (a last event) leaves before the close
            self._loop.wait_until(lambda: False, time.monotonic() + LAST_MESSAGES)
        except Exception:
            pass
        return [member for member in self._membership.expected() if not ended(member)]
