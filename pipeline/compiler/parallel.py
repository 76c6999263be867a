"""The block functions a kernel calls, compiled ahead of it and in parallel when the cache lacks them.

Typing a kernel compiles each block function it calls when it first meets the call, one after
another in this process: on a fresh cache that is about half of the main job's start-up. But
every argument's numba type is known before the kernel is typed (the layout says each
variable's pool and shape), so the functions the cache lacks are compiled first, by this
process and by helper processes (`python -m pipeline.compiler.parallel CLAIMS PARENT`, the
tasks in CLAIMS/.tasks), each taking the next function nobody has claimed. Each saves what it
compiled in the block functions' cache (pipeline.block.function_cache), where the kernel's
typing then finds it.

Nothing a kernel computes depends on which process compiled a function: each is compiled alone
for the same signature (its cache key), as the kernel's own typing would have. If a helper fails
or a signature was foreseen wrongly, the kernel compiles what is missing itself, as before.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from numba.core import types

from ..block.compiled import code_size
from ..block.function_cache import in_cache, use_library_cache
from ..cpus import usable_cpus
from ..heap import collector_paused
from ..paths import cache_dir
from ..registry import load_library
from ..signals import die_with_parent
from .cache import kernel_in_cache, load_kernel
from .codegen import ahead_calls, loop_calls

#: numba's type of a scalar read from each pool, and of the pools' arrays' elements
POOL_TYPES = {"f": types.float64, "i": types.int64, "b": types.boolean}
#: fewer missing functions than this are left to the kernel's typing: a helper process costs
#: about a second to start (interpreter, numba, the block library)
MIN_MISSING = 4
#: the file of the claims folder that holds the tasks (claims are named after functions: no dot first)
TASKS = ".tasks"


def helpers_available(sharing: int = 1) -> int:
    """The helper processes a compile may use: one per CPU this process may run on, but its own;
    `sharing` processes that compile at the same time (a session's nodes) share the CPUs."""
    return max(usable_cpus() // max(sharing, 1) - 1, 0)


def call_signatures(plan) -> dict[tuple, set]:
    """{(block class, function name): {argument types}} of every block function call in the
    kernel of this node plan, as the kernel's typing will find them."""
    out: dict[tuple, set] = {}
    calls = [(info, fn, args) for _, info, fn, args in loop_calls(plan)]
    calls += [(info, "ahead", args) for info, args in ahead_calls(plan)]
    for info, fn, args in calls:
        argtypes = tuple(_argument_type(plan.layout, argument) for argument in args)
        out.setdefault((info.cls, fn), set()).add(argtypes)
    return out


def _argument_type(layout, argument):
    if isinstance(argument, tuple):                  # a port group: a tuple of buffers
        return types.BaseTuple.from_types([_argument_type(layout, item) for item in argument])
    entry = layout.entries.get(argument)
    if entry is None:                                # the engine's k (or k // ratio)
        return types.int64
    if not entry.shape:                              # a scalar read from its pool
        return POOL_TYPES[entry.pool]
    return types.Array(POOL_TYPES[entry.pool], len(entry.shape), "C")   # pool_entry's type


def load_kernels(plans, helpers: int | None = None) -> list:
    """Each plan's kernel (pipeline.compiler.cache.Kernel), from the cache or compiled, the block
    functions the cache lacks compiled ahead first (compile_ahead); the first kernel's seconds
    include that."""
    plans = list(plans)
    start = time.perf_counter()
    with collector_paused():
        compile_ahead(plans, helpers)
        ahead = time.perf_counter() - start
        kernels = [load_kernel(plan.source, plan.block_classes()) for plan in plans]
    if kernels:
        kernels[0].seconds += ahead
    return kernels


def compile_ahead(plans, helpers: int | None = None) -> int:
    """Compile the block functions these node plans' kernels call and the cache lacks, in this
    process and up to `helpers` others (default: helpers_available()); how many there were.
    A kernel already in the cache needs none of them."""
    missing = missing_functions([plan for plan in plans if not kernel_in_cache(plan.source)])
    helpers = min(helpers_available() if helpers is None else helpers, len(missing) - 1)
    if len(missing) < MIN_MISSING or helpers < 1:
        return len(missing)              # the kernel's typing compiles them, one after another
    with tempfile.TemporaryDirectory(prefix="rehabflow-claims-") as claims:
        (Path(claims) / TASKS).write_bytes(pickle.dumps(missing))
        processes = []
        try:
            for _ in range(helpers):
                processes.append(_start_helper(claims))
        except OSError:          # no helper could start (a process limit): this process does it all
            pass
        try:
            compile_claimed(missing, Path(claims), load_library())
            for process in processes:
                process.wait()
        finally:             # this process failed or was interrupted: its helpers stop too
            for process in processes:
                if process.poll() is None:
                    process.kill()
                    process.wait()
    return len(missing)


def missing_functions(plans) -> list[tuple]:
    """The helpers' tasks: (block type, function name, [argument types]) of each library
    function these plans' kernels call for signatures the cache lacks (once per function, even
    if several block types share it)."""
    library = load_library()
    missing: dict[str, tuple] = {}
    for plan in plans:
        for (cls, fn), signatures in call_signatures(plan).items():
            if library.get(cls.type) is not cls:
                continue        # not a type of the library (a test's own): the helpers lack it
            block_type = cls.type
            dispatcher = _dispatcher(library, block_type, fn)
            lacking = [s for s in signatures if not in_cache(dispatcher, s)]
            if lacking:
                name = _claim_name(dispatcher)
                known = missing.get(name, (block_type, fn, []))
                missing[name] = (known[0], known[1], sorted(set(known[2]) | set(lacking), key=str))
    # the largest first: the last function taken then ends about when the others' do
    # (the main job's ILC update alone is a sixth of its functions' compile)
    return sorted(missing.values(), key=lambda task: -code_size(_python(library, task)))


def compile_claimed(tasks, claims: Path, library) -> None:
    """Compile each task (block type, function, argument types) no other process has claimed."""
    for block_type, fn, signatures in tasks:
        dispatcher = _dispatcher(library, block_type, fn)
        try:
            os.close(os.open(claims / _claim_name(dispatcher), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            continue
        for signature in signatures:
            dispatcher.compile(signature)


def _dispatcher(library, block_type: str, fn: str):
    dispatcher = library[block_type].compiled_function(fn).dispatcher
    use_library_cache(dispatcher)
    return dispatcher


def _python(library, task) -> object:
    block_type, fn, _ = task
    return library[block_type].compiled_function(fn).python


def _claim_name(dispatcher) -> str:
    return f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}"


def _start_helper(claims: str) -> subprocess.Popen:
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(cache_dir()))
    return subprocess.Popen([sys.executable, "-m", __name__, claims, str(os.getpid())],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)


def _helper(claims: str, parent: int) -> None:
    """A helper process: the tasks are in the claims folder's TASKS file."""
    die_with_parent(parent)
    with collector_paused():
        compile_claimed(pickle.loads((Path(claims) / TASKS).read_bytes()), Path(claims), load_library())


if __name__ == "__main__":
    _helper(sys.argv[1], int(sys.argv[2]))
