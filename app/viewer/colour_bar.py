"""Colour bars as small images for the GUI: the colours, round values under them, a title.

Drawn with Pillow's ImageDraw (its built-in font), not matplotlib: the render loop draws them
on its own thread, and matplotlib's Agg drawing off the main thread made the process abort at
exit ("terminate called without an active exception"). Cached per range.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from surfaces.colormap import colormap

WIDTH, HEIGHT = 380, 62
BAR = (12, 22, WIDTH - 12, 38)
"""Left, top, right, bottom of the colour strip in the image."""


def nice_ticks(lo: float, hi: float, count: int = 6) -> list[float]:
    """Round values in [lo, hi] about ``count`` of them (1, 2, 2.5 or 5 times a power of ten)."""
    span = hi - lo
    if not span > 0:
        return [lo]
    raw = span / max(count - 1, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _label(v: float) -> str:
    text = f"{v:.3g}"
    return "0" if text in ("-0", "0") else text  # ASCII minus: the built-in font has no U+2212


@functools.lru_cache(maxsize=32)
def colour_bar(
    lo: float,
    hi: float,
    label: str,
    cmap: str = "viridis",
    log: bool = False,
    marks: tuple[tuple[float, str], ...] = (),
    below: str = "",
    above: str = "",
) -> np.ndarray:
    """An RGB image (H, W, 3): a horizontal colour bar from ``lo`` to ``hi``, ticks, ``label``.

    ``log``: the values are log10 of the quantity (ticks show the quantity at whole powers of
    ten); ``marks``: extra labelled ticks (value, text), e.g. a tolerance; ``below``/``above``:
    what the two ends mean.
    """
    from PIL import Image, ImageDraw, ImageFont

    img = Image.new("RGB", (WIDTH, HEIGHT), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=11)
    x0, y0, x1, y1 = BAR
    strip = colormap(np.linspace(0.0, 1.0, x1 - x0), cmap).astype(np.uint8)
    img.paste(Image.fromarray(np.repeat(strip[None, :, :], y1 - y0, axis=0)), (x0, y0))
    draw.rectangle((x0, y0, x1 - 1, y1), outline=(90, 90, 90))

    def at(v: float) -> float:
        return x0 + (v - lo) / (hi - lo) * (x1 - x0) if hi > lo else x0

    if log:
        ticks = [float(k) for k in range(math.ceil(lo), math.floor(hi) + 1)]
        names = [_label(10**k) for k in ticks]
    else:
        ticks = nice_ticks(lo, hi)
        names = [_label(v) for v in ticks]
    for v, name in zip(ticks, names, strict=True):
        x = at(v)
        draw.line((x, y1, x, y1 + 4), fill=(40, 40, 40))
        draw.text((x, y1 + 5), name, fill=(30, 30, 30), font=font, anchor="ma")
    for v, text in marks:
        x = at(v)
        draw.line((x, y0 - 3, x, y1 + 3), fill=(0, 0, 0), width=2)
        side = "ld" if x < WIDTH / 3 else "rd" if x > 2 * WIDTH / 3 else "md"
        draw.text((x, y0 - 4), text, fill=(0, 0, 0), font=font, anchor=side)
    ink = (30, 30, 30)
    if marks:
        left = all(at(v) < WIDTH / 2 for v, _ in marks)
        draw.text(
            (x1 if left else x0, 2), label, fill=ink, font=font, anchor="ra" if left else "la"
        )
    else:
        draw.text((WIDTH / 2, 2), label, fill=ink, font=font, anchor="ma")
    if below:
        draw.text((x0, 2), below, fill=(110, 110, 110), font=font, anchor="la")
    if above:
        draw.text((x1, 2), above, fill=(110, 110, 110), font=font, anchor="ra")
    out = np.asarray(img).copy()
    out.flags.writeable = False
    return out
