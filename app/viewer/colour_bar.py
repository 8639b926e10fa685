"""Colour bars as small images for the GUI: the colours, and the values under them.

Rendered off-screen with matplotlib's object API (no pyplot state, the Agg canvas), once per
range: a few tens of milliseconds, only when the range changes.
"""

from __future__ import annotations

import functools

import numpy as np

from surfaces.colormap import lut


@functools.lru_cache(maxsize=16)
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

    ``log``: the values are log10 of the quantity (ticks show the quantity); ``marks``: extra
    labelled ticks (value, text), e.g. a tolerance; ``below``/``above``: what the ends mean.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    fig = Figure(figsize=(3.8, 0.78), dpi=100)
    ax = fig.add_axes((0.05, 0.52, 0.9, 0.3))
    colours = ListedColormap(lut(cmap) / 255.0)
    ax.imshow(np.linspace(0, 1, 256)[None, :], aspect="auto", cmap=colours, extent=(lo, hi, 0, 1))
    ax.set_yticks([])
    ax.xaxis.set_major_locator(MaxNLocator(6))
    if log:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{10**v:.3g}"))
    ax.tick_params(axis="x", labelsize=8, length=3, pad=1)
    for value, text in marks:
        ax.axvline(value, color="white", lw=1.5)
        ax.axvline(value, color="black", lw=0.8, ls="--")
        ax.text(value, 1.15, text, ha="center", va="bottom", fontsize=7)
    title = label
    if below or above:
        title = f"{below} ◂ {label} ▸ {above}".strip(" ◂▸")
    ax.set_title(title, fontsize=8, pad=10 if marks else 2)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    image.flags.writeable = False
    return image
