"""The report's two vehicles (chapter 5): the vertical rolling disk and the two-wheeled robot.

Each is a frozen dataclass of named physical parameters that provides what the generic engine
needs (coordinates, metric G, constraints Ω), what the geometry needs (the vector fields X_i of
D, the principal-bundle split and the local connection A), and closed-form accelerations for
fast, vectorized simulation. The closed forms are checked against :mod:`dynamics.engine`.

Array conventions: ``q`` and ``qdot`` have shape (..., n), torques ``tau`` shape (..., k);
leading axes are a batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


class Vehicle(Protocol):
    """What the engine, the controller and the app need of a vehicle (either of chapter 5's)."""

    @property
    def name(self) -> str: ...

    @property
    def coordinates(self) -> tuple[str, ...]: ...

    @property
    def torques(self) -> tuple[str, ...]: ...

    @property
    def actuated(self) -> tuple[int, ...]: ...

    @property
    def group(self) -> tuple[int, ...]: ...

    @property
    def base(self) -> tuple[int, ...]: ...

    @property
    def report_rank_claim(self) -> int: ...

    @property
    def rho(self) -> float: ...

    @property
    def n(self) -> int: ...

    def metric(self, q: NDArray) -> NDArray: ...

    def constraints(self, q: NDArray) -> NDArray: ...

    def input_matrix(self) -> NDArray: ...

    def vector_fields(self) -> dict[str, Callable[[NDArray], NDArray]]: ...

    def connection(self, q: NDArray) -> NDArray: ...

    def left_translation(self, q: NDArray) -> NDArray: ...

    def accelerations(self, q: NDArray, qdot: NDArray, tau: NDArray) -> NDArray: ...


def _positive(obj) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
            raise ValueError(
                f"{type(obj).__name__}.{f.name} = {value!r}: must be a finite number > 0"
            )


def _stack(*columns) -> NDArray:
    """Stack equally-shaped component arrays along a new last axis (works for duals too)."""
    return np.stack(np.broadcast_arrays(*columns), axis=-1)


@dataclass(frozen=True)
class RollingDisk:
    """Vertical rolling disk, q = (x, y, θ, φ) (Examples 5.2.1, 5.4.1-5.4.4).

    Parameters
    ----------
    m
        Mass.
    rho
        Radius ρ.
    J_spin
        Moment of inertia about the vertical axis (the θ direction).
    J_roll
        Moment of inertia about the rolling axis (the φ direction).
    """

    m: float = 1.0
    rho: float = 1.0
    J_spin: float = 1.0
    J_roll: float = 1.0

    name = "rolling disk"
    report_rank_claim = 4
    """Bracket rank the report states (end of Example 5.2.2)."""
    coordinates = ("x", "y", "theta", "phi")
    torques = ("tau_theta", "tau_phi")
    actuated = (2, 3)
    """Indices of the base variables (θ, φ), the directions the torques act on."""
    group = (0, 1)
    """Indices of the group variables g = (x, y) in G = R²."""
    base = (3, 2)
    """Indices of the base variables in the report's order x = (φ, θ) (Example 5.3.9)."""

    def __post_init__(self) -> None:
        _positive(self)

    @property
    def n(self) -> int:
        return 4

    def metric(self, q: NDArray) -> NDArray:
        """[G] = diag(m, m, J_spin, J_roll) (eq. 5.4.1)."""
        return np.diag([self.m, self.m, self.J_spin, self.J_roll]).astype(float)

    def constraints(self, q: NDArray) -> NDArray:
        """Ω(q) of eq. (5.2.3): ẋ = ρ φ̇ cos θ, ẏ = ρ φ̇ sin θ."""
        th = q[2]
        zero, one = 0.0 * th, 1.0 + 0.0 * th
        return np.array(
            [
                [one, zero, zero, -self.rho * np.cos(th)],
                [zero, one, zero, -self.rho * np.sin(th)],
            ]
        )

    def input_matrix(self) -> NDArray:
        """B with F = B τ: τ_θ dθ + τ_φ dφ (Example 5.4.2)."""
        B = np.zeros((4, 2))
        B[2, 0] = B[3, 1] = 1.0
        return B

    def vector_fields(self):
        """X1 = ρ cos θ ∂x + ρ sin θ ∂y + ∂φ, X2 = ∂θ (eq. 5.2.6), as functions of q."""

        def X1(q):
            th = q[2]
            return np.array([self.rho * np.cos(th), self.rho * np.sin(th), 0.0 * th, 1.0 + 0 * th])

        def X2(q):
            zero = 0.0 * q[2]
            return np.array([zero, zero, 1.0 + zero, zero])

        return {"X1": X1, "X2": X2}

    def connection(self, q: NDArray) -> NDArray:
        """Local connection A(x), base x = (φ, θ), group (x, y) (Example 5.3.9)."""
        th = q[2]
        return np.array([[-self.rho * np.cos(th), 0.0], [-self.rho * np.sin(th), 0.0]])

    def left_translation(self, q: NDArray) -> NDArray:
        """T_e L_g for G = R² (eq. 5.3.2): the identity."""
        return np.eye(2)

    def accelerations(self, q: NDArray, qdot: NDArray, tau: NDArray) -> NDArray:
        """Closed-form constrained accelerations (eq. 5.4.6), vectorized over leading axes."""
        th = q[..., 2]
        thd, phd = qdot[..., 2], qdot[..., 3]
        tau_theta, tau_phi = tau[..., 0], tau[..., 1]
        c, s = np.cos(th), np.sin(th)
        M = self.m * self.rho**2 + self.J_roll
        phdd = tau_phi / M
        xdd = self.rho * c * phdd - self.rho * thd * phd * s
        ydd = self.rho * s * phdd + self.rho * thd * phd * c
        thdd = tau_theta / self.J_spin
        return _stack(xdd, ydd, thdd, phdd)

    def rolling_inertia(self) -> float:
        """mρ² + J_roll: the inertia that the rolling torque sees (eq. 5.4.6)."""
        return self.m * self.rho**2 + self.J_roll


@dataclass(frozen=True)
class TwoWheeledRobot:
    """Two-wheeled differential-drive robot, q = (x, y, θ, ψ_R, ψ_L) (Examples 5.2.3-5.4.8).

    Parameters
    ----------
    m
        Mass of the whole robot.
    rho
        Wheel radius ρ.
    I_body
        Moment of inertia of the body about the vertical axis through its centre.
    J_roll
        Moment of inertia of each wheel about its axle.
    d
        Distance between the wheels.
    """

    m: float = 1.0
    rho: float = 1.0
    I_body: float = 1.0
    J_roll: float = 1.0
    d: float = 1.0

    name = "two-wheeled robot"
    report_rank_claim = 5
    """Bracket rank the report states (end of Example 5.2.4); the true rank is 4 (ERRATA)."""
    coordinates = ("x", "y", "theta", "psi_R", "psi_L")
    torques = ("tau_R", "tau_L")
    actuated = (3, 4)
    group = (2, 0, 1)
    """Indices of the group variables g = (θ, x, y) in SE(2)."""
    base = (3, 4)

    def __post_init__(self) -> None:
        _positive(self)

    @property
    def n(self) -> int:
        return 5

    def metric(self, q: NDArray) -> NDArray:
        """[G] = diag(m, m, I_body, J_roll, J_roll) (eq. 5.4.7)."""
        return np.diag([self.m, self.m, self.I_body, self.J_roll, self.J_roll]).astype(float)

    def constraints(self, q: NDArray) -> NDArray:
        """Ω(q) of eq. (5.2.8)."""
        th = q[2]
        zero, one = 0.0 * th, 1.0 + 0.0 * th
        hc, hs = 0.5 * self.rho * np.cos(th), 0.5 * self.rho * np.sin(th)
        k = self.rho / self.d
        return np.array(
            [
                [one, zero, zero, -hc, -hc],
                [zero, one, zero, -hs, -hs],
                [zero, zero, one, -k + zero, k + zero],
            ]
        )

    def input_matrix(self) -> NDArray:
        """B with F = B τ: τ_R dψ_R + τ_L dψ_L (Example 5.4.6)."""
        B = np.zeros((5, 2))
        B[3, 0] = B[4, 1] = 1.0
        return B

    def vector_fields(self):
        """X1, X2 of eq. (5.2.10), as functions of q."""
        k = self.rho / self.d

        def X(sign):
            def field(q):
                th = q[2]
                zero = 0.0 * th
                return np.array(
                    [
                        0.5 * self.rho * np.cos(th),
                        0.5 * self.rho * np.sin(th),
                        sign * k + zero,
                        (1.0 if sign > 0 else 0.0) + zero,
                        (0.0 if sign > 0 else 1.0) + zero,
                    ]
                )

            return field

        return {"X1": X(+1), "X2": X(-1)}

    def connection(self, q: NDArray) -> NDArray:
        """Local connection A(x), base (ψ_R, ψ_L), group (θ, x, y) (Example 5.3.10)."""
        k, h = self.rho / self.d, 0.5 * self.rho
        return np.array([[-k, k], [-h, -h], [0.0, 0.0]])

    def left_translation(self, q: NDArray) -> NDArray:
        """T_e L_g for SE(2) at g = (θ, x, y) (eq. 5.3.8)."""
        c, s = np.cos(q[2]), np.sin(q[2])
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])

    def accelerations(self, q: NDArray, qdot: NDArray, tau: NDArray) -> NDArray:
        """Closed-form constrained accelerations (eq. 5.4.9 with ERRATA item 1 for ψ̈_L)."""
        m, rho, Ib, J, d = self.m, self.rho, self.I_body, self.J_roll, self.d
        th = q[..., 2]
        thd = qdot[..., 2]
        psd = 0.5 * (qdot[..., 3] + qdot[..., 4])
        tau_R, tau_L = tau[..., 0], tau[..., 1]
        c, s = np.cos(th), np.sin(th)
        fwd = rho / (m * rho**2 + 2 * J) * (tau_R + tau_L)
        xdd = c * fwd - rho * thd * psd * s
        ydd = s * fwd + rho * thd * psd * c
        thdd = rho * d / (2 * Ib * rho**2 + J * d**2) * (tau_R - tau_L)
        A = 4 * J * d**2 + rho**2 * (m * d**2 + 4 * Ib)
        B = rho**2 * (m * d**2 - 4 * Ib)
        den = 2 * (m * rho**2 + 2 * J) * (2 * Ib * rho**2 + J * d**2)
        psRdd = (A * tau_R - B * tau_L) / den
        psLdd = (A * tau_L - B * tau_R) / den
        return _stack(xdd, ydd, thdd, psRdd, psLdd)

    def heading_invariant(self, q: NDArray) -> NDArray:
        """θ − (ρ/d)(ψ_R − ψ_L): constant along every motion (ERRATA, "Claims that do not hold")."""
        return q[..., 2] - self.rho / self.d * (q[..., 3] - q[..., 4])


def lift(vehicle: Vehicle, q: NDArray, base_rates: NDArray) -> NDArray:
    """q̇ in D from the rates of the base variables: the group part is −T_e L_g A(x) ẋ.

    The principal-bundle split of Example 5.3.9 (the disk) and 5.3.10 (the robot): the base
    rates ẋ determine the whole velocity through the local connection A.
    """
    base_rates = np.asarray(base_rates, dtype=float)
    qdot = np.zeros(vehicle.n)
    qdot[list(vehicle.group)] = -vehicle.left_translation(q) @ vehicle.connection(q) @ base_rates
    qdot[list(vehicle.base)] = base_rates
    return qdot


VEHICLES: dict[str, type[RollingDisk] | type[TwoWheeledRobot]] = {
    "disk": RollingDisk,
    "robot": TwoWheeledRobot,
}
"""Vehicle kinds by the short name used in scenario files and on the command line."""
