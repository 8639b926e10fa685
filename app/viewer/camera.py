"""Where to put the camera so that the region fills the part of the page the panel leaves free.

viser's control panel sits over the right of the canvas (about 400 px at the "large" control
width): a view centred on the canvas hides the right of the surface under it. :func:`fit_view`
puts the camera so that the region's box (with its heights) fits the visible part left of the
panel, seen from the south at ``elevation`` above the horizon (90° looks straight down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PANEL_PX = 410.0
"""Width of viser's control panel (control_width="large") and its margin, in CSS pixels."""
MOBILE_PX = 750.0
"""Below this canvas width viser lays the panel out at the bottom, not over the right."""


TOP = math.radians(89.5)
"""The top view's elevation: straight down but for a hair, so that north stays up on screen
(the scene's up is +z; exactly 90° would leave the screen's orientation undefined)."""


@dataclass(frozen=True)
class View:
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]


def fit_view(
    box: tuple[float, float, float, float, float, float],
    *,
    aspect: float = 1100 / 700,
    width_px: float = 1100.0,
    fov: float = math.radians(50.0),
    elevation: float = math.radians(55.0),
    margin: float = 1.2,
) -> View:
    """The camera that shows ``box`` = (x0, x1, y0, y1, z0, z1) in the canvas left of the panel.

    ``fov`` is the vertical field of view, ``aspect`` the canvas's width over height. The
    camera looks north, down at ``elevation``; its look-at point is shifted right so that the
    box's centre lands in the middle of the visible part.
    """
    x0, x1, y0, y1, z0, z1 = box
    cx, cy, cz = (x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2
    w, d, h = x1 - x0, y1 - y0, z1 - z0
    visible = 1.0
    if width_px >= MOBILE_PX:
        visible = max(0.35, (width_px - PANEL_PX) / width_px)
    tan_v = math.tan(fov / 2)
    tan_h = tan_v * aspect
    se, ce = math.sin(elevation), math.cos(elevation)
    # the box seen along the view: its width across, its depth and height foreshortened
    across = w / 2
    upward = (d * se + h * ce) / 2
    near_extra = (d * ce + h * se) / 2  # the near half of the box comes closer to the camera
    dist = margin * max(across / (visible * tan_h), upward / tan_v) + near_extra
    # shift the look-at right so the centre projects to the middle of the visible part
    shift = (1.0 - visible) * dist * tan_h
    look = (cx + shift, cy, cz)
    pos = (look[0], cy - dist * ce, cz + dist * se)
    return View(pos, look)
