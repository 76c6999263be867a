"""A member's event loop: the inbox, the frame channels, the timers, and `wait_until`.

zenoh's callbacks only put messages into the inbox (they never block, so a busy member never
stalls zenoh's network threads); the member's own thread takes them out and acts on them
(`handle`). That thread is the only one that changes the member's state.

Frames for a node's inputs take another way: they queue in zenoh channels (no Python callback
thread, one wake-up less per frame), and the member takes them out itself, sleeping in one
channel's recv() while it waits for that input. A service message, or the alarm at the wait's
deadline, rings that channel (a session-local empty message) to wake it.

Otherwise it sleeps on the inbox, in a get() without a timeout, and the alarm puts a bell into
the inbox at the deadline. CPython's own timeout cannot be trusted there: SimpleQueue.get(timeout=t)
(Modules/_queuemodule.c) takes its lock at once when the queue is empty and unlocked, then
recomputes the time left, and if the thread was preempted past the deadline in between, waits on
with a negative time, which means forever. Under load that froze a launcher for 290 s in a wait
of 0.46 ms (tests/transport/test_equivalence.py, a 3-node loop, three pytest workers on 2 CPUs).
"""
from __future__ import annotations

import heapq
import queue
import time
from dataclasses import dataclass
from enum import Enum, auto

from .alarm import Alarm

IDLE_FLUSH = 0.002       # s: blocked this long, a member calls its idle hook (publishes its progress)
LONGEST_SLEEP = 0.1      # s: a wait wakes at least this often (to check its deadline and timers)


#: what the alarm puts into the inbox to end a sleep there (nothing to handle)
BELL = ("bell",)


class Tag(Enum):
    """What a message in the inbox is; the message is a tuple of its tag and its fields."""

    BUNDLE = auto()        # (BUNDLE, node, payload, attachment or None): a node's tap bundle (collector)
    PROGRESS = auto()      # (PROGRESS, key, payload): windows a member completed
    EVENT = auto()         # (EVENT, key, payload): a member's JSON event
    CONTROL = auto()       # (CONTROL, key, payload): stop or start
    ALIVE = auto()         # (ALIVE, token key, sample kind text): a liveliness token came or went
    INTERRUPT = auto()     # (INTERRUPT, why): SIGINT or SIGTERM in this process
    TIMING = auto()        # (TIMING, key, payload): a live node's frame timing (a frame)
    DEVICES = auto()       # (DEVICES, key, payload): a live node's devices' state (JSON)
    TUNE = auto()          # (TUNE, query): a zenoh query asking a node to change parameters


@dataclass
class Channel:
    """The frames of one input, queued in zenoh until the member takes them out."""

    subscriber: object     # zenoh subscriber with a FifoChannel
    wake: object           # a session-local publisher on the same key: rings the channel
    on_frame: object       # fn(payload bytes, attachment bytes | None)


class EventLoop:
    """Takes a member's messages out of its inbox and channels and hands them to `handle`,
    runs its timers, and waits (`wait_until`) without spinning and without missing a message.

    `on_idle` (or None) is called once per wait that blocked IDLE_FLUSH seconds."""

    def __init__(self, handle, on_idle, name: str):
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.channels: list[Channel] = []
        self.waiting_for: Channel | None = None     # the channel whose frame the member waits for
        self._handle = handle
        self._on_idle = on_idle
        self._sleeping_in: Channel | None = None    # the channel it sleeps in now (ring it to wake it)
        self._sleeping_on_inbox = False
        self._rung = False
        self._alarm = Alarm(self._alarm_rings, name)
        self._timers: list = []                     # heap of (monotonic due time, order, fn)
        self._timers_set = 0

    def post(self, message) -> None:
        """A message from another thread (zenoh's callbacks): into the inbox, and wake the member."""
        self.inbox.put(message)
        self.ring()

    def add_channel(self, channel: Channel) -> None:
        self.channels.append(channel)

    def poll_channels(self) -> None:
        """Deliver every frame already queued in the channels."""
        for channel in self.channels:
            receive = channel.subscriber.try_recv
            while True:
                sample = receive()
                if sample is None:
                    break
                _deliver(channel, sample)

    def drain(self) -> None:
        """Handle everything already in the inbox and the channels, and the timers due, without waiting."""
        if self.channels:
            self.poll_channels()
        while not self.inbox.empty():
            self._take(self.inbox.get_nowait())
        self._run_timers()

    def wait_until(self, ready, deadline: float | None = None) -> bool:
        """Handle messages until ready() (True) or the monotonic deadline passes (False).

        While it waits for a frame of one channel (`waiting_for`, set by the member) it sleeps
        in that channel's recv(); service messages and the alarm ring it awake. Otherwise it
        sleeps on the inbox, until a message or the alarm's bell."""
        idle_called = self._on_idle is None
        idle_at = time.monotonic() + IDLE_FLUSH
        while True:
            self.drain()
            if ready():
                return True
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return False
            if not idle_called and now >= idle_at:
                self._on_idle()
                idle_called = True
            wake_at = now + LONGEST_SLEEP
            if deadline is not None:
                wake_at = min(wake_at, deadline)
            if self._timers:
                wake_at = min(wake_at, self._timers[0][0])
            if not idle_called:
                wake_at = min(wake_at, idle_at)
            channel = self.waiting_for
            if channel is None:
                self._sleep_on_inbox(wake_at)
                continue
            self._rung = False
            self._sleeping_in = channel
            if not self.inbox.empty():       # arrived before we were ringable
                self._sleeping_in = None
                continue
            self._alarm.set(wake_at)
            sample = channel.subscriber.recv()
            self._sleeping_in = None
            self._alarm.cancel()
            _deliver(channel, sample)
            if self.inbox.empty() and ready():      # the frame waited for: go on at once
                return True

    def _sleep_on_inbox(self, wake_at: float) -> None:
        """Take the next message, or the bell the alarm puts in at wake_at (the module's
        docstring says why get() has no timeout)."""
        self._sleeping_on_inbox = True
        self._alarm.set(wake_at)
        try:
            message = self.inbox.get()
        finally:
            self._sleeping_on_inbox = False
            self._alarm.cancel()
        self._take(message)

    def _take(self, message) -> None:
        if message is not BELL:        # a bell only woke us (or came late, after a message did)
            self._handle(message)

    def _alarm_rings(self) -> None:
        """The wait's deadline: wake the member from whichever sleep it is in."""
        if self._sleeping_on_inbox:
            self.inbox.put(BELL)
        else:
            self.ring()

    def ring(self) -> None:
        """Wake the member if it sleeps in a channel's recv() (at most one bell per sleep,
        so a bell never fills a channel)."""
        channel = self._sleeping_in
        if channel is not None and not self._rung:
            self._rung = True
            try:
                channel.wake.put(b"")
            except Exception:
                pass

    def later(self, delay: float, action) -> None:
        """Call action() from the loop `delay` seconds from now."""
        self._timers_set += 1
        heapq.heappush(self._timers, (time.monotonic() + delay, self._timers_set, action))

    def _run_timers(self) -> None:
        now = time.monotonic()
        while self._timers and self._timers[0][0] <= now:
            _, _, action = heapq.heappop(self._timers)
            action()

    def close(self) -> None:
        self._alarm.close()
        self.channels.clear()


def _deliver(channel: Channel, sample) -> None:
    attachment = sample.attachment
    if attachment is None and len(sample.payload) == 0:
        return             # a bell: it only woke us
    channel.on_frame(sample.payload.to_bytes(), attachment.to_bytes() if attachment is not None else None)
