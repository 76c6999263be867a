"""The alarm clock of a member's event loop: rings it awake at a given time.

While a member waits for a frame it sleeps in a zenoh channel's recv(), which has no timeout,
and otherwise in its inbox's get(), given none (event_loop.py says why); the alarm wakes it
from either when the wait's deadline (or the next timer) comes. One thread serves every wait of
the member: starting a thread per wait would cost more than the wait.
"""
from __future__ import annotations

import threading
import time


class Alarm:
    """Rings (calls `ring`) at the time last set, unless cancelled before; one daemon thread,
    started at the first `set`, ended by `close`."""

    def __init__(self, ring, name: str):
        self._ring = ring
        self._name = name
        self._condition = threading.Condition()
        self._ring_at: float | None = None        # monotonic
        self._sleeps_until = float("inf")         # what the thread sleeps towards now
        self._thread: threading.Thread | None = None
        self._closed = False

    def set(self, when: float) -> None:
        """Ring at `when` (monotonic), unless cancelled before."""
        with self._condition:
            self._ring_at = when
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, daemon=True,
                                                name=f"rehabflow-alarm-{self._name}")
                self._thread.start()
            elif when < self._sleeps_until:
                self._condition.notify()

    def cancel(self) -> None:
        """Not needed any more: no notify, the thread just sleeps on and then finds nothing."""
        self._ring_at = None

    def close(self) -> None:
        with self._condition:
            self._closed = True
            self._condition.notify()

    def _run(self) -> None:
        condition = self._condition
        while True:
            with condition:
                if self._closed:
                    return
                when = self._ring_at
                now = time.monotonic()
                if when is None or when > now:
                    self._sleeps_until = when if when is not None else float("inf")
                    condition.wait(None if when is None else when - now)
                    self._sleeps_until = float("inf")
                    continue
                self._ring_at = None
            self._ring()
