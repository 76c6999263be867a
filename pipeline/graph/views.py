"""`views:`: the panels a graph file asks a viewer to show (rerun, `rehabflow view`), each a
set of signals plotted together in one kind of plot.

    views:
      alpha:                               # the view's name: its panel's title
        plot: lines                        # lines (default), points, events, text or trials
        signals: [chain.normalize.out]     # block.port (a block alone: its only output)
        threshold: 0.3                     # optional: a horizontal line at this value
        window: 5                          # optional: seconds of history shown behind the cursor

`events` draws a marker where a signal becomes nonzero (an onset), `text` writes a signal's
value each time it changes, `trials` overlays the signals trial by trial (the graph needs a
trial_sequencer). Only the top graph's views apply: a subsystem's are for running it alone.
Here the mapping is read and its blocks checked; that each port is an output of its block is
checked with the block types (pipeline.validation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import Diagnostics, Loc, did_you_mean, one_of
from .assembly import Assembly
from .syntax import NAME, PLOT_KINDS, VIEW_KEYS
from .toplevel import check_keys
from .yamlsource import Document


@dataclass(frozen=True)
class ViewSignal:
    """One signal of a view as written: `block.port`, or a block alone (port None)."""

    text: str
    block: str
    port: str | None
    loc: Loc


@dataclass
class ViewSpec:
    """One entry of `views:`, checked."""

    name: str
    plot: str
    signals: list = field(default_factory=list)     # ViewSignal
    threshold: float | None = None
    window: float | None = None
    loc: Loc | None = None


def read_views(assembly: Assembly, doc: Document, data: dict) -> list[ViewSpec]:
    """The graph's `views:`, every mistake reported; a signal naming an unknown block is
    reported and left out."""
    views = parse_views(assembly.errors, doc, data)
    blocks = set(assembly.blocks) | assembly.failed
    for view in views:
        known = []
        for signal in view.signals:
            block, port = split_signal(signal.text, blocks)
            if block is None:
                names = sorted(blocks)
                written = signal.text.rpartition(".")[0] or signal.text
                assembly.errors.add(f"view '{view.name}' shows '{signal.text}', but there is no block "
                                    f"'{written}'", signal.loc, allowed=one_of(names),
                                    hint=did_you_mean(written, names))
                continue
            if block not in assembly.failed:
                known.append(ViewSignal(signal.text, block, port, signal.loc))
        view.signals = known
    return views


def split_signal(text: str, blocks) -> tuple:
    """(block, port) for "block.port" or "block" (port None), among these block names;
    (None, None) if neither names a block."""
    if text in blocks:
        return text, None
    block, dot, port = text.rpartition(".")
    if dot and block in blocks:
        return block, port
    return None, None


def parse_views(errors: Diagnostics, doc: Document, data: dict) -> list[ViewSpec]:
    """The `views:` mapping read without knowing the blocks (also what a viewer of a recording
    reads back from the recorded graph file)."""
    spec = data.get("views")
    if spec is None:
        return []
    if not isinstance(spec, dict):
        errors.add("'views' must be a mapping of view name: {plot: …, signals: […]}", doc.loc(("views",)),
                   allowed="views: {NAME: {plot: lines, signals: [block.port, …]}}")
        return []
    out = []
    for name, body in spec.items():
        view = _view(errors, doc, str(name), body)
        if view is not None:
            out.append(view)
    return out


def _view(errors: Diagnostics, doc: Document, name: str, body) -> ViewSpec | None:
    path = ("views", name)
    if not NAME.match(name):
        errors.add(f"view name '{name}' is not a valid name", doc.key_loc(path),
                   allowed="letters, digits and _, not starting with a digit")
        return None
    if not isinstance(body, dict):
        errors.add(f"view '{name}' must be a mapping like {{plot: lines, signals: [a.out]}}", doc.loc(path),
                   allowed="{plot: KIND, signals: [block.port, …], threshold: X, window: S}")
        return None
    check_keys(errors, doc, path, body, VIEW_KEYS, "view key")
    plot = body.get("plot", "lines")
    if plot not in PLOT_KINDS:
        errors.add(f"view '{name}': unknown plot kind {plot!r}", doc.loc(path + ("plot",)),
                   allowed=", ".join(PLOT_KINDS), hint=did_you_mean(str(plot), PLOT_KINDS))
        plot = "lines"
    view = ViewSpec(name, plot, _signals(errors, doc, name, body), loc=doc.key_loc(path))
    view.threshold = _number(errors, doc, name, body, "threshold", "a number", lambda x: True)
    view.window = _number(errors, doc, name, body, "window", "a number of seconds > 0", lambda x: x > 0)
    return view


def _signals(errors: Diagnostics, doc: Document, name: str, body: dict) -> list[ViewSignal]:
    path = ("views", name, "signals")
    signals = body.get("signals")
    if not isinstance(signals, list) or not signals:
        where = doc.loc(path) if "signals" in body else doc.key_loc(("views", name))
        errors.add(f"view '{name}' needs signals: a list of block.port", where,
                   allowed="signals: [block.port, …]")
        return []
    out = []
    for i, text in enumerate(signals):
        loc = doc.loc(path + (i,))
        if not isinstance(text, str) or not text or text.startswith(".") or text.endswith("."):
            errors.add(f"view '{name}': a signal must be written block.port, got {text!r}", loc,
                       allowed="block.port, or a block with one output")
            continue
        block, _, port = text.rpartition(".")
        out.append(ViewSignal(text, block or text, port if block else None, loc))
    return out


def _number(errors: Diagnostics, doc: Document, name: str, body: dict, key: str, allowed: str, ok):
    value = body.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
        errors.add(f"view '{name}': {key} must be {allowed}, got {value!r}", doc.loc(("views", name, key)),
                   allowed=allowed)
        return None
    return float(value)
