"""What a viewer knows of a session: its blocks (type, rate, parameters), its wires, the
signals it can show (rate, width, dtype) and the views its graph file declares.

The same facts come from a validated Model (a run being viewed) or from a recording's
resolved graph, channels and graph file (a recording being viewed), so that both get the same
layout.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from ..errors import Diagnostics
from ..graph import load_text
from ..graph.views import ViewSpec, parse_views, split_signal


@dataclass(frozen=True)
class SignalFacts:
    """One signal a viewer can show: "block.port", its rate (Hz), width and dtype."""

    name: str
    rate: float                         # Hz
    width: int
    dtype: str
    block: str = field(init=False)      # the name's parts
    port: str = field(init=False)

    def __post_init__(self):
        block, _, port = self.name.rpartition(".")
        object.__setattr__(self, "block", block)
        object.__setattr__(self, "port", port)


@dataclass
class GraphFacts:
    """The blocks, wires, signals and declared views of one session's graph."""

    name: str
    base_rate: float
    blocks: dict                       # name -> {"type", "rate", "params"} (resolved.yaml's form)
    wires: list                        # ("block.port", "block.port"): output -> input
    signals: dict                      # "block.port" -> SignalFacts
    views: list = field(default_factory=list)     # graph.views.ViewSpec, as declared

    def of_type(self, type_name: str) -> list[str]:
        """The blocks of one type, in declaration order."""
        return [name for name, info in self.blocks.items() if info.get("type") == type_name]

    def param(self, block: str, name: str, default=None):
        return self.blocks.get(block, {}).get("params", {}).get(name, default)

    def driver(self, block: str, port: str) -> str | None:
        """The output that drives an input "block.port", if any."""
        target = f"{block}.{port}"
        return next((src for src, dst in self.wires if dst == target), None)

    def signal(self, name: str) -> SignalFacts | None:
        return self.signals.get(name)


def facts_of_recording(name: str, base_rate: float, resolved_yaml: bytes | None, channels: list,
                       graph_text: str | None, graph_file: str = "graph.yaml") -> GraphFacts:
    """The facts of a recording: its resolved graph (attachment resolved.yaml), its channels'
    metadata (dicts with block, port, rate, width, dtype) and its graph file as written (for
    its views; declared views naming signals that were not recorded are kept: they show
    nothing)."""
    resolved = yaml.safe_load(resolved_yaml or b"{}") or {}
    signals = {}
    for meta in channels:
        signal = f"{meta['block']}.{meta['port']}"
        signals[signal] = SignalFacts(signal, float(meta.get("rate", base_rate)), int(meta.get("width", 1)),
                                      meta.get("dtype", "float64"))
    blocks = resolved.get("blocks") or {}
    views = declared_views(graph_text, graph_file, set(blocks)) if graph_text else []
    return GraphFacts(name, base_rate, blocks, wires_of(resolved), signals, views)


def declared_views(text: str, file: str, blocks: set) -> list[ViewSpec]:
    """The views a recorded graph file declares, its block names resolved (the file was
    validated when it was recorded, so a mistake here only drops what it concerns)."""
    try:
        doc = load_text(text, file, keep_going=True)
    except Exception:      # the recording's copy of the file is not ours to report on
        return []
    if not isinstance(doc.data, dict):
        return []
    views = parse_views(Diagnostics(), doc, doc.data)
    for view in views:
        resolved = []
        for signal in view.signals:
            block, port = split_signal(signal.text, blocks)
            if block is not None:
                resolved.append(type(signal)(signal.text, block, port, signal.loc))
        view.signals = resolved
    return views


def wires_of(resolved: dict) -> list[tuple[str, str]]:
    out = []
    for text in resolved.get("wires") or []:
        src, _, dst = text.partition(" -> ")
        out.append((src.strip(), dst.strip()))
    return out
