"""A smooth planar curve through waypoints, and the closest point on it to any point.

The curve is a cubic spline in the cumulative chord length u of the waypoints (periodic when
closed). The closest point to p is found from a dense sampling (a k-d tree) refined by Newton's
method on c'(u)·(c(u) − p) = 0, so the distance is that of the smooth curve, not of a polyline.
Both the one-point path (plain floats, for the live loop) and the batch path start Newton from
the last answer wherever a bound certifies that it gives the global search's answer.

The file is long because those paths must agree to rounding and share the curve's tables (the
pieces, the dense samples, the arc-length spline): apart, each would reach into the other's.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.spatial
from numpy.typing import NDArray

_SAMPLES_PER_SEGMENT = 64
WINDOW = 8
"""Dense samples either side of the last nearest one that a warm-started search scans."""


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


class Curve:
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
        mid = np.linalg.norm(self._d1(0.5 * (self._u_dense[1:] + self._u_dense[:-1])), axis=1)
        ds = np.diff(self._u_dense) * (speed[:-1] + 4 * mid + speed[1:]) / 6
        s = np.concatenate([[0.0], np.cumsum(ds)])
        self._s = scipy.interpolate.CubicSpline(self._u_dense, s)
        self.length = float(s[-1])
        self._s_dense = s
        self._last: tuple | None = None
        self._last_u: tuple | None = None
        self._knots = np.array(self._spline.x)
        self._coef = np.array(self._spline.c)
        # plain lists for the one-point path: coef_list[k][axis] = (a, b, c, d) of piece k
        self._knots_list = self._knots.tolist()
        self._coef_list = np.transpose(self._coef, (1, 2, 0)).tolist()
        # piece k as one flat tuple (a_x, b_x, c_x, d_x, a_y, b_y, c_y, d_y) for the Newton loop
        self._pieces = [tuple(px_ + py_) for px_, py_ in self._coef_list]
        self._last_scalar: tuple | None = None
        # s(u) in plain floats for one point: its knots and the pieces' (a, b, c, d)
        self._s_knots = np.asarray(self._s.x).tolist()
        self._s_dense_list = s.tolist()
        self._u_dense_list = self._u_dense.tolist()
        self._s_coef = np.asarray(self._s.c).T.tolist()
        start_tangent = self._d1(0.0)
        self._t0 = (start_tangent / np.linalg.norm(start_tangent)).tolist()
        self._near: tuple | None = None
        """(x0, y0, radius, i0): for any point within radius of (x0, y0) the nearest dense
        sample is within WINDOW samples of i0 (see :meth:`_start_u`)."""
        self._warm_u: float | None = None
        self.global_searches = 0
        """How many closest points were searched globally (the rest started warm)."""
        self._warm_batch: tuple | None = None
        """(K, u, anchors, radii) of the last batch of K points (see :meth:`_start_u_batch`)."""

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

    def _eval(self, u: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """c(u), c'(u), c''(u) by Horner on the spline's own pieces (faster than 3 calls)."""
        k = np.searchsorted(self._knots, u, side="right") - 1
        k = np.minimum(np.maximum(k, 0), len(self._knots) - 2)
        h = (u - self._knots[k])[:, None]
        a, b, c, d = self._coef[0, k], self._coef[1, k], self._coef[2, k], self._coef[3, k]
        pos = ((a * h + b) * h + c) * h + d
        d1 = (3 * a * h + 2 * b) * h + c
        d2 = 6 * a * h + 2 * b
        return pos, d1, d2

    def _arc(self, u: NDArray, p: NDArray) -> NDArray:
        """Arc length of the closest point; behind an open curve's start it runs on, negative,
        along the start's tangent (so the drive pushes onto the path from behind)."""
        s = np.asarray(self._s(u), dtype=float).reshape(-1)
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

    def _start_u(self, px: float, py: float) -> float:
        """Where Newton starts for (px, py): the last answer when it can be trusted, else the
        nearest of the dense samples (the global search, as :meth:`closest` does).

        A global search at p0 also finds d_far, the distance to the nearest sample more than
        WINDOW samples from the nearest one, i0. Each sample's distance is 1-Lipschitz in p, so
        within (d_far − d_near)/2 of p0 the nearest sample stays within WINDOW of i0: the last
        answer (from that stretch of the curve) starts Newton in the same basin, and it converges
        to the same point. Near a crossing of the curve with itself, or after a jump, the radius
        is small or exceeded, and the global search runs again.
        """
        near, warm = self._near, self._warm_u
        if near is not None and warm is not None and self.warm_start:
            x0, y0, r, _ = near
            dx, dy = px - x0, py - y0
            if dx * dx + dy * dy < r * r:
                return warm
        self.global_searches += 1
        cd = self._c_dense
        d2 = (cd[:, 0] - px) ** 2 + (cd[:, 1] - py) ** 2
        i = int(np.argmin(d2))
        m = len(d2)
        away = np.ones(m, dtype=bool)
        idx = np.arange(i - WINDOW, i + WINDOW + 1)
        away[idx % m if self.closed else idx[(idx >= 0) & (idx < m)]] = False
        d_far = math.sqrt(float(d2[away].min())) if away.any() else math.inf
        self._near = (px, py, 0.5 * (d_far - math.sqrt(float(d2[i]))), i)
        return float(self._u_dense[i])

    def closest_global(self, px: float, py: float) -> tuple[float, ...]:
        """:meth:`_closest_scalar`'s answer from a global search (no warm start): for tests."""
        self._near = self._warm_u = self._last_scalar = None
        return self._closest_scalar(px, py, 6)

    def _closest_scalar(self, px: float, py: float, newton_steps: int):
        """The same computation as :meth:`closest` for one point, in plain floats."""
        if self._last_scalar is not None and self._last_scalar[0] == (px, py, newton_steps):
            return self._last_scalar[1]
        knots, pieces = self._knots_list, self._pieces
        u = self._start_u(px, py)
        h_max = float(self._u_dense[1] - self._u_dense[0])
        last = len(knots) - 2
        closed, u_end = self.closed, self.u_end
        tol = 1e-13 * (1.0 + u_end)
        bisect_right = bisect.bisect_right
        steps = newton_steps
        for n in range(newton_steps + 1):
            # c(u), c'(u), c''(u) by Horner on the spline's piece (inline: this is the hot loop)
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
            if n == steps:
                break
            ex, ey = cx - px, cy - py
            F = dx1 * ex + dy1 * ey
            dF = dx1 * dx1 + dy1 * dy1 + dx2 * ex + dy2 * ey
            step = F / dF if dF > 0 else 0.0
            step = h_max if step > h_max else -h_max if step < -h_max else step
            u -= step
            u = u % u_end if closed else (0.0 if u < 0.0 else u_end if u > u_end else u)
            if abs(step) < tol:
                steps = n + 1  # converged: one more evaluation, at this u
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
        self._warm_u = u
        return result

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

    def _closest_u(self, p: NDArray, newton_steps: int, key=None) -> NDArray:
        """Curve parameters of the closest points to the points p (K, 2): k-d tree, Newton.

        The last answer is kept under ``key`` (the points' bytes): a path's trough, drive and
        heading law ask for the same points at every stage.
        """
        if key is not None and self._last_u is not None and self._last_u[0] == key:
            return self._last_u[1]
        u = self._start_u_batch(p)
        h = self._u_dense[1] - self._u_dense[0]
        for _ in range(newton_steps):
            c, d1, d2 = self._eval(u)
            diff = c - p
            F = np.einsum("ij,ij->i", d1, diff)
            dF = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", d2, diff)
            step = np.where(dF > 0, F / np.where(dF > 0, dF, 1.0), 0.0)
            u = u - np.clip(step, -h, h)  # stay in the basin the k-d tree found
            u = np.mod(u, self.u_end) if self.closed else np.clip(u, 0.0, self.u_end)
            if np.all(np.abs(step) < 1e-13 * (1.0 + self.u_end)):
                break
        if key is not None:
            self._last_u = (key, u)
        if self._warm_batch is not None and self._warm_batch[0] == len(p):
            self._warm_batch[1][:] = u
        return u

    def _start_u_batch(self, p: NDArray) -> NDArray:
        """Where Newton starts for each of the points p (K, 2): as :meth:`_start_u` for one
        point, per point. The warm state is kept for batches of K points (a batch's stages ask
        with the same K); a point outside its trusted radius is searched globally again."""
        n = len(p)
        w = self._warm_batch
        if w is None or w[0] != n or not self.warm_start:
            u0, radius = self._global_batch(p)
            self._warm_batch = (n, u0.copy(), p.copy(), radius)
            return u0
        _, u_warm, anchors, radius = w
        with np.errstate(invalid="ignore"):  # a member that blew up compares False: warm
            cold = np.hypot(p[:, 0] - anchors[:, 0], p[:, 1] - anchors[:, 1]) >= radius
        u0 = u_warm.copy()
        if cold.any():
            k = np.nonzero(cold)[0]
            u0[k], radius[k] = self._global_batch(p[k])
            anchors[k] = p[k]
        return u0

    def _global_batch(self, p: NDArray) -> tuple[NDArray, NDArray]:
        """(u of the nearest dense sample, the radius within which the nearest sample stays
        within WINDOW samples of it) for each point: from the 2·WINDOW + 2 nearest samples (if
        none of them is beyond the window, the last one's distance bounds d_far from below)."""
        self.global_searches += len(p)
        finite = np.isfinite(p).all(axis=1)
        if not finite.all():  # a batch member that blew up: no closest point (u = 0, untrusted)
            u, radius = np.zeros(len(p)), np.zeros(len(p))
            if finite.any():
                u[finite], radius[finite] = self._global_batch(p[finite])
            return u, radius
        m = len(self._u_dense)
        k = min(2 * WINDOW + 2, m)
        dist, idx = self._tree.query(p, k=k)
        dist, idx = dist.reshape(len(p), k), np.minimum(idx.reshape(len(p), k), m - 1)
        gap = np.abs(idx - idx[:, :1])  # (a point that is not finite has no neighbours: index m)
        if self.closed:
            gap = np.minimum(gap, m - 1 - gap)
        beyond = gap > WINDOW
        first = np.argmax(beyond, axis=1)
        d_far = np.where(beyond.any(axis=1), dist[np.arange(len(p)), first], dist[:, -1])
        radius = 0.5 * (d_far - dist[:, 0])
        return self._u_dense[idx[:, 0]], np.where(np.isfinite(radius), radius, 0.0)

    def frames(self, x: NDArray, y: NDArray, newton_steps: int = 6):
        """:meth:`frame_at` for arrays of points: (t_x, t_y, curvature, offset, directed)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        key = (x.tobytes(), y.tobytes(), x.shape)
        x, y = x.ravel(), y.ravel()
        p = np.stack([x, y], axis=1)
        u = self._closest_u(p, newton_steps, key if newton_steps == 6 else None)
        c, d1, d2 = self._eval(u)
        speed = np.sqrt(np.einsum("ij,ij->i", d1, d1))
        tx, ty = d1[:, 0] / speed, d1[:, 1] / speed
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        offset = (x - c[:, 0]) * -ty + (y - c[:, 1]) * tx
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
        u = self._closest_u(p, newton_steps, key if newton_steps == 6 else None)
        c, d1, d2 = self._eval(u)
        speed2 = np.einsum("ij,ij->i", d1, d1)
        denom = speed2 + np.einsum("ij,ij->i", d2, c - p)
        scale = np.where(denom > 0.5 * speed2, speed2 / np.maximum(denom, 1e-300), 2.0)
        if not self.closed:
            scale = np.where(u >= self.u_end, 0.0, np.where(u <= 0.0, 1.0, scale))
        t = d1 / np.sqrt(speed2)[:, None]
        result = ClosestPoint(
            x=c[:, 0].reshape(shape),
            y=c[:, 1].reshape(shape),
            s=self._arc(u, p).reshape(shape),
            tx=t[:, 0].reshape(shape),
            ty=t[:, 1].reshape(shape),
            arc_gradient_scale=scale.reshape(shape),
        )
        self._last = (key, result)
        return result
