"""Small colour maps for height fields (nine control points each, linear in between).

The control points are matplotlib's maps sampled at 0, 1/8, ..., 1, so that the surface reads
the same as the figures; no plotting library is needed to colour a mesh.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

_MAPS = {
    "viridis": [
        (68, 1, 84),
        (71, 45, 123),
        (59, 82, 139),
        (44, 114, 142),
        (33, 145, 140),
        (40, 174, 128),
        (94, 201, 98),
        (173, 220, 48),
        (253, 231, 37),
    ],
    "magma": [
        (0, 0, 4),
        (28, 16, 68),
        (79, 18, 123),
        (129, 37, 129),
        (181, 54, 122),
        (229, 80, 100),
        (251, 135, 97),
        (254, 194, 135),
        (252, 253, 191),
    ],
    "terrain": [
        (51, 51, 153),
        (8, 136, 238),
        (1, 204, 102),
        (129, 230, 128),
        (254, 254, 152),
        (190, 172, 118),
        (129, 94, 86),
        (193, 176, 172),
        (255, 255, 255),
    ],
    "coolwarm": [
        (59, 76, 192),
        (98, 130, 234),
        (141, 176, 254),
        (185, 208, 249),
        (221, 220, 220),
        (245, 196, 172),
        (244, 152, 122),
        (221, 95, 75),
        (180, 4, 38),
    ],
}
COLORMAPS = tuple(_MAPS)


LEVELS = 1024
"""Entries of each map's lookup table: steps of 1/1023, well below one uint8 level per step."""


@functools.cache
def _lut(name: str) -> NDArray:
    """The map's control colours linearly interpolated at LEVELS points, uint8 (LEVELS, 3)."""
    table = np.asarray(_MAPS[name], dtype=float)
    x = np.linspace(0.0, 1.0, LEVELS) * (len(table) - 1)
    i = np.minimum(x.astype(int), len(table) - 2)
    f = (x - i)[:, None]
    return np.round(table[i] * (1 - f) + table[i + 1] * f).astype(np.uint8)


def lut(name: str = "viridis") -> NDArray:
    """The map as a lookup table, uint8 (LEVELS, 3): row k is the colour at k / (LEVELS − 1)."""
    if name not in _MAPS:
        raise ValueError(f"colour map {name!r}: must be one of {', '.join(COLORMAPS)}")
    return _lut(name)


def lut_index(t: NDArray) -> NDArray:
    """Lookup-table rows for values ``t`` in [0, 1] (clipped; NaN as 0)."""
    x = np.asarray(t, dtype=float) * (LEVELS - 1)
    x = np.nan_to_num(x, nan=0.0, posinf=LEVELS - 1, neginf=0.0)
    np.clip(x, 0.0, LEVELS - 1, out=x)
    x += 0.5
    return x.astype(np.intp)


def colormap(t: NDArray, name: str = "viridis") -> NDArray:
    """RGB uint8 colours (..., 3) for values ``t`` in [0, 1] (clipped; NaN as 0)."""
    return lut(name)[lut_index(t)]
