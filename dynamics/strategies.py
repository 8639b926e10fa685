"""Strategies: which surface and gains drive the vehicle, and when to switch (section 6.5).

A strategy is a sequence of phases, each a surface with its gains, and for each phase but the
last a switching function g(q, q̇): the phase ends, once and for good, when g crosses zero
upward. The accurate integrator locates that time by event detection; the live loop checks g
after every step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dynamics.control import Gains, HeadingLaw, SurfaceLike


@dataclass(frozen=True)
class Phase:
    """One phase: a surface with its gains, and optionally a potential on the heading."""

    name: str
    surface: SurfaceLike
    gains: Gains
    heading: HeadingLaw | None = None


SwitchFunction = Callable[[NDArray, NDArray], NDArray]
"""A switching function g(q, q̇) on arrays of states (..., n), whose rise through zero ends a
phase."""


class Strategy(Protocol):
    """A sequence of phases and, for each but the last, the function whose rise ends it."""

    name: str

    @property
    def phases(self) -> tuple[Phase, ...]: ...

    def switch_function(self, phase: int) -> SwitchFunction | None: ...


@dataclass(frozen=True)
class Descent:
    """Plain descent: one surface, one set of gains, no switching (Examples 6.4.1, 6.5.2-6.5.3)."""

    surface: SurfaceLike
    gains: Gains
    heading: HeadingLaw | None = None
    """A heading law that replaces τ* of (6.4.2) (e.g. a PathHeading); None for the report's."""

    name = "descent"

    @property
    def phases(self) -> tuple[Phase, ...]:
        return (Phase("descent", self.surface, self.gains, self.heading),)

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


@dataclass(frozen=True)
class Park:
    """Stop at a full pose (x_f, y_f, θ_f): reach the line, turn on it, roll along it.

    1. *approach*: descend the trough along the line through the goal at angle θ_f, with τ* of
       (6.4.2) turning the heading downhill, until the disk is on the line (|n| < tol_n) and
       stopped (speed < tol_v);
    2. *turn*: a heading potential U(θ) = K_θ(1 − cos(θ − θ_f)) turns the heading to θ_f while
       the trough holds the position, until |wrap(θ − θ_f)| < tol_θ and |θ̇| < tol_ω;
    3. *roll*: the same heading potential holds θ_f while a trough across the line, through the
       goal, rolls the disk along the line to the goal (it moves only along its heading, which
       is the line, so the offset from the line stays below tol_n).

    The switches wait for position and velocity (or angle and rate) together: a momentary
    crossing, such as the heading swinging through θ_f, never fires them.
    """

    approach: Phase
    turn: Phase
    roll: Phase
    x_f: float
    y_f: float
    theta_f: float
    tol_n: float = 0.002
    tol_v: float = 0.005
    tol_theta: float = 0.002
    tol_omega: float = 0.005

    name = "park"

    @property
    def phases(self) -> tuple[Phase, ...]:
        return (self.approach, self.turn, self.roll)

    def line_offset(self, q):
        """Signed distance n of the position from the line through the goal at θ_f."""
        c, s = np.cos(self.theta_f), np.sin(self.theta_f)
        return (q[..., 1] - self.y_f) * c - (q[..., 0] - self.x_f) * s

    def switch_function(self, phase: int) -> SwitchFunction | None:
        theta_f = self.theta_f
        if phase == 0:

            def on_line_and_stopped(q, qdot):
                n = np.abs(self.line_offset(q)) / self.tol_n
                v = np.hypot(qdot[..., 0], qdot[..., 1]) / self.tol_v
                return 1.0 - np.maximum(n, v)

            return on_line_and_stopped
        if phase == 1:

            def aligned_and_still(q, qdot):
                e = np.abs(wrap_angle(q[..., 2] - theta_f)) / self.tol_theta
                w = np.abs(qdot[..., 2]) / self.tol_omega
                return 1.0 - np.maximum(e, w)

            return aligned_and_still
        return None


def with_terms(strategy, *terms):
    """The same strategy with ``terms`` added to the surface of every phase."""
    if isinstance(strategy, Descent):
        return replace(strategy, surface=strategy.surface.with_terms(*terms))
    changes = {
        f.name: replace(p, surface=p.surface.with_terms(*terms))
        for f in fields(strategy)
        if isinstance(p := getattr(strategy, f.name), Phase)
    }
    return replace(strategy, **changes)
