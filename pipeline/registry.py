"""The block registry: every block type of the library, found by importing `blocks/`.

The engine never imports a specific block: it walks the `blocks` package, and each `Block`
subclass registers itself by its `type` when its module is imported.
"""
from __future__ import annotations

import hashlib
import importlib
import pkgutil
from pathlib import Path

from .block import Block, registry

_loaded = False


def load_library() -> dict[str, type[Block]]:
    global _loaded
    if not _loaded:
        import blocks
        for module in pkgutil.walk_packages(blocks.__path__, prefix="blocks."):
            importlib.import_module(module.name)
        _loaded = True
    return registry()


def block_types() -> dict[str, type[Block]]:
    return load_library()


def by_domain() -> dict[str, list[type[Block]]]:
    out: dict[str, list] = {}
    for cls in sorted(load_library().values(), key=lambda c: (c.domain, c.type)):
        out.setdefault(cls.domain, []).append(cls)
    return out



_library_hash: str | None = None


def library_hash() -> str:
    """A hash of the whole block library's source (and of the kernel helpers): part of every
    cache key, so editing a block or any helper it imports never reuses a stale kernel."""
    global _library_hash
    if _library_hash is None:
        import blocks
        from . import block
        from .compiler import kernel_support
        digest = hashlib.sha256()
        files = sorted(p for root in blocks.__path__ for p in Path(root).rglob("*.py"))
        for path in files + [Path(block.__file__), Path(kernel_support.__file__)]:
            digest.update(str(path.name).encode())
            digest.update(path.read_bytes())
        _library_hash = digest.hexdigest()[:20]
    return _library_hash
