"""A scene drawn as a PNG with Pillow (a dependency of rerun-sdk, so installed with pip alone),
the same shapes as the SVG; curves are drawn as 24-segment polylines."""
from __future__ import annotations

import math

from .scene import Line, Rect, Scene, Text

SCALE = 1.5          # pixels per scene unit: a sharper picture than 1:1


def write_png(scene: Scene, path) -> None:
    from PIL import Image, ImageDraw, ImageFont     # here: only PNG output needs Pillow
    image = Image.new("RGB", (int(scene.width * SCALE), int(scene.height * SCALE)), "white")
    draw = ImageDraw.Draw(image)
    fonts = {}

    def font(size, bold):
        key = (size, bold)
        if key not in fonts:
            fonts[key] = ImageFont.load_default(size=size * SCALE)
        return fonts[key]
    for shape in scene.shapes:
        if isinstance(shape, Rect):
            _rect(draw, shape)
        elif isinstance(shape, Line):
            _line(draw, shape)
        elif isinstance(shape, Text):
            anchor = {"start": "ls", "middle": "ms", "end": "rs"}[shape.anchor]
            draw.text((shape.x * SCALE, shape.y * SCALE), shape.text, fill=shape.colour,
                      font=font(shape.size, shape.bold), anchor=anchor,
                      stroke_width=1 if shape.bold else 0, stroke_fill=shape.colour)
    image.save(path, "PNG")


def _rect(draw, r: Rect) -> None:
    box = [r.x * SCALE, r.y * SCALE, (r.x + r.w) * SCALE, (r.y + r.h) * SCALE]
    fill = None if r.fill == "none" else r.fill
    outline = None if r.stroke == "none" else r.stroke
    if r.dash and outline:
        draw.rounded_rectangle(box, radius=r.radius * SCALE, fill=fill)
        x0, y0, x1, y1 = box
        for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
            _dashed(draw, [a, b], outline, max(1, round(r.width * SCALE)))
        return
    draw.rounded_rectangle(box, radius=r.radius * SCALE, fill=fill, outline=outline,
                           width=max(1, round(r.width * SCALE)) if outline else 0)


def _line(draw, line: Line) -> None:
    points = _bezier(line.points) if line.curve else line.points
    points = [(x * SCALE, y * SCALE) for x, y in points]
    width = max(1, round(line.width * SCALE))
    if line.dash:
        _dashed(draw, points, line.stroke, width)
    else:
        draw.line(points, fill=line.stroke, width=width, joint="curve")
    if line.arrow and len(points) >= 2:
        (x0, y0), (x1, y1) = points[-2], points[-1]
        angle = math.atan2(y1 - y0, x1 - x0)
        size = 7 * SCALE
        left = (x1 - size * math.cos(angle - 0.4), y1 - size * math.sin(angle - 0.4))
        right = (x1 - size * math.cos(angle + 0.4), y1 - size * math.sin(angle + 0.4))
        draw.polygon([(x1, y1), left, right], fill=line.stroke)


def _bezier(p: list, steps: int = 24) -> list:
    out = []
    for i in range(steps + 1):
        t = i / steps
        a, b, c, d = (1 - t) ** 3, 3 * (1 - t) ** 2 * t, 3 * (1 - t) * t ** 2, t ** 3
        out.append((a * p[0][0] + b * p[1][0] + c * p[2][0] + d * p[3][0],
                    a * p[0][1] + b * p[1][1] + c * p[2][1] + d * p[3][1]))
    return out


def _dashed(draw, points: list, colour: str, width: int, on: float = 9.0, off: float = 6.0) -> None:
    """A dashed polyline: the dash pattern carried along the segments."""
    phase, drawing = 0.0, True
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        length = math.hypot(x1 - x0, y1 - y0)
        at = 0.0
        while at < length:
            step = min((on if drawing else off) - phase, length - at)
            if drawing:
                f0, f1 = at / length, (at + step) / length
                draw.line([(x0 + (x1 - x0) * f0, y0 + (y1 - y0) * f0), (x0 + (x1 - x0) * f1, y0 + (y1 - y0) * f1)],
                          fill=colour, width=width)
            at += step
            phase += step
            if phase >= (on if drawing else off) - 1e-9:
                phase, drawing = 0.0, not drawing
