"""Progress with an ETA for long runs, replays, exports, conversions and calibrations.

A bar (rich) on standard error, only when it is a terminal and the command is not quiet (-q):
a pipe, a log file or a test sees nothing. `progress_bar` gives a function to call with how
far the work has got; `SampleProgress` is a session listener that calls it with the samples run.
"""
from __future__ import annotations

from contextlib import contextmanager

from .runtime import Listener


@contextmanager
def progress_bar(description: str, quiet: bool = False, total: float | None = 1.0, unit: str = ""):
    """Yields advance(done): done out of `total` (None: a count with no end known)."""
    if quiet:
        yield _ignore
        return
    from rich.console import Console     # here: only a command on a terminal draws a bar
    console = Console(stderr=True)
    if not console.is_terminal:
        yield _ignore
        return
    # (the same: rich only on a terminal)
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TaskProgressColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)
    columns = [TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    if unit:
        columns.insert(3, MofNCompleteColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(description, total=total)
        yield lambda done: bar.update(task, completed=done)


def _ignore(done) -> None:
    pass


class SampleProgress(Listener):
    """Advances a progress bar with the base-rate samples a session has run."""

    def __init__(self, advance):
        self.advance = advance

    def frame(self, k0: int, n: int, frames: dict) -> None:
        self.advance(k0 + n)
