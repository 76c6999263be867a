"""A diagram laid out and turned into shapes (rectangles, lines, text) that the SVG and PNG
writers draw the same way.

The look follows the paper's block diagrams: signals flow left to right, each block a box with
its name and type, its inputs on the left edge and outputs on the right; a feedback wire goes
back along the bottom. Colours say the rate of each block (legend below), bands the node
(process) it runs in, a dashed blue wire a zenoh hop between nodes, red an algebraic loop or a
block with an error (listed under the picture). A collapsed subsystem has a double border; an
expanded one (`--expand NAME`) is a box holding its own blocks, its ports at its edges.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .diagram import Box, Diagram, Level
from .layered import Item, layout

RATE_COLOURS = ("#cfe3ff", "#d4f2d4", "#fff0b8", "#ffd8c6", "#e6d6ff", "#cdf1f1", "#f6d2e6")
NO_RATE = "#ececec"
BAND_COLOURS = ("#f4f5fa", "#f5f9ef", "#fbf5ee", "#f0f7f8")
HOP, LOOP, ERROR, INK, FAINT = "#1f6fd1", "#d62728", "#d62728", "#222222", "#777777"
HEADER, ROW, PAD = 34.0, 15.0, 16.0
CHAR = 7.0                       # width of a character of the 12 px font, about


@dataclass
class Rect:
    x: float
    y: float
    w: float
    h: float
    fill: str = "none"
    stroke: str = INK
    width: float = 1.0
    dash: bool = False
    radius: float = 3.0


@dataclass
class Line:
    points: list                 # [(x, y), …]; `curve`: a cubic Bézier through 4 points
    stroke: str = INK
    width: float = 1.2
    dash: bool = False
    arrow: bool = True
    curve: bool = False


@dataclass
class Text:
    x: float
    y: float
    text: str
    size: float = 12.0
    colour: str = INK
    anchor: str = "start"        # start, middle, end
    bold: bool = False


@dataclass
class Scene:
    width: float
    height: float
    shapes: list = field(default_factory=list)


def build_scene(diagram: Diagram) -> Scene:
    colours = {rate: RATE_COLOURS[i % len(RATE_COLOURS)] for i, rate in enumerate(diagram.rates)}
    lanes = diagram.nodes if len(diagram.nodes) > 1 else []
    drawn = _draw_level(diagram.top, colours, lanes)
    margin, title = 20.0, 34.0
    scene = Scene(0, 0)
    scene.shapes.append(Text(margin, 24, f"{diagram.name}  ({diagram.base_rate:g} Hz base rate)", 16, bold=True))
    scene.shapes.extend(_moved(drawn.shapes, margin + (90 if lanes else 0), title + margin))
    y = title + margin + drawn.height + 30
    legend, y = _legend(diagram, colours, margin, y)
    scene.shapes.extend(legend)
    scene.width = max(margin * 2 + drawn.width + (120 if lanes else 0), 640)
    scene.height = y + margin
    return scene


@dataclass
class _Drawn:
    width: float
    height: float
    shapes: list
    inputs: dict = field(default_factory=dict)     # the level's own input port -> (x, y)
    outputs: dict = field(default_factory=dict)


def _draw_level(level: Level, colours: dict, lanes: list) -> _Drawn:
    inner = {name: _draw_level(box.level, colours, []) for name, box in level.boxes.items() if box.level}
    items = []
    for port in level.inputs:
        items.append(Item("in:" + port, CHAR * len(port) + 20, 22, pinned="first"))
    for name, box in level.boxes.items():
        width, height = _box_size(box, inner.get(name))
        lane = lanes.index(box.node) if box.node in lanes else 0
        items.append(Item(name, width, height, lane=lane))
    for port in level.outputs:
        items.append(Item("out:" + port, CHAR * len(port) + 20, 22, pinned="last"))
    edges = [(_end(w.src, "in:", w.src_port), _end(w.dst, "out:", w.dst_port)) for w in level.wires]
    placed = layout(items, edges, max(1, len(lanes)))
    shapes = []
    for k, (top, bottom) in enumerate(placed.lanes if lanes else []):
        shapes.append(Rect(-80, top - 4, placed.width + 100, bottom - top + 8, fill=BAND_COLOURS[k % len(BAND_COLOURS)],
                           stroke="#d0d0dc", dash=True, radius=6))
        shapes.append(Text(-72, top + 14, f"node {lanes[k]}", 12, FAINT, bold=True))
    ports = {}
    for port in level.inputs:
        item = placed.items["in:" + port]
        shapes += [Rect(item.x, item.y, item.width, item.height, fill="#ffffff", radius=11),
                   Text(item.x + item.width / 2, item.y + 15, port, 11, anchor="middle")]
        ports[("in:" + port, "")] = (item.x + item.width, item.y + item.height / 2)
    for port in level.outputs:
        item = placed.items["out:" + port]
        shapes += [Rect(item.x, item.y, item.width, item.height, fill="#ffffff", radius=11),
                   Text(item.x + item.width / 2, item.y + 15, port, 11, anchor="middle")]
        ports[("out:" + port, "")] = (item.x, item.y + item.height / 2)
    for name, box in level.boxes.items():
        item = placed.items[name]
        box_shapes, box_ports = _draw_box(box, item, colours, inner.get(name))
        shapes += box_shapes
        ports.update(box_ports)
    bottom = placed.height
    for k, wire in enumerate(level.wires):
        a, b = _end(wire.src, "in:", wire.src_port), _end(wire.dst, "out:", wire.dst_port)
        start = ports.get((a, "" if a.startswith("in:") else "out:" + wire.src_port))
        end = ports.get((b, "" if b.startswith("out:") else "in:" + wire.dst_port))
        if start is None or end is None:
            continue
        back = (a, b) in placed.feedback or end[0] <= start[0]
        shapes += _wire_shapes(wire, start, end, back, bottom + 14 + 7 * (k % 4))
    extra = 44 if any((_end(w.src, "in:", w.src_port), _end(w.dst, "out:", w.dst_port)) in placed.feedback
                      for w in level.wires) else 0
    return _Drawn(placed.width, placed.height + extra, shapes,
                  {port: ports[("in:" + port, "")] for port in level.inputs},
                  {port: ports[("out:" + port, "")] for port in level.outputs})


def _end(box: str | None, own: str, port: str) -> str:
    return box if box is not None else own + port


def _box_size(box: Box, inner: _Drawn | None) -> tuple[float, float]:
    if inner is not None:
        return inner.width + 2 * PAD + 90, inner.height + HEADER + 2 * PAD
    labels = max([len(box.label), len(_short(box.kind))], default=4)
    ports = max([len(p) for p in box.inputs], default=0) + max([len(p) for p in box.outputs], default=0)
    width = max(96.0, CHAR * labels + 24, CHAR * 0.85 * ports + 40)
    return width, HEADER + ROW * max(len(box.inputs), len(box.outputs), 1) + 6


def _draw_box(box: Box, item: Item, colours: dict, inner: _Drawn | None) -> tuple[list, dict]:
    fill = colours.get(box.rate, NO_RATE)
    stroke, width, dash = (ERROR, 2.4, True) if box.error else ((LOOP, 2.4, False) if box.loop else (INK, 1.0, False))
    x, y, w, h = item.x, item.y, item.width, item.height
    ox, oy = x + PAD + 45, y + HEADER + PAD          # where an expanded box's level starts
    shapes, ports = [], {}
    if inner is not None:                 # an expanded subsystem: a box around its level
        shapes.append(Rect(x, y, w, h, fill="#fbfbfb", stroke=stroke, width=max(width, 1.6), dash=dash, radius=8))
        shapes.append(Rect(x, y, w, HEADER - 6, fill=fill, stroke="none", radius=8))
        shapes.append(Text(x + 10, y + 19, f"▾ {box.label}  ({box.kind})", 12, bold=True))
        shapes.extend(_moved(inner.shapes, ox, oy))
    else:
        if box.level is None and box.kind.endswith((".yaml", ".yml")):     # a collapsed subsystem
            shapes.append(Rect(x - 3, y - 3, w + 6, h + 6, fill="none", stroke=stroke, width=width, dash=dash, radius=5))
        shapes.append(Rect(x, y, w, h, fill=fill, stroke=stroke, width=width, dash=dash))
        title = ("! " if box.error else "") + box.label
        shapes.append(Text(x + w / 2, y + 15, title, 12, ERROR if box.error else INK, "middle", bold=True))
        shapes.append(Text(x + w / 2, y + 28, _short(box.kind), 10, FAINT, "middle"))
    for i, port in enumerate(box.inputs):
        py = y + HEADER + ROW * i + 8
        ports[(box.name, "in:" + port)] = (x, py)
        shapes.append(Rect(x - 3, py - 3, 6, 6, fill=INK, stroke="none", radius=1))
        if inner is None:
            shapes.append(Text(x + 5, py + 4, port, 10, INK))
    for i, port in enumerate(box.outputs):
        py = y + HEADER + ROW * i + 8
        ports[(box.name, "out:" + port)] = (x + w, py)
        shapes.append(Rect(x + w - 3, py - 3, 6, 6, fill=INK, stroke="none", radius=1))
        if inner is None:
            shapes.append(Text(x + w - 5, py + 4, port, 10, INK, "end"))
    if inner is not None:                 # the edge ports join the level's own ports inside
        for port in box.inputs:
            sx, sy = ports[(box.name, "in:" + port)]
            px, py = inner.inputs[port]
            pill = px - (CHAR * len(port) + 20)
            shapes.append(Line([(sx, sy), (sx + 12, sy), (ox + pill - 12, oy + py), (ox + pill, oy + py)],
                               FAINT, 1.0, arrow=False, curve=True))
        for port in box.outputs:
            sx, sy = ports[(box.name, "out:" + port)]
            px, py = inner.outputs[port]
            pill = px + CHAR * len(port) + 20
            shapes.append(Line([(ox + pill, oy + py), (ox + pill + 12, oy + py), (sx - 12, sy), (sx, sy)],
                               FAINT, 1.0, arrow=False, curve=True))
    return shapes, ports


def _wire_shapes(wire, start, end, back: bool, below: float) -> list:
    colour, width = (LOOP, 2.4) if wire.loop else ((HOP, 1.6) if wire.hop else (INK, 1.2))
    if back:
        x1, y1 = start
        x2, y2 = end
        points = [start, (x1 + 14, y1), (x1 + 14, below), (x2 - 14, below), (x2 - 14, y2), end]
        shapes = [Line(points, colour, width, dash=wire.hop)]
    else:
        dx = max(28.0, (end[0] - start[0]) / 2)
        points = [start, (start[0] + dx, start[1]), (end[0] - dx, end[1]), end]
        shapes = [Line(points, colour, width, dash=wire.hop, curve=True)]
    if wire.hop:
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2 - 4
        shapes.append(Text(mx, my, "zenoh", 10, HOP, "middle", bold=True))
    return shapes


def _legend(diagram: Diagram, colours: dict, x: float, y: float) -> tuple[list, float]:
    shapes, cx = [], x
    for rate, colour in list(colours.items()) + [(None, NO_RATE)]:
        label = f"{rate:g} Hz" if rate is not None else "rate-free / several rates"
        shapes += [Rect(cx, y - 11, 22, 14, fill=colour, stroke=INK), Text(cx + 28, y, label, 11)]
        cx += 40 + CHAR * len(label)
    cx += 10
    for label, colour, dash in (("zenoh hop", HOP, True), ("algebraic loop", LOOP, False)):
        shapes += [Line([(cx, y - 4), (cx + 30, y - 4)], colour, 2.0, dash=dash, arrow=False), Text(cx + 36, y, label, 11)]
        cx += 50 + CHAR * len(label)
    shapes += [Rect(cx, y - 11, 22, 14, fill=NO_RATE, stroke=ERROR, width=2.4, dash=True), Text(cx + 28, y, "error", 11)]
    y += 24
    if diagram.errors:
        shapes.append(Text(x, y, f"{len(diagram.errors)} error(s):", 12, ERROR, bold=True))
        for d in diagram.errors[:10]:
            y += 17
            where = f"{d.loc}: " if d.loc is not None else ""
            shapes.append(Text(x + 10, y, f"{where}{d.message}", 11, ERROR))
        y += 8
    return shapes, y


def _short(kind: str) -> str:
    return kind.rsplit("/", 1)[-1]


def _moved(shapes: list, dx: float, dy: float) -> list:
    out = []
    for s in shapes:
        if isinstance(s, Line):
            out.append(Line([(px + dx, py + dy) for px, py in s.points], s.stroke, s.width, s.dash, s.arrow, s.curve))
        elif isinstance(s, Rect):
            out.append(Rect(s.x + dx, s.y + dy, s.w, s.h, s.fill, s.stroke, s.width, s.dash, s.radius))
        else:
            out.append(Text(s.x + dx, s.y + dy, s.text, s.size, s.colour, s.anchor, s.bold))
    return out
