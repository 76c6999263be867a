"""The block registry: every block type of the library, found by importing `blocks/`.

The engine never imports a specific block: it walks the `blocks` package, and each `Block`
subclass registers itself by its `type` when its module is imported.
"""
from __future__ import annotations

import importlib
import pkgutil

import blocks

from .block import Block, registry

_loaded = False


def load_library() -> dict[str, type[Block]]:
    global _loaded
    if not _loaded:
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
