"""Several vehicles in one scene, each seeing the others (and every mover) as moving obstacles.

Vehicle i's surface is its own strategy's surface plus keep-out barriers (the profile of
:class:`surfaces.terms.BarrierObstacle`) centred on every other vehicle and on every
:class:`surfaces.moving.Mover`, at their positions at the start of each step (zero-order hold:
within a step every vehicle rolls on a static surface). Each vehicle keeps its own live
:class:`dynamics.simulate.Stepper`, strategy and phase.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dynamics.simulate import LIVE_DT, Stepper
from dynamics.strategies import with_terms


@dataclass(frozen=True)
class Separation:
    """The keep-out barrier each vehicle puts around the others' contact points."""

    radius: float = 2.5
    """Keep-out radius R (centre to centre)."""
    width: float = 3.0
    strength: float = 1.0

    def __post_init__(self) -> None:
        for name in ("radius", "width", "strength"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"Separation.{name} = {v!r}: must be a number > 0")


class Fleet:
    """Vehicles (vehicle, strategy, y0) stepped together; movers move with time.

    ``barriers(radii, widths, strengths)`` makes the term one vehicle sees: keep-out barriers
    whose centres :meth:`set` moves (:class:`surfaces.moving.MovingBarriers`; passed in, since
    dynamics knows surfaces only through the terms it is given). Movers need ``centre(t)``,
    ``radius``, ``width`` and ``strength``.
    """

    def __init__(
        self,
        members: Sequence,
        barriers: Callable,
        movers: Sequence = (),
        separation: Separation = Separation(),
        dt: float = LIVE_DT,
        t: float = 0.0,
    ):
        self.movers = tuple(movers)
        self.separation = separation
        self.dt = float(dt)
        self.t = float(t)
        n = len(members)
        self.barriers: list = []
        self.steppers: list[Stepper] = []
        for vehicle, strategy, y0 in members:
            mb = barriers(
                [separation.radius] * (n - 1) + [m.radius for m in self.movers],
                [separation.width] * (n - 1) + [m.width for m in self.movers],
                [separation.strength] * (n - 1) + [m.strength for m in self.movers],
            )
            self.barriers.append(mb)
            self.steppers.append(
                Stepper(vehicle, with_terms(strategy, mb), y0, dt=self.dt, t=self.t)
            )
        self.closest = math.inf
        """Least centre-to-centre distance between two vehicles seen at any step."""
        self.closest_mover = math.inf
        """Least clearance r − R from a vehicle to a mover's keep-out disk at any step."""
        self._update()

    def positions(self) -> np.ndarray:
        return np.array([(st.y[0], st.y[1]) for st in self.steppers])

    def mover_centres(self, t: float | None = None) -> np.ndarray:
        t = self.t if t is None else t
        return np.array([m.centre(t) for m in self.movers]).reshape(-1, 2)

    def _update(self) -> None:
        """Each vehicle's barriers to the others and the movers now; the closest approaches.

        In plain floats: a handful of points, every step (numpy's per-call cost dominated)."""
        P = [(float(st.y[0]), float(st.y[1])) for st in self.steppers]
        M = [m.centre(self.t) for m in self.movers]
        for i, mb in enumerate(self.barriers):
            mb.set_points(P[:i] + P[i + 1 :] + M)
        near2 = self.closest * self.closest  # compared squared: one square root a step
        for i, (xi, yi) in enumerate(P):
            for xj, yj in P[i + 1 :]:
                dx, dy = xi - xj, yi - yj
                d2 = dx * dx + dy * dy
                if d2 < near2:
                    near2 = d2
        self.closest = math.sqrt(near2)
        for m, (mx, my) in zip(self.movers, M, strict=True):
            near2 = math.inf
            for xi, yi in P:
                dx, dy = xi - mx, yi - my
                d2 = dx * dx + dy * dy
                if d2 < near2:
                    near2 = d2
            self.closest_mover = min(self.closest_mover, math.sqrt(near2) - m.radius)

    def step(self, count: int = 1) -> None:
        """Advance every vehicle ``count`` steps; the barriers move between steps."""
        for _ in range(count):
            for st in self.steppers:
                st.step()
            self.t += self.dt
            self._update()
