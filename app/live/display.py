"""What the viewer draws V* on: the region, the height field on its grid, and the display scale.

The mesh's height is a :class:`~app.live.snapshot.HeightShape` of V*: linear over the range of
V* that matters, compressed or clipped beyond it (see :class:`Display`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scenario.fields import FIELDS
from app.scenario.model import Scenario
from app.scenario.region import fit_region, key_points
from surfaces import Grid, HeightField, Surface

MAX_SLOPE = 1.5
"""The steepest the drawn surface is where it matters (the upper quartile of its slope, at
exaggeration 1): a deep trough, park's or the figure-eight's, stood as walls at 30 % of the
region's size and hid the vehicle in it."""
MAX_HEIGHT = 1e6
"""The highest (and lowest) point drawn, in scene units."""

HEIGHT_MODES = FIELDS["height_mode"].choices
"""How V* becomes the mesh's height: ``compress`` is linear over the range that matters and
grows as asinh beyond it (C¹), ``clip`` is flat beyond it, ``linear`` is V* as it is."""


@dataclass(frozen=True)
class HeightShape:
    """The map from V* to the mesh's height z, and from V* to the colour map's [0, 1].

    [v_lo, v_hi] is the range of V* over the region that matters (around the start, goal,
    obstacles and paths; the whole grid for ``linear``); z_scale the height per unit of V* there.
    """

    mode: str
    v_lo: float
    v_hi: float
    z_scale: float

    @property
    def knee(self) -> float:
        """The asinh scale of ``compress`` beyond the range: a twentieth of its span."""
        return 0.05 * (self.v_hi - self.v_lo)

    def z(self, V) -> NDArray:
        """Scene heights of V* values (finite: a barrier's near-infinite V* stays drawable)."""
        V = np.asarray(V, dtype=float)
        lo, hi = self.v_lo, self.v_hi
        if self.mode == "clip":
            h = np.clip(V, lo, hi) - lo
        elif self.mode == "compress":  # asinh only where V is beyond the range (few points)
            k = self.knee
            flat = np.atleast_1d(V).ravel()
            h = flat - lo
            with np.errstate(over="ignore", invalid="ignore"):
                above, below = flat > hi, flat < lo
                h[above] = (hi - lo) + k * np.arcsinh((flat[above] - hi) / k)
                h[below] = -k * np.arcsinh((lo - flat[below]) / k)
            h = h.reshape(V.shape)
        else:
            h = V - lo
        z = np.nan_to_num(self.z_scale * h, nan=0.0, posinf=MAX_HEIGHT, neginf=-MAX_HEIGHT)
        return np.clip(z, -MAX_HEIGHT, MAX_HEIGHT)

    def slope(self, V) -> NDArray:
        """dz/dV* (for the mesh's normals)."""
        V = np.asarray(V, dtype=float)
        lo, hi = self.v_lo, self.v_hi
        if self.mode == "clip":
            return np.where((V >= lo) & (V <= hi), self.z_scale, 0.0)
        if self.mode == "compress":
            k = self.knee
            with np.errstate(over="ignore", invalid="ignore"):
                u = np.where(V > hi, (V - hi) / k, np.where(V < lo, (lo - V) / k, 0.0))
                return np.nan_to_num(self.z_scale / np.sqrt(1.0 + u * u))
        return np.full_like(V, self.z_scale)

    def colour(self, V) -> NDArray:
        """V* on the colour map's [0, 1]: the range that matters, saturated beyond it."""
        span = self.v_hi - self.v_lo
        return np.clip((np.nan_to_num(np.asarray(V, dtype=float)) - self.v_lo) / span, 0.0, 1.0)


RESOLUTIONS = (64, 128, 192, 256)
"""Vertices per side of the surface mesh that the GUI offers."""


