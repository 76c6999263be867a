"""What a member says and remembers: its log lines, and the events its reports show."""
from __future__ import annotations

import sys
import threading
import time


class Journal:
    """A member's notes on what happened: each kept with its time (for `status` and --report)
    and logged, unless it is only the session's ordinary course and the launcher reports it
    anyway (a managed member's quiet notes)."""

    def __init__(self, log, managed: bool):
        self.log = log                  # fn(text): one line for the user
        self.managed = managed
        self.started = time.monotonic()
        self.events: list = []          # (seconds since the member started, text)

    def note(self, text: str, loud: bool = True) -> None:
        """Remember `text`; say it, unless it is quiet (not loud) and this member is managed."""
        self.events.append((round(time.monotonic() - self.started, 4), text))
        if loud or not self.managed:
            self.log(text)


def stderr_log(prefix: str):
    """A log function writing `rehabflow PREFIX: TEXT` lines to stderr, one thread at a time."""
    lock = threading.Lock()

    def log(text: str) -> None:
        with lock:
            print(f"rehabflow {prefix}: {text}", file=sys.stderr, flush=True)
    return log
