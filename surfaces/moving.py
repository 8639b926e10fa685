"""Obstacles that move: keep-out barriers whose centres change with time.

A :class:`Mover` is a scenario term: a keep-out barrier (the profile of
:class:`surfaces.terms.BarrierObstacle`) whose centre moves at a constant velocity or along a
path. :class:`MovingBarriers` is the term a simulation adds to a surface for everything that
moves (movers, and other vehicles seen as obstacles): a set of barrier centres it updates
between steps, evaluated like any other term. The surface is frozen during a step (zero-order
hold), so within a step it is an ordinary static surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from surfaces.terms import as_xy, barrier_profile, require_positive, shared_curve


@dataclass(frozen=True)
class Mover:
    """A keep-out barrier of radius R moving with velocity (v_x, v_y), or along waypoints.

    With waypoints the centre runs along the smooth path through them at ``speed``, back and
    forth along an open path, round and round a closed one; (x_o, y_o) and (v_x, v_y) are then
    unused.
    """

    x_o: float = 0.0
    y_o: float = 0.0
    v_x: float = 0.0
    v_y: float = 0.0
    waypoints: tuple[tuple[float, float], ...] = ()
    closed: bool = False
    speed: float = 1.0
    radius: float = 1.0
    width: float = 1.0
    strength: float = 1.0

    kind: ClassVar[str] = "mover"

    def __post_init__(self) -> None:
        require_positive(self, "radius", "width", "strength")
        if self.waypoints and len(self.waypoints) < 2:
            raise ValueError(f"Mover.waypoints: {len(self.waypoints)} given, need at least 2")
        object.__setattr__(self, "waypoints", tuple(tuple(map(float, p)) for p in self.waypoints))
        if self.waypoints:
            shared_curve(self.waypoints, self.closed)  # a path that cannot be made fails here

    def centre(self, t: float) -> tuple[float, float]:
        """Where the centre is at time t."""
        if not self.waypoints:
            return self.x_o + self.v_x * t, self.y_o + self.v_y * t
        curve = self.__dict__.get("_curve")  # kept: the live loop asks at every step
        if curve is None:
            curve = shared_curve(self.waypoints, self.closed)
            object.__setattr__(self, "_curve", curve)
        length = curve.length
        s = self.speed * t
        if self.closed:
            s = s % length
        else:  # back and forth
            s = s % (2 * length)
            s = s if s <= length else 2 * length - s
        return curve.point_at_arc(s)

    def centres(self, t: NDArray) -> NDArray:
        """:meth:`centre` at each of the times ``t`` (1-D), as (len, 2)."""
        t = np.asarray(t, dtype=float)
        if not self.waypoints:
            return np.stack([self.x_o + self.v_x * t, self.y_o + self.v_y * t], axis=1)
        self.centre(0.0)  # keeps the curve
        curve = self.__dict__["_curve"]
        length = curve.length
        s = self.speed * t
        if self.closed:
            s = np.mod(s, length)
        else:  # back and forth
            s = np.mod(s, 2 * length)
            s = np.where(s <= length, s, 2 * length - s)
        return curve.points_at_arc(s)

    def __getstate__(self) -> dict:
        """Pickled without its curve (rebuilt from the waypoints)."""
        state = dict(self.__dict__)
        state.pop("_curve", None)
        return state

    # a mover is not a static term: a surface at time t holds its barrier at centre(t)
    def value(self, x, y):
        raise TypeError("a Mover moves: evaluate it through MovingBarriers at a time")

    gradient = value


NEAR = 0.5
"""How far (m) a point may be from where :meth:`MovingBarriers.gradient_at` last listed the
barriers in reach before it lists them again (a step's RK4 stages stay within a few cm)."""


class MovingBarriers:
    """Keep-out barriers at centres set between steps (movers and other vehicles).

    Not a frozen term: a simulation owns one per vehicle and calls :meth:`set` before each step.
    Equality is identity, so two of them are never confused in a surface.
    """

    kind: ClassVar[str] = "moving"

    def __init__(self, radius, width, strength):
        self.radius = np.atleast_1d(np.asarray(radius, dtype=float))
        self.width = np.atleast_1d(np.asarray(width, dtype=float))
        self.strength = np.atleast_1d(np.asarray(strength, dtype=float))
        self._shape = (self.radius.tolist(), self.width.tolist(), self.strength.tolist())
        self._points: list[tuple[float, float]] = [(0.0, 0.0)] * len(self.radius)
        """The centres as (x, y) floats: what the live loop sets and reads."""
        self._centres: NDArray | None = None
        self._near: tuple | None = None
        """(x0, y0, the barriers that can reach within NEAR of (x0, y0)) for gradient_at."""

    def set(self, centres: NDArray) -> None:
        c = np.asarray(centres, dtype=float).reshape(len(self.radius), 2)
        self.set_points([(x, y) for x, y in c.tolist()])

    def set_points(self, points: list[tuple[float, float]]) -> None:
        """:meth:`set` from (x, y) pairs of floats (the live loop's path: no numpy per step)."""
        if len(points) != len(self.radius):
            raise ValueError(f"{len(points)} centres given for {len(self.radius)} barriers")
        self._points = points
        self._centres = None
        self._near = None

    @property
    def centres(self) -> NDArray:
        if self._centres is None:
            self._centres = np.array(self._points, dtype=float).reshape(len(self.radius), 2)
        return self._centres

    def value(self, x, y):
        """V of every barrier at the points, summed (the barriers along a last axis: one numpy
        pass for a fleet's 50, not a loop)."""
        x, y = as_xy(x, y)
        shape = np.broadcast(x, y).shape
        c = self.centres
        r = np.hypot(x[..., None] - c[:, 0], y[..., None] - c[:, 1])
        V = barrier_profile(r, self.radius, self.width, self.strength)[0]
        return np.broadcast_to(V.sum(axis=-1), shape)

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        shape = np.broadcast(x, y).shape
        c = self.centres
        dx, dy = x[..., None] - c[:, 0], y[..., None] - c[:, 1]
        r = np.hypot(dx, dy)
        dV = barrier_profile(r, self.radius, self.width, self.strength)[1]
        f = np.where(r > 0, dV / np.where(r > 0, r, 1.0), 0.0)
        gx, gy = (f * dx).sum(axis=-1), (f * dy).sum(axis=-1)
        return np.broadcast_to(gx, shape), np.broadcast_to(gy, shape)

    def _near_list(self, x: float, y: float) -> list[tuple[float, ...]]:
        """The barriers whose reach R + w comes within NEAR of (x, y), as (c_x, c_y, R, R + w,
        ε, 1/w, −2 strength): from any point within NEAR of (x, y) the others are out of
        reach."""
        out: list[tuple[float, ...]] = []
        for (cx, cy), R, w, k in zip(self._points, *self._shape, strict=True):
            reach = R + w
            if (x - cx) ** 2 + (y - cy) ** 2 < (reach + NEAR) ** 2:
                out.append((cx, cy, R, reach, 1e-3 * w, 1.0 / w, -2.0 * k))
        return out

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        near = self._near
        if near is None or (x - near[0]) ** 2 + (y - near[1]) ** 2 > NEAR * NEAR:
            near = self._near = (x, y, self._near_list(x, y))
        gx = gy = 0.0
        for cx, cy, R, reach, eps, inv_w, k2 in near[2]:  # often none: the others are far
            dx, dy = x - cx, y - cy
            r2 = dx * dx + dy * dy
            if r2 >= reach * reach or r2 == 0.0:  # beyond its reach: zero
                continue
            r = math.sqrt(r2)
            if r >= reach:
                continue
            u = r - R
            if u < eps:  # inside R + ε the profile continues as its tangent line
                u = eps
            f = k2 * (1.0 / u - inv_w) / (u * u) / r
            gx += f * dx
            gy += f * dy
        return gx, gy

    def min_clearance(self, x: float, y: float) -> float:
        """Least r − R over the barriers: how far (x, y) is from entering one."""
        if len(self.radius) == 0:
            return math.inf
        r = np.hypot(self.centres[:, 0] - x, self.centres[:, 1] - y)
        return float(np.min(r - self.radius))
