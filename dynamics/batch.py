"""Many starts at once (basin maps, sweeps, studies): the compiled engine, or the reference.

:func:`batch_for` gives the compiled engine (:class:`dynamics.compiled.Engine`, both vehicles,
N starts in one call) wherever it writes the strategy, else :class:`ReferenceBatch` (a
reference :class:`dynamics.simulate.Stepper` per start); both are read the same way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dynamics import compiled, controller, simulate
from dynamics.integrate import BlowUpError


class ReferenceBatch:
    """Many starts, each stepped by its own reference :class:`dynamics.simulate.Stepper`: slow,
    for checking the compiled engine (``--engine reference``). Seen as the engine is seen."""

    def __init__(self, vehicle, strategy, starts: NDArray, dt: float):
        starts = np.atleast_2d(np.asarray(starts, dtype=float))
        self.n = vehicle.n
        self.steppers = [
            simulate.Stepper(vehicle, strategy, y0, dt=dt, engine="reference") for y0 in starts
        ]
        self.y = starts.copy()
        self.phase = np.array([st.phase for st in self.steppers], dtype=np.int64)
        self.status = np.zeros(len(starts), dtype=np.int64)
        self.t = 0.0
        self.dt = float(dt)

    @property
    def b(self) -> NDArray:
        """Rows x, y of every start."""
        return self.y[:, :2].T

    def advance(self, count: int, lanes: NDArray) -> None:
        for i in lanes:
            st = self.steppers[i]
            if self.status[i]:
                continue
            try:
                st.step(count)
            except BlowUpError:
                self.status[i] = 1
            self.y[i], self.phase[i] = st.y, st.phase
        self.t += count * self.dt

    def speed(self, lanes: NDArray) -> NDArray:
        y, n = self.y[lanes], self.n
        return y[:, n] * np.cos(y[:, 2]) + y[:, n + 1] * np.sin(y[:, 2])

    def turn_rate(self, lanes: NDArray) -> NDArray:
        return self.y[lanes, self.n + 2]

    def torques(self, lanes: NDArray) -> NDArray:
        """(len(lanes), 2): each start's two torques now."""
        return np.array([self.steppers[i].torques() for i in lanes]).reshape(-1, 2)


def batch_for(vehicle, strategy, starts: NDArray, dt: float, engine: str | None = None):
    """Many starts under one strategy: the compiled engine (either vehicle) where it writes the
    strategy, else (or if ``engine``, default :data:`dynamics.controller.ENGINE`, is "reference")
    every start on the reference path. Each has ``b`` (rows x, y first), ``phase``, ``status``,
    ``t``, ``advance(count, lanes)``, ``speed(lanes)``, ``turn_rate(lanes)`` and
    ``torques(lanes)``."""
    if (engine or controller.ENGINE) == "reference":
        return ReferenceBatch(vehicle, strategy, starts, dt)
    law = compiled.law_for(vehicle, strategy)
    if law is not None and compiled.prepare():
        return compiled.Engine(vehicle, law, starts, dt)
    return ReferenceBatch(vehicle, strategy, starts, dt)
