"""V* and its gradient sampled on a grid, with fast obstacle edits, meshes and ray hits.

The grid keeps the obstacle-free part of the surface and the sum of the obstacle bumps apart.
Adding, moving or removing one obstacle touches only the grid cells within that obstacle's
truncation radius (its contribution is added or subtracted there), so an edit costs in
proportion to the cells the obstacle touches, not to the grid times the number of obstacles.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray

from surfaces.colormap import colormap
from surfaces.surface import Surface
from surfaces.terms import TRUNCATION_TOL, GaussianObstacle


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


def _bump(o: GaussianObstacle, X: NDArray, Y: NDArray, R2: float):
    """One truncated bump's (value, V_x, V_y) on grid arrays: the same rule as ObstacleIndex."""
    dx, dy = X - o.x_o, Y - o.y_o
    r2 = dx * dx + dy * dy
    e = np.where(r2 < R2, 0.5 * o.weight * o.alpha * np.exp(-r2 / o.beta), 0.0)
    g = (-2.0 / o.beta) * e
    return e, g * dx, g * dy


class HeightField:
    """V*, V*_x and V*_y of a :class:`Surface` on a :class:`Grid`, kept up to date by edits.

    Arrays have shape (ny, nx): row i is y = ys[i], column j is x = xs[j].
    """

    def __init__(self, surface: Surface, grid: Grid, tol: float = TRUNCATION_TOL):
        self.grid = grid
        self.tol = tol
        self._X, self._Y = np.meshgrid(grid.xs, grid.ys)
        self._obstacles: Counter[GaussianObstacle] = Counter()
        self._base_terms: tuple = ()
        self._obs = np.zeros((3, grid.ny, grid.nx))
        self._base = np.zeros((3, grid.ny, grid.nx))
        self.version = 0
        """Increases with every change, so that a viewer can tell what it has shown."""
        self.sync(surface)

    # -- edits ------------------------------------------------------------------------------
    def _apply(self, o: GaussianObstacle, sign: float) -> tuple[slice, slice]:
        R = o.radius(self.tol)
        rows, cols = self.grid.window(o.x_o, o.y_o, R)
        if rows.stop > rows.start and cols.stop > cols.start:
            v, gx, gy = _bump(o, self._X[rows, cols], self._Y[rows, cols], R * R)
            self._obs[0, rows, cols] += sign * v
            self._obs[1, rows, cols] += sign * gx
            self._obs[2, rows, cols] += sign * gy
        return rows, cols

    def add_obstacle(self, o: GaussianObstacle) -> tuple[slice, slice]:
        """Add one bump; return the (rows, cols) window that changed."""
        self._obstacles[o] += 1
        self.version += 1
        return self._apply(o, +1.0)

    def remove_obstacle(self, o: GaussianObstacle) -> tuple[slice, slice]:
        """Remove one bump equal to ``o``; KeyError if there is none."""
        if self._obstacles[o] <= 0:
            raise KeyError(f"no such obstacle: {o}")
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
        self._obs[:] = 0.0
        for o, count in self._obstacles.items():
            for _ in range(count):
                self._apply(o, +1.0)
        self.version += 1

    def sync(self, surface: Surface) -> None:
        """Make the grid show ``surface`` with the fewest edits (obstacles diffed as multisets)."""
        if surface.base_terms != self._base_terms:
            self.set_base(surface.base_terms)
        wanted = Counter(surface.obstacles)
        for o, count in (self._obstacles - wanted).items():
            for _ in range(count):
                self.remove_obstacle(o)
        for o, count in (wanted - self._obstacles).items():
            for _ in range(count):
                self.add_obstacle(o)

    # -- reading ----------------------------------------------------------------------------
    @property
    def surface(self) -> Surface:
        return Surface((*self._base_terms, *self._obstacles.elements()))

    @property
    def V(self) -> NDArray:
        return self._base[0] + self._obs[0]

    @property
    def gradient(self) -> tuple[NDArray, NDArray]:
        return self._base[1] + self._obs[1], self._base[2] + self._obs[2]

    def sample(self, x: NDArray, y: NDArray) -> NDArray:
        """Bilinear interpolation of V on the grid (points outside are clamped to the edge)."""
        g = self.grid
        fx = np.clip((np.asarray(x, dtype=float) - g.x_min) / g.dx, 0, g.nx - 1 - 1e-9)
        fy = np.clip((np.asarray(y, dtype=float) - g.y_min) / g.dy, 0, g.ny - 1 - 1e-9)
        j, i = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - j, fy - i
        V = self.V
        return (
            V[i, j] * (1 - tx) * (1 - ty)
            + V[i, j + 1] * tx * (1 - ty)
            + V[i + 1, j] * (1 - tx) * ty
            + V[i + 1, j + 1] * tx * ty
        )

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
    ) -> NDArray | None:
        """First point where a ray meets the displayed surface z = z_scale·V + z_offset.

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
        z = z_scale * self.V + z_offset
        z_lo, z_hi = float(z.min()) - 1e-9, float(z.max()) + 1e-9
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
        f = P[:, 2] - (z_scale * self.sample(P[:, 0], P[:, 1]) + z_offset)
        if f[0] == 0:
            return P[0]
        # first crossing, from above (the usual case) or from below (seen through the underside)
        above = f[0] > 0
        crossed = np.flatnonzero((f > 0) != above)
        if crossed.size == 0:
            return None
        k = int(crossed[0])
        lo, hi = ts[k - 1], ts[k]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            p = o + mid * d
            if (p[2] - (z_scale * self.sample(p[0], p[1]) + z_offset) > 0) == above:
                lo = mid
            else:
                hi = mid
        return o + 0.5 * (lo + hi) * d
