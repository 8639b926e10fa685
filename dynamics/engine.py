"""The generic constrained simple mechanical system (report chapters 2 and 4).

A system is anything with

* ``coordinates``: the names of q in R^n,
* ``metric(q)``: the kinetic-energy metric [G](q), an n x n symmetric positive-definite matrix,
* ``constraints(q)``: Ω(q), m x n, whose rows are the one-forms that annihilate D (Ω q̇ = 0).

Both must be written with numpy so that they accept complex ``q`` (the engine differentiates
them by complex step). A system may instead provide ``metric_derivative(q)`` and
``constraints_derivative(q)`` (index order ``[..., k]`` = ∂/∂q_k) to skip that.

From these the engine computes, numerically and for any such system, a basis of D, the
G-orthogonal projections P_D and P_D⊥ (eq. 5.4.2; the printed (5.4.3)-(5.4.4) are wrong, see
ERRATA items 2-3), the constraint force λ and the constrained accelerations (eq. 4.4.4):

    G q̈ + C(q, q̇) = F + Ωᵀ λ,     Ω q̈ + Ω̇ q̇ = 0,

where C_i = Σ_jk (∂_k G_ij − ½ ∂_i G_jk) q̇_j q̇_k are the Christoffel (Coriolis) terms.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from dynamics.autodiff import complex_step_jacobian


class MechanicalSystem(Protocol):
    """What the engine needs to know about a constrained simple mechanical system."""

    @property
    def coordinates(self) -> tuple[str, ...]: ...

    def metric(self, q: NDArray) -> NDArray: ...

    def constraints(self, q: NDArray) -> NDArray: ...


@dataclass(frozen=True)
class GenericSystem:
    """A constrained system given by plain functions, for systems that are not vehicles.

    Parameters
    ----------
    coordinates
        Names of the configuration coordinates.
    metric
        q -> [G](q), n x n.
    constraints
        q -> Ω(q), m x n (may have m = 0 rows).
    """

    coordinates: tuple[str, ...]
    metric_fn: Callable[[NDArray], ArrayLike]
    constraints_fn: Callable[[NDArray], ArrayLike]

    def metric(self, q: NDArray) -> NDArray:
        return np.asarray(self.metric_fn(q))

    def constraints(self, q: NDArray) -> NDArray:
        out = np.asarray(self.constraints_fn(q))
        return out.reshape(-1, len(self.coordinates))


def metric_derivative(system: MechanicalSystem, q: NDArray) -> NDArray:
    """Return dG with ``dG[i, j, k] = ∂G_ij/∂q_k``."""
    if hasattr(system, "metric_derivative"):
        return np.asarray(system.metric_derivative(q))
    return complex_step_jacobian(system.metric, q)


def constraints_derivative(system: MechanicalSystem, q: NDArray) -> NDArray:
    """Return dΩ with ``dΩ[a, j, k] = ∂Ω_aj/∂q_k``."""
    if hasattr(system, "constraints_derivative"):
        return np.asarray(system.constraints_derivative(q))
    return complex_step_jacobian(system.constraints, q)


def distribution_basis(system: MechanicalSystem, q: NDArray) -> NDArray:
    """Return an n x (n - m) matrix whose columns are an orthonormal basis of D_q = ker Ω(q)."""
    omega = system.constraints(np.asarray(q, dtype=float))
    if omega.shape[0] == 0:
        return np.eye(len(system.coordinates))
    return scipy.linalg.null_space(omega)


def projections(system: MechanicalSystem, q: NDArray) -> tuple[NDArray, NDArray]:
    """Return the G-orthogonal projections (P_D, P_D⊥) at q.

    P_D = X (Xᵀ G X)⁻¹ Xᵀ G for any basis X of D (eq. 5.4.2), and
    P_D⊥ = G⁻¹ Ωᵀ (Ω G⁻¹ Ωᵀ)⁻¹ Ω = I − P_D (ERRATA item 3).
    """
    q = np.asarray(q, dtype=float)
    G = system.metric(q)
    X = distribution_basis(system, q)
    P_D = X @ np.linalg.solve(X.T @ G @ X, X.T @ G)
    return P_D, np.eye(len(q)) - P_D


def coriolis(system: MechanicalSystem, q: NDArray, qdot: NDArray) -> NDArray:
    """Return C(q, q̇), the covector of Christoffel terms: C_i = Γ_ijk-lowered q̇_j q̇_k.

    From the Euler-Lagrange equations of L = ½ q̇ᵀ G q̇:
    C_i = Σ_jk (∂_k G_ij − ½ ∂_i G_jk) q̇_j q̇_k.
    """
    dG = metric_derivative(system, q)
    term1 = np.einsum("ijk,j,k->i", dG, qdot, qdot)
    term2 = np.einsum("jki,j,k->i", dG, qdot, qdot)
    return term1 - 0.5 * term2


@dataclass(frozen=True)
class ConstrainedAcceleration:
    """The solution of the constrained Euler-Lagrange equations at one state (eq. 4.4.4)."""

    qddot: NDArray
    """Constrained accelerations q̈."""
    lam: NDArray
    """Constraint-force multipliers λ (the constraint force is Ωᵀ λ, a covector)."""


def constrained_acceleration(
    system: MechanicalSystem, q: NDArray, qdot: NDArray, force: NDArray
) -> ConstrainedAcceleration:
    """Solve G q̈ + C = F + Ωᵀ λ with Ω q̈ + Ω̇ q̇ = 0 for q̈ and λ.

    ``force`` is the covector F (components F_i dq^i), for example ``B @ tau`` for actuator
    torques tau acting on the actuated coordinates.
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    G = system.metric(q)
    rhs = np.asarray(force, dtype=float) - coriolis(system, q, qdot)
    omega = system.constraints(q)
    Ginv_rhs = np.linalg.solve(G, rhs)
    if omega.shape[0] == 0:
        return ConstrainedAcceleration(Ginv_rhs, np.zeros(0))
    omega_dot_qdot = np.einsum("ajk,j,k->a", constraints_derivative(system, q), qdot, qdot)
    Ginv_omegaT = np.linalg.solve(G, omega.T)
    lam = np.linalg.solve(omega @ Ginv_omegaT, -omega_dot_qdot - omega @ Ginv_rhs)
    return ConstrainedAcceleration(Ginv_rhs + Ginv_omegaT @ lam, lam)


def kinetic_energy(system: MechanicalSystem, q: NDArray, qdot: NDArray) -> float:
    """Return ½ q̇ᵀ G(q) q̇."""
    qdot = np.asarray(qdot, dtype=float)
    return float(0.5 * qdot @ system.metric(np.asarray(q, dtype=float)) @ qdot)


def constraint_residual(system: MechanicalSystem, q: NDArray, qdot: NDArray) -> float:
    """Return |Ω(q) q̇|, zero along any motion that respects the constraints."""
    omega = system.constraints(np.asarray(q, dtype=float))
    return float(np.linalg.norm(omega @ np.asarray(qdot, dtype=float)))


def project_velocity(system: MechanicalSystem, q: NDArray, qdot: NDArray) -> NDArray:
    """Return P_D q̇: the admissible velocity nearest to q̇ in the kinetic-energy norm."""
    P_D, _ = projections(system, q)
    return P_D @ np.asarray(qdot, dtype=float)
