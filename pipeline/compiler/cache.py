"""The kernel cache: generated sources written under a name derived from their content (which
includes a hash of every block's source code) and imported, so numba's own on-disk cache lets an
unchanged graph start without compiling. The block functions a kernel calls are cached too, each
on its own, so that a new graph (or the next test) compiles only its kernel's own code.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from numba import types

from ..block.function_cache import in_cache, use_library_cache
from ..block.inlining import KERNEL_MODULE_PREFIX
from ..paths import cache_dir

@dataclass
class Kernel:
    function: object
    path: Path
    cached: bool          # loaded from numba's on-disk cache, no compilation
    seconds: float        # time to load or compile


def kernel_signature():
    return types.int64(types.Array(types.uint8, 1, "C"), types.int64, types.int64)   # (M, k0, n)


def load_kernel(source: str, block_classes=()) -> Kernel:
    """Import (and compile, unless numba's cache has it) the kernel for this source; the
    functions of `block_classes` (those it calls) come from, or go to, the block cache."""
    cache_block_functions(block_classes)
    fn = _kernel_function(source)
    start = time.perf_counter()
    if not fn.overloads:
        fn.compile(kernel_signature())
    seconds = time.perf_counter() - start
    cached = sum(fn.stats.cache_hits.values()) > 0 if hasattr(fn, "stats") else False
    return Kernel(fn, _kernel_path(source), cached, seconds)


def kernel_in_cache(source: str) -> bool:
    """Whether the kernel of this source is compiled already, here or in numba's on-disk cache."""
    fn = _kernel_function(source)
    return bool(fn.overloads) or in_cache(fn, kernel_signature())


def _kernel_path(source: str) -> Path:
    digest = hashlib.sha256(f"{sys.version}\n{source}".encode()).hexdigest()[:20]
    return cache_dir() / "kernels" / f"{KERNEL_MODULE_PREFIX}{digest}.py"


def _kernel_function(source: str):
    """The kernel's numba dispatcher: its source written once to the kernel cache, and imported."""
    path = _kernel_path(source)
    name = path.stem
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        # write once, atomically: rewriting would change the mtime numba's cache checks
        tmp = path.parent / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return module.kernel


# ------------------------------------------------------------------ block functions
def cache_block_functions(block_classes) -> None:
    """Give every @compiled function of these block classes numba's on-disk cache, in this
    cache directory: compiled once per signature, for any graph and any later process."""
    for cls in block_classes:
        for name in cls.functions():
            use_library_cache(cls.compiled_function(name).dispatcher)
