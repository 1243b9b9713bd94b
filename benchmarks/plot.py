"""docs/benchmarks_scaling.png: build time against objects and against pixels, drawn with
PIL (the project has no plotting dependency). Input: run.py's results dict."""
from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

PANEL_W, PANEL_H, MARGIN = 460, 340, 56
COLOURS = {"default": (31, 119, 180), "fast": (255, 127, 14), "pixels": (44, 160, 44)}


def _panel(draw: ImageDraw.ImageDraw, left: int, title: str, xlabel: str,
           series: dict[str, list[tuple[float, float]]]) -> None:
    """One panel at x offset left: axes from 0, ticks, a polyline and dots per series."""
    xs = [x for pts in series.values() for x, _ in pts]
    ys = [y for pts in series.values() for _, y in pts]
    x_max, y_max = max(xs) * 1.08, max(ys) * 1.15
    x0, y0 = left + MARGIN, PANEL_H - MARGIN  # the origin, pixels
    w, h = PANEL_W - MARGIN - 16, PANEL_H - MARGIN - 30

    def at(x: float, y: float) -> tuple[float, float]:
        return x0 + w * x / x_max, y0 - h * y / y_max

    draw.line([(x0, y0 - h), (x0, y0), (x0 + w, y0)], fill="black")
    for i in range(6):
        yv, xv = y_max * i / 5, x_max * i / 5
        py, px = at(0, yv)[1], at(xv, 0)[0]
        draw.line([(x0 - 4, py), (x0, py)], fill="black")
        draw.text((x0 - 40, py - 6), f"{yv:.1f}", fill="black")
        draw.line([(px, y0), (px, y0 + 4)], fill="black")
        draw.text((px - 10, y0 + 8), f"{xv:.1f}" if x_max < 5 else f"{xv:.0f}", fill="black")
    draw.text((left + MARGIN, 8), title, fill="black")
    draw.text((x0 + w // 2 - 40, y0 + 26), xlabel, fill="black")
    draw.text((left + 4, 22), "seconds", fill="black")
    for k, (name, pts) in enumerate(series.items()):
        colour = COLOURS.get(name, (120, 120, 120))
        pix = [at(x, y) for x, y in sorted(pts)]
        if len(pix) > 1:
            draw.line(pix, fill=colour, width=2)
        for px, py in pix:
            draw.ellipse([px - 3, py - 3, px + 3, py + 3], fill=colour)
        draw.text((x0 + 10, y0 - h + 14 * k), name, fill=colour)


def write_scaling_plot(results: dict, path: Path) -> Path | None:
    """The objects curve (each mode) and the pixel curve side by side; None without data."""
    curve, pixels = results.get("curve") or {}, results.get("pixel_curve") or {}
    if not curve and not pixels:
        return None
    image = Image.new("RGB", (2 * PANEL_W, PANEL_H), "white")
    draw = ImageDraw.Draw(image)
    if curve:
        _panel(draw, 0, "build time (library call) vs objects built, 640x480", "objects",
               {mode: [(p["objects"], p["stages"]["total"]) for p in c["points"]]
                for mode, c in curve.items()})
    if pixels:
        _panel(draw, PANEL_W, "build time vs image size, 5 objects, default", "megapixels",
               {"pixels": [(p["megapixels"], p["stages"]["total"]) for p in pixels["points"]]})
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
    return path
