"""How a run ends, said the same way everywhere: in the summary, the exit status and a
recording's end record.

A run ends `complete` (every sample run), `stopped` (a block or a session's stop sample ended
it), `interrupted` (Ctrl-C), `terminated` (SIGTERM: how a service manager stops a process),
`overrun` (the live overrun policy `stop`) or `failed` (an error). However it ends, a session
first puts its I/O blocks in their safe state, then ends its listeners with what it computed.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..signals import Terminated
from .pacing import Overrun

OUTCOMES = ("complete", "stopped", "interrupted", "terminated", "overrun", "failed")


@dataclass(frozen=True)
class Ending:
    """How a run ended (one of OUTCOMES) and, unless it completed, why."""

    outcome: str = "complete"
    message: str = ""


def ending_of(exc: BaseException) -> Ending:
    """The Ending of a run that an exception ended."""
    if isinstance(exc, KeyboardInterrupt):
        return Ending("interrupted", "Ctrl-C")
    if isinstance(exc, Terminated):
        return Ending("terminated", "SIGTERM")
    if isinstance(exc, Overrun):
        return Ending("overrun", str(exc))
    return Ending("failed", f"{type(exc).__name__}: {exc}")
