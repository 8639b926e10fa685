"""A smooth planar curve through waypoints, and the closest point on it to any point.

The curve is a cubic spline in the cumulative chord length u of the waypoints (periodic when
closed). The closest point to p is found from a dense sampling (a k-d tree) refined by Newton's
method on c'(u)·(c(u) − p) = 0, so the distance is that of the smooth curve, not of a polyline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.spatial
from numpy.typing import NDArray

_SAMPLES_PER_SEGMENT = 64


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


class Curve:
    """A C² cubic spline through ``waypoints`` (K x 2), open or closed."""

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
        speed = np.linalg.norm(self._d1(self._u_dense), axis=1)
        # s(u): Simpson-accurate arc length on the dense grid, then a spline in u
        mid = np.linalg.norm(self._d1(0.5 * (self._u_dense[1:] + self._u_dense[:-1])), axis=1)
        ds = np.diff(self._u_dense) * (speed[:-1] + 4 * mid + speed[1:]) / 6
        s = np.concatenate([[0.0], np.cumsum(ds)])
        self._s = scipy.interpolate.CubicSpline(self._u_dense, s)
        self.length = float(s[-1])

    def points(self, count: int = 200) -> NDArray:
        """``count`` points along the curve, (count, 2), for drawing."""
        return self._spline(np.linspace(0.0, self.u_end, count))

    def closest(self, x: NDArray, y: NDArray, newton_steps: int = 8) -> ClosestPoint:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = x.shape
        p = np.stack([x.ravel(), y.ravel()], axis=1)
        _, idx = self._tree.query(p)
        u = self._u_dense[idx]
        h = self._u_dense[1] - self._u_dense[0]
        for _ in range(newton_steps):
            c, d1, d2 = self._spline(u), self._d1(u), self._d2(u)
            diff = c - p
            F = np.einsum("ij,ij->i", d1, diff)
            dF = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", d2, diff)
            step = np.where(dF > 0, F / np.where(dF > 0, dF, 1.0), 0.0)
            u = u - np.clip(step, -h, h)  # stay in the basin the k-d tree found
            if self.closed:
                u = np.mod(u, self.u_end)
            else:
                u = np.clip(u, 0.0, self.u_end)
        c, d1, d2 = self._spline(u), self._d1(u), self._d2(u)
        speed2 = np.einsum("ij,ij->i", d1, d1)
        denom = speed2 + np.einsum("ij,ij->i", d2, c - p)
        scale = np.where(denom > 0.5 * speed2, speed2 / np.maximum(denom, 1e-300), 2.0)
        if not self.closed:
            at_end = (u <= 0.0) | (u >= self.u_end)
            scale = np.where(at_end, 0.0, scale)
        t = d1 / np.sqrt(speed2)[:, None]
        return ClosestPoint(
            x=c[:, 0].reshape(shape),
            y=c[:, 1].reshape(shape),
            s=self._s(u).reshape(shape),
            tx=t[:, 0].reshape(shape),
            ty=t[:, 1].reshape(shape),
            arc_gradient_scale=scale.reshape(shape),
        )
