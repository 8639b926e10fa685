"""The whole run, kept: states and torques at a fixed interval, decimated as it grows.

The plots draw from it (at most a few thousand points, however long the run), and "Download
CSV" writes it with the columns of ``virtual-surfaces simulate``: t, the coordinates, their
rates, the torques. Memory is bounded: past ``capacity`` rows every other row is dropped and the
interval doubles, so an hour-long run holds as many rows as a minute-long one, evenly spread.
"""

from __future__ import annotations

import io

import numpy as np
from numpy.typing import NDArray

SAMPLE_DT = 0.02
"""Simulated seconds between kept rows at the start of a run."""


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
        self.marks: list[tuple[float, str]] = []
        """(t, what) of the events shown on the plots: phase switches, edits."""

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

    def mark(self, t: float, what: str) -> None:
        self.marks.append((t, what))
        del self.marks[:-500]  # the most recent 500 events

    def rows(self) -> NDArray:
        return self._data[: self.count].copy()

    def decimated(self, n: int) -> NDArray:
        """At most about ``n`` rows, evenly spread over the whole run, the last one included."""
        if self.count <= n:
            return self.rows()
        idx = np.unique(np.linspace(0, self.count - 1, n).round().astype(int))
        return self._data[idx].copy()

    def csv(self, header: list[str], columns: slice) -> str:
        """The record as CSV text with ``header``, from the rows' ``columns``."""
        buf = io.StringIO()
        buf.write(",".join(header) + "\n")
        np.savetxt(buf, self._data[: self.count, columns], delimiter=",", fmt="%.10g")
        return buf.getvalue()
