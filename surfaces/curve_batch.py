"""The batch path of :class:`surfaces.curve.Curve`'s closest point: many points at once.

Newton from each point's last answer where a bound certifies that it gives the global
search's answer (the same bound as the one-point path's ``Curve._start_u``), else from the
nearest dense sample, found by a k-d tree in bounded blocks; the same iteration as the
one-point path, point by point, so the two agree to rounding. :class:`BatchSearch` is a part of
:class:`~surfaces.curve.Curve`: it reads the curve's tables, listed below.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

WARM_SIZES = 4
"""How many batch sizes keep a warm start at once."""
BRUTE_FORCE = 200_000
"""Points × dense samples up to which a batch's global search meets every sample."""
NEIGHBOURS = 256
"""Nearest dense samples a batch's global search asks the k-d tree for (at most)."""
QUERY_BLOCK = 4096
"""Points a batch's global search asks the k-d tree about at once (its memory: k per point)."""


class BatchSearch:
    """The closest points to many points (:meth:`_closest_u`), a part of
    :class:`~surfaces.curve.Curve`, whose tables it reads."""

    closed: bool
    u_end: float
    window: int
    warm_start: bool
    global_searches: int
    _u_dense: NDArray
    _c_dense: NDArray
    _tree: Any
    _h_max: float
    _tol: float
    _knots: NDArray
    _table: NDArray
    _piece_of: Callable[[NDArray], NDArray]
    _last_u: tuple | None
    _warm_batch: dict[int, tuple]

    def _closest_u(self, p: NDArray, newton_steps: int, key=None) -> tuple[NDArray, tuple]:
        """Curve parameters of the closest points to the points p (K, 2), and the curve there
        (c_x, c_y, c'_x, c'_y, c''_x, c''_y): Newton from :meth:`_start_u_batch`.

        The same iteration as :meth:`_closest_scalar`, point by point: a point that has
        converged is evaluated once more, at its last u, and leaves the iteration (so converged
        points cost nothing while the rest converge). The last answer is kept under ``key``
        (the points' bytes): a path's trough, drive and heading law ask for the same points at
        every stage.
        """
        if key is not None and self._last_u is not None and self._last_u[0] == key:
            return self._last_u[1]
        u, parts = self._start_u_batch(p)
        px, py = p[:, 0], p[:, 1]
        h_max, tol = self._h_max, self._tol
        act: NDArray | None = None  # None: every point still iterates
        sub, prev = parts, np.zeros(len(p))  # the last moves (none yet)
        left = np.full(len(p), newton_steps)  # Newton steps left; clipped ones besides:
        extra = np.full(len(p), 2 * self.window)
        with np.errstate(divide="ignore", invalid="ignore"):  # once: a blown-up member is NaN
            for _ in range(newton_steps + 2 * self.window if newton_steps > 0 else 0):
                cx, cy, dx1, dy1, dx2, dy2 = sub
                qx, qy = (px, py) if act is None else (px[act], py[act])
                ex, ey = cx - qx, cy - qy
                F = dx1 * ex + dy1 * ey
                dF = dx1 * dx1 + dy1 * dy1 + dx2 * ex + dy2 * ey
                step = np.where(dF > 0, F / dF, 0.0)
                clipped = np.abs(step) > h_max
                np.minimum(np.maximum(step, -h_max, out=step), h_max, out=step)  # stay in the basin
                free = clipped & (extra > 0)
                extra -= free
                left -= ~free
                before = u if act is None else u[act]
                ua = before - step
                if self.closed:
                    ua = np.mod(ua, self.u_end)
                    moved = np.abs(step)
                else:
                    np.minimum(np.maximum(ua, 0.0, out=ua), self.u_end, out=ua)
                    moved = np.abs(ua - before)
                sub = self._eval_rows(ua)
                if act is None:
                    u, parts = ua, sub
                else:
                    u[act] = ua
                    for full, r in zip(parts, sub, strict=True):
                        full[act] = r
                quadratic = (moved <= 1e-3 * prev) & (prev < h_max)  # (a clipped step is not)
                done = (moved < tol) | (quadratic & (moved * moved * moved < tol * prev * prev))
                done |= left == 0
                if done.any():
                    going = ~done
                    act = np.flatnonzero(going) if act is None else act[going]
                    if act.size == 0:
                        break
                    sub, prev = tuple(r[going] for r in sub), moved[going]
                    left, extra = left[going], extra[going]
                else:
                    prev = moved
        result = (u, parts)
        if key is not None:
            self._last_u = (key, result)
        w = self._warm_batch.get(len(p))
        if w is not None:
            self._warm_batch[len(p)] = (u, w[1], w[2], parts)
        return result

    def _eval_rows(self, u: NDArray) -> tuple[NDArray, ...]:
        """(c_x, c_y, c'_x, c'_y, c''_x, c''_y) at u (1-D), by Horner on the spline's pieces."""
        k = self._piece_of(u)
        h = u - self._knots[k]
        ax, bx, cx, dx, ay, by, cy, dy = np.take(self._table, k, axis=1)
        return (
            ((ax * h + bx) * h + cx) * h + dx,
            ((ay * h + by) * h + cy) * h + dy,
            (3 * ax * h + 2 * bx) * h + cx,
            (3 * ay * h + 2 * by) * h + cy,
            6 * ax * h + 2 * bx,
            6 * ay * h + 2 * by,
        )

    def _start_u_batch(self, p: NDArray) -> tuple[NDArray, tuple]:
        """Where Newton starts for each of the points p (K, 2), with the curve there: as
        :meth:`_start_u` for one point, per point. The warm state is kept for batches of K
        points (a batch's stages ask with the same K); a point outside its trusted radius is
        searched globally again."""
        n = len(p)
        w = self._warm_batch.get(n)
        if w is None or not self.warm_start:
            u0, radius = self._global_batch(p)
            parts = self._eval_rows(u0)
            while len(self._warm_batch) >= WARM_SIZES:
                del self._warm_batch[next(iter(self._warm_batch))]  # the oldest size
            self._warm_batch[n] = (u0, p.copy(), radius, parts)
            return u0.copy(), tuple(r.copy() for r in parts)
        u_warm, anchors, radius, parts_warm = w
        with np.errstate(invalid="ignore"):  # a member that blew up compares False: warm
            ex, ey = p[:, 0] - anchors[:, 0], p[:, 1] - anchors[:, 1]
            cold = ex * ex + ey * ey >= radius * radius
        u0, parts = u_warm.copy(), tuple(r.copy() for r in parts_warm)
        if cold.any():
            k = np.nonzero(cold)[0]
            u0[k], radius[k] = self._global_batch(p[k])
            anchors[k] = p[k]
            for full, r in zip(parts, self._eval_rows(u0[k]), strict=True):
                full[k] = r
        return u0, parts

    def _global_batch(self, p: NDArray) -> tuple[NDArray, NDArray]:
        """(u of the nearest dense sample, the radius within which the nearest sample stays
        within the window of it) for each point: from the 2·window + 2 nearest samples (if
        none of them is beyond the window, the last one's distance bounds d_far from below), or,
        for a few points, from every sample (d_far exactly)."""
        self.global_searches += len(p)
        finite = np.isfinite(p).all(axis=1)
        if not finite.all():  # a batch member that blew up: no closest point (u = 0, untrusted)
            u, radius = np.zeros(len(p)), np.zeros(len(p))
            if finite.any():
                u[finite], radius[finite] = self._global_batch(p[finite])
            return u, radius
        m = len(self._u_dense)
        if len(p) * m <= BRUTE_FORCE:  # a few points: every sample (the tree costs more)
            cd = self._c_dense
            d2 = (p[:, :1] - cd[:, 0]) ** 2 + (p[:, 1:] - cd[:, 1]) ** 2
            i = np.argmin(d2, axis=1)
            gap = np.abs(np.arange(m) - i[:, None])
            if self.closed:
                gap = np.minimum(gap, m - 1 - gap)
            d_far = np.sqrt(np.where(gap > self.window, d2, np.inf).min(axis=1))
            radius = 0.5 * (d_far - np.sqrt(d2[np.arange(len(p)), i]))
            return self._u_dense[i], np.where(np.isfinite(radius), radius, 0.0)
        # the nearest k: if none of them is beyond the window, every sample beyond it is farther
        # than the k-th (a lower bound of d_far, so a radius that still holds); k at most
        # NEIGHBOURS (a nearly straight path of 500 waypoints has a window of ~8,000 samples)
        # and the points asked in blocks: time and memory bounded for any curve
        k = min(2 * self.window + 2, m, NEIGHBOURS)
        dist, idx = np.empty((len(p), k)), np.empty((len(p), k), dtype=np.intp)
        for a in range(0, len(p), QUERY_BLOCK):
            d, i = self._tree.query(p[a : a + QUERY_BLOCK], k=k)
            dist[a : a + QUERY_BLOCK] = np.reshape(d, (-1, k))
            idx[a : a + QUERY_BLOCK] = np.reshape(i, (-1, k))
        idx = np.minimum(idx, m - 1)
        gap = np.abs(idx - idx[:, :1])  # (a point that is not finite has no neighbours: index m)
        if self.closed:
            gap = np.minimum(gap, m - 1 - gap)
        beyond = gap > self.window
        first = np.argmax(beyond, axis=1)
        d_far = np.where(beyond.any(axis=1), dist[np.arange(len(p)), first], dist[:, -1])
        radius = 0.5 * (d_far - dist[:, 0])
        return self._u_dense[idx[:, 0]], np.where(np.isfinite(radius), radius, 0.0)
