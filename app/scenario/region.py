"""The region of the plane that shows a scenario: what the viewer draws and a basin map covers."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from app.scenario.model import Scenario


def key_points(s: Scenario) -> NDArray:
    """The points a view of ``s`` must show: start, goal, obstacles, paths, other vehicles."""
    sx, sy = s.start_xy
    pts = [(sx, sy)]
    goal = s.goal()
    if goal is not None:
        pts.append(goal)
    for t in s.terms:
        if t.kind in ("obstacle", "barrier"):
            pts.append((t.x_o, t.y_o))
        elif t.kind in ("curve", "curve_drive"):
            pts += [(float(a), float(b)) for a, b in t.curve.points(max(20, 4 * len(t.waypoints)))]
    for o in s.others:
        pts += [(o.x, o.y), o.goal]
    for m in s.movers:
        pts += [(float(p[0]), float(p[1])) for p in m.waypoints]
    if goal is None:  # room to roll along a drive for a while
        for t in s.terms:
            if t.kind == "drive" and t.c != 0:
                d = np.sign(t.c) * np.array([math.cos(t.gamma), math.sin(t.gamma)])
                pts += [(sx + k * d[0], sy + k * d[1]) for k in (10.0, 20.0, 30.0)]
                break
    return np.array(pts, dtype=float)


def fit_region(
    s: Scenario, pad: float = 5.0, also: tuple[tuple[float, float], ...] = ()
) -> tuple[float, float, float, float]:
    """A rectangle that shows the scenario: start, goal, obstacles, paths, and room to drive;
    and the points ``also`` (where the vehicle went near the edge of the region shown)."""
    P = key_points(s)
    if also:
        P = np.vstack([P, np.asarray(also, dtype=float).reshape(-1, 2)])
    xs, ys = P[:, 0].tolist(), P[:, 1].tolist()
    x0, x1 = min(xs) - pad, max(xs) + pad
    y0, y1 = min(ys) - pad, max(ys) + pad
    # not too thin: at least half as tall as wide and vice versa
    w, h = x1 - x0, y1 - y0
    if h < w / 2:
        c = (y0 + y1) / 2
        y0, y1 = c - w / 4, c + w / 4
    if w < h / 2:
        c = (x0 + x1) / 2
        x0, x1 = c - h / 4, c + h / 4
    return x0, x1, y0, y1
