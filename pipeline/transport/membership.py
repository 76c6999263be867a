"""Who belongs to a session, and how each member is: present, finished, lost, failed.

Each member declares a liveliness token `@<kind>/<name>/<hash>.<nonce>` once its subscribers
exist, and watches everyone else's. A token that disappears before its owner said "finished" is
a lost member: seen at once when its process dies (the TCP link closes), within the lease
(about 1 s) when it hangs or its link is cut. What happens then is the member's decision
(`on_lost`): a simulation stops, a live run may wait `reconnect` seconds for it.

The session's hash is in the token: a member that finds others running a different hash (or
its own name already taken) refuses to join; one that sees a newcomer do so warns and carries on.
"""
from __future__ import annotations

import secrets
import time
from dataclasses import dataclass, field
from enum import StrEnum

from ..errors import UserError
from . import keys
from .event_loop import Tag

LOST_GRACE = 0.05        # s: a "finished" event may trail its owner's token (other callback thread)
RECHECK_CONFLICT = 2.0   # s: when a member that refused a newcomer looks again (both started at once?)


class MemberState(StrEnum):
    """How a member is, as this member sees it (printed and sent as its value)."""

    ABSENT = "absent"          # not seen yet
    PRESENT = "present"        # its token is there
    FINISHED = "finished"      # it said so
    LOST = "lost"              # its token went before it finished
    FAILED = "failed"          # it said so, or its process ended without saying anything


class Refused(UserError):
    """This member may not join the session (another hash, its name taken)."""


@dataclass
class Member:
    """One member of the session as this member sees it."""

    kind: str
    name: str
    state: MemberState = MemberState.ABSENT
    token: keys.Token | None = None
    progress: int = 0              # windows it has completed (its credit to producers)
    lost_at: float | None = None
    info: dict = field(default_factory=dict)    # its last "ready"/"finished"/"failed" event

    @property
    def label(self) -> str:
        return keys.label((self.kind, self.name))

    @property
    def done(self) -> bool:
        return self.state in (MemberState.FINISHED, MemberState.FAILED)


