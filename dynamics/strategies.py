"""Strategies: which surface and gains drive the vehicle, and when to switch (section 6.5).

A strategy is a sequence of phases, each a surface with its gains, and for each phase but the
last a switching function g(q, q̇): the phase ends, once and for good, when g crosses zero
upward. The accurate integrator locates that time by event detection; the live loop checks g
after every step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynamics.control import Gains, SurfaceLike


@dataclass(frozen=True)
class Phase:
    name: str
    surface: SurfaceLike
    gains: Gains


SwitchFunction = Callable[[NDArray, NDArray], float]


@dataclass(frozen=True)
class Descent:
    """Plain descent: one surface, one set of gains, no switching (Examples 6.4.1, 6.5.2-6.5.3)."""

    surface: SurfaceLike
    gains: Gains

    name = "descent"

    @property
    def phases(self) -> tuple[Phase, ...]:
        return (Phase("descent", self.surface, self.gains),)

    def switch_function(self, phase: int) -> SwitchFunction | None:
        return None


def wrap_angle(a):
    """Angle in [−π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class OrientSettle:
    """The report's Orient-Settle point stabilisation (section 6.5.1), as stated.

    Orient on V_O (a trough along the line through the goal at angle θ_f) with its gains, then,
    once |wrap(θ − θ_f)| < ε, settle on V_S (the trough along the perpendicular line) with its
    gains. The switch is one-way. The switching function cos(θ − θ_f) − cos ε is smooth and
    positive exactly when |wrap(θ − θ_f)| < ε.
    """

    orient: Phase
    settle: Phase
    theta_f: float
    epsilon: float

    name = "orient-settle"

    def __post_init__(self) -> None:
        if not 0 < self.epsilon < np.pi:
            raise ValueError(f"OrientSettle.epsilon = {self.epsilon!r}: must be in (0, pi)")

    @property
    def phases(self) -> tuple[Phase, ...]:
        return (self.orient, self.settle)

    def switch_function(self, phase: int) -> SwitchFunction | None:
        if phase != 0:
            return None
        theta_f, cos_eps = self.theta_f, float(np.cos(self.epsilon))

        def g(q, qdot):
            return np.cos(q[..., 2] - theta_f) - cos_eps

        return g
