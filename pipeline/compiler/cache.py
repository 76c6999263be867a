"""The kernel cache: generated sources written under a name derived from their content (which
includes a hash of every block's source code) and imported, so numba's own on-disk cache lets an
unchanged graph start without compiling. The block functions a kernel calls are cached too, each
on its own, so that a new graph (or the next test) compiles only its kernel's own code.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from numba import types
from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

import blocks

from .. import block
from ..block.inlining import KERNEL_MODULE_PREFIX
from ..paths import cache_dir
from . import kernel_support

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
    digest = hashlib.sha256(f"{sys.version}\n{source}".encode()).hexdigest()[:20]
    directory = cache_dir() / "kernels"
    directory.mkdir(parents=True, exist_ok=True)
    name = f"{KERNEL_MODULE_PREFIX}{digest}"
    path = directory / f"{name}.py"
    if not path.exists():
        # write once, atomically: rewriting would change the mtime numba's cache checks
        tmp = directory / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    fn = module.kernel
    start = time.perf_counter()
    if not fn.overloads:
        fn.compile(kernel_signature())
    seconds = time.perf_counter() - start
    cached = sum(fn.stats.cache_hits.values()) > 0 if hasattr(fn, "stats") else False
    return Kernel(fn, path, cached, seconds)


@functools.lru_cache(maxsize=1)
def library_hash() -> str:
    """A hash of the whole block library's source, of the block contract and of the kernel
    helpers: part of every cache key, so editing a block or any helper it imports never reuses
    a stale kernel."""
    digest = hashlib.sha256()
    files = sorted(p for root in blocks.__path__ for p in Path(root).rglob("*.py"))
    files += sorted(Path(block.__file__).parent.glob("*.py")) + [Path(kernel_support.__file__)]
    for path in files:
        digest.update(str(path.name).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


# ------------------------------------------------------------------ block functions
def cache_block_functions(block_classes) -> None:
    """Give every @compiled function of these block classes numba's on-disk cache, in this
    cache directory: compiled once per signature, for any graph and any later process."""
    for cls in block_classes:
        for name in cls.functions():
            dispatcher = cls.compiled_function(name).dispatcher
            cache = dispatcher._cache          # numba's Dispatcher.enable_caching sets the same
            if not isinstance(cache, _BlockFunctionCache) or cache.directory != _functions_dir():
                dispatcher._cache = _BlockFunctionCache(dispatcher.py_func)


def _functions_dir() -> Path:
    return cache_dir() / "functions" / library_hash()


class _LibraryLocator(_CacheLocator):
    """Where numba caches a block function: a folder named by the block library's hash. numba's
    own locators check only the function's own file for changes, but a block function inlines
    helpers from other files: any edit of the library starts a new folder."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self.directory = _functions_dir()
        self._path = str(self.directory / self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return library_hash()

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        locator = cls(py_func, py_file)
        locator.ensure_cache_path()
        return locator


class _BlockFunctionImpl(CompileResultCacheImpl):
    _locator_classes = [_LibraryLocator]


class _BlockFunctionCache(FunctionCache):
    _impl_class = _BlockFunctionImpl

    @property
    def directory(self) -> Path:
        return self._impl.locator.directory
