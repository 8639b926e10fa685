"""V* and its gradient sampled on a grid, with fast obstacle edits, meshes and ray hits.

The grid keeps the obstacle-free part of the surface and the sum of the obstacle bumps apart.
Adding, moving or removing one obstacle touches only the grid cells within that obstacle's
truncation radius (its contribution is added or subtracted there), so an edit costs in
proportion to the cells the obstacle touches, not to the grid times the number of obstacles.

A Gaussian bump is separable, exp(−(dx² + dy²)/β) = exp(−dx²/β) · exp(−dy²/β), so on a grid it
is the outer product of a column and a row: an edit costs one exp per row and column of its
window, and a full rebuild of K bumps is three (ny × K) @ (K × nx) matrix products. Each factor
is cut off at |dx| ≥ R (R the bump's truncation radius): the square window holds the circle of
:class:`surfaces.surface.ObstacleIndex`, and beyond the circle a bump is below the tolerance, so
both rules leave out at most ``TRUNCATION_TOL`` per obstacle.

A keep-out barrier is exactly zero beyond R + width, so it is kept the same way, in a layer of
its own: adding, moving or removing one evaluates it only on the square of half-side R + width
around it (which holds its whole support: no truncation at all).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from surfaces.barrier_layer import BarrierLayer, positional_diff
from surfaces.colormap import colormap
from surfaces.surface import Surface
from surfaces.terms import TRUNCATION_TOL, BarrierObstacle, GaussianObstacle

REBUILD_AFTER = 16
"""More obstacle changes than this in one :meth:`HeightField.sync` rebuild the bumps instead."""


@dataclass(frozen=True)
class Grid:
    """A rectangle [x_min, x_max] x [y_min, y_max] sampled at nx x ny points."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    nx: int = 128
    ny: int = 128

    def __post_init__(self) -> None:
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise ValueError(f"grid bounds {self}: need x_max > x_min and y_max > y_min")
        if self.nx < 2 or self.ny < 2:
            raise ValueError(f"grid resolution {self.nx} x {self.ny}: need at least 2 x 2")

    @property
    def xs(self) -> NDArray:
        return np.linspace(self.x_min, self.x_max, self.nx)

    @property
    def ys(self) -> NDArray:
        return np.linspace(self.y_min, self.y_max, self.ny)

    @property
    def dx(self) -> float:
        return (self.x_max - self.x_min) / (self.nx - 1)

    @property
    def dy(self) -> float:
        return (self.y_max - self.y_min) / (self.ny - 1)

    def window(self, x: float, y: float, r: float) -> tuple[slice, slice]:
        """Row and column slices of the grid points within the square of half-side r."""
        j0 = max(0, int(np.ceil((x - r - self.x_min) / self.dx)))
        j1 = min(self.nx, int(np.floor((x + r - self.x_min) / self.dx)) + 1)
        i0 = max(0, int(np.ceil((y - r - self.y_min) / self.dy)))
        i1 = min(self.ny, int(np.floor((y + r - self.y_min) / self.dy)) + 1)
        return slice(i0, max(i0, i1)), slice(j0, max(j0, j1))


def _factors(centres: NDArray, beta: NDArray, R: NDArray, axis: NDArray):
    """Cut-off 1-D Gaussian factors and their derivative factors, (K, n) each.

    e = exp(−d²/β) where |d| < R, else 0, with d = axis − centre; de = (−2 d/β) e.
    """
    d = axis[None, :] - centres[:, None]
    e = np.exp(-(d * d) / beta[:, None])
    e[np.abs(d) >= R[:, None]] = 0.0
    return e, (-2.0 / beta)[:, None] * d * e


def _bumps(obstacles, xs: NDArray, ys: NDArray, tol: float, counts=None) -> NDArray:
    """Σ of truncated bumps (value, V_x, V_y) on the grid xs × ys, shape (3, ny, nx)."""
    obs = list(obstacles)
    amp = np.array([0.5 * o.weight * o.alpha for o in obs], dtype=float)
    if counts is not None:
        amp = amp * np.asarray(counts, dtype=float)
    beta = np.array([o.beta for o in obs], dtype=float)
    R = np.array([o.radius(tol) for o in obs], dtype=float)
    ex, dex = _factors(np.array([o.x_o for o in obs], dtype=float), beta, R, xs)
    ey, dey = _factors(np.array([o.y_o for o in obs], dtype=float), beta, R, ys)
    ay = (amp[:, None] * ey).T  # (ny, K)
    return np.stack([ay @ ex, ay @ dex, (amp[:, None] * dey).T @ ex])


