"""What a viewer reads: a :class:`Snapshot` of one moment, and the bounded buffers behind it."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.experiments.basins import BasinMap
from app.live.display import HeightShape
from surfaces import Grid
from surfaces.heightfield import bilinear


@dataclass(frozen=True)
class Versions:
    """Counters that tell a viewer what to redraw: each rises when its part changes."""

    structure: int
    """Terms added or removed, the scenario or the strategy replaced: rebuild the panels."""
    obstacles: int
    """The obstacle set or an obstacle's parameters changed: redraw the obstacle list."""
    surface: int
    """V* or its display changed: rebuild the mesh."""
    edit: int
    """The scenario changed at all (goal, start, a term): redraw the markers, autosave."""


@dataclass(frozen=True)
class Snapshot:
    """What a viewer needs for one frame, copied out under the state's lock."""

    t: float
    y: NDArray
    tau: NDArray
    V_grad: tuple[float, float]
    V: float
    """V* at the vehicle's contact point (the phase's surface)."""
    phase: str
    playing: bool
    status: str
    trail: NDArray
    speed_requested: float
    speed_actual: float
    versions: Versions
    others: tuple[NDArray, ...] = ()
    """The states of the other vehicles of a fleet."""
    movers: NDArray | None = None
    """The movers' centres now, shape (k, 2)."""
    switches: int = 0
    """Phase switches so far (each has a marker)."""
    ghosts: tuple[NDArray, ...] = ()
    """The configuration q of each ghost run."""
    ghost_trails: tuple[NDArray, ...] = ()
    other_trails: tuple[NDArray, ...] | None = None
    """While looking back on the timeline: the other vehicles' trails up to that time."""
    loop: str = ""
    """Which closed loop steps the run: "compiled", "reference" or "reference (compiling)"."""


class RingBuffer:
    """Fixed-size rolling window of rows (bounded memory however long the run)."""

    def __init__(self, width: int, size: int):
        self.data = np.zeros((size, width))
        self.size = size
        self.count = 0
        self.head = 0

    def append(self, row) -> None:
        self.data[self.head] = row
        self.head = (self.head + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def clear(self) -> None:
        self.count = 0
        self.head = 0

    def rows(self) -> NDArray:
        if self.count < self.size:
            return self.data[: self.count].copy()
        return np.concatenate([self.data[self.head :], self.data[: self.head]])


@dataclass(frozen=True)
class MeshSource:
    """What the surface mesh is built from, copied out under the state's lock."""

    grid: Grid
    V: NDArray
    gradient: tuple[NDArray, NDArray]
    shape: HeightShape
    basin: BasinMap | None
    version: int
    """The state's surface version this is of."""

    @functools.cached_property
    def Z(self) -> NDArray:
        """The mesh's heights on the grid."""
        return self.shape.z(self.V)

    def height(self, x, y) -> NDArray:
        """The mesh's height at (x, y): what a marker or a vehicle drawn on it sits on."""
        return bilinear(self.grid, self.Z, x, y)


@dataclass(frozen=True)
class Marks:
    """Where the scene's markers go, copied out under the state's lock."""

    obstacles: tuple[tuple[int, float, float], ...]
    """(term id, x_o, y_o) of every Gaussian obstacle."""
    goal: tuple[float, float] | None
    start: tuple[float, float]
    pose: tuple[float, float, float] | None
    """(x_f, y_f, θ_f) of a strategy with a goal pose (the gizmo), else None."""
    switch_points: tuple[tuple[float, float], ...]
    paths: tuple[NDArray, ...] = ()
    """Centre lines of the paths on the surface now, polylines (K, 2)."""
    rings: tuple[tuple[float, float, float], ...] = ()
    """(x, y, R) of every keep-out disk."""
    stuck_at: tuple[float, float] | None = None
    """Where the vehicle is held short of its goal (a local minimum of V*), while it is."""