class Membership:
    """The members this member expects (every node of the graph, the observers it was told to
    wait for, itself), kept current from the liveliness tokens; refuses to join a session that
    runs another graph or has this member's name taken.

    `on_lost(member)` decides what a lost member means; `connection`, `loop` and `journal` are
    the member's own."""

    def __init__(self, plan, kind: str, name: str, wait_for, *, connection, loop, journal, on_lost):
        self.plan, self.kind, self.name = plan, kind, name
        self.session_id = plan.session
        self.own_key = (kind, name)
        self.nonce = secrets.token_hex(4)      # per process: two tokens of one name are two processes
        self.members: dict = {("node", node): Member("node", node) for node in plan.model.nodes}
        for observer in wait_for:
            self.members[("observer", observer)] = Member("observer", observer)
        self.members.setdefault(self.own_key, Member(kind, name))
        self.members[self.own_key].state = MemberState.PRESENT
        self.announced = False
        self.lost_log: list = []        # (member name, monotonic time its token went)
        self.seen_lost: list = []       # what the others said: (who, lost member, when, host)
        self._connection, self._loop, self._journal = connection, loop, journal
        self._on_lost = on_lost

    def expected(self) -> list[Member]:
        """Every member but this one."""
        return [member for key, member in self.members.items() if key != self.own_key]

    def member_of_key(self, key: str) -> Member | None:
        """The member a progress/event/status key belongs to, if it is one of the session's."""
        who = keys.member_of(key)
        return self.members.get(who) if who else None

    def states(self) -> dict:
        return {member.label: member.state for member in self.members.values()}

    # ------------------------------------------------------------------ joining
    def announce(self) -> None:
        """Declare the liveliness token: everything this member listens to is declared. Before,
        look at who is there already (their hash, their names): a conflict refuses this member."""
        try:
            for key in self._connection.member_tokens():
                self._loop.inbox.put((Tag.ALIVE, key, "SampleKind.PUT"))
        except Exception as exc:
            self._journal.log(f"could not list the session's members: {exc}")
        self._loop.drain()
        token = keys.Token(self.kind, self.name, self.plan.hash, self.nonce)
        self._connection.declare_token(token)
        self.announced = True

    # ------------------------------------------------------------------ liveliness
    def on_alive(self, key: str, sample_kind: str) -> None:
        """A liveliness token came (PUT) or went (DELETE)."""
        token = keys.parse_token(key)
        if token is None:
            return
        if token.nonce == self.nonce and token.member == self.own_key:
            return
        member = self.members.get(token.member)
        put = sample_kind.endswith("PUT")
        if put and token.hash != self.plan.hash:
            self._conflict(token, f"{keys.label(token.member)} runs graph hash {token.hash}, "
                                  f"this {self.kind} '{self.name}' has {self.plan.hash}")
            return
        if member is None:
            if put and token.kind == "node":
                self._journal.note(f"a node '{token.name}' that is not in this graph joined; ignored")
            return
        if token.member == self.own_key:
            if put:
                self._conflict(token, f"{keys.label(self.own_key)} already runs in session "
                                      f"'{self.session_id}' (another process)")
            return
        if put:
            self._came(member, token)
        else:
            self._went(member, token)

    def _came(self, member: Member, token: keys.Token) -> None:
        if member.state == MemberState.PRESENT and member.token is not None and member.token.nonce != token.nonce:
            self._conflict(token, f"two processes claim {member.label}")
            return
        back = member.state == MemberState.LOST
        member.token, member.state = token, MemberState.PRESENT
        if back:
            self._journal.note(f"{member.label} is back after {time.monotonic() - member.lost_at:.2f} s")

    def _went(self, member: Member, token: keys.Token) -> None:
        if member.token is None or member.token.nonce != token.nonce:
            return          # a refused duplicate leaving
        if member.state in (MemberState.FINISHED, MemberState.LOST):
            return
        if member.state == MemberState.FAILED:     # known dead already (its process ended): note when seen
            self.lost_log.append((member.name, time.monotonic()))
            self._connection.publish_event("lost", member=member.name, seen_at=self.lost_log[-1][1])
            return
        member.state, member.lost_at = MemberState.LOST, time.monotonic()
        self._loop.later(LOST_GRACE, lambda: self._lost_settled(member))

    def _lost_settled(self, member: Member) -> None:
        # not only a "finished" that trailed its token
        if member.state in (MemberState.LOST, MemberState.FAILED):
            ago = (time.monotonic() - member.lost_at) * 1000
            self._journal.note(f"lost {member.label}: its liveliness token went {ago:.0f} ms ago")
            self.lost_log.append((member.name, member.lost_at))
            # when (CLOCK_MONOTONIC of this host) it saw the token go, for whoever watches
            self._connection.publish_event("lost", member=member.name, seen_at=member.lost_at)
            if member.state == MemberState.LOST:
                self._on_lost(member)

    def heard_lost(self, reporter: Member, body: dict) -> None:
        """Another member says it saw one go (its "lost" event)."""
        self.seen_lost.append((reporter.name, body.get("member"), body.get("seen_at"), body.get("host")))

    # ------------------------------------------------------------------ refusals
    def _conflict(self, token: keys.Token, what: str) -> None:
        if not self.announced:
            raise Refused(f"{self.kind} '{self.name}' refused: {what}",
                          hint=f"every member of a session runs the same graph hash: "
                               f"{self.plan.describe_hash()}; or give another --session")
        self._journal.note(f"refused a newcomer: {what}")

        def recheck():       # both may have started at once: then the one with the larger nonce leaves
            if not self.announced or self.nonce < token.nonce or not self._connection.is_open:
                return
            if self._connection.token_present(token):
                raise Refused(f"{self.kind} '{self.name}' refused: {what} (both started at once)",
                              hint=self.plan.describe_hash())
        self._loop.later(RECHECK_CONFLICT, recheck)
