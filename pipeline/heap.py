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

Compiling pauses the collector too (`collector_paused`), for time rather than for latency: numba
allocates hundreds of thousands of objects that live until its compile ends, so they survive the
young collections and bring on full ones, each over the whole process. Compiling the main job's
kernel with every signal tapped, 6 full collections took 0.46 s of the compile's 0.61 s of
collecting; in a process that has loaded many graphs (a pytest worker) each takes far longer.
What a compile leaves behind is little: its peak memory grew 4 MB (296 MB against 292 MB)
with the collector paused throughout.
"""
from __future__ import annotations

import gc
import threading
from contextlib import contextmanager

_frozen_runs = 0                 # the runs of this process inside frozen_heap now
_frozen_lock = threading.Lock()
_pauses = 0                      # the compiles of this process inside collector_paused now
_collector_was_enabled = False   # as the first of them found it
_pause_lock = threading.Lock()


@contextmanager
def collector_paused():
    """No cyclic garbage collection inside (numba compiling; see above), then as it was before:
    still paused if it was (by the caller, or by another thread compiling meanwhile)."""
    global _pauses, _collector_was_enabled
    with _pause_lock:
        if _pauses == 0:
            _collector_was_enabled = gc.isenabled()
            gc.disable()
        _pauses += 1
    try:
        yield
    finally:
        with _pause_lock:
            _pauses -= 1
            if _pauses == 0 and _collector_was_enabled:
                gc.enable()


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
