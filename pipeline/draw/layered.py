"""A layered layout, written here (the Sugiyama method, as graphviz's `dot` does it), so that
`rehabflow draw` installs with pip alone: graphviz's layout engine is a C program that pip
cannot install, and pip-only layout packages either wrap it or lay out general graphs without
ports, lanes or left-to-right signal flow, which a block diagram needs.

1. feedback: a depth-first search in declaration order finds the wires that close loops; they
   are laid out reversed (and drawn as feedback wires, back along the bottom);
2. layers: each box one layer right of the furthest box feeding it (longest path), so the
   signal flows left to right as in the paper's Simulink diagrams; a level's own input ports
   are the first layer, its output ports the last;
3. order: within each layer, boxes are sorted by lane (the node, a process, drawn as a band)
   and then by the mean position of their neighbours, sweeping right and left a few times,
   which untangles most crossings;
4. coordinates: layers side by side, each as wide as its widest box; in each lane the boxes of
   a layer stacked from the top; each lane as tall as its tallest stack.
"""
from __future__ import annotations

from dataclasses import dataclass, field

LAYER_GAP = 70.0      # horizontal space between layers, for the wires
BOX_GAP = 26.0        # vertical space between boxes
LANE_GAP = 34.0       # space between node bands (room for a band's label)
SWEEPS = 6


@dataclass
class Item:
    """Something to place: a box, or a level's own port."""

    id: str
    width: float
    height: float
    lane: int = 0
    pinned: str = ""          # "first" / "last": a level's input / output port
    x: float = 0.0
    y: float = 0.0


@dataclass
class Placement:
    """Where everything went, the size of the whole, and which edges are feedback."""

    items: dict
    width: float
    height: float
    feedback: set = field(default_factory=set)     # (src, dst) laid out reversed
    lanes: list = field(default_factory=list)      # (top, bottom) of each lane


def layout(items: list[Item], edges: list[tuple[str, str]], lanes: int = 1) -> Placement:
    """Place items (declaration order) joined by directed edges (src, dst)."""
    by_id = {item.id: item for item in items}
    edges = [(a, b) for a, b in edges if a in by_id and b in by_id and a != b]
    feedback = _feedback_edges([i.id for i in items], edges)
    forward = [(b, a) if (a, b) in feedback else (a, b) for a, b in edges]
    layer = _layers(items, forward)
    order = _order(items, forward, layer)
    width, height, bands = _coordinates(items, layer, order, lanes)
    return Placement(by_id, width, height, feedback, bands)


def _feedback_edges(ids: list[str], edges: list) -> set:
    successors = {i: [] for i in ids}
    for a, b in edges:
        successors[a].append(b)
    state, back = {}, set()
    for root in ids:
        if root in state:
            continue
        stack = [(root, iter(successors[root]))]
        state[root] = "open"
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = "done"
                stack.pop()
            elif state.get(child) == "open":
                back.add((node, child))
            elif child not in state:
                state[child] = "open"
                stack.append((child, iter(successors[child])))
    return back


def _layers(items: list[Item], edges: list) -> dict:
    preds = {i.id: [] for i in items}
    for a, b in edges:
        preds[b].append(a)
    layer: dict = {}

    def depth(node, seen=()):
        if node not in layer:
            layer[node] = 1 + max((depth(p, seen + (node,)) for p in preds[node] if p not in seen), default=-1)
        return layer[node]
    for item in items:
        depth(item.id)
    last = max([layer[i.id] for i in items if not i.pinned], default=0) + 1
    for item in items:
        if item.pinned == "first":
            layer[item.id] = 0
        elif item.pinned == "last":
            layer[item.id] = last
    if any(i.pinned == "first" for i in items):      # the inputs' column of their own
        for item in items:
            if not item.pinned:
                layer[item.id] = max(layer[item.id], 1)
    return layer


def _order(items: list[Item], edges: list, layer: dict) -> dict:
    """The position of each item within its layer."""
    lane = {i.id: i.lane for i in items}
    columns: dict = {}
    for item in items:
        columns.setdefault(layer[item.id], []).append(item.id)
    position = {node: k for column in columns.values() for k, node in enumerate(column)}
    neighbours = {i.id: ([], []) for i in items}      # (left, right)
    for a, b in edges:
        neighbours[b][0].append(a)
        neighbours[a][1].append(b)
    for sweep in range(SWEEPS):
        side = 0 if sweep % 2 == 0 else 1
        for index in sorted(columns, reverse=bool(side)):
            column = columns[index]

            def key(node):
                near = neighbours[node][side]
                mean = sum(position[n] for n in near) / len(near) if near else position[node]
                return (lane[node], mean, position[node])
            column.sort(key=key)
            for k, node in enumerate(column):
                position[node] = k
    return columns


def _coordinates(items: list[Item], layer: dict, columns: dict, lanes: int) -> tuple:
    by_id = {i.id: i for i in items}
    lane_height = [0.0] * lanes
    for column in columns.values():
        stack = [0.0] * lanes
        for node in column:
            item = by_id[node]
            stack[item.lane] += item.height + BOX_GAP
        lane_height = [max(h, s) for h, s in zip(lane_height, stack)]
    tops, y = [], 0.0
    for height in lane_height:
        tops.append(y)
        y += max(height, BOX_GAP) + LANE_GAP
    total_height = y - LANE_GAP
    x = 0.0
    for index in sorted(columns):
        column = columns[index]
        width = max(by_id[n].width for n in column)
        stack = list(tops)
        for node in column:
            item = by_id[node]
            item.x = x + (width - item.width) / 2
            item.y = stack[item.lane] + BOX_GAP / 2
            stack[item.lane] += item.height + BOX_GAP
        x += width + LAYER_GAP
    bands = [(top, top + max(h, BOX_GAP)) for top, h in zip(tops, lane_height)]
    return x - LAYER_GAP, total_height, bands
