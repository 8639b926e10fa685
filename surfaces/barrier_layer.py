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
from itertools import compress
from operator import is_, is_not

import numpy as np
from numpy.typing import NDArray

from surfaces.terms import BarrierObstacle, barrier_profile

REBUILD_AFTER = 16
"""More barrier changes than this in one :meth:`BarrierLayer.sync` rebuild the layer."""


def merged_boxes(boxes: list[tuple[float, float, float, float]]) -> list[tuple]:
    """The boxes (x0, x1, y0, y1) with every overlapping pair replaced by their union, until
    none overlap (a handful: an edit's squares)."""
    out = list(boxes)
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]:
                    out[i] = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


def positional_diff(old: tuple, new: tuple) -> tuple[list, list] | None:
    """(gone, added) from ``old`` to ``new`` by identity, position by position, when ``new`` is
    ``old`` with some objects replaced in place, or one inserted or one removed; else None.
    The comparisons run in C (``map`` of ``operator.is_not``): no Python loop over a thousand."""
    n, m = len(old), len(new)
    differ = list(compress(range(min(n, m)), map(is_not, old, new)))
    if n == m:
        gone, added = [old[i] for i in differ], [new[i] for i in differ]
        same = {id(b) for b in gone} & {id(b) for b in added}  # moved along: not an edit
        if same:
            gone = [b for b in gone if id(b) not in same]
            added = [b for b in added if id(b) not in same]
        return gone, added
    i = differ[0] if differ else min(n, m)
    if m == n + 1 and all(map(is_, old[i:], new[i + 1 :])):
        return [], [new[i]]
    if n == m + 1 and all(map(is_, old[i + 1 :], new[i:])):
        return [old[i]], []
    return None