def centre_lines(terms, grid: Grid) -> list[NDArray]:
    """The centre lines of the path terms among ``terms`` as polylines (K, 2) within ``grid``:
    curve paths (once per path: its trough and drive share it), PT-1/PT-2 centre lines and line
    troughs (Orient-Settle's and Park's lines)."""
    out, seen = [], set()
    xs = np.linspace(grid.x_min, grid.x_max, 240)
    size = max(grid.x_max - grid.x_min, grid.y_max - grid.y_min)
    for t in terms:
        if t.kind in ("curve", "curve_drive"):
            key = (t.waypoints, t.closed)
            if key not in seen:
                seen.add(key)
                out.append(t.curve.points(max(60, 8 * len(t.waypoints))))
        elif t.kind == "path":
            out.append(np.column_stack([xs, t.centre(xs)]))
        elif t.kind == "line":
            u = np.linspace(-size, size, 2)
            out.append(
                np.column_stack([t.x_f + u * math.cos(t.beta), t.y_f + u * math.sin(t.beta)])
            )
    inside = []
    for P in out:  # the part within the region (lines run on past it)
        keep = (
            (P[:, 0] >= grid.x_min)
            & (P[:, 0] <= grid.x_max)
            & (P[:, 1] >= grid.y_min)
            & (P[:, 1] <= grid.y_max)
        )
        if len(P) == 2:  # a straight line: clip it by sampling
            P = np.linspace(P[0], P[1], 400)
            keep = (
                (P[:, 0] >= grid.x_min)
                & (P[:, 0] <= grid.x_max)
                & (P[:, 1] >= grid.y_min)
                & (P[:, 1] <= grid.y_max)
            )
        if keep.sum() >= 2:
            inside.append(P[keep])
    return inside


@functools.lru_cache(maxsize=32)
def drive_is_a_wall(term, grid: Grid) -> bool:
    """Whether a drive along a path (−c s) jumps somewhere on ``grid``: on a closed loop (s
    jumps by its length at the seam), or where two parts of an open path are equally near (a
    U bend): drawn as a height it would be a wall there, which is not a force."""
    if term.closed:
        return True
    X, Y = np.meshgrid(grid.xs, grid.ys)
    V = term.value(X, Y)
    bound = 4.0 * abs(term.c * term.weight) * max(grid.dx, grid.dy)  # |∇s| ≤ 2 (capped)
    jumps = max(float(np.abs(np.diff(V, axis=0)).max()), float(np.abs(np.diff(V, axis=1)).max()))
    return jumps > bound


def region_that_matters(s: Scenario, grid: Grid, radius: float) -> NDArray:
    """A mask of the grid's cells within ``radius`` of the scenario's key points (start, goal,
    obstacles, paths, others), outside every keep-out disk and its barrier's rim."""
    X, Y = np.meshgrid(grid.xs, grid.ys)
    mask = np.zeros(X.shape, dtype=bool)
    for x, y in key_points(s):
        mask |= (X - x) ** 2 + (Y - y) ** 2 <= radius * radius
    for t in s.terms:
        if t.kind == "barrier":
            mask &= (X - t.x_o) ** 2 + (Y - t.y_o) ** 2 > (t.radius + 0.5 * t.width) ** 2
    return mask


def value_range(V: NDArray, mask: NDArray | None = None) -> tuple[float, float]:
    """The 5th to 95th percentile of the finite V* over ``mask`` (the whole grid if too few)."""
    vals = V[mask] if mask is not None and mask.sum() >= 16 else V.ravel()
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return 0.0, 1.0
    lo, hi = (float(v) for v in np.percentile(vals, [5, 95]))
    if not hi - lo > 1e-9 * max(1.0, abs(lo)):
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


EDGE = 0.08
"""A vehicle within this share of the region's size of its edge makes the region grow (it is
fitted again with the vehicle's position inside, 5 m in)."""


