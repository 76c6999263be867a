"""How a run ends, said the same way everywhere: in the summary, the exit status and a
recording's end record.

A run ends `complete` (every sample run), `stopped` (a block or a session's stop sample ended
it), `interrupted` (Ctrl-C), `terminated` (SIGTERM: how a service manager stops a process),
`overrun` (the live overrun policy `stop`) or `failed` (an error). However it ends, a session
first puts its I/O blocks in their safe state, then ends its listeners with what it computed.
"""
from __future__ import annotations

import signal
import threading
from dataclasses import dataclass

from .pacing import Overrun

OUTCOMES = ("complete", "stopped", "interrupted", "terminated", "overrun", "failed")


@dataclass(frozen=True)
class Ending:
    """How a run ended (one of OUTCOMES) and, unless it completed, why."""

    outcome: str = "complete"
    message: str = ""


class Terminated(BaseException):
    """SIGTERM arrived (raised in the main thread like KeyboardInterrupt is for SIGINT)."""


def ending_of(exc: BaseException) -> Ending:
    """The Ending of a run that an exception ended."""
    if isinstance(exc, KeyboardInterrupt):
        return Ending("interrupted", "Ctrl-C")
    if isinstance(exc, Terminated):
        return Ending("terminated", "SIGTERM")
    if isinstance(exc, Overrun):
        return Ending("overrun", str(exc))
    return Ending("failed", f"{type(exc).__name__}: {exc}")


def terminate_on_sigterm():
    """From now on SIGTERM raises Terminated in the main thread (returns the handler it replaced,
    or None outside the main thread, where Python cannot set one)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise Terminated()
    return signal.signal(signal.SIGTERM, handler)
