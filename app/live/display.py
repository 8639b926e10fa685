"""What the viewer draws V* on: the region, the height field on its grid, and the display scale.

The mesh is z = z_scale (V − v_ref): the surface's spread over the region (2nd to 98th
percentile) is shown as 30 % of the region's size, times the user's vertical exaggeration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from app.scenario.model import Scenario
from surfaces import Grid, HeightField, Surface

RESOLUTIONS = (64, 128, 192, 256)
"""Vertices per side of the surface mesh that the GUI offers."""


def fit_region(s: Scenario, pad: float = 5.0) -> tuple[float, float, float, float]:
    """A rectangle that shows the scenario: start, goal, obstacles, paths, and room to drive."""
    sx, sy = s.start_xy
    xs, ys = [sx], [sy]
    goal = s.goal()
    if goal is not None:
        xs.append(goal[0])
        ys.append(goal[1])
    drive = None
    for t in s.terms:
        if t.kind == "obstacle":
            xs.append(t.x_o)
            ys.append(t.y_o)
        elif t.kind in ("curve", "curve_drive"):
            pts = np.array(t.waypoints)
            xs += pts[:, 0].tolist()
            ys += pts[:, 1].tolist()
        elif t.kind == "drive":
            drive = (math.cos(t.gamma) * np.sign(t.c), math.sin(t.gamma) * np.sign(t.c))
    if drive is not None and goal is None:  # leave room to roll along the drive for a while
        xs.append(xs[0] + 30.0 * drive[0])
        ys.append(ys[0] + 30.0 * drive[1])
    x0, x1 = min(xs) - pad, max(xs) + pad
    y0, y1 = min(ys) - pad, max(ys) + pad
    # not too thin: at least half as tall as wide and vice versa
    w, h = x1 - x0, y1 - y0
    if h < w / 2:
        c = (y0 + y1) / 2
        y0, y1 = c - w / 4, c + w / 4
    if w < h / 2:
        c = (x0 + x1) / 2
        x0, x1 = c - h / 4, c + h / 4
    return x0, x1, y0, y1


class Display:
    """The displayed surface sampled on the region's grid, and how high it is drawn."""

    def __init__(self, resolution: int = 128):
        self.resolution = resolution
        self.exaggeration = 1.0
        self.grid: Grid
        self.heightfield: HeightField
        self.z_scale_base = 1.0
        self.v_ref = 0.0
        self.v_range = (0.0, 1.0)

    def fit(self, scenario: Scenario, surface: Surface) -> None:
        """Fit the region to ``scenario`` and the scale to ``surface`` on it."""
        x0, x1, y0, y1 = fit_region(scenario)
        n = self.resolution
        self.grid = Grid(x0, x1, y0, y1, n, n)
        self.heightfield = HeightField(surface, self.grid)
        V = self.heightfield.V
        lo, hi = (float(v) for v in np.percentile(V, [2, 98]))
        spread = max(hi - lo, 1e-9)
        g = self.grid
        size = max(g.x_max - g.x_min, g.y_max - g.y_min)
        self.z_scale_base = 0.3 * size / spread
        self.v_ref = lo
        self.v_range = (lo, hi)

    def sync(self, surface: Surface) -> bool:
        """Bring the height field up to ``surface`` (only what changed); True if it changed."""
        before = self.heightfield.version
        self.heightfield.sync(surface)
        return self.heightfield.version != before

    @property
    def z_scale(self) -> float:
        """Display height per unit of V*: the fitted scale times the vertical exaggeration."""
        return self.z_scale_base * self.exaggeration

    def display_z(self, V) -> NDArray:
        """Height in the scene of a surface value (the mesh is z = z_scale (V − v_ref))."""
        return self.z_scale * (np.asarray(V) - self.v_ref)

    def on_mesh(self, x, y, V: NDArray | None = None) -> NDArray:
        """The mesh's own height at (x, y): what a marker sits on (``V``: the grid's, if known)."""
        return self.display_z(self.heightfield.sample(x, y, V))

    def hit_point(self, origin: NDArray, direction: NDArray) -> NDArray | None:
        """Where a click's ray meets the displayed surface, or None (sky, or past its edge)."""
        zs = self.z_scale
        return self.heightfield.intersect_ray(origin, direction, zs, -zs * self.v_ref)
