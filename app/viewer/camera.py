"""Where to put the camera so that the region fills the part of the page the panel leaves free.

viser's control panel sits over the right of the canvas (about 400 px at the "large" control
width): a view centred on the canvas hides the right of the surface under it. :func:`fit_view`
puts the camera so that the mesh's vertices fit the visible part left of the panel, centred
across it, seen from the south at ``elevation`` above the horizon (90° looks straight down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    points: np.ndarray | None = None,
) -> View:
    """The camera that shows ``box`` = (x0, x1, y0, y1, z0, z1) in the canvas left of the panel.

    ``fov`` is the vertical field of view, ``aspect`` the canvas's width over height. The
    camera looks north, down at ``elevation``; it stands back just far enough that every one of
    ``points`` (N, 3; default the box's eight corners: tall pillars fill little of theirs) falls
    within the visible part, shrunk by ``margin``, and is moved east or west until they sit in
    the middle of it (in perspective the near edge of a wide surface is wider than the far one).
    """
    x0, x1, y0, y1, z0, z1 = box
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2])
    if points is None:
        points = np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    visible = 1.0
    if width_px >= MOBILE_PX:
        visible = max(0.35, (width_px - PANEL_PX) / width_px)
    tan_v = math.tan(fov / 2)
    tan_h = tan_v * aspect
    se, ce = math.sin(elevation), math.cos(elevation)

    def stand_back(c: np.ndarray) -> tuple[float, np.ndarray]:
        """The distance from the look-at point c, and where each point lands across (x over
        depth, from the middle of the visible part)."""
        a = P - c  # offsets along the camera's right, up and forward axes:
        right, up, forward = a[:, 0], a[:, 1] * se + a[:, 2] * ce, a[:, 1] * ce - a[:, 2] * se
        # at distance D a point lands at x/depth = (right + (1 - v) tan_h forward) / (D + forward)
        # from the visible part's middle (with the look-at shifted (1 - v) D tan_h to the
        # right), and at y/depth = up / (D + forward): each bound is linear in D
        lateral = right + (1.0 - visible) * tan_h * forward
        across = np.abs(lateral) * margin / (visible * tan_h)
        upward = np.abs(up) * margin / tan_v
        dist = float(np.max(np.maximum(across, upward) - forward))
        dist = max(dist, float(np.max(-forward)) + 1e-3, 1e-3)  # every point in front
        return dist, lateral / (dist + forward)

    for _ in range(3):  # centre the points across; the distance follows
        dist, x = stand_back(centre)
        centre = centre + np.array([0.5 * (x.max() + x.min()) * dist, 0.0, 0.0])
    dist, _ = stand_back(centre)
    shift = (1.0 - visible) * dist * tan_h
    cx, cy, cz = centre.tolist()
    look = (cx + shift, cy, cz)
    pos = (look[0], cy - dist * ce, cz + dist * se)
    return View(pos, look)
