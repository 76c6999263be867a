"""Imports run one way: every module of the engine and of the block library imports only its
own layer and the layers below it (design: blocks → the block contract; runtime → compiler →
model → graph file; a reader of recordings needs numpy and mcap, not the compiler).

The layers, lowest first, are listed once below; the test reads every module's imports (top
level and inside functions) from its syntax tree.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# module prefixes per layer, lowest first; a module belongs to the layer of its longest prefix
LAYERS = [
    ["pipeline.errors", "pipeline.frames", "pipeline.changes", "pipeline.paths", "pipeline.signals",
     "pipeline.loopback", "pipeline.heap", "pipeline.cpus"],
    ["pipeline.recording.format", "pipeline.recording.chunks", "pipeline.recording.reader",
     "pipeline.recording.diff", "pipeline.recording.export", "pipeline.recording.repair",
     "pipeline.recording"],                       # reading recordings: numpy and mcap only
    ["pipeline.graph"],                           # graph files parsed (they know no block)
    ["pipeline.view"],                            # logging to rerun (the rerun_view block, the viewers)
    ["pipeline.block"],                           # the block contract
    ["blocks"],                                   # the block library
    ["pipeline.registry"],
    ["pipeline.validation", "pipeline.schema"],   # checked into a model
    ["pipeline.compiler"],                        # compiled
    ["pipeline.runtime"],                         # run in one process
    ["pipeline.recording.writer", "pipeline.testing"],
    ["pipeline.progress", "pipeline.view.listener", "pipeline.view.convert",   # what a run or a
     "pipeline.draw", "pipeline.report"],                                      # recording looks like
    ["pipeline.replay", "pipeline.calibration", "pipeline.scan"],
    ["pipeline.transport"],                       # sent over zenoh
    ["pipeline.runner"],                          # what `rehabflow run` does
    ["pipeline.cli"],
]


def layer_of(module: str) -> int | None:
    best, found = -1, None
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, found = len(prefix), index
    return found


def modules():
    for top in ("pipeline", "blocks"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            yield name, path


def imported(name: str, path: Path) -> list[tuple[str, int]]:
    """(module, line) for every import of a project module in the file, relative ones resolved."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            # `from pkg import sub` may name a submodule: count the deepest one that is a layer's
            out += [(f"{target}.{alias.name}" if layer_of(f"{target}.{alias.name}") is not None
                     and layer_of(f"{target}.{alias.name}") != layer_of(target) else target, node.lineno)
                    for alias in node.names]
    return [(m, line) for m, line in out if m.split(".")[0] in ("pipeline", "blocks")]


CASES = [(name, path) for name, path in modules()]


def test_every_module_has_a_layer():
    missing = [name for name, _ in CASES if layer_of(name) is None and name not in ("pipeline",)]
    assert not missing, f"modules in no layer (add them to LAYERS): {missing}"


@pytest.mark.parametrize("name, path", CASES, ids=[name for name, _ in CASES])
def test_no_module_imports_a_higher_layer(name, path):
    own = layer_of(name)
    if own is None:
        return            # the package's own __init__ (the library API) may reach every layer
    higher = [f"{path.relative_to(ROOT)}:{line} imports {target}" for target, line in imported(name, path)
              if layer_of(target) is not None and layer_of(target) > own]
    assert not higher, "\n".join(higher)
