"""No garbage-collection pause in a live run.

Python's full garbage collection goes over every object of the process and holds the interpreter
meanwhile, so every thread of it stops. With the main job's kernels loaded a process holds
170,000-250,000 objects (numba's dispatchers, types and caches; the graph) and a full collection
takes 135-175 ms on this machine; a process that loaded many graphs (a test run's) holds
millions, and its collections take up to a second. A paced loop that met one started its frame
that late, whatever its priority, and an emulated device stopped answering for as long.

So a live run freezes (gc.freeze) every object that exists when it starts, after collecting them
once: its collections go over what the run itself allocates, which is young and few, and the
frozen objects return to the collector when it ends.
"""
from __future__ import annotations

import gc
import threading
from contextlib import contextmanager

_frozen_runs = 0                 # the runs of this process inside frozen_heap now
_frozen_lock = threading.Lock()


@contextmanager
def frozen_heap(collect: bool = True):
    """The objects of the process frozen out of the collector's passes until the last run of the
    process inside this leaves (nodes in threads, an emulator beside a run). collect: collect
    first, unless another run is inside already (that would pause it). The collection takes as
    long as the pause it prevents: enter this before the run's start instant."""
    global _frozen_runs
    with _frozen_lock:
        if collect and _frozen_runs == 0:
            gc.collect()
        gc.freeze()                      # each run freezes what exists when it starts
        _frozen_runs += 1
    try:
        yield
    finally:
        with _frozen_lock:
            _frozen_runs -= 1
            if _frozen_runs == 0:
                gc.unfreeze()
