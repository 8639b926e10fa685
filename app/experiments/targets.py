"""What a basin map or a study measures each start against: the goal, else the path, and the
distance to it for a batch of starts (:func:`lane_distance`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from app.scenario.model import Scenario
from dynamics import compiled

Distance = Callable[..., NDArray]
"""``d(x, y, lanes, tol=None)``: see :func:`lane_distance`."""


class BasinError(ValueError):
    """The scenario cannot be mapped (no goal or path to measure against, not a disk)."""


def target_distance(scenario: Scenario) -> tuple[str, Callable[[NDArray, NDArray], NDArray]]:
    """What the map measures against and the distance to it: the goal, else the path."""
    goal = scenario.goal()
    if goal is not None:
        gx, gy = goal
        return f"goal ({gx:g}, {gy:g})", lambda x, y: np.hypot(x - gx, y - gy)
    for t in scenario.terms:
        if t.kind == "path":
            return f"{t.shape} path", lambda x, y, t=t: np.abs(y - t.centre(x))
        if t.kind == "line":
            return "line", lambda x, y, t=t: np.abs(t.signed_distance(x, y))
        if t.kind == "curve":

            def d(x, y, t=t):
                cp = t.curve.closest(x, y)
                return np.hypot(x - cp.x, y - cp.y)

            return "curve", d
    raise BasinError(f"scenario {scenario.name!r} has no goal or path to measure a basin against")


def lane_distance(scenario: Scenario, n: int, batch=None) -> Distance:
    """:func:`target_distance` for a batch of n starts: ``d(x, y, lanes, tol=None)``, the points
    being the starts ``lanes`` (with ``tol``: a number on the same side of tol as the distance,
    not always the distance itself). To a curve each start's closest point is found from its
    last one (:class:`dynamics.compiled.CurveDistance`: a few Newton steps, not a global
    search), and, stepped by the compiled ``batch``, mostly not at all (:class:`PathSide`)."""
    _, d = target_distance(scenario)
    curve = next((t.curve for t in scenario.terms if t.kind == "curve"), None)
    if scenario.goal() is not None or curve is None or not compiled.available():
        return lambda x, y, lanes, tol=None: d(x, y)
    for t in scenario.terms:
        if t.kind in ("path", "line"):  # target_distance measures against the first of these
            return lambda x, y, lanes, tol=None: d(x, y)
        if t.kind == "curve":
            break
    points = getattr(batch, "curve_points", None)
    if points is None or points(curve, np.zeros(0, dtype=np.int64)) is None:
        measure = compiled.CurveDistance(curve, n)
        return lambda x, y, lanes, tol=None: measure(x, y, lanes)
    return PathSide(curve, n, points)


class PathSide:
    """Whether each start is within tol of a path, mostly without a closest point of its own.

    The distance to the path is at most that to any point of it: the batch's own last closest
    point of the vehicle (``points``, :meth:`dynamics.compiled.Engine.curve_points`: that of
    its last RK4 stage, the step's end as the third stage predicted it). And since a distance
    is 1-Lipschitz, it is at least the last one measured less how far the start has moved
    since. Only the starts these two leave undecided (within :data:`MARGIN` of tol either way)
    are measured (:class:`dynamics.compiled.CurveDistance`), so the outcome is the one that
    measuring every start at every check gives. (On the figure-eight's map the measure was a
    fifth of the time.)
    """

    MARGIN = 1e-9
    """Room for the rounding of the bounds and of a measured distance."""

    def __init__(self, curve, n: int, points: Callable) -> None:
        self.curve, self.points = curve, points
        self.measure = compiled.CurveDistance(curve, n)
        self.at = np.full((3, n), np.nan)
        """(x, y, distance) where each start was last measured (NaN: not yet)."""

    def __call__(self, x: NDArray, y: NDArray, lanes: NDArray, tol: float | None = None):
        if tol is None:  # the distance itself
            d = self.measure(x, y, lanes)
            self.at[:, lanes] = np.stack([x, y, d])
            return d
        cx, cy = self.points(self.curve, lanes)
        px, py, d0 = self.at[:, lanes]
        with np.errstate(invalid="ignore"):  # (NaN: no bound, undecided)
            upper = np.hypot(x - cx, y - cy)
            lower = d0 - np.hypot(x - px, y - py)
            out = np.where(upper <= tol - self.MARGIN, upper, np.nan)
            out = np.where(lower > tol + self.MARGIN, lower, out)
        todo = np.flatnonzero(np.isnan(out))
        if todo.size:
            out[todo] = self(x[todo], y[todo], lanes[todo])
        return out
