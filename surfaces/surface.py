"""A virtual surface: an immutable sum of terms, evaluated with far obstacles left out.

Obstacle bumps decay like Gaussians, so each one is evaluated only within its truncation
radius R (see :meth:`surfaces.terms.GaussianObstacle.radius`): leaving it out beyond R changes
the value and each gradient component by at most ``TRUNCATION_TOL`` = 1e-12 per obstacle. A
uniform grid of cells no smaller than the largest R indexes the obstacles, so a point only meets
the obstacles of its own and the eight neighbouring cells: far obstacles cost nothing.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from itertools import compress, repeat
from operator import is_, is_not

import numpy as np
from numpy.typing import ArrayLike, NDArray

from surfaces.terms import TRUNCATION_TOL, BarrierObstacle, GaussianObstacle, barrier_profile

FEW = 16
"""Up to this many bumps, a batch of points meets every bump (grouping them costs more)."""


class ObstacleIndex:
    """Gaussian bumps bucketed on a grid of cells of side ``cell`` ≥ every truncation radius."""

    def __init__(self, obstacles: Iterable[GaussianObstacle], tol: float = TRUNCATION_TOL):
        obs = list(obstacles)
        self.count = len(obs)
        cols = np.array(
            [(o.x_o, o.y_o, o.weight * o.alpha, o.beta) for o in obs], dtype=float
        ).reshape(-1, 4)
        self.xo, self.yo, self.beta = cols[:, 0].copy(), cols[:, 1].copy(), cols[:, 3].copy()
        self.amp = 0.5 * cols[:, 2]
        # truncation radii: one computation per distinct (height, β), most obstacles share them
        pairs, inverse = np.unique(np.abs(cols[:, 2:4]), axis=0, return_inverse=True)
        R = np.array([GaussianObstacle(alpha=2 * h, beta=b).radius(tol) for h, b in pairs])
        self.R2 = (R**2)[inverse.reshape(-1)] if obs else np.zeros(0)
        self.cell = float(np.sqrt(self.R2.max())) if obs and self.R2.max() > 0 else 1.0
        buckets: dict[tuple[int, int], list[int]] = defaultdict(list)
        ci = np.floor(self.xo / self.cell).astype(np.int64).tolist()
        cj = np.floor(self.yo / self.cell).astype(np.int64).tolist()
        for k, key in enumerate(zip(ci, cj, strict=True)):
            buckets[key].append(k)
        self._buckets = {c: np.array(v) for c, v in buckets.items()}
        self._near_cache: dict[tuple[int, int], NDArray] = {}
        self._rows_cache: dict[tuple[int, int], list[tuple[float, ...]]] = {}
        self._lists = tuple(a.tolist() for a in (self.xo, self.yo, self.amp, self.beta, self.R2))

    def _cell_of(self, x: float, y: float) -> tuple[int, int]:
        return int(np.floor(x / self.cell)), int(np.floor(y / self.cell))

    def near(self, cell: tuple[int, int]) -> NDArray:
        """Indices of the obstacles that can reach any point of ``cell``."""
        hit = self._near_cache.get(cell)
        if hit is None:
            i, j = cell
            parts = [
                self._buckets[(i + a, j + b)]
                for a in (-1, 0, 1)
                for b in (-1, 0, 1)
                if (i + a, j + b) in self._buckets
            ]
            hit = np.concatenate(parts) if parts else np.zeros(0, dtype=int)
            self._near_cache[cell] = hit
        return hit

    def _rows_near(self, cell: tuple[int, int]) -> list[tuple[float, ...]]:
        """(x_o, y_o, R², β, −2·amplitude/β) of the bumps that can reach ``cell``, as floats."""
        rows = self._rows_cache.get(cell)
        if rows is None:
            xo, yo, amp, beta, R2 = self._lists
            rows = [
                (xo[i], yo[i], R2[i], beta[i], -2.0 * amp[i] / beta[i])
                for i in self.near(cell).tolist()
            ]
            self._rows_cache[cell] = rows
        return rows

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        """Sum of the bumps' gradients at one point, in plain floats (the live loop's path)."""
        if self.count == 0:
            return 0.0, 0.0
        gx = gy = 0.0
        for xo, yo, R2, beta, g0 in self._rows_near(
            (math.floor(x / self.cell), math.floor(y / self.cell))
        ):
            dx, dy = x - xo, y - yo
            r2 = dx * dx + dy * dy
            if r2 < R2:
                g = g0 * math.exp(-r2 / beta)
                gx += g * dx
                gy += g * dy
        return gx, gy

    def evaluate(self, x: NDArray, y: NDArray, want_value: bool, want_gradient: bool):
        """Sum of the bumps (value, V_x, V_y) at flat arrays of points; None if not wanted."""
        n = x.shape[0]
        V = np.zeros(n) if want_value else None
        Gx = np.zeros(n) if want_gradient else None
        Gy = np.zeros(n) if want_gradient else None
        if self.count == 0 or n == 0:
            return V, Gx, Gy
        if self.count <= FEW and n > 1:  # a few bumps: each over every point, no grouping
            dx = x - self.xo[:, None]  # (bumps, points): numpy's inner loop runs over points
            dy = y - self.yo[:, None]
            r2 = dx * dx + dy * dy
            e = np.exp(r2 * (-1.0 / self.beta[:, None]))
            e *= self.amp[:, None]
            e[r2 >= self.R2[:, None]] = 0.0
            if V is not None:
                V += e.sum(axis=0)
            if Gx is not None and Gy is not None:
                e *= (-2.0 / self.beta)[:, None]
                Gx += (e * dx).sum(axis=0)
                Gy += (e * dy).sum(axis=0)
            return V, Gx, Gy
        ci = np.floor(x / self.cell).astype(np.int64)
        cj = np.floor(y / self.cell).astype(np.int64)
        if n == 1:
            groups = [((int(ci[0]), int(cj[0])), np.zeros(1, dtype=int))]
        else:
            keys = ci * 1_000_003 + cj
            order = np.argsort(keys, kind="stable")
            bounds = np.flatnonzero(np.diff(keys[order])) + 1
            groups = [
                ((int(ci[g[0]]), int(cj[g[0]])), g) for g in np.split(order, bounds) if g.size
            ]
        for cell, idx in groups:
            k = self.near(cell)
            if k.size == 0:
                continue
            dx = x[idx, None] - self.xo[k]
            dy = y[idx, None] - self.yo[k]
            r2 = dx * dx + dy * dy
            e = np.where(r2 < self.R2[k], self.amp[k] * np.exp(-r2 / self.beta[k]), 0.0)
            if V is not None:
                V[idx] += e.sum(axis=1)
            if Gx is not None and Gy is not None:
                g = (-2.0 / self.beta[k]) * e
                Gx[idx] += (g * dx).sum(axis=1)
                Gy[idx] += (g * dy).sum(axis=1)
        return V, Gx, Gy


def _split(terms: tuple, kind: type) -> tuple[tuple, tuple]:
    """(the terms of exactly this type, the others), each in order, with no Python loop."""
    types = list(map(type, terms))
    return (
        tuple(compress(terms, map(is_, types, repeat(kind)))),
        tuple(compress(terms, map(is_not, types, repeat(kind)))),
    )


def grid_axes(x: NDArray, y: NDArray) -> tuple[NDArray, NDArray] | None:
    """(xs, ys) when x, y are a meshgrid (x[i, j] = xs[j], y[i, j] = ys[i], both increasing),
    else None."""
    if x.ndim != 2 or x.size < 4:
        return None
    xs, ys = x[0], y[:, 0]
    if not (np.all(np.diff(xs) > 0) and np.all(np.diff(ys) > 0)):
        return None
    if not (
        np.array_equal(x, np.broadcast_to(xs, x.shape))
        and np.array_equal(y.T, np.broadcast_to(ys, y.T.shape))
    ):
        return None
    return xs, ys


def add_barriers(barriers: tuple, x: NDArray, y: NDArray, V, Gx, Gy) -> None:
    """Add the barriers' V*, V*_x, V*_y (into the arrays given; None: not wanted), each only
    where it is not zero: within R + width of its centre. On a meshgrid that square is a block
    of rows and columns; elsewhere, the points inside its bounding box."""
    axes = grid_axes(x, y)
    fx, fy = x.ravel(), y.ravel()
    for b in barriers:
        reach = b.radius + b.width
        if axes is not None:
            xs, ys = axes
            j0, j1 = np.searchsorted(xs, (b.x_o - reach, b.x_o + reach))
            i0, i1 = np.searchsorted(ys, (b.y_o - reach, b.y_o + reach))
            if i1 <= i0 or j1 <= j0:
                continue
            where: tuple | NDArray = (slice(i0, i1), slice(j0, j1))
            px, py = x[where], y[where]
        else:
            where = np.flatnonzero((np.abs(fx - b.x_o) < reach) & (np.abs(fy - b.y_o) < reach))
            if where.size == 0:
                continue
            px, py = fx[where], fy[where]
        for out, part in (
            (V, b.value(px, py) if V is not None else None),
            *zip((Gx, Gy), b.gradient(px, py) if Gx is not None else (None, None), strict=True),
        ):
            if out is not None:
                if axes is not None:
                    out[where] += part
                else:
                    out.reshape(-1)[where] += part


ALL_AT_ONCE = 50_000
"""Points × barriers up to which every barrier meets every point in one array operation (the
integrator's one point against 200 barriers: 200 small operations each were 20x slower)."""


def barrier_table(barriers: tuple) -> NDArray:
    """(5, B): each barrier's x_o, y_o, R, width and strength, for :func:`add_barriers_at_once`."""
    rows = [(b.x_o, b.y_o, b.radius, b.width, b.strength) for b in barriers]
    return np.array(rows, dtype=float).reshape(-1, 5).T.copy()


def add_barriers_at_once(table: NDArray, x: NDArray, y: NDArray, V, Gx, Gy) -> None:
    """:func:`add_barriers` for few points: every point against every barrier at once (the
    same profile, :func:`surfaces.terms.barrier_profile`, term by term)."""
    xo, yo, R, w, k = table
    px, py = x.reshape(-1, 1), y.reshape(-1, 1)
    dx, dy = px - xo, py - yo
    r = np.hypot(dx, dy)
    v, dv = barrier_profile(r, R, w, k)
    if V is not None:
        V.reshape(-1)[:] += v.sum(axis=1)
    if Gx is not None:
        q = np.where(r > 0, dv / np.where(r > 0, r, 1.0), 0.0)
        Gx.reshape(-1)[:] += (q * dx).sum(axis=1)
        Gy.reshape(-1)[:] += (q * dy).sum(axis=1)


@dataclass(frozen=True)
class Surface:
    """V*(x, y) as a sum of terms (the report's surfaces "added together")."""

    terms: tuple = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))

    @cached_property
    def _kinds(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(obstacle bumps, every other term, the keep-out barriers among them, the rest), in
        order, by type (a keep-out field may hold a thousand terms, and an edit makes a new
        surface)."""
        terms = self.terms
        kinds = set(map(type, terms))
        if GaussianObstacle in kinds:
            bumps, rest = _split(terms, GaussianObstacle)
        else:
            bumps, rest = (), terms
        kinds.discard(GaussianObstacle)
        if BarrierObstacle not in kinds:
            return bumps, rest, (), rest
        if kinds == {BarrierObstacle}:
            return bumps, rest, rest, ()
        return (bumps, rest, *_split(rest, BarrierObstacle))

    @property
    def obstacles(self) -> tuple[GaussianObstacle, ...]:
        return self._kinds[0]

    @property
    def base_terms(self) -> tuple:
        """Every term that is not an obstacle bump."""
        return self._kinds[1]

    @property
    def barriers(self) -> tuple[BarrierObstacle, ...]:
        """The keep-out barriers (among :attr:`base_terms`)."""
        return self._kinds[2]

    @property
    def plain_terms(self) -> tuple:
        """The terms that are neither bumps nor barriers (the rest of :attr:`base_terms`)."""
        return self._kinds[3]

    @cached_property
    def _barrier_table(self) -> NDArray:
        return barrier_table(self.barriers)

    @cached_property
    def _index(self) -> ObstacleIndex:
        return ObstacleIndex(self.obstacles)

    def with_terms(self, *terms) -> Surface:
        return Surface((*self.terms, *terms))

    def _evaluate(self, x: ArrayLike, y: ArrayLike, want_value: bool, want_gradient: bool):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        shape = x.shape
        V, Gx, Gy = self._index.evaluate(x.ravel(), y.ravel(), want_value, want_gradient)
        if want_value:
            V = V.reshape(shape)
        if want_gradient:
            Gx, Gy = Gx.reshape(shape), Gy.reshape(shape)
        for term in self.plain_terms:
            if want_value:
                V = V + term.value(x, y)
            if want_gradient:
                gx, gy = term.gradient(x, y)
                Gx, Gy = Gx + gx, Gy + gy
        if self.barriers:  # the sums above are fresh arrays (a sum of 0-d ones is a scalar)
            if shape == ():
                V, Gx, Gy = (None if a is None else np.array(a, dtype=float) for a in (V, Gx, Gy))
            if x.size * len(self.barriers) <= ALL_AT_ONCE:
                add_barriers_at_once(self._barrier_table, x, y, V, Gx, Gy)
            else:
                add_barriers(self.barriers, x, y, V, Gx, Gy)
            if shape == ():
                V, Gx, Gy = (None if a is None else a[()] for a in (V, Gx, Gy))
        return V, Gx, Gy

    @cached_property
    def _gradients_at(self) -> tuple:
        """The bound ``gradient_at`` of the bumps' index (if any bumps) and of every other term:
        the live loop calls them at every stage."""
        bumps = (self._index.gradient_at,) if self.obstacles else ()
        return bumps + tuple(term.gradient_at for term in self.base_terms)

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        """(∂V*/∂x, ∂V*/∂y) at one point as floats: the same numbers as :meth:`gradient`."""
        gx = gy = 0.0
        for f in self._gradients_at:
            tx, ty = f(x, y)
            gx += tx
            gy += ty
        return gx, gy

    def value(self, x: ArrayLike, y: ArrayLike) -> NDArray:
        """V*(x, y), shape of the broadcast inputs."""
        return self._evaluate(x, y, True, False)[0]

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray]:
        """(∂V*/∂x, ∂V*/∂y)."""
        _, Gx, Gy = self._evaluate(x, y, False, True)
        return Gx, Gy

    def value_and_gradient(self, x: ArrayLike, y: ArrayLike):
        return self._evaluate(x, y, True, True)

    def hessian(self, x: ArrayLike, y: ArrayLike):
        """(V_xx, V_xy, V_yy), exact (no truncation); every term must provide a Hessian."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = [np.zeros(x.shape) for _ in range(3)]
        for term in self.terms:
            if not hasattr(term, "hessian"):
                raise NotImplementedError(f"{type(term).__name__} has no Hessian")
            for acc, h in zip(out, term.hessian(x, y), strict=True):
                acc += h
        return tuple(out)


TRUNCATION_NOTE = (
    f"each obstacle is left out beyond the radius where both its value and gradient are below "
    f"{TRUNCATION_TOL:g}; the error is at most {TRUNCATION_TOL:g} times the number of obstacles"
)