class Display:
    """The displayed surface sampled on the region's grid, and how high it is drawn.

    The height is V* over the range that matters (the 1st to 99th percentile of V* within a few
    metres of the start, goal, obstacles and paths) drawn as 30 % of the region's size, or
    lower where that would draw it steeper than :data:`MAX_SLOPE` there, times the vertical
    exaggeration; beyond that range it is compressed (asinh), clipped, or, in
    ``linear`` mode, drawn as it is (its range then taken over the whole grid).
    """

    def __init__(self, resolution: int = 128):
        self.resolution = resolution
        self.exaggeration = 1.0
        self.mode = HEIGHT_MODES[0]
        self.grid: Grid
        self.heightfield: HeightField
        self.local_range = (0.0, 1.0)
        self.full_range = (0.0, 1.0)
        self.slope = 0.0
        """|∇V*|'s upper quartile where it matters (what :data:`MAX_SLOPE` holds)."""
        self._mask: NDArray | None = None

    def fit(
        self, scenario: Scenario, surface: Surface, also: tuple[tuple[float, float], ...] = ()
    ) -> None:
        """Fit the region to ``scenario`` (and the points ``also``) and the height's range to
        ``surface`` on it."""
        self.place(scenario, also)
        self.draw(surface)

    def place(self, scenario: Scenario, also: tuple[tuple[float, float], ...] = ()) -> None:
        """The region fitted to ``scenario`` (and the points ``also``): the grid, before what
        is drawn on it (which terms are drawn can depend on the grid)."""
        x0, x1, y0, y1 = fit_region(scenario, also=also)
        n = self.resolution
        self.grid = g = Grid(x0, x1, y0, y1, n, n)
        self._mask = region_that_matters(scenario, g, 2.0)

    def draw(self, surface: Surface) -> None:
        """``surface`` on the placed grid, the height's range fitted to it."""
        self.heightfield = HeightField(surface, self.grid)
        self.fit_range()

    def fit_range(self) -> None:
        """Fit the height's range to the surface as synced now (another strategy's surface:
        drawn with the old one's range, park's trough stood as a wall), and its slope."""
        V = self.heightfield.V
        self.local_range = value_range(V, self._mask)
        self.full_range = value_range(V)
        g = self.grid
        with np.errstate(invalid="ignore", over="ignore"):
            gy, gx = np.gradient(V, g.ys, g.xs)
            slope = np.hypot(gx, gy)[self._mask if self._mask is not None else slice(None)]
        slope = slope[np.isfinite(slope)]
        self.slope = float(np.percentile(slope, 75)) if slope.size else 0.0

    def near_edge(self, x: float, y: float, share: float = EDGE) -> bool:
        """Whether (x, y) is outside the region shown, or within ``share`` of its size of an
        edge (a vehicle there sits at the border of the picture, or off it)."""
        g = self.grid
        mx, my = share * (g.x_max - g.x_min), share * (g.y_max - g.y_min)
        inside_x = g.x_min + mx <= x <= g.x_max - mx
        return not (inside_x and g.y_min + my <= y <= g.y_max - my)

    def sync(self, surface: Surface) -> bool:
        """Bring the height field up to ``surface`` (only what changed); True if it changed.

        The height's range stays as fitted (a click's bump must not rescale the whole mesh);
        :meth:`fit` refits it.
        """
        before = self.heightfield.version
        self.heightfield.sync(surface)
        return self.heightfield.version != before

    @property
    def shape(self) -> HeightShape:
        """The map from V* to the mesh's height and colours, as set now."""
        lo, hi = self.full_range if self.mode == "linear" else self.local_range
        g = self.grid
        size = max(g.x_max - g.x_min, g.y_max - g.y_min)
        z = 0.3 * size / (hi - lo)
        if self.slope > 0:  # a deep trough is drawn no steeper than MAX_SLOPE where it matters
            z = min(z, MAX_SLOPE / self.slope)
        return HeightShape(self.mode, lo, hi, z * self.exaggeration)

    def on_mesh(self, x, y) -> NDArray:
        """The mesh's own height at (x, y): what a marker sits on."""
        return self.shape.z(self.heightfield.sample(x, y))

    def hit_point(self, origin: NDArray, direction: NDArray) -> NDArray | None:
        """Where a click's ray meets the displayed surface, or None (sky, or past its edge)."""
        return self.heightfield.intersect_ray(origin, direction, heights=self.shape.z)