def bilinear(g: Grid, V: NDArray, x: ArrayLike, y: ArrayLike) -> NDArray:
    """Bilinear interpolation of the grid array V at points; points outside are clamped."""
    fx = np.clip((np.asarray(x, dtype=float) - g.x_min) / g.dx, 0, g.nx - 1 - 1e-9)
    fy = np.clip((np.asarray(y, dtype=float) - g.y_min) / g.dy, 0, g.ny - 1 - 1e-9)
    j, i = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = fx - j, fy - i
    return (
        V[i, j] * (1 - tx) * (1 - ty)
        + V[i, j + 1] * tx * (1 - ty)
        + V[i + 1, j] * (1 - tx) * ty
        + V[i + 1, j + 1] * tx * ty
    )


class HeightField:
    """V*, V*_x and V*_y of a :class:`Surface` on a :class:`Grid`, kept up to date by edits.

    Arrays have shape (ny, nx): row i is y = ys[i], column j is x = xs[j].
    """

    def __init__(self, surface: Surface, grid: Grid, tol: float = TRUNCATION_TOL):
        self.grid = grid
        self.tol = tol
        self._xs, self._ys = grid.xs, grid.ys
        self._X, self._Y = np.meshgrid(self._xs, self._ys)
        self._obstacles: Counter[GaussianObstacle] = Counter()
        self._synced: tuple | None = None  # the obstacles of the last sync (held alive)
        self._base_terms: tuple = ()
        self._obs = np.zeros((3, grid.ny, grid.nx))
        self._base = np.zeros((3, grid.ny, grid.nx))
        self._barrier_layer = BarrierLayer(grid)
        self._order_from = Surface()
        """The surface last synced: its non-obstacle terms, in its order, are the grid's."""
        self._synced_terms: tuple | None = None
        """Its terms (held alive, so that an edit can be found by identity)."""
        self.version = 0
        """Increases with every change, so that a viewer can tell what it has shown."""
        self.sync(surface)

    # -- edits ------------------------------------------------------------------------------
    def _apply(self, o: GaussianObstacle, sign: float) -> tuple[slice, slice]:
        R = o.radius(self.tol)
        rows, cols = self.grid.window(o.x_o, o.y_o, R)
        if rows.stop > rows.start and cols.stop > cols.start:
            bump = _bumps((o,), self._xs[cols], self._ys[rows], self.tol)
            self._obs[:, rows, cols] += sign * bump
        return rows, cols

    def add_obstacle(self, o: GaussianObstacle) -> tuple[slice, slice]:
        """Add one bump; return the (rows, cols) window that changed."""
        self._synced = self._synced_terms = None
        self._obstacles[o] += 1
        self.version += 1
        return self._apply(o, +1.0)

    def remove_obstacle(self, o: GaussianObstacle) -> tuple[slice, slice]:
        """Remove one bump equal to ``o``; KeyError if there is none."""
        if self._obstacles[o] <= 0:
            raise KeyError(f"no such obstacle: {o}")
        self._synced = self._synced_terms = None
        self._obstacles[o] -= 1
        if self._obstacles[o] == 0:
            del self._obstacles[o]
        self.version += 1
        return self._apply(o, -1.0)

    def move_obstacle(self, old: GaussianObstacle, new: GaussianObstacle):
        """Replace ``old`` by ``new`` (a move or a change of α, β)."""
        return self.remove_obstacle(old), self.add_obstacle(new)

    def set_base(self, terms: tuple) -> None:
        """Re-evaluate the obstacle-free terms over the whole grid."""
        base = Surface(tuple(terms))
        V, Gx, Gy = base.value_and_gradient(self._X, self._Y)
        self._base = np.stack([V, Gx, Gy])
        self._base_terms = tuple(terms)
        self.version += 1

    def rebuild_obstacles(self) -> None:
        """Re-sum every bump from scratch (clears the rounding left by many edits)."""
        if self._obstacles:
            obs, counts = zip(*self._obstacles.items(), strict=True)
            self._obs = _bumps(obs, self._xs, self._ys, self.tol, counts)
        else:
            self._obs = np.zeros((3, self.grid.ny, self.grid.nx))
        self.version += 1

    def sync(self, surface: Surface) -> None:
        """Make the grid show ``surface`` with the fewest edits (obstacles and barriers diffed
        as multisets; a few barriers replaced, added or removed in the last surface's terms
        are found by position, with no pass over the terms in Python)."""
        if self._barriers_edited(surface):
            return
        self._synced_terms = surface.terms
        barriers, base = surface.barriers, surface.plain_terms
        if base != self._base_terms:
            self.set_base(base)
        if self._barrier_layer.sync(barriers):
            self.version += 1
        self._order_from = surface
        gone, new = self._diff(surface.obstacles)
        if gone.total() + new.total() > REBUILD_AFTER:  # many at once (a load): rebuild
            self._obstacles = Counter(surface.obstacles)
            self.rebuild_obstacles()
            self._synced = surface.obstacles
            return
        for o, count in gone.items():
            for _ in range(count):
                self.remove_obstacle(o)
        for o, count in new.items():
            for _ in range(count):
                self.add_obstacle(o)
        self._synced = surface.obstacles

    def _barriers_edited(self, surface: Surface) -> bool:
        """True if ``surface`` is the last one synced with only a few barriers changed, and
        those changes are made (nothing else differs, by identity, position by position)."""
        last = self._synced_terms
        if last is None or self._synced is None:
            return False
        diff = positional_diff(last, surface.terms)
        if diff is None:
            return False
        gone, added = diff
        if not gone and not added:
            self._synced_terms, self._order_from = surface.terms, surface
            return True
        if any(type(t) is not BarrierObstacle for t in (*gone, *added)):
            return False
        if not self._barrier_layer.edit(gone, added):
            return False
        self._barrier_layer.forget_order()
        self._synced_terms, self._order_from = surface.terms, surface
        self.version += 1
        return True

    def _diff(self, obstacles: tuple) -> tuple[Counter, Counter]:
        """(to remove, to add) to go from the bumps held to ``obstacles``, as multisets.

        After a sync the obstacles are compared by identity first (an edit keeps every other
        obstacle object as it was), which costs no dataclass hashing; else by value.
        """
        last = self._synced
        if last is None:
            wanted = Counter(obstacles)
            return self._obstacles - wanted, wanted - self._obstacles
        old = {id(o): o for o in last}
        new = {id(o): o for o in obstacles}
        if len(old) != len(last) or len(new) != len(obstacles):  # an object twice: by value
            wanted = Counter(obstacles)
            return self._obstacles - wanted, wanted - self._obstacles
        gone = Counter(old[i] for i in old.keys() - new.keys())
        added = Counter(new[i] for i in new.keys() - old.keys())
        same = gone & added  # an equal obstacle both gone and added (a new object): no change
        return gone - same, added - same

    # -- reading ----------------------------------------------------------------------------
    @property
    def surface(self) -> Surface:
        return Surface((*self._order_from.base_terms, *self._obstacles.elements()))

    @property
    def V(self) -> NDArray:
        return self._base[0] + self._barrier_layer.values[0] + self._obs[0]

    @property
    def obstacles_V(self) -> NDArray:
        """The Gaussian obstacles' part of V on the grid (the rest is the base terms')."""
        return self._obs[0]

    @property
    def gradient(self) -> tuple[NDArray, NDArray]:
        return (
            self._base[1] + self._barrier_layer.values[1] + self._obs[1],
            self._base[2] + self._barrier_layer.values[2] + self._obs[2],
        )

    def sample(self, x: NDArray, y: NDArray, V: NDArray | None = None) -> NDArray:
        """Bilinear interpolation of V (or of the given grid array) at points; points outside
        are clamped to the edge."""
        return bilinear(self.grid, self.V if V is None else V, x, y)

    # -- meshes -----------------------------------------------------------------------------
    def faces(self) -> NDArray:
        """Two triangles per grid cell, counter-clockwise seen from +z, (2(nx−1)(ny−1), 3)."""
        nx, ny = self.grid.nx, self.grid.ny
        idx = np.arange(nx * ny).reshape(ny, nx)
        a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
        c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
        return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)

    def vertices(self, z_scale: float = 1.0, z_offset: float = 0.0) -> NDArray:
        """Vertices (x, y, z_scale·V + z_offset), float32, (nx·ny, 3)."""
        out = np.empty((self.grid.ny, self.grid.nx, 3), dtype=np.float32)
        out[..., 0] = self._X
        out[..., 1] = self._Y
        out[..., 2] = z_scale * self.V + z_offset
        return out.reshape(-1, 3)

    def colors(self, v_min: float | None = None, v_max: float | None = None, cmap="viridis"):
        """Per-vertex RGB (uint8) of V through a colour map, over [v_min, v_max]."""
        V = self.V
        lo = float(np.percentile(V, 2)) if v_min is None else v_min
        hi = float(np.percentile(V, 98)) if v_max is None else v_max
        t = (V - lo) / (hi - lo) if hi > lo else np.zeros_like(V)
        return colormap(t.ravel(), cmap)

    def mesh(self, z_scale: float = 1.0, z_offset: float = 0.0, cmap="viridis") -> trimesh.Trimesh:
        """A trimesh height-field mesh with per-vertex colours."""
        return trimesh.Trimesh(
            vertices=self.vertices(z_scale, z_offset),
            faces=self.faces(),
            vertex_colors=self.colors(cmap=cmap),
            process=False,
        )

    def intersect_ray(
        self,
        origin: NDArray,
        direction: NDArray,
        z_scale: float = 1.0,
        z_offset: float = 0.0,
        heights: Callable[[NDArray], NDArray] | None = None,
    ) -> NDArray | None:
        """First point where a ray meets the displayed surface z = z_scale·V + z_offset, or,
        given ``heights`` (V ↦ z, increasing), the bilinear surface through heights(V) at the
        grid's nodes (a mesh drawn with a nonlinear height).

        Marches along the ray inside the box that holds the surface in steps of half a cell and
        refines the first crossing by bisection on the bilinear surface. Returns (x, y, z), or
        None when the ray misses.
        """
        o = np.asarray(origin, dtype=float)
        d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        g = self.grid
        # Clip the ray to the box that holds the surface (slab method).
        t0, t1 = 0.0, np.inf
        Z = heights(self.V) if heights is not None else z_scale * self.V + z_offset
        z_lo, z_hi = float(Z.min()) - 1e-9, float(Z.max()) + 1e-9
        for k, (lo, hi) in enumerate(((g.x_min, g.x_max), (g.y_min, g.y_max), (z_lo, z_hi))):
            if abs(d[k]) < 1e-15:
                if not lo <= o[k] <= hi:
                    return None
                continue
            a, b = (lo - o[k]) / d[k], (hi - o[k]) / d[k]
            t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
        if not t1 > t0:
            return None
        step = 0.5 * min(g.dx, g.dy) / max(np.hypot(d[0], d[1]), 1e-3)
        n = int(np.ceil((t1 - t0) / step)) + 1
        ts = np.linspace(t0, t1, max(n, 2))
        P = o + ts[:, None] * d
        f = P[:, 2] - self.sample(P[:, 0], P[:, 1], Z)
        if f[0] == 0:
            return P[0]
        # first crossing, from above (the usual case) or from below (seen through the underside)
        above = f[0] > 0
        crossed = np.flatnonzero((f > 0) != above)
        if crossed.size == 0:
            return None
        k = int(crossed[0])
        lo, hi = ts[k - 1], ts[k]
        for _ in range(40):  # 2^-40 of a half-cell step: far below anything drawn
            mid = 0.5 * (lo + hi)
            p = o + mid * d
            if (p[2] - self.sample(p[0], p[1], Z) > 0) == above:
                lo = mid
            else:
                hi = mid
        return o + 0.5 * (lo + hi) * d
