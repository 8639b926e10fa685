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

from dynamics import compiled, controller
from dynamics.loop_tables import fleet_law, unpack, vehicle_row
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
        self._law = self._compiled_law(members)
        self._engine: compiled.Engine | None = None
        self._left: tuple = ()
        """The fleet's (states, phases, t) as the compiled loop left them."""
        self._update()

    def _compiled_law(self, members: Sequence):
        """The whole fleet as one law of the compiled loop (None: the reference path, for
        ``engine="reference"`` or members of different vehicles)."""
        if controller.ENGINE != "compiled" or not self.steppers:
            return None
        vehicle = self.steppers[0].vehicle
        rows = [vehicle_row(st.vehicle) for st in self.steppers]
        first = rows[0]
        if first is None or any(r is None or not np.array_equal(r, first) for r in rows):
            return None
        n, movers = len(self.steppers), len(self.movers)
        sources = {
            id(mb): [j for j in range(n) if j != i] + [-1 - m for m in range(movers)]
            for i, mb in enumerate(self.barriers)
        }
        return fleet_law(vehicle, [st.strategy for st in self.steppers], sources)

    @property
    def loop(self) -> str:
        """Which closed loop steps the fleet (as :attr:`dynamics.simulate.Stepper.loop`)."""
        if self._law is None:
            return "reference"
        return "compiled" if compiled.ready() else "reference (compiling)"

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
        if self._law is not None and count > 0 and compiled.prepare(background=True):
            self._step_compiled(count)
            return
        for _ in range(count):
            for st in self.steppers:
                st.step()
            self.t += self.dt
            self._update()

    def _state(self) -> tuple:
        return tuple(st.y.tolist() for st in self.steppers), self.phases(), self.t

    def phases(self) -> tuple[int, ...]:
        return tuple(st.phase for st in self.steppers)

    def _step_compiled(self, count: int) -> None:
        """``count`` steps of the whole fleet in one call of the compiled loop (each vehicle's
        Stepper then holds its state, phase and switches); a step in which a vehicle would
        blow up is taken again by its Stepper on the reference path, which raises."""
        law = self._law
        assert law is not None
        eng = self._engine
        if eng is None or self._left != self._state():  # set since: go on from there
            y = np.array([st.y for st in self.steppers])
            eng = self._engine = compiled.Engine(self.steppers[0].vehicle, law, y, self.dt, self.t)
            eng.phase[:] = eng.first + np.array(self.phases())
        times, t = [], self.t
        for _ in range(count + 1):  # the movers at the start of each step and after the last
            times.append(t)
            t += self.dt
        centres = np.zeros((count + 1, len(self.movers), 2))
        for k, m in enumerate(self.movers):
            centres[:, k] = m.centres(np.array(times))
        radii = np.array([m.radius for m in self.movers], dtype=float)
        near = np.array([self.closest**2, self.closest_mover])
        done = eng.advance_fleet(count, centres, radii, near)
        y = unpack(eng.vehicle, eng.b, law.vehicle)
        for i, st in enumerate(self.steppers):
            old, new = st.phase, int(eng.phase[i] - eng.first[i])
            for p in range(old + 1, new + 1):
                ts, xs, ys = eng.switch_t[i, eng.first[i] + p]
                st.control.enter_next(ts, (xs, ys))
            st.y, st.t = y[i].copy(), st.t + done * self.dt
        self.t = times[done]
        self.closest, self.closest_mover = math.sqrt(near[0]), float(near[1])
        self._update()
        self._left = self._state()
        if done < count:  # the vehicle's own step from the last good state says why
            bad = int(np.flatnonzero(eng.status)[0])
            eng.status[:] = 0
            self._left = ()
            self.steppers[bad].step()


def sample_run(
    fleet: Fleet, t_end: float, every: int, progress: Callable[[float], None] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fleet stepped to ``t_end`` (its live steps, the others held for a step), kept every
    ``every``-th step from the start: (times (N,), each vehicle's state (N, vehicles, 2n) and
    torques (N, vehicles, k)). A blow-up raises :class:`dynamics.integrate.BlowUpError`."""
    rows = round(t_end / fleet.dt) // every + 1
    first = fleet.steppers[0].vehicle
    t = np.empty(rows)
    y = np.empty((rows, len(fleet.steppers), 2 * first.n))
    tau = np.empty((rows, len(fleet.steppers), len(first.torques)))
    for k in range(rows):
        if k:
            fleet.step(every)
            if progress is not None:
                progress(fleet.t)
        t[k] = fleet.t
        for i, st in enumerate(fleet.steppers):
            y[k, i], tau[k, i] = st.y, st.torques()
    return t, y, tau
