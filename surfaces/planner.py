"""A route around keep-out disks: grid A* with clearance, then shortcuts (pure plane geometry).

Used to lay a path trough around obstacles so that a path-following vehicle reaches the goal
where a plain potential field would stall at a saddle in front of an obstacle.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import scipy.ndimage
from numpy.typing import NDArray


def _blocked(X, Y, disks, margin):
    mask = np.zeros(X.shape, dtype=bool)
    for x, y, r in disks:
        mask |= (X - x) ** 2 + (Y - y) ** 2 < (r + margin) ** 2
    return mask


def segment_clear(p, q, disks, margin) -> bool:
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = q - p
    L2 = float(d @ d)
    for x, y, r in disks:
        c = np.array([x, y])
        t = 0.0 if L2 == 0 else float(np.clip((c - p) @ d / L2, 0.0, 1.0))
        if np.linalg.norm(p + t * d - c) < r + margin:
            return False
    return True


def plan_route(
    start, goal, disks, margins=(1.3, 0.9, 0.6, 0.35), cell: float = 0.25, pad: float = 6.0
) -> NDArray | None:
    """Waypoints from ``start`` to ``goal`` that keep ``margin`` outside every disk (x, y, r).

    Tries the margins in order (widest first) and returns the first route found, as an (N, 2)
    array including both ends; None when even the narrowest margin leaves no way through.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    for margin in margins:
        if segment_clear(start, goal, disks, margin):
            return np.array([start, goal])
        route = _astar(start, goal, disks, margin, cell, pad)
        if route is not None:
            return route
    return None


MAX_CELLS_PER_SIDE = 300
"""The search grid's cells are made coarser than ``cell`` where the region would need more:
the search costs at most this squared, whatever the spread of the disks."""


def _astar(start, goal, disks, margin, cell, pad):
    lo = np.minimum(start, goal) - pad
    hi = np.maximum(start, goal) + pad
    for x, y, r in disks:
        lo = np.minimum(lo, [x - r - pad, y - r - pad])
        hi = np.maximum(hi, [x + r + pad, y + r + pad])
    cell = max(cell, float(np.max(hi - lo)) / MAX_CELLS_PER_SIDE)
    nx, ny = math.ceil((hi[0] - lo[0]) / cell) + 1, math.ceil((hi[1] - lo[1]) / cell) + 1
    xs, ys = lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    blocked = _blocked(X, Y, disks, margin)

    def idx(p):
        return (round((p[0] - lo[0]) / cell), round((p[1] - lo[1]) / cell))

    s, g = idx(start), idx(goal)
    blocked[s] = blocked[g] = False  # the ends themselves are given
    regions, _ = scipy.ndimage.label(~blocked, structure=np.ones((3, 3), dtype=int))
    if regions[s] != regions[g]:  # walled off: no search needed to know it
        return None
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    best = {s: 0.0}
    came: dict = {}
    heap = [(0.0, s)]
    while heap:
        _, u = heapq.heappop(heap)
        if u == g:
            break
        for di, dj in steps:
            v = (u[0] + di, u[1] + dj)
            if not (0 <= v[0] < nx and 0 <= v[1] < ny) or blocked[v]:
                continue
            cost = best[u] + math.hypot(di, dj)
            if cost < best.get(v, math.inf):
                best[v] = cost
                came[v] = u
                h = math.hypot(v[0] - g[0], v[1] - g[1])
                heapq.heappush(heap, (cost + h, v))
    if g not in came and g != s:
        return None
    cells = [g]
    while cells[-1] != s:
        cells.append(came[cells[-1]])
    pts = [np.array([xs[i], ys[j]]) for i, j in reversed(cells)]
    pts[0], pts[-1] = start, goal
    # shortcuts: keep the farthest point still in sight
    out = [pts[0]]
    k = 0
    while k < len(pts) - 1:
        j = len(pts) - 1
        while j > k + 1 and not segment_clear(pts[k], pts[j], disks, margin):
            j -= 1
        out.append(pts[j])
        k = j
    return np.array(out)


def densify(route: NDArray, spacing: float = 1.0) -> NDArray:
    """Extra points along each segment, so that a spline through them stays near the segments."""
    out = [route[0]]
    for p, q in itertools.pairwise(route):
        n = max(1, math.ceil(np.linalg.norm(q - p) / spacing))
        out += [p + (q - p) * (k / n) for k in range(1, n + 1)]
    return np.array(out)
