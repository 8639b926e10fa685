"""A smooth planar curve through waypoints, and the closest point on it to any point.

The curve is a cubic spline in the cumulative chord length u of the waypoints (periodic when
closed). The closest point to p is found from a dense sampling (a k-d tree) refined by Newton's
method on c'(u)·(c(u) − p) = 0, so the distance is that of the smooth curve, not of a polyline.
Both the one-point path (plain floats, for the live loop) and the batch path start Newton from
the last answer wherever a bound certifies that it gives the global search's answer.

The batch path's search is :class:`surfaces.curve_batch.BatchSearch`'s. The file is long because
the one-point path and the curve's tables (the pieces, the dense samples, the arc-length spline)
must agree to rounding and are read together.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.spatial
from numpy.typing import NDArray

from surfaces.curve_batch import NEIGHBOURS as NEIGHBOURS
from surfaces.curve_batch import BatchSearch

_SAMPLES_PER_SEGMENT = 64
WINDOW = 8
"""The fewest dense samples either side of the nearest one that count as its stretch of the
curve (see :meth:`Curve._start_u`); a curve's own window spans ±half its least radius of
curvature (:attr:`Curve.window`)."""
HEADER = 20
"""Numbers in a curve's header for the compiled loop (:meth:`Curve.kernel_tables`)."""
CHUNK = 16
"""Dense samples per bounding circle of the compiled loop's global search."""


@dataclass(frozen=True)
class ClosestPoint:
    """Closest points c(p) on a curve, with what the path terms need; arrays like p."""

    x: NDArray
    y: NDArray
    s: NDArray
    """Arc length from the curve's start to the closest point."""
    tx: NDArray
    ty: NDArray
    """Unit tangent at the closest point."""
    arc_gradient_scale: NDArray
    """|∇s| along t: |c'|² / (|c'|² + c''·(c − p)), capped to [0, 2]; 0 past an open end."""


MIN_SPACING = 1e-3
"""The closest two consecutive waypoints may be (closer, the closest point is ill-posed)."""


class PieceIndex:
    """The piece of a piecewise polynomial holding each u, as ``bisect_right(knots, u) − 1``
    clipped to the pieces, for arrays of u: a table over cells no longer than a quarter of the
    shortest piece (so a cell holds at most one knot) and one comparison with the next knot.
    ``np.searchsorted`` costs ~40 ns a point here; this costs a few."""

    MAX_CELLS = 1 << 20

    def __init__(self, knots: NDArray):
        self.knots = np.asarray(knots, dtype=float)
        self.last = len(self.knots) - 2
        span = float(self.knots[-1] - self.knots[0])
        cell = 0.25 * float(np.min(np.diff(self.knots)))
        self.count = int(span / cell) + 2 if span / cell < self.MAX_CELLS else 0
        if self.count:
            self.start, self.inv_cell = float(self.knots[0]), 1.0 / cell
            # each cell's piece from just before its left edge, so that rounding in the cell's
            # number can only leave the piece one short (which the comparison below fixes)
            at = self.start + (np.arange(self.count) - 1e-6) * cell
            table = np.searchsorted(self.knots, at, side="right") - 1
            self.table = np.clip(table, 0, self.last)
            self.next = np.append(self.knots[1:-1], np.inf)  # the last piece runs on

    def __call__(self, u: NDArray) -> NDArray:
        if not self.count:
            k = np.searchsorted(self.knots, u, side="right") - 1
            return np.clip(k, 0, self.last, out=k)
        with np.errstate(invalid="ignore"):
            j = ((u - self.start) * self.inv_cell).astype(np.intp)
        # (np.minimum/np.maximum: np.clip's wrapper costs ~10 µs a call, in a hot loop)
        np.minimum(np.maximum(j, 0, out=j), self.count - 1, out=j)
        k = self.table[j]
        k += u >= self.next[k]
        return k


