"""A scene written as SVG text (no library: the shapes are rectangles, paths and text)."""
from __future__ import annotations

from xml.sax.saxutils import escape

from .scene import Line, Rect, Scene, Text

FONT = "DejaVu Sans, Helvetica, Arial, sans-serif"


def svg_text(scene: Scene) -> str:
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{scene.width:.0f}" height="{scene.height:.0f}" '
           f'viewBox="0 0 {scene.width:.0f} {scene.height:.0f}" font-family="{FONT}">',
           '<defs><marker id="arrow" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
           'orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" fill="context-stroke"/></marker></defs>',
           '<rect width="100%" height="100%" fill="#ffffff"/>']
    for shape in scene.shapes:
        out.append(_element(shape))
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _element(shape) -> str:
    if isinstance(shape, Rect):
        dash = ' stroke-dasharray="5,3"' if shape.dash else ""
        return (f'<rect x="{shape.x:.1f}" y="{shape.y:.1f}" width="{shape.w:.1f}" height="{shape.h:.1f}" '
                f'rx="{shape.radius:.1f}" fill="{shape.fill}" stroke="{shape.stroke}" '
                f'stroke-width="{shape.width:.1f}"{dash}/>')
    if isinstance(shape, Line):
        p = shape.points
        if shape.curve:
            d = f"M{p[0][0]:.1f},{p[0][1]:.1f} C{p[1][0]:.1f},{p[1][1]:.1f} {p[2][0]:.1f},{p[2][1]:.1f} {p[3][0]:.1f},{p[3][1]:.1f}"
        else:
            d = "M" + " L".join(f"{x:.1f},{y:.1f}" for x, y in p)
        dash = ' stroke-dasharray="6,4"' if shape.dash else ""
        arrow = ' marker-end="url(#arrow)"' if shape.arrow else ""
        return (f'<path d="{d}" fill="none" stroke="{shape.stroke}" stroke-width="{shape.width:.1f}"'
                f'{dash}{arrow}/>')
    if isinstance(shape, Text):
        weight = ' font-weight="bold"' if shape.bold else ""
        return (f'<text x="{shape.x:.1f}" y="{shape.y:.1f}" font-size="{shape.size:.0f}" fill="{shape.colour}" '
                f'text-anchor="{shape.anchor}"{weight}>{escape(shape.text)}</text>')
    raise TypeError(f"not a shape: {shape!r}")
