"""Keep-out barriers on a grid: a layer of V*, V*_x, V*_y that an edit changes only where the
edited barrier reaches.

A keep-out barrier is exactly zero beyond R + width, so adding, moving or removing one touches
only the grid points in the square of half-side R + width around it (which holds its whole
support: no truncation at all). There the layer is re-summed from the barriers that reach into
the square rather than updated by subtraction: a barrier's near-infinite values near its radius
would leave rounding behind. A full rebuild groups the barriers by the shape of their squares
and evaluates each group in one broadcast.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from numpy.typing import NDArray

from surfaces.terms import BarrierObstacle, barrier_profile

REBUILD_AFTER = 16
"""More barrier changes than this in one :meth:`BarrierLayer.sync` rebuild the layer."""


class BarrierLayer:
    """V*, V*_x, V*_y of a set of barriers on a grid (``values``, shape (3, ny, nx))."""

    def __init__(self, grid):
        self.grid = grid
        self.xs, self.ys = grid.xs, grid.ys
        self.values: NDArray = np.zeros((3, grid.ny, grid.nx))
        self._reset_barrier_slots(())

    def _add_barrier(self, b: BarrierObstacle, rows: slice, cols: slice) -> None:
        """Add barrier ``b`` on the part of its square that lies in (rows, cols)."""
        br, bc = self.grid.window(b.x_o, b.y_o, b.radius + b.width)
        r = slice(max(br.start, rows.start), min(br.stop, rows.stop))
        c = slice(max(bc.start, cols.start), min(bc.stop, cols.stop))
        if r.stop > r.start and c.stop > c.start:
            dx = (self.xs[c] - b.x_o)[None, :]
            dy = (self.ys[r] - b.y_o)[:, None]
            rr = np.hypot(dx, dy)
            V, dV = barrier_profile(rr, b.radius, b.width, b.strength)  # as b.value, b.gradient
            f = np.where(rr > 0, dV / np.where(rr > 0, rr, 1.0), 0.0)
            self.values[0, r, c] += V
            self.values[1, r, c] += f * dx
            self.values[2, r, c] += f * dy

    def _add_barriers(self, barriers: list, rows: slice, cols: slice) -> None:
        """Add many barriers at once: grouped by the shape of their squares (within (rows,
        cols)), each group evaluated in one broadcast and scattered with ``np.add.at``."""
        groups: dict[tuple[int, int], list] = defaultdict(list)
        for b in barriers:
            br, bc = self.grid.window(b.x_o, b.y_o, b.radius + b.width)
            r0, r1 = max(br.start, rows.start), min(br.stop, rows.stop)
            c0, c1 = max(bc.start, cols.start), min(bc.stop, cols.stop)
            if r1 > r0 and c1 > c0:
                groups[(r1 - r0, c1 - c0)].append((r0, c0, b))
        for (nr, nc), items in groups.items():
            r0 = np.array([i[0] for i in items])[:, None, None]
            c0 = np.array([i[1] for i in items])[:, None, None]
            I = r0 + np.arange(nr)[None, :, None]  # noqa: E741 (the grid's row index)
            J = c0 + np.arange(nc)[None, None, :]
            p = np.array([(b.x_o, b.y_o, b.radius, b.width, b.strength) for *_, b in items]).T[
                :, :, None, None
            ]
            dx, dy = self.xs[J] - p[0], self.ys[I] - p[1]
            r = np.hypot(dx, dy)
            V, dV = barrier_profile(r, p[2], p[3], p[4])
            f = np.where(r > 0, dV / np.where(r > 0, r, 1.0), 0.0)
            I, J = np.broadcast_arrays(I, J)  # noqa: E741
            np.add.at(self.values[0], (I, J), V)
            np.add.at(self.values[1], (I, J), f * dx)
            np.add.at(self.values[2], (I, J), f * dy)

    def sync(self, barriers: tuple) -> bool:
        """The barrier layer to show ``barriers``. They are diffed by identity (an edit keeps
        every other barrier object; a new object equal to an old one is a remove and an add).
        An edit re-sums, on each changed barrier's square, the barriers that reach into it
        (no subtraction: a barrier's near-infinite values leave no rounding behind); many
        changes at once, or one object listed twice, rebuild the layer. True if it changed."""
        new = {id(b): b for b in barriers}
        old = self._bar_slot
        gone = [i for i in old if i not in new]
        added = [i for i in new if i not in old]
        if not gone and not added and len(new) == len(barriers):
            return False
        if len(gone) + len(added) > REBUILD_AFTER or len(new) != len(barriers):
            self._reset_barrier_slots(barriers)
            self.values = np.zeros((3, self.grid.ny, self.grid.nx))
            self._add_barriers(list(barriers), slice(0, self.grid.ny), slice(0, self.grid.nx))
        else:
            changed = [self._bar_objs[old[i]] for i in gone] + [new[i] for i in added]
            for i in gone:
                self._bar_alive[old.pop(i)] = False
            for i in added:
                self._add_slot(new[i])
            boxes, alive = self._bar_boxes, self._bar_alive
            for c in changed:
                reach = c.radius + c.width
                rows, cols = self.grid.window(c.x_o, c.y_o, reach)
                self.values[:, rows, cols] = 0.0
                n = len(self._bar_objs)
                near = np.nonzero(
                    alive[:n]
                    & (np.abs(boxes[:n, 0] - c.x_o) < boxes[:n, 2] + reach)
                    & (np.abs(boxes[:n, 1] - c.y_o) < boxes[:n, 2] + reach)
                )[0]
                for k in near:
                    self._add_barrier(self._bar_objs[k], rows, cols)
        return True

    def _reset_barrier_slots(self, barriers: tuple) -> None:
        # every object given a slot is held here (dead slots too, until the next rebuild), so
        # no id the diff compares can be reused by a new object meanwhile
        self._bar_objs: list = []
        self._bar_slot: dict[int, int] = {}
        self._bar_boxes = np.zeros((max(16, len(barriers)), 3))
        self._bar_alive = np.zeros(len(self._bar_boxes), dtype=bool)
        for b in barriers:
            self._add_slot(b)

    def _add_slot(self, b: BarrierObstacle) -> None:
        k = len(self._bar_objs)
        if k == len(self._bar_boxes):  # grow by doubling (dead slots are kept until a rebuild)
            self._bar_boxes = np.vstack([self._bar_boxes, np.zeros_like(self._bar_boxes)])
            self._bar_alive = np.concatenate([self._bar_alive, np.zeros(k, dtype=bool)])
        self._bar_objs.append(b)
        self._bar_boxes[k] = (b.x_o, b.y_o, b.radius + b.width)
        self._bar_alive[k] = True
        self._bar_slot[id(b)] = k