class BarrierLayer:
    """V*, V*_x, V*_y of a set of barriers on a grid (``values``, shape (3, ny, nx))."""

    def __init__(self, grid):
        self.grid = grid
        self.xs, self.ys = grid.xs, grid.ys
        self.values: NDArray = np.zeros((3, grid.ny, grid.nx))
        self._synced: tuple | None = ()
        """The barriers of the last sync (None after an :meth:`edit`: the next sync diffs as
        sets)."""
        self._bar_alive: NDArray = np.zeros(0, dtype=bool)
        self._reset_barrier_slots(())

    def _block(self, k: int) -> tuple[int, int, NDArray]:
        """(first row, first column, V*, V*_x, V*_y over its square) of the barrier in slot k,
        evaluated once (as b.value, b.gradient) and kept: a re-sum adds its neighbours' kept
        blocks instead of evaluating them again."""
        kept = self._bar_blocks[k]
        if kept is None:
            b = self._bar_objs[k]
            r, c = self.grid.window(b.x_o, b.y_o, b.radius + b.width)
            dx = (self.xs[c] - b.x_o)[None, :]
            dy = (self.ys[r] - b.y_o)[:, None]
            rr = np.sqrt(dx * dx + dy * dy)
            V, dV = barrier_profile(rr, b.radius, b.width, b.strength)
            f = np.divide(dV, rr, out=np.zeros_like(rr), where=rr > 0)
            kept = self._bar_blocks[k] = (r.start, c.start, np.stack([V, f * dx, f * dy]))
        return kept

    def _add_barrier(self, k: int, rows: slice, cols: slice) -> None:
        """Add the barrier in slot k on the part of its square that lies in (rows, cols)."""
        r0, c0, block = self._block(k)
        i0, i1 = max(r0, rows.start), min(r0 + block.shape[1], rows.stop)
        j0, j1 = max(c0, cols.start), min(c0 + block.shape[2], cols.stop)
        if i1 > i0 and j1 > j0:
            self.values[:, i0:i1, j0:j1] += block[:, i0 - r0 : i1 - r0, j0 - c0 : j1 - c0]

    def _add_barriers(self, barriers: list, rows: slice, cols: slice) -> None:
        """Add many barriers at once: grouped by the shape of their squares (within (rows,
        cols)), each group evaluated in one broadcast and scattered with ``np.add.at``."""
        whole = rows == slice(0, self.grid.ny) and cols == slice(0, self.grid.nx)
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
            blocks = np.stack([V, f * dx, f * dy], axis=1)  # (k, 3, nr, nc)
            for q in range(3):
                np.add.at(self.values[q], (I, J), blocks[:, q])
            if whole:  # each item's square is its whole window: kept for the re-sums
                for (r0, c0, b), block in zip(items, blocks, strict=True):
                    self._bar_blocks[self._bar_slot[id(b)]] = (r0, c0, block)

    def sync(self, barriers: tuple) -> bool:
        """The barrier layer to show ``barriers``. They are diffed by identity (an edit keeps
        every other barrier object; a new object equal to an old one is a remove and an add),
        first by position against the last barriers (:func:`positional_diff`), else as sets.
        An edit re-sums, on each changed barrier's square, the barriers that reach into it
        (no subtraction: a barrier's near-infinite values leave no rounding behind); many
        changes at once, or one object listed twice, rebuild the layer. True if it changed."""
        slot = self._bar_slot
        diff = None if self._synced is None else positional_diff(self._synced, barriers)
        if diff is None:  # no simple edit of the last ones: as sets of identities
            at = dict(zip(map(id, barriers), range(len(barriers)), strict=True))  # (in C)
            twice = len(at) != len(barriers)
            gone = [self._bar_objs[slot[i]] for i in slot.keys() - at.keys()]
            added = [barriers[at[i]] for i in at.keys() - slot.keys()]
        else:
            gone, added = diff
            twice = False
        self._synced = barriers
        if not gone and not added and not twice:
            return False
        if twice or not self.edit(gone, added):
            self._reset_barrier_slots(barriers)
            self.values = np.zeros((3, self.grid.ny, self.grid.nx))
            self._add_barriers(list(barriers), slice(0, self.grid.ny), slice(0, self.grid.nx))
        return True

    def forget_order(self) -> None:
        """After an :meth:`edit` made from outside: the next sync diffs as sets."""
        self._synced = None

    def edit(self, gone: list, added: list) -> bool:
        """Remove the barriers ``gone`` and add ``added``, re-summing their squares; False
        (nothing done) when they are too many, or an added one is held already (listed twice:
        only a rebuild from the whole list can tell)."""
        slot = self._bar_slot
        gone_ids = {id(b) for b in gone}
        if len(gone) + len(added) > REBUILD_AFTER or any(
            id(b) in slot and id(b) not in gone_ids for b in added
        ):
            return False
        for b in gone:
            k = slot.pop(id(b))
            self._bar_alive[k] = False
            self._bar_blocks[k] = None
        for b in added:
            self._add_slot(b)
        for x0, x1, y0, y1 in merged_boxes(
            [
                (
                    c.x_o - c.radius - c.width,
                    c.x_o + c.radius + c.width,
                    c.y_o - c.radius - c.width,
                    c.y_o + c.radius + c.width,
                )
                for c in gone + added
            ]
        ):  # a move's old and new squares overlap: one re-sum over both
            self._resum((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2)
        return True

    def _resum(self, x: float, y: float, hx: float, hy: float) -> None:
        """Zero the grid points within (hx, hy) of (x, y) and add back every barrier that
        reaches into that rectangle."""
        rows, _ = self.grid.window(x, y, hy)
        _, cols = self.grid.window(x, y, hx)
        self.values[:, rows, cols] = 0.0
        n = len(self._bar_objs)
        boxes = self._bar_boxes[:n]
        near = np.nonzero(
            self._bar_alive[:n]
            & (np.abs(boxes[:, 0] - x) < boxes[:, 2] + hx)
            & (np.abs(boxes[:, 1] - y) < boxes[:, 2] + hy)
        )[0]
        for k in near.tolist():
            self._add_barrier(k, rows, cols)

    def _reset_barrier_slots(self, barriers: tuple) -> None:
        # every object given a slot is held here (dead slots too, until the next rebuild), so
        # no id the diff compares can be reused by a new object meanwhile
        self._bar_objs: list = []
        self._bar_blocks: list[tuple[int, int, NDArray] | None] = []
        self._bar_slot: dict[int, int] = {}
        self._synced = tuple(barriers)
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
        self._bar_blocks.append(None)
        self._bar_boxes[k] = (b.x_o, b.y_o, b.radius + b.width)
        self._bar_alive[k] = True
        self._bar_slot[id(b)] = k
