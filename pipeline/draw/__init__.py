"""`rehabflow draw GRAPH -o graph.svg|png`: a picture of a graph, from the graph file alone.

One job per module: `diagram` (what the picture shows: levels of boxes and wires, rates,
nodes, zenoh hops, loops and errors), `layered` (the layered layout, written here so that
drawing installs with pip alone), `scene` (the laid-out picture as shapes), `svg` and `png`
(the two writers). `draw()` does all of it.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import Loc, UserError
from .diagram import Diagram, read_diagram
from .png import write_png
from .scene import build_scene
from .svg import svg_text

FORMATS = (".svg", ".png")


def draw(graph, out, expand=(), set_args=(), profile=None) -> Diagram:
    """Write the picture of `graph` to `out` (.svg or .png); the Diagram drawn (its errors:
    what is wrong with the graph, highlighted in the picture)."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UserError(f"-o {out}: the picture is written as SVG or PNG", loc=Loc("-o"),
                        allowed="a file name ending in .svg or .png")
    diagram = read_diagram(graph, expand=expand, set_args=set_args, profile=profile)
    scene = build_scene(diagram)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".svg":
        out.write_text(svg_text(scene), encoding="utf-8")
    else:
        write_png(scene, out)
    return diagram


__all__ = ["FORMATS", "draw"]