class Curve(BatchSearch):
    """A C² cubic spline through ``waypoints`` (K x 2), open or closed."""

    warm_start = True
    """One-point closest points start from the last answer where that is certified (False:
    always the global search; the benchmark's baseline)."""

    def __init__(self, waypoints: NDArray, closed: bool = False):
        P = np.asarray(waypoints, dtype=float)
        if P.ndim != 2 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
            raise ValueError("waypoints must be a list of finite (x, y) pairs")
        if closed and len(P) >= 2 and np.allclose(P[0], P[-1]):
            P = P[:-1]
        need = 3 if closed else 2
        if len(P) < need:
            raise ValueError(
                f"waypoints: {len(P)} distinct points given; a {'closed' if closed else 'open'} "
                f"path needs at least {need}"
            )
        if closed:
            P = np.vstack([P, P[:1]])
        chord = np.linalg.norm(np.diff(P, axis=0), axis=1)
        if np.any(chord < 1e-9):
            raise ValueError("waypoints: two consecutive waypoints coincide")
        if np.any(chord < MIN_SPACING):
            raise ValueError(
                f"waypoints: two consecutive waypoints are closer than {MIN_SPACING:g}"
            )
        u = np.concatenate([[0.0], np.cumsum(chord)])
        self.closed = closed
        self.waypoints = P
        self.u_end = float(u[-1])
        bc = "periodic" if closed else "not-a-knot" if len(P) > 3 else "natural"
        self._spline = scipy.interpolate.CubicSpline(u, P, bc_type=bc, axis=0)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        # Dense samples: a k-d tree for the first guess and the arc-length table s(u).
        m = _SAMPLES_PER_SEGMENT * (len(P) - 1) + 1
        self._u_dense = np.linspace(0.0, self.u_end, m)
        self._c_dense = self._spline(self._u_dense)
        self._tree = scipy.spatial.cKDTree(self._c_dense)
        tangent = self._d1(self._u_dense)
        speed = np.linalg.norm(tangent, axis=1)
        unit = tangent / np.maximum(speed, 1e-300)[:, None]
        if speed.min() <= 1e-9 * chord.max() or np.min(np.sum(unit[1:] * unit[:-1], 1)) < 0:
            raise ValueError(
                "waypoints: the curve turns back on itself (a cusp, e.g. a closed curve "
                "through points on one line); move a waypoint off the line"
            )
        # s(u): Simpson-accurate arc length on the dense grid, then a spline in u
        # the window: dense samples spanning half the least radius of curvature each way, over
        # which the curve turns by less than a radian in all (so that the distance from any
        # point has one minimum on it, as on a circular arc turning less than half a turn)
        bend = self._d2(self._u_dense)
        cross = np.abs(tangent[:, 0] * bend[:, 1] - tangent[:, 1] * bend[:, 0])
        kappa_max = float(np.max(cross / speed**3))
        spacing = float(np.max(speed)) * float(self._u_dense[1] - self._u_dense[0])
        half = 0.5 / kappa_max / spacing if kappa_max > 0 else math.inf
        self.window = int(max(WINDOW, min(half, (m - 1) // 4)))
        """Dense samples either side of the nearest one that count as its stretch."""
        mid = np.linalg.norm(self._d1(0.5 * (self._u_dense[1:] + self._u_dense[:-1])), axis=1)
        ds = np.diff(self._u_dense) * (speed[:-1] + 4 * mid + speed[1:]) / 6
        s = np.concatenate([[0.0], np.cumsum(ds)])
        self._s = scipy.interpolate.CubicSpline(self._u_dense, s)
        self.length = float(s[-1])
        self._s_dense = s
        self._last: tuple | None = None
        self._last_u: tuple | None = None
        self._knots = np.array(self._spline.x)
        self._piece_of = PieceIndex(self._knots)
        self._coef = np.array(self._spline.c)
        # rows (a_x, b_x, c_x, d_x, a_y, b_y, c_y, d_y) by piece, for the batch's Newton loop
        self._table = np.ascontiguousarray(np.transpose(self._coef, (2, 0, 1)).reshape(8, -1))
        # plain lists for the one-point path: coef_list[k][axis] = (a, b, c, d) of piece k
        self._knots_list = self._knots.tolist()
        self._coef_list = np.transpose(self._coef, (1, 2, 0)).tolist()
        # piece k as one flat tuple (a_x, b_x, c_x, d_x, a_y, b_y, c_y, d_y) for the Newton loop
        self._pieces = [tuple(px_ + py_) for px_, py_ in self._coef_list]
        self._last_scalar: tuple | None = None
        self._h_max = float(self._u_dense[1] - self._u_dense[0])
        self._tol = 1e-13 * (1.0 + self.u_end)
        """Newton has converged when u moves less than this (:meth:`_closest_scalar`)."""
        # s(u) in plain floats for one point: its knots and the pieces' (a, b, c, d)
        self._s_knots = np.asarray(self._s.x).tolist()
        self._s_dense_list = s.tolist()
        self._u_dense_list = self._u_dense.tolist()
        self._s_coef = np.asarray(self._s.c).T.tolist()
        self._s_piece_of = PieceIndex(self._s.x)
        self._s_knots_array = np.asarray(self._s.x, dtype=float)
        self._s_table = np.ascontiguousarray(self._s.c, dtype=float)
        start_tangent = self._d1(0.0)
        self._t0 = (start_tangent / np.linalg.norm(start_tangent)).tolist()
        self._near: tuple | None = None
        """(x0, y0, radius, i0, d_far): for any point within radius of (x0, y0) the nearest
        dense sample is within the window of i0, and every sample outside that window is at
        least d_far from (x0, y0) (see :meth:`_start_u`)."""
        self._warm_u: tuple | None = None
        self.global_searches = 0
        """How many closest points were searched globally (the rest started warm)."""
        self.recertified = 0
        """How many warm starts the check within the window trusted (:meth:`_start_u`)."""
        self._warm_batch: dict[int, tuple] = {}
        """(u, anchors, radii, the curve at u) of the last batch of K points, by K, for the
        last few sizes (see :meth:`_start_u_batch`): a batch's stages ask with its size, a
        check of its outcomes with another."""

    def kernel_tables(self) -> tuple[NDArray, NDArray]:
        """The curve as numbers for a compiled closest point (:mod:`dynamics.compiled`): a
        header of :data:`HEADER` numbers (offsets into the second array) and one flat array of
        the knots, the pieces' (a_x, b_x, c_x, d_x, a_y, b_y, c_y, d_y), the dense samples'
        (x, y, u), the arc-length spline's knots and its pieces' (a, b, c, d), and a bounding
        circle (x, y, r) of each :data:`CHUNK` dense samples in a row and of each CHUNK² (the
        global search skips those that cannot hold a nearer sample). The same search, windows
        and Newton iteration as :meth:`_closest_scalar` read them."""
        knots, pieces = self._knots, np.array(self._pieces, dtype=float)
        dense = np.column_stack([self._c_dense, self._u_dense])
        s_knots, s_coef = np.asarray(self._s.x, dtype=float), np.asarray(self._s.c).T

        def circles(size: int) -> NDArray:
            out = []
            for a in range(0, len(dense), size):
                pts = self._c_dense[a : a + size]
                centre = pts.mean(axis=0)
                r = float(np.max(np.hypot(*(pts - centre).T)))
                out.append((*centre, r * (1.0 + 1e-9) + 1e-12))  # (rounded up)
            return np.array(out, dtype=float).ravel()

        parts = [knots, pieces.ravel(), dense.ravel(), s_knots, s_coef.ravel()]
        parts += [circles(CHUNK), circles(CHUNK * CHUNK)]
        offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
        (x0, y0), (t0x, t0y) = self.waypoints[0], self._t0
        header = np.zeros(HEADER)
        sizes = (len(knots), offsets[0], offsets[1], len(dense), offsets[2])
        arc = (len(s_knots), offsets[3], offsets[4], x0, y0, t0x, t0y)
        shape = (float(self.closed), self.u_end, self.window, self._h_max, self._tol)
        header[:17] = (*shape, *sizes, *arc)
        header[17:20] = CHUNK, offsets[5], offsets[6]
        return header, np.concatenate(parts)

    def point_at_arc(self, s: float) -> tuple[float, float]:
        """The point at arc length s from the start (clamped to [0, length]), in plain floats
        (movers ask at every step)."""
        s = min(max(float(s), 0.0), self.length)
        sd, ud = self._s_dense_list, self._u_dense_list
        k = min(max(bisect.bisect_left(sd, s), 1), len(ud) - 1)
        s0, s1 = sd[k - 1], sd[k]
        u = ud[k - 1] + (ud[k] - ud[k - 1]) * ((s - s0) / (s1 - s0) if s1 > s0 else 0.0)
        for _ in range(3):  # Newton on s(u) = s from the linear guess
            _, _, dx1, dy1 = self._piece_at(u)
            u -= (self._arc_scalar_u(u) - s) / max(math.hypot(dx1, dy1), 1e-12)
        x, y, _, _ = self._piece_at(min(max(u, 0.0), self.u_end))
        return x, y

    def points_at_arc(self, s: NDArray) -> NDArray:
        """:meth:`point_at_arc` of each of the arc lengths ``s`` (1-D), as (len, 2): the same
        steps in numpy (a fleet's movers, at every step of a call at once)."""
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        sd, ud = self._s_dense, self._u_dense
        k = np.minimum(np.maximum(np.searchsorted(sd, s, side="left"), 1), len(ud) - 1)
        s0, s1 = sd[k - 1], sd[k]
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.where(s1 > s0, (s - s0) / (s1 - s0), 0.0)
        u = ud[k - 1] + (ud[k] - ud[k - 1]) * frac
        knots, last, s_knots = self._knots, len(self._knots) - 2, self._s_knots_array
        for step in range(4):  # three Newton steps on s(u) = s, then the point
            j = np.minimum(np.maximum(np.searchsorted(knots, u, side="right") - 1, 0), last)
            h = u - knots[j]
            ax, bx, cx, dx, ay, by, cy, dy = np.take(self._table, j, axis=1)
            if step == 3:
                return np.stack(
                    [((ax * h + bx) * h + cx) * h + dx, ((ay * h + by) * h + cy) * h + dy], axis=1
                )
            dx1 = (3 * ax * h + 2 * bx) * h + cx
            dy1 = (3 * ay * h + 2 * by) * h + cy
            js = np.searchsorted(s_knots, u, side="right") - 1
            js = np.minimum(np.maximum(js, 0), len(s_knots) - 2)
            hs = u - s_knots[js]
            a, b, c, d = np.take(self._s_table, js, axis=1)
            arc = ((a * hs + b) * hs + c) * hs + d
            u = u - (arc - s) / np.maximum(np.hypot(dx1, dy1), 1e-12)
            if step == 2:
                u = np.minimum(np.maximum(u, 0.0), self.u_end)
        raise AssertionError  # (the loop returns)

    def _piece_at(self, u: float) -> tuple[float, float, float, float]:
        """(c_x, c_y, c'_x, c'_y) at u, in plain floats."""
        knots = self._knots_list
        k = min(max(bisect.bisect_right(knots, u) - 1, 0), len(knots) - 2)
        h = u - knots[k]
        ax, bx, cx, dx, ay, by, cy, dy = self._pieces[k]
        return (
            ((ax * h + bx) * h + cx) * h + dx,
            ((ay * h + by) * h + cy) * h + dy,
            (3 * ax * h + 2 * bx) * h + cx,
            (3 * ay * h + 2 * by) * h + cy,
        )

    def u_short_of(self, s: float) -> float:
        """A u below which the arc length is certainly less than s: the last dense sample more
        than 0.01 short of s (between samples the arc-length spline strays far less)."""
        k = bisect.bisect_left(self._s_dense_list, s - 0.01)
        return self._u_dense_list[max(k - 1, 0)]

    def _arc_scalar_u(self, u: float) -> float:
        """s(u) on the curve itself (no extension behind an open start), in plain floats."""
        knots = self._s_knots
        k = min(max(bisect.bisect_right(knots, u) - 1, 0), len(knots) - 2)
        h = u - knots[k]
        a, b, c, d = self._s_coef[k]
        return ((a * h + b) * h + c) * h + d

    def points(self, count: int = 200) -> NDArray:
        """``count`` points along the curve, (count, 2), for drawing."""
        return self._spline(np.linspace(0.0, self.u_end, count))

    def _arc(self, u: NDArray, p: NDArray) -> NDArray:
        """Arc length of the closest point; behind an open curve's start it runs on, negative,
        along the start's tangent (so the drive pushes onto the path from behind)."""
        u = np.asarray(u, dtype=float).reshape(-1)
        k = self._s_piece_of(u)
        h = u - self._s_piece_of.knots[k]
        a, b, c, d = np.take(self._s_table, k, axis=1)
        s = ((a * h + b) * h + c) * h + d  # as :meth:`_arc_scalar_u`, point by point
        if not self.closed:
            behind = np.asarray(u).reshape(-1) <= 0.0
            if np.any(behind):
                c0, t0 = self.waypoints[0], self._d1(0.0)
                t0 = t0 / np.linalg.norm(t0)
                s = np.where(behind, (p - c0) @ t0, s)
        return s

    def _arc_scalar(self, u: float, px: float, py: float) -> float:
        """:meth:`_arc` for one point, in plain floats."""
        if not self.closed and u <= 0.0:
            (x0, y0), (tx, ty) = self.waypoints[0], self._t0
            return float((px - x0) * tx + (py - y0) * ty)
        return self._arc_scalar_u(u)

    def _start_u(self, px: float, py: float) -> float | tuple:
        """Where Newton starts for (px, py): the last answer (u, with the curve there) when it
        can be trusted, else the nearest of the dense samples (the global search, as
        :meth:`closest` does).

        A global search at p0 also finds d_far, the distance to the nearest sample more than
        :attr:`window` samples from the nearest one, i0. Each sample's distance is 1-Lipschitz in
        p, so within (d_far − d_near)/2 of p0 the nearest sample stays within the window: the last
        answer (from that stretch of the curve) starts Newton in the same basin, and it converges
        to the same point. Farther from p0, the samples outside the window are still at least
        d_far − |p − p0| away: if the nearest sample within the window is nearer than that, the
        nearest of all is still in the window, and p becomes the anchor (with that bound as its
        d_far) without a global search: a far start, whose radius is tiny, costs 2·window + 1
        distances a stage, not all of them. Near a crossing of the curve with itself, or after a
        jump, neither holds, and the global search runs again.
        """
        near, warm = self._near, self._warm_u
        if near is not None and warm is not None and self.warm_start:
            x0, y0, r, i0, d_far = near
            dx, dy = px - x0, py - y0
            dd = dx * dx + dy * dy
            if dd < r * r:
                return warm
            bound = d_far - math.sqrt(dd)  # the least distance outside the window about i0
            if bound > 0.0:
                idx = np.arange(i0 - self.window, i0 + self.window + 1)
                idx = (
                    idx % len(self._c_dense)
                    if self.closed
                    else idx[(idx >= 0) & (idx < len(self._c_dense))]
                )
                cd = self._c_dense[idx]
                d_in = math.sqrt(float(((cd[:, 0] - px) ** 2 + (cd[:, 1] - py) ** 2).min()))
                if d_in < bound:
                    self.recertified += 1
                    self._near = (px, py, 0.5 * (bound - d_in), i0, bound)
                    return warm
        self.global_searches += 1
        cd = self._c_dense
        d2 = (cd[:, 0] - px) ** 2 + (cd[:, 1] - py) ** 2
        i = int(np.argmin(d2))
        m = len(d2)
        away = np.ones(m, dtype=bool)
        idx = np.arange(i - self.window, i + self.window + 1)
        away[idx % m if self.closed else idx[(idx >= 0) & (idx < m)]] = False
        d_far = math.sqrt(float(d2[away].min())) if away.any() else math.inf
        self._near = (px, py, 0.5 * (d_far - math.sqrt(float(d2[i]))), i, d_far)
        return float(self._u_dense[i])

    def unique_radius(self, px: float, py: float) -> float:
        """A radius about (px, py) within which the closest point stays on one stretch of the
        curve (the one Newton converges on from the nearest dense sample, see
        :meth:`_start_u`): there it moves continuously, and so do a path's terms."""
        return float(self._global_batch(np.array([[px, py]], dtype=float))[1][0])

    def closest_global(self, px: float, py: float) -> tuple[float, ...]:
        """:meth:`_closest_scalar`'s answer from a global search (no warm start): for tests."""
        self._near = self._warm_u = self._last_scalar = None
        return self._closest_scalar(px, py, 6)

    def _closest_scalar(self, px: float, py: float, newton_steps: int):
        """The same computation as :meth:`closest` for one point, in plain floats.

        Newton on c'(u)·(c(u) − p) = 0, each step at most one dense spacing (it stays in the
        basin the search found): ``newton_steps`` steps, and besides them up to two windows of
        clipped ones (the closest point can run far along the stretch where the distance is
        flat, near a centre of curvature). It has converged when u moves less than the
        tolerance, or when it converges quadratically (|Δu_n| ≤ 10⁻³ |Δu_{n−1}|, neither step
        clipped) and the next error, ≈ |Δu_n|³/|Δu_{n−1}|², is below it; then the curve is
        evaluated once more, at the last u. A warm start reuses the curve as
        evaluated at the last answer, so its first step costs no evaluation of the spline.
        """
        if self._last_scalar is not None and self._last_scalar[0] == (px, py, newton_steps):
            return self._last_scalar[1]
        knots, pieces = self._knots_list, self._pieces
        start = self._start_u(px, py)
        u, at = start if isinstance(start, tuple) else (start, None)
        h_max = self._h_max
        last = len(knots) - 2
        closed, u_end = self.closed, self.u_end
        tol = self._tol
        bisect_right = bisect.bisect_right
        left, extra = newton_steps, 2 * self.window  # Newton steps; clipped ones besides
        final = False
        prev = 0.0  # the last move (none yet: the quadratic test cannot pass)
        while True:
            if at is not None:  # the curve at this u is known (a warm start, or u unchanged)
                cx, cy, dx1, dy1, dx2, dy2 = at
                at = None
            else:  # c(u), c'(u), c''(u) by Horner on the spline's piece (inline: the hot loop)
                k = bisect_right(knots, u) - 1
                k = 0 if k < 0 else last if k > last else k
                h = u - knots[k]
                ax, bx, cx_, dx_, ay, by, cy_, dy_ = pieces[k]
                cx = ((ax * h + bx) * h + cx_) * h + dx_
                cy = ((ay * h + by) * h + cy_) * h + dy_
                dx1 = (3 * ax * h + 2 * bx) * h + cx_
                dy1 = (3 * ay * h + 2 * by) * h + cy_
                dx2 = 6 * ax * h + 2 * bx
                dy2 = 6 * ay * h + 2 * by
            if final or left == 0:
                break
            ex, ey = cx - px, cy - py
            F = dx1 * ex + dy1 * ey
            dF = dx1 * dx1 + dy1 * dy1 + dx2 * ex + dy2 * ey
            step = F / dF if dF > 0 else 0.0
            if step > h_max or step < -h_max:  # a long way to go along the stretch
                step = h_max if step > 0 else -h_max
                if extra:
                    extra -= 1
                else:
                    left -= 1
            else:
                left -= 1
            if closed:
                u = (u - step) % u_end
                moved = abs(step)
            else:
                new = u - step
                new = 0.0 if new < 0.0 else u_end if new > u_end else new
                moved, u = abs(new - u), new
            if moved == 0.0:  # held at an end (or F = 0): the curve there is the one just found
                break
            if moved < tol or (
                moved <= 1e-3 * prev and prev < h_max and moved**3 < tol * prev * prev
            ):
                final = True  # converged: one more evaluation, at this u
            prev = moved
        speed2 = dx1 * dx1 + dy1 * dy1
        denom = speed2 + dx2 * (cx - px) + dy2 * (cy - py)
        scale = speed2 / denom if denom > 0.5 * speed2 else 2.0
        if not self.closed:
            if u >= self.u_end:
                scale = 0.0  # past the far end the drive stops: the path ends there
            elif u <= 0.0:
                scale = 1.0  # behind the start, s runs on along the start's tangent
        speed = math.sqrt(speed2)
        tx, ty = dx1 / speed, dy1 / speed
        curvature = (dx1 * dy2 - dy1 * dx2) / (speed2 * speed)
        offset = (px - cx) * -ty + (py - cy) * tx  # along the left normal (−t_y, t_x)
        result = (u, cx, cy, tx, ty, scale, curvature, offset)
        self._last_scalar = ((px, py, newton_steps), result)
        self._warm_u = (u, (cx, cy, dx1, dy1, dx2, dy2))
        return result

    def nearest_at(self, px: float, py: float) -> tuple[float, ...]:
        """(u, c_x, c_y, t_x, t_y, arc_gradient_scale, curvature, offset) of the closest point
        to one point, in plain floats; the last answer is kept (a path's terms ask in turn)."""
        last = self._last_scalar
        if last is not None and last[0] == (px, py, 6):
            return last[1]
        return self._closest_scalar(px, py, 6)

    def arc_of(self, u: float, px: float, py: float) -> float:
        """Arc length s at the closest point's u (from :meth:`nearest_at`) to (px, py)."""
        return self._arc_scalar(u, px, py)

    def closest_at(self, px: float, py: float) -> tuple[float, float, float, float, float]:
        """(c_x, c_y, t_x, t_y, arc_gradient_scale) for one point, in plain floats."""
        return self._closest_scalar(px, py, 6)[1:6]

    def arc_at(self, px: float, py: float) -> float:
        """Arc length s of the closest point to one point (as :meth:`closest`'s ``s``)."""
        return self._arc_scalar(self._closest_scalar(px, py, 6)[0], px, py)

    def frame_at(self, px: float, py: float) -> tuple[float, float, float, float, bool]:
        """(t_x, t_y, curvature, signed offset, directed) at the closest point to (px, py).

        The offset is positive to the left of the direction of travel (the normal (−t_y, t_x)).
        Past the far end of an open curve the frame is the end's: its tangent, no curvature, the
        offset from the line along it; ``directed`` is False there (the end may be reached going
        either way). The frame is continuous across the end: no direction jumps there (aiming
        at the end point would turn the heading half a turn as the vehicle rolls over it).
        """
        r = self._closest_scalar(px, py, 6)
        if not self.closed and r[0] >= self.u_end:
            return r[3], r[4], 0.0, r[7], False
        return r[3], r[4], r[6], r[7], True

    def frames(self, x: NDArray, y: NDArray, newton_steps: int = 6):
        """:meth:`frame_at` for arrays of points: (t_x, t_y, curvature, offset, directed)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        key = (x.tobytes(), y.tobytes(), x.shape)
        x, y = x.ravel(), y.ravel()
        p = np.stack([x, y], axis=1)
        u, (cx, cy, dx1, dy1, dx2, dy2) = self._closest_u(
            p, newton_steps, key if newton_steps == 6 else None
        )
        speed = np.sqrt(dx1 * dx1 + dy1 * dy1)
        tx, ty = dx1 / speed, dy1 / speed
        kappa = (dx1 * dy2 - dy1 * dx2) / speed**3
        offset = (x - cx) * -ty + (y - cy) * tx
        directed = np.ones(len(x), dtype=bool)
        if not self.closed:  # past the far end: the end's tangent, no curvature, either way
            end = u >= self.u_end
            kappa = np.where(end, 0.0, kappa)
            directed = ~end
        return tx, ty, kappa, offset, directed

    def closest(self, x: NDArray, y: NDArray, newton_steps: int = 6) -> ClosestPoint:
        """Closest points on the curve to the points (x, y) (any shape)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        key = (x.tobytes(), y.tobytes(), x.shape)
        if self._last is not None and self._last[0] == key:
            return self._last[1]  # the trough and the drive of one path ask for the same points
        shape = x.shape
        if x.size == 1:
            u, *vals = self._closest_scalar(float(x.ravel()[0]), float(y.ravel()[0]), newton_steps)
            vals = vals[:5]
            vals.insert(2, self._arc_scalar(u, float(x.ravel()[0]), float(y.ravel()[0])))
            result = ClosestPoint(*(np.full(shape, v) for v in vals))
            self._last = (key, result)
            return result
        p = np.stack([x.ravel(), y.ravel()], axis=1)
        u, (cx, cy, dx1, dy1, dx2, dy2) = self._closest_u(
            p, newton_steps, key if newton_steps == 6 else None
        )
        speed2 = dx1 * dx1 + dy1 * dy1
        denom = speed2 + dx2 * (cx - p[:, 0]) + dy2 * (cy - p[:, 1])
        scale = np.where(denom > 0.5 * speed2, speed2 / np.maximum(denom, 1e-300), 2.0)
        if not self.closed:
            scale = np.where(u >= self.u_end, 0.0, np.where(u <= 0.0, 1.0, scale))
        speed = np.sqrt(speed2)
        result = ClosestPoint(
            x=cx.reshape(shape),
            y=cy.reshape(shape),
            s=self._arc(u, p).reshape(shape),
            tx=(dx1 / speed).reshape(shape),
            ty=(dy1 / speed).reshape(shape),
            arc_gradient_scale=scale.reshape(shape),
        )
        self._last = (key, result)
        return result
