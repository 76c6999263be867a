"""A member of a session: the parts every member has, wired together.

A participant (a node, or an observer such as the launcher's collector) owns one zenoh session
and one event loop. Its parts, each in its own module:

- `journal`: what it says and remembers (log lines, the events of its reports);
- `checks`: the rejections of messages that are not what they should be, the frame check;
- `event_loop` (with `alarm`): the inbox, the frame channels, the timers, `wait_until`;
- `connection`: its zenoh session, the service subscribers feeding the inbox, its publishers,
  its status queryable and liveliness token;
- `membership`: who is in the session and how each is (present, finished, lost, failed),
  refusals;
- `control`: progress (credits), events, stop and start;
- `barrier`: waiting for the others before the run and lingering after it.

The participant hands each inbox message to the part it is for, and decides (in subclasses:
`NodeRunner`, `Collector`) what a lost member or another member's event means.
"""
from __future__ import annotations

import os
import signal
import socket
import threading

from .barrier import Barrier
from .checks import Rejections
from .connection import Connection
from .control import Control
from .event_loop import EventLoop, Tag
from .journal import Journal, stderr_log
from .membership import Membership
from .plan import RunPlan


class Participant:
    """One member (kind, name) of a session running `plan`: its journal, rejections, event
    loop, zenoh connection, membership, control protocol and barrier, owned and wired here.

    Subclasses add what they do with frames (`handle` for extra inbox messages, channels for
    a node's inputs) and decide with `on_lost` and `on_event`. `managed` members (started by
    the launcher) keep quiet about the session's ordinary course: the launcher reports it."""

    kind = "node"
    paces = True          # follows the live clock (the leader's go); observers do not

    def __init__(self, plan: RunPlan, name: str, *, listen=(), connect=(), mode: str = "peer",
                 tls=None, connect_timeout: float = 30.0, wait_for=(), log=None, managed: bool = False):
        self.plan, self.name = plan, name
        self.session_id = plan.session
        self.managed = managed
        self.state = "starting"
        self.journal = Journal(log or stderr_log(f"{self.kind} {name}"), managed)
        self.rejections = Rejections(self.journal.log)
        # blocked a while, a simulation tells producers where it is (their credit); a live
        # run needs no credit, and an idle flush would only cost a wake-up per frame
        self.loop = EventLoop(self.handle, None if plan.live.live else self._on_idle, name)
        self.connection = Connection(plan, self.kind, name, post=self.loop.post, status=self.status,
                                     log=self.journal.log, listen=listen, connect=connect, mode=mode,
                                     tls=tls, connect_timeout=connect_timeout,
                                     urgent=lambda *message: self.control.urgent(*message))
        self.membership = Membership(plan, self.kind, name, wait_for, connection=self.connection,
                                     loop=self.loop, journal=self.journal, on_lost=self.on_lost)
        self.control = Control(plan, self.kind, name, connection=self.connection,
                               membership=self.membership, journal=self.journal,
                               rejections=self.rejections, on_event=self.on_event)
        self.barrier = Barrier(plan, self.kind, name, paces=self.paces, managed=managed, loop=self.loop,
                               membership=self.membership, control=self.control,
                               connection=self.connection, journal=self.journal)

    # ------------------------------------------ what the CLI's reports, the launcher and tests read
    @property
    def members(self) -> dict:
        """(kind, name) -> Member: the session's members as this one sees them."""
        return self.membership.members

    @property
    def lost_log(self) -> list:
        """(member name, monotonic time) of every member this one saw lost."""
        return self.membership.lost_log

    @property
    def seen_lost(self) -> list:
        """(who, lost member, when, host) of every loss another member reported."""
        return self.membership.seen_lost

    @property
    def events(self) -> list:
        """(seconds, text) of what happened, for reports."""
        return self.journal.events

    @property
    def rejected(self) -> int:
        """How many messages this member rejected."""
        return self.rejections.count

    # ------------------------------------------------------------------ life cycle
    def open(self) -> None:
        self.connection.open()

    def add_channel(self, key: str, on_frame, capacity: int = 256):
        """Frames of `key` queue in zenoh (no Python callback thread: one wake-up less per
        frame); the event loop takes them out itself, blocking on one when it waits for it."""
        channel = self.connection.channel(key, on_frame, capacity)
        self.loop.add_channel(channel)
        return channel

    def wait_for_members(self) -> None:
        """Until every expected member is present (and, live, the leader's go)."""
        self.state = "waiting"
        self.barrier.wait_for_members()

    def close(self) -> None:
        self.loop.close()
        self.connection.close()

    # ------------------------------------------------------------------ the inbox
    def handle(self, message) -> None:
        """One message from the inbox, to the part it is for."""
        tag = message[0]
        if tag is Tag.PROGRESS:
            self.control.on_progress(message[1], message[2])
        elif tag is Tag.EVENT:
            self.control.on_event(message[1], message[2])
        elif tag is Tag.CONTROL:
            self.control.on_control(message[1], message[2])
        elif tag is Tag.ALIVE:
            self.membership.on_alive(message[1], message[2])
        elif tag is Tag.INTERRUPT:
            self.control.interrupt(message[1])

    def _on_idle(self) -> None:
        """Blocked a while: let producers know where we are."""
        self.control.flush_progress()

    # ------------------------------------------------------------------ decisions
    def on_lost(self, member) -> None:
        """A member vanished before finishing; default: the session stops."""
        if self.barrier.lingering:
            return
        self.control.stop_session(None, "lost", f"{member.label} was lost")

    def on_event(self, member, body: dict) -> None:
        """Another member's event (ready, finished, failed, lost, missing …); default: nothing."""

    # ------------------------------------------------------------------ reporting
    def status(self) -> dict:
        return {"kind": self.kind, "name": self.name, "session": self.session_id, "hash": self.plan.hash,
                "pid": os.getpid(), "host": socket.gethostname(), "state": self.state,
                "rejected": self.rejected, "members": self.membership.states()}


def install_signal_handlers(participant: Participant) -> dict:
    """SIGINT/SIGTERM stop the session cleanly; a second one leaves at once. Returns the
    handlers it replaced (none outside the main thread, where Python cannot set any)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    count = [0]

    def handler(signum, _frame):
        count[0] += 1
        if count[0] > 1:
            os._exit(130 if signum == signal.SIGINT else 143)
        participant.loop.inbox.put((Tag.INTERRUPT, "interrupted" if signum == signal.SIGINT else "terminated"))
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return previous
