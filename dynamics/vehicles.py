"""The report's two vehicles (chapter 5): the vertical rolling disk and the two-wheeled robot.

Each is a frozen dataclass of named physical parameters that provides what the generic engine
needs (coordinates, metric G, constraints Ω), what the geometry needs (the vector fields X_i of
D, the principal-bundle split and the local connection A), and closed-form accelerations for
fast, vectorized simulation. The closed forms are checked against :mod:`dynamics.engine`.

A robot can also be given by its parts (:class:`RobotParts`: a chassis and two wheels), from
which its lumped parameters are made; a lumped set no rigid robot has is refused.

Array conventions: ``q`` and ``qdot`` have shape (..., n), torques ``tau`` shape (..., k);
leading axes are a batch. The file is long because each vehicle carries every structure the
report gives it (G, Ω, X_i, A, T_eL_g, the closed forms), with their equation numbers.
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

    The parameters are lumped, as in the metric (5.4.7); :meth:`from_parts` makes them from a
    chassis and two wheels. The model keeps the centre of mass on the wheels' axle, midway
    between the wheels (where (x, y) is).

    A rigid robot needs a wheel whose mass lies within its radius (J_s ≤ m_w ρ², so
    2 J_roll ≤ m ρ²) and a yaw inertia at least its wheels' (J_d ≥ J_s/2 for a body of
    revolution, so I_body ≥ J_roll (1 + d²/(2ρ²))); a set that breaks either is refused. The
    defaults are the robot of :data:`DEFAULT_PARTS`: a 1 kg chassis with I_c = 0.5 and two
    0.5 kg ring wheels of radius 1 at d = 1. Its inertias mρ² + 2J_roll = 3 and
    2I_body ρ² + J_roll d² = 3 are those of the earlier unit set (m = I_body = J_roll = 1),
    which no rigid robot has, so every run under torques is the same as with that set.

    Parameters
    ----------
    m
        Mass of the whole robot: chassis and both wheels, m = m_c + 2 m_w.
    rho
        Wheel radius ρ.
    I_body
        Yaw inertia of the whole robot about the vertical through the axle's centre: the
        chassis's own, I_c, and each wheel's yaw inertia (about a diameter, J_d) and its offset
        d/2 from the centre, I_body = I_c + 2 (J_d + m_w d²/4).
    J_roll
        Moment of inertia of each wheel about its axle, J_s.
    d
        Distance between the wheels (the track; each wheel is d/2 from the centre).
    """

    m: float = 2.0
    rho: float = 1.0
    I_body: float = 1.25
    J_roll: float = 0.5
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
        why = rigid_robot_problem(self.m, self.rho, self.I_body, self.J_roll, self.d)
        if why:
            raise ValueError(why)

    @classmethod
    def from_parts(cls, parts: RobotParts) -> TwoWheeledRobot:
        """The lumped robot of a chassis and two wheels (see :class:`RobotParts`)."""
        return cls(**parts.lumped())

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


def rigid_robot_problem(m: float, rho: float, I_body: float, J_roll: float, d: float) -> str:
    """Why no rigid robot has these lumped parameters ("" if one does): its wheels' mass m_w
    ≤ m/2 must hold J_roll within radius ρ (J_roll ≤ m_w ρ²), and its yaw inertia must hold
    the wheels' own, J_d ≥ J_roll/2 each at d/2: I_body ≥ J_roll (1 + d²/(2ρ²))."""
    if 2.0 * J_roll > m * rho**2 * (1 + 1e-12):
        return (
            f"robot J_roll = {J_roll:g} with m = {m:g}, rho = {rho:g}: no rigid robot, its "
            f"wheels (at most m/2 each) would hold it only if J_roll <= m rho²/2 = "
            f"{m * rho**2 / 2:g}"
        )
    least = J_roll * (1.0 + d**2 / (2.0 * rho**2))
    if I_body < least * (1 - 1e-12):
        return (
            f"robot I_body = {I_body:g}: no rigid robot, its wheels alone (J_roll = {J_roll:g}"
            f" at d = {d:g}, rho = {rho:g}) give it at least J_roll (1 + d²/(2 rho²)) = "
            f"{least:g}"
        )
    return ""


@dataclass(frozen=True)
class RobotParts:
    """A two-wheeled robot by its parts: a chassis and two equal wheels, the centre of mass on
    the axle. :meth:`lumped` gives :class:`TwoWheeledRobot`'s parameters:

        m = m_c + 2 m_w,   I_body = I_c + 2 (J_d + m_w d²/4),   J_roll = J_s.

    Parameters
    ----------
    chassis_mass
        m_c, the chassis without its wheels.
    chassis_inertia
        I_c, the chassis's yaw inertia about the vertical through the axle's centre.
    wheel_mass
        m_w, each wheel.
    wheel_spin_inertia
        J_s, each wheel about its axle (≤ m_w ρ²: a thin ring has m_w ρ², a uniform disk
        m_w ρ²/2).
    wheel_diameter_inertia
        J_d, each wheel about a diameter (≥ J_s/2: a thin ring or disk has exactly J_s/2).
    rho
        Wheel radius ρ.
    d
        Distance between the wheels.
    """

    chassis_mass: float = 1.0
    chassis_inertia: float = 0.5
    wheel_mass: float = 0.5
    wheel_spin_inertia: float = 0.5
    wheel_diameter_inertia: float = 0.25
    rho: float = 1.0
    d: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, int | float) and np.isfinite(value)
            if not ok or value < 0 or (value == 0 and f.name in ("wheel_mass", "rho", "d")):
                raise ValueError(
                    f"RobotParts.{f.name} = {value!r}: must be a finite number "
                    + ("> 0" if f.name in ("wheel_mass", "rho", "d") else ">= 0")
                )
        m_w, J_s, J_d, rho = (
            self.wheel_mass,
            self.wheel_spin_inertia,
            self.wheel_diameter_inertia,
            self.rho,
        )
        if J_s > m_w * rho**2 * (1 + 1e-12):
            raise ValueError(
                f"wheel_spin_inertia = {J_s:g}: a wheel of mass {m_w:g} and radius {rho:g} "
                f"has at most m_w rho² = {m_w * rho**2:g} (all its mass at the rim)"
            )
        if J_d < J_s / 2 * (1 - 1e-12):
            raise ValueError(
                f"wheel_diameter_inertia = {J_d:g}: a wheel of spin inertia {J_s:g} has at "
                f"least half of it, {J_s / 2:g}, about a diameter"
            )

    def lumped(self) -> dict[str, float]:
        """m, rho, I_body, J_roll, d of :class:`TwoWheeledRobot`."""
        m_w, d = self.wheel_mass, self.d
        return {
            "m": self.chassis_mass + 2 * m_w,
            "rho": self.rho,
            "I_body": self.chassis_inertia + 2 * (self.wheel_diameter_inertia + m_w * d**2 / 4),
            "J_roll": self.wheel_spin_inertia,
            "d": d,
        }


DEFAULT_PARTS = RobotParts()
"""The default robot's parts (:class:`TwoWheeledRobot`'s defaults are their lumped values)."""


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
