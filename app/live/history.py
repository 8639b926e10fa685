"""The whole run, kept: states and torques at a fixed interval, decimated as it grows; the
trail's points; when a run has reached its goal; and a :class:`Moment` of it (the timeline).

The plots draw from it (at most a few thousand points, however long the run), and "Download
CSV" writes it with the columns of ``virtual-surfaces simulate``: t, the coordinates, their
rates, the torques. Memory is bounded: past ``capacity`` rows every other row is dropped and the
interval doubles, so an hour-long run holds as many rows as a minute-long one, evenly spread.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from app.live.snapshot import RingBuffer
    from dynamics.simulate import Stepper

SAMPLE_DT = 0.02
"""Simulated seconds between kept rows at the start of a run."""


GOAL_TOLERANCE = 0.05
"""A run within this distance of its goal (in its last phase) has reached it."""
TRAIL_STEP = 0.02
"""A trail keeps a point each time its vehicle has moved this far (metres)."""


def reached_goal(stepper: Stepper, goal) -> float | None:
    """The distance to ``goal`` when ``stepper`` is in its last phase and within tolerance."""
    if goal is None or stepper.phase != len(stepper.strategy.phases) - 1:
        return None
    d = math.hypot(stepper.y[0] - goal[0], stepper.y[1] - goal[1])
    return d if d < GOAL_TOLERANCE else None


def moved_enough(trail: RingBuffer, xy) -> bool:
    """Whether the trail should keep ``xy`` (it is TRAIL_STEP from the last point kept)."""
    if trail.count == 0:
        return True
    last = trail.data[trail.head - 1]
    return math.hypot(xy[0] - last[0], xy[1] - last[1]) >= TRAIL_STEP


def trail_points(xy: NDArray, step: float = TRAIL_STEP) -> NDArray:
    """The points of a path ``xy`` (N, 2) that a trail keeps: each ``step`` metres moved."""
    if len(xy) == 0:
        return xy.reshape(0, 2)
    kept, last = [0], xy[0]
    for k in range(1, len(xy)):
        if math.hypot(xy[k, 0] - last[0], xy[k, 1] - last[1]) >= step:
            kept.append(k)
            last = xy[k]
    return xy[kept]


@dataclass(frozen=True)
class Moment:
    """Every vehicle as the record has it at one time of the run (the timeline shows it)."""

    index: int
    """The record's row."""
    t: float
    ys: tuple[NDArray, ...]
    """The state y = (q, q̇) of each vehicle, the main one first."""
    torques: NDArray
    """The main vehicle's torques."""
    phases: tuple[int, ...]
    """Each vehicle's phase at that time."""
    trail: NDArray
    """The main vehicle's trail up to that time."""
    other_trails: tuple[NDArray, ...] = ()
    """The other vehicles' trails up to that time."""
    ghosts: tuple[NDArray, ...] = ()
    """The state of each ghost run."""
    ghost_phases: tuple[int, ...] = ()
    ghost_trails: tuple[NDArray, ...] = ()


class RunRecord:
    """Rows (t, y…, τ…, E, W) of one run, at an interval that doubles to stay within capacity."""

    def __init__(self, width: int, capacity: int = 50_000, sample_dt: float = SAMPLE_DT):
        self.width = width
        self.capacity = capacity
        self.sample_dt0 = sample_dt
        self.sample_dt = sample_dt
        self._data = np.empty((capacity, width))
        self.count = 0
        self._next_t = 0.0
        self.marks: list[tuple[float, str, str]] = []
        """(t, what, kind) of the events shown on the plots and the timeline: kind "switch" (a
        phase switch; what is the phase's name) or "edit"."""

    def clear(self) -> None:
        self.count = 0
        self.sample_dt = self.sample_dt0
        self._next_t = 0.0
        self.marks = []

    def due(self, t: float) -> bool:
        """Whether a row at time ``t`` would be kept."""
        return not self.count or t >= self._next_t - 1e-9

    def append(self, row) -> None:
        """Keep ``row`` (its first entry is t) if it is due; decimate when full."""
        t = row[0]
        if self.count and t < self._next_t - 1e-9:
            return
        if self.count == self.capacity:
            half = self._data[: self.count : 2].copy()
            self.count = len(half)
            self._data[: self.count] = half
            self.sample_dt *= 2.0
        self._data[self.count] = row
        self.count += 1
        self._next_t = t + self.sample_dt

    def mark(self, t: float, what: str, kind: str = "edit") -> None:
        self.marks.append((t, what, kind))
        del self.marks[:-500]  # the most recent 500 events

    def rows(self) -> NDArray:
        return self._data[: self.count].copy()

    @property
    def t_end(self) -> float:
        """The time of the last row (0 when empty)."""
        return float(self._data[self.count - 1, 0]) if self.count else 0.0

    def index_at(self, t: float) -> int:
        """The last row at or before ``t`` (the first row if ``t`` is before it); −1 if empty."""
        if not self.count:
            return -1
        k = int(np.searchsorted(self._data[: self.count, 0], t + 1e-9, side="right")) - 1
        return max(k, 0)

    def row(self, k: int) -> NDArray:
        return self._data[k].copy()

    def up_to(self, k: int) -> NDArray:
        """Rows 0..k (a copy)."""
        return self._data[: k + 1].copy()

    def truncate(self, k: int) -> None:
        """Keep rows 0..k and the marks up to row k's time: the run after it is dropped."""
        self.count = min(self.count, k + 1)
        t = self.t_end
        self.marks = [m for m in self.marks if m[0] <= t + 1e-9]
        self._next_t = t + self.sample_dt

    def decimated(self, n: int, last: int | None = None) -> NDArray:
        """At most about ``n`` rows, evenly spread over rows 0..``last`` (all of them by default),
        the last one included."""
        count = self.count if last is None else min(self.count, last + 1)
        if count <= n:
            return self._data[:count].copy()
        idx = np.unique(np.linspace(0, count - 1, n).round().astype(int))
        return self._data[idx].copy()

    def csv(self, header: list[str], columns: slice) -> str:
        """The record as CSV text with ``header``, from the rows' ``columns``."""
        buf = io.StringIO()
        buf.write(",".join(header) + "\n")
        np.savetxt(buf, self._data[: self.count, columns], delimiter=",", fmt="%.10g")
        return buf.getvalue()
