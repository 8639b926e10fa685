"""Colour bars as small images for the GUI: the colours, round values under them, a title.

Drawn with Pillow's ImageDraw (its built-in font), not matplotlib: the render loop draws them
on its own thread, and matplotlib's Agg drawing off the main thread made the process abort at
exit ("terminate called without an active exception"). Cached per range.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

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


def label(v: float) -> str:
    """A short tick label: 3 significant digits, exponents as 2.6e9 (ASCII minus: the built-in
    font has no U+2212)."""
    if v != 0 and not 1e-3 <= abs(v) < 1e5:
        mantissa, exponent = f"{v:.1e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    text = f"{v:.3g}"
    return "0" if text in ("-0", "0") else text


Ticks = tuple[tuple[float, str], ...]
"""(position in [0, 1] along the bar, label)."""


def linear_ticks(lo: float, hi: float, log: bool = False) -> Ticks:
    """Round values of [lo, hi] placed linearly (``log``: lo, hi are log10, ticks at powers)."""
    if log:
        ks = range(math.ceil(lo), math.floor(hi) + 1)
        return tuple(((k - lo) / (hi - lo), label(10.0**k)) for k in ks)
    return tuple(((v - lo) / (hi - lo), label(v)) for v in nice_ticks(lo, hi))


@dataclass(frozen=True)
class Bar:
    """A colour bar as the panel shows it and as presenter mode draws it larger: the arguments
    of :func:`colour_bar` and the caption that goes with it (the same range, the same units)."""

    label: str
    ticks: Ticks
    cmap: str = "viridis"
    marks: Ticks = ()
    below: str = ""
    above: str = ""
    caption: str = ""

    def image(self, scale: int = 1) -> np.ndarray:
        return colour_bar(
            self.label, self.ticks, self.cmap, self.marks, self.below, self.above, scale
        )


@functools.lru_cache(maxsize=32)
def colour_bar(
    label: str,
    ticks: Ticks,
    cmap: str = "viridis",
    marks: Ticks = (),
    below: str = "",
    above: str = "",
    scale: int = 1,
) -> np.ndarray:
    """An RGB image (H, W, 3): a horizontal colour bar, ``ticks`` under it, ``label`` over it.

    ``marks``: extra labelled ticks across the bar (a tolerance, say); ``below``/``above``: what
    its two ends mean; ``scale``: every length and the type that many times larger (2 for a
    projector).
    """
    from PIL import Image, ImageDraw, ImageFont

    k = scale
    width = WIDTH * k
    img = Image.new("RGB", (width, HEIGHT * k), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=11 * k)
    x0, y0, x1, y1 = (c * k for c in BAR)
    strip = colormap(np.linspace(0.0, 1.0, x1 - x0), cmap).astype(np.uint8)
    img.paste(Image.fromarray(np.repeat(strip[None, :, :], y1 - y0, axis=0)), (x0, y0))
    draw.rectangle((x0, y0, x1 - 1, y1), outline=(90, 90, 90), width=k)

    def at(pos: float) -> float:
        return x0 + min(max(pos, 0.0), 1.0) * (x1 - x0)

    last = -1e9
    for pos, name in ticks:
        x = at(pos)
        draw.line((x, y1, x, y1 + 4 * k), fill=(40, 40, 40), width=k)
        if x - last > 34 * k:  # labels that would overlap are left out (the tick stays)
            side = "la" if x < x0 + 18 * k else "ra" if x > x1 - 18 * k else "ma"  # inside
            draw.text((x, y1 + 5 * k), name, fill=(30, 30, 30), font=font, anchor=side)
            last = x
    for pos, text in marks:
        x = at(pos)
        draw.line((x, y0 - 3 * k, x, y1 + 3 * k), fill=(0, 0, 0), width=2 * k)
        side = "ld" if x < width / 3 else "rd" if x > 2 * width / 3 else "md"
        draw.text((x, y0 - 4 * k), text, fill=(0, 0, 0), font=font, anchor=side)
    ink = (30, 30, 30)
    if marks:
        left = all(at(p) < width / 2 for p, _ in marks)
        draw.text(
            (x1 if left else x0, 2 * k), label, fill=ink, font=font, anchor="ra" if left else "la"
        )
    else:
        draw.text((width / 2, 2 * k), label, fill=ink, font=font, anchor="ma")
    if below:
        draw.text((x0, 2 * k), below, fill=(110, 110, 110), font=font, anchor="la")
    if above:
        draw.text((x1, 2 * k), above, fill=(110, 110, 110), font=font, anchor="ra")
    out = np.asarray(img).copy()
    out.flags.writeable = False
    return out
