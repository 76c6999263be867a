"""The CPUs this process may run on: what the compile helpers (pipeline.compiler.parallel) and
the test command's workers (tests/run.py) are counted from. A module of its own, importing
nothing heavy, so that the test command needs no numba to count them."""
from __future__ import annotations

import os


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity), or the machine's where that is unknown."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # not Linux
        return os.cpu_count() or 1
