"""numba's on-disk cache for the block library's compiled functions: the block functions
(given it when a kernel is built: pipeline.compiler.cache.cache_block_functions) and the
helpers marked `compiled_helper(cache=True)` (given it when they are defined).

Everything is kept in `functions/<library hash>/` of rehabflow's cache folder. numba's own
locators check only the function's own file for changes, but a compiled function inlines
helpers from other files (and links them as they were before optimisation: inlining.py); a
hash of the whole library in the path means any edit of it starts a new folder. They also
write beside the source (`__pycache__` of blocks/), which a read-only install cannot.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

from ..paths import cache_dir

_PIPELINE = Path(__file__).resolve().parents[1]
_BLOCKS = _PIPELINE.parent / "blocks"           # the block library, beside the engine (installed or not)


@functools.lru_cache(maxsize=1)
def library_hash() -> str:
    """A hash of the whole block library's source, of the block contract and of the kernel
    helpers: part of every cache key, so editing a block or any helper it imports never reuses
    a stale kernel or function."""
    digest = hashlib.sha256()
    files = sorted(_BLOCKS.rglob("*.py"))
    files += sorted((_PIPELINE / "block").glob("*.py")) + [_PIPELINE / "compiler" / "kernel_support.py"]
    for path in files:
        digest.update(str(path.name).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


def functions_dir() -> Path:
    return cache_dir() / "functions" / library_hash()


def use_library_cache(dispatcher) -> None:
    """Give a numba dispatcher this cache (again, if the cache folder has changed since)."""
    cache = dispatcher._cache          # numba's Dispatcher.enable_caching sets the same attribute
    if not isinstance(cache, _LibraryCache) or cache.directory != functions_dir():
        dispatcher._cache = _LibraryCache(dispatcher.py_func)


class _LibraryLocator(_CacheLocator):
    """Where numba caches a compiled function of the library: the folder of its hash."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self.directory = functions_dir()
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


class _LibraryCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_LibraryLocator]


class _LibraryCache(FunctionCache):
    _impl_class = _LibraryCacheImpl

    @property
    def directory(self) -> Path:
        return self._impl.locator.directory


def in_cache(dispatcher, signature) -> bool:
    """Whether the dispatcher's on-disk cache holds it compiled for this signature (as given to
    its `compile`: argument types, as a kernel's typing passes them), without loading it."""
    cache = dispatcher._cache
    if not hasattr(cache, "_cache_file"):         # a dispatcher without caching
        return False
    key = cache._index_key(signature, dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()
