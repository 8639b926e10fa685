"""The virtual-surface controller (report sections 6.2-6.4).

A surface is anything with ``gradient(x, y) -> (V_x, V_y)`` (and ``value(x, y)`` for energies):
this module knows nothing else about surfaces.

Two routes to the same torques:

* :func:`disk_torques`, the report's closed form for the rolling disk, exactly as stated:
  τ_θ = −a θ̇ + τ* (6.3.1), τ_φ = −a φ̇ − ρ (V_x cos θ + V_y sin θ) (6.3.2), τ* from (6.4.2).
* :func:`matched_torques`, for any vehicle: the actuator torques τ whose projected force
  matches the virtual one, P_D(G♯ B τ) = P_D(G♯(−dV* + F_d + F*)) (eq. 6.2.7). For the disk it
  reproduces the closed form; for the two-wheeled robot it gives (τ_R, τ_L), with the heading
  torque τ* dθ mapped through P_D.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dynamics import engine
from dynamics.vehicles import RollingDisk, Vehicle


class SurfaceLike(Protocol):
    """A surface V*: its value and gradient at arrays of points, and the gradient at one."""

    def value(self, x, y): ...

    def gradient(self, x, y): ...

    def gradient_at(self, x: float, y: float) -> tuple[float, float]: ...


SATURATIONS = ("componentwise", "norm")


def fade_factor(V_x, V_y, fade: float):
    """|∇V*|² / (|∇V*|² + fade²): 1 on a slope, → 0 where ∇V* vanishes (at a goal).

    Downhill is undefined where ∇V* = 0, and near such a point it turns as fast as the vehicle
    moves: τ* would keep the heading chasing it round the goal. Scaled by this factor, τ* lets
    go there and the Rayleigh term −aθ̇ stops the turning. ``fade = 0`` gives 1 everywhere
    (the report's law as stated).
    """
    g2 = V_x * V_x + V_y * V_y
    den = g2 + fade * fade
    if np.ndim(den) == 0:
        return g2 / den if den > 0 else (1.0 if fade == 0 else 0.0)
    return np.where(den > 0, g2 / np.where(den > 0, den, 1.0), 1.0 if fade == 0 else 0.0)


def heading_torque(
    theta, V_x, V_y, K_star: float, saturation: str = "componentwise", fade: float = 0.0
):
    """τ* of eq. (6.4.2): a virtual torque that turns the heading toward downhill.

    ``componentwise`` is the report's: each gradient component saturated on its own,
    τ* = −K*(−sin θ · V_x/√(V_x²+1) + cos θ · V_y/√(V_y²+1)).
    ``norm`` saturates the whole gradient, ∇V/√(|∇V|²+1), which keeps the downhill direction
    (the componentwise form bends it on slanted slopes). ``fade`` > 0 multiplies τ* by
    :func:`fade_factor` (the app's built-ins; 0 is the report's).
    """
    if saturation == "componentwise":
        sx = V_x / np.sqrt(V_x * V_x + 1.0)
        sy = V_y / np.sqrt(V_y * V_y + 1.0)
    elif saturation == "norm":
        k = 1.0 / np.sqrt(V_x * V_x + V_y * V_y + 1.0)
        sx, sy = V_x * k, V_y * k
    else:
        raise ValueError(f"saturation = {saturation!r}: must be one of {SATURATIONS}")
    tau = -K_star * (-np.sin(theta) * sx + np.cos(theta) * sy)
    return tau if fade == 0.0 else tau * fade_factor(V_x, V_y, fade)


def disk_torques(
    disk,
    q,
    qdot,
    V_x,
    V_y,
    K_star: float,
    a: float,
    saturation="componentwise",
    heading: HeadingLaw | None = None,
    fade: float = 0.0,
):
    """(τ_θ, τ_φ) of eqs. (6.3.1)-(6.3.2) with F_d = a(θ̇ dθ + φ̇ dφ) and τ* of (6.4.2).

    With a ``heading`` potential, τ* = −∂U/∂θ instead. Vectorized: q, q̇ of shape (..., 4),
    V_x, V_y of shape (...); returns (..., 2).
    """
    th = q[..., 2]
    if heading is None:
        tau_star = heading_torque(th, V_x, V_y, K_star, saturation, fade)
    else:
        tau_star = heading.torque(q, qdot)
    tau_theta = -a * qdot[..., 2] + tau_star
    tau_phi = -a * qdot[..., 3] - disk.rho * (V_x * np.cos(th) + V_y * np.sin(th))
    return np.stack([tau_theta, tau_phi], axis=-1)


def virtual_force(
    vehicle,
    q,
    qdot,
    V_x,
    V_y,
    K_star: float,
    a: float,
    saturation="componentwise",
    heading: HeadingLaw | None = None,
    fade: float = 0.0,
):
    """The virtual covector −dV* + F_d + F* on Q at one state (n,).

    −dV* = −V_x dx − V_y dy; F_d = −a Σ q̇_i dq_i over the actuated (base) coordinates (Rayleigh
    dissipation, section 6.2); F* = τ* dθ (section 6.3.1).
    """
    F = np.zeros(vehicle.n)
    F[0], F[1] = -V_x, -V_y
    for i in vehicle.actuated:
        F[i] -= a * qdot[i]
    F[2] += (
        heading_torque(q[2], V_x, V_y, K_star, saturation, fade)
        if heading is None
        else heading.torque(q, qdot)
    )
    return F


def matched_torques(vehicle, q, F_virtual):
    """Solve P_D(G♯ B τ) = P_D(G♯ F_virtual) for τ (eq. 6.2.7), at one state.

    The map τ ↦ P_D G⁻¹ B τ is onto D for both vehicles (the torques act on the base
    variables), so the solution is exact and unique; it is computed in the least-squares sense
    of the kinetic-energy metric.
    """
    q = np.asarray(q, dtype=float)
    G = vehicle.metric(q)
    P_D, _ = engine.projections(vehicle, q)
    M = P_D @ np.linalg.solve(G, vehicle.input_matrix())
    target = P_D @ np.linalg.solve(G, np.asarray(F_virtual, dtype=float))
    return np.linalg.solve(M.T @ G @ M, M.T @ G @ target)


class HeadingLaw(Protocol):
    """A virtual torque on the heading that takes the place of τ* of (6.4.2)."""

    def torque(self, q: NDArray, qdot: NDArray) -> NDArray | float: ...

    def torque_at(
        self, x: float, y: float, theta: float, speed: float, theta_dot: float
    ) -> float: ...


Frame = Callable[[float, float], tuple[float, float, float, float, bool]]
"""(x, y) -> (t_x, t_y, κ, n, directed) at the closest point of a path."""


@dataclass(frozen=True)
class HeadingPotential:
    """U(θ) = K_θ (1 − cos(θ − θ_f)): a virtual potential on the heading (report conclusion 4).

    Its force F* = −dU = −K_θ sin(θ − θ_f) dθ takes the place of τ* of (6.4.2): the heading is
    pulled to θ_f (mod 2π), whatever the surface's slope.
    """

    theta_f: float
    K_theta: float = 4.0

    def torque(self, q, qdot):
        return -self.K_theta * np.sin(q[..., 2] - self.theta_f)

    def torque_at(self, x: float, y: float, theta: float, speed: float, theta_dot: float) -> float:
        return -self.K_theta * math.sin(theta - self.theta_f)


@dataclass(frozen=True)
class PathHeading:
    """A heading law that follows a path: F* = τ* dθ with

    τ* = −K_θ sin(θ − θ_d) − b (θ̇ − v κ) + a v κ,   θ_d = θ_t − atan(k_n n),

    θ_t the path's tangent angle at the closest point, n the signed offset (left positive), κ the
    curvature and v the speed along the heading. The first term is a heading potential centred on
    a direction that leans back toward the path, the second damps the turn rate about the path's
    own (v κ), and the third feeds forward the torque that the Rayleigh term −a θ̇ takes away at
    that rate: curves are followed without the lag of PT-2. ``frame(x, y)`` gives (t_x, t_y, κ, n,
    directed); undirected (a path's end point) means the heading may face either way.
    """

    frame: Frame
    K_theta: float = 100.0
    b: float = 14.0
    k_n: float = 2.0
    a: float = 2.0
    frames: Callable[..., tuple] | None = None
    """The same as ``frame`` for arrays of points (optional: batches use it, else loop)."""

    def torque_at(self, x: float, y: float, theta: float, speed: float, theta_dot: float) -> float:
        tx, ty, kappa, n, directed = self.frame(x, y)
        theta_d = math.atan2(ty, tx) - math.atan(self.k_n * n)
        rate = speed * kappa
        error = theta - theta_d
        if not directed:  # aiming at a point (a path's end): forward or backward will do
            error = (error + math.pi / 2) % math.pi - math.pi / 2
        return -self.K_theta * math.sin(error) - self.b * (theta_dot - rate) + self.a * rate

    def torque_batch(self, x, y, theta, speed, theta_dot):
        """:meth:`torque_at` for arrays (needs ``frames``)."""
        assert self.frames is not None, "PathHeading.torque_batch needs frames"
        tx, ty, kappa, n, directed = self.frames(x, y)
        error = theta - (np.arctan2(ty, tx) - np.arctan(self.k_n * n))
        error = np.where(directed, error, (error + np.pi / 2) % np.pi - np.pi / 2)
        rate = speed * kappa
        return -self.K_theta * np.sin(error) - self.b * (theta_dot - rate) + self.a * rate

    def torque(self, q, qdot):
        q = np.asarray(q)
        qdot = np.asarray(qdot)
        if q.ndim > 1 and self.frames is not None:
            th = q[..., 2]
            v = qdot[..., 0] * np.cos(th) + qdot[..., 1] * np.sin(th)
            out = self.torque_batch(
                q[..., 0].ravel(), q[..., 1].ravel(), th.ravel(), v.ravel(), qdot[..., 2].ravel()
            )
            return out.reshape(q.shape[:-1])
        if q.ndim == 1:
            v = qdot[0] * math.cos(q[2]) + qdot[1] * math.sin(q[2])
            return self.torque_at(float(q[0]), float(q[1]), float(q[2]), float(v), float(qdot[2]))
        flat_q, flat_qd = q.reshape(-1, q.shape[-1]), qdot.reshape(-1, q.shape[-1])
        out = [self.torque(a, b) for a, b in zip(flat_q, flat_qd, strict=True)]
        return np.array(out).reshape(q.shape[:-1])


@dataclass(frozen=True)
class Gains:
    """Controller gains: K* of (6.4.2) and the Rayleigh dissipation gain a (section 6.2).

    ``fade`` > 0 lets τ* go where |∇V*| is below about ``fade`` (:func:`fade_factor`), so that a
    vehicle at its goal stops turning; 0, the default, is the report's law as stated.
    """

    K_star: float = 1.0
    a: float = 1.0
    saturation: str = "componentwise"
    fade: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.fade, int | float) and 0 <= self.fade < math.inf):
            raise ValueError(f"Gains.fade = {self.fade!r}: must be a finite number >= 0")
        for name in ("K_star", "a"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v)):
                raise ValueError(f"Gains.{name} = {v!r}: must be a finite number")
        if self.a < 0:
            raise ValueError(f"Gains.a = {self.a!r}: must be >= 0 (it removes energy)")
        if self.saturation not in SATURATIONS:
            raise ValueError(f"Gains.saturation = {self.saturation!r}: one of {SATURATIONS}")


@dataclass(frozen=True)
class VirtualSurfaceController:
    """Torques that make a vehicle roll on ``surface`` like the virtual system (6.2.3)-(6.2.7).

    ``method = "closed"`` uses the disk's closed form (6.3.1)-(6.3.2) (vectorized over batches);
    ``"matching"`` solves (6.2.7) numerically for any vehicle. The disk defaults to the closed
    form, every other vehicle to matching.
    """

    vehicle: Vehicle
    surface: SurfaceLike
    gains: Gains
    method: str | None = None
    heading: HeadingLaw | None = None

    @property
    def resolved_method(self) -> str:
        if self.method is not None:
            return self.method
        return "closed" if isinstance(self.vehicle, RollingDisk) else "matching"

    def torques(self, q: NDArray, qdot: NDArray) -> NDArray:
        V_x, V_y = self.surface.gradient(q[..., 0], q[..., 1])
        g = self.gains
        if self.resolved_method == "closed":
            return disk_torques(
                self.vehicle, q, qdot, V_x, V_y, g.K_star, g.a, g.saturation, self.heading, g.fade
            )
        if q.ndim == 1:
            F = virtual_force(
                self.vehicle, q, qdot, V_x, V_y, g.K_star, g.a, g.saturation, self.heading, g.fade
            )
            return matched_torques(self.vehicle, q, F)
        flat_q, flat_qd = q.reshape(-1, q.shape[-1]), qdot.reshape(-1, q.shape[-1])
        out = [
            matched_torques(
                self.vehicle,
                qi,
                virtual_force(
                    self.vehicle, qi, qdi, gx, gy, g.K_star, g.a, g.saturation, self.heading, g.fade
                ),
            )
            for qi, qdi, gx, gy in zip(flat_q, flat_qd, V_x.ravel(), V_y.ravel(), strict=True)
        ]
        return np.array(out).reshape(*q.shape[:-1], -1)

    def __call__(self, t: float, q: NDArray, qdot: NDArray) -> NDArray:
        return self.torques(q, qdot)


def rolling_energy(disk, surface: SurfaceLike, q: NDArray, qdot: NDArray) -> NDArray:
    """W = V* + ½(mρ² + J_roll) φ̇²: along the disk's closed loop dW/dt = −a φ̇² (ERRATA)."""
    return surface.value(q[..., 0], q[..., 1]) + 0.5 * disk.rolling_inertia() * qdot[..., 3] ** 2


def total_energy(vehicle, surface: SurfaceLike, q: NDArray, qdot: NDArray) -> NDArray:
    """V* + kinetic energy (not monotone under τ*: it can pump spin energy, ERRATA)."""
    G = vehicle.metric(q if q.ndim == 1 else q[0])
    ke = 0.5 * np.einsum("...i,ij,...j->...", qdot, G, qdot)
    return surface.value(q[..., 0], q[..., 1]) + ke
