"""The generic constrained engine: projections, multipliers, Christoffel terms, energy."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from dynamics import engine
from dynamics.autodiff import complex_step_jacobian
from dynamics.engine import GenericSystem
from dynamics.integrate import generic_rhs, solve
from tests.strategies import vehicle_states


@given(vehicle_states())
def test_projections_are_g_orthogonal_complements(state):
    vehicle, q, _, _ = state
    G = vehicle.metric(q)
    P, Pp = engine.projections(vehicle, q)
    n = vehicle.n
    np.testing.assert_allclose(P @ P, P, atol=1e-9)  # idempotent
    np.testing.assert_allclose(Pp @ Pp, Pp, atol=1e-9)
    np.testing.assert_allclose(P + Pp, np.eye(n), atol=1e-12)
    # G-orthogonal: <P u, Pp v>_G = 0 for all u, v, i.e. Pᵀ G Pp = 0; P is G-self-adjoint.
    scale = np.max(np.abs(G))
    np.testing.assert_allclose(P.T @ G @ Pp, 0, atol=1e-9 * scale)
    np.testing.assert_allclose(G @ P, (G @ P).T, atol=1e-9 * scale)
    # image of P_D lies in D = ker Ω
    omega = vehicle.constraints(q)
    np.testing.assert_allclose(omega @ P, 0, atol=1e-9 * max(1, np.max(np.abs(omega))))
    # P_D X_i = X_i for the report's vector fields
    for X in vehicle.vector_fields().values():
        x = np.asarray(X(q), dtype=float)
        np.testing.assert_allclose(P @ x, x, atol=1e-9 * max(1.0, np.max(np.abs(x))))


@given(vehicle_states())
def test_perp_projection_formula_of_errata(state):
    """P_D⊥ = G⁻¹Ωᵀ(ΩG⁻¹Ωᵀ)⁻¹Ω (ERRATA item 3) equals I − P_D from the basis formula (5.4.2)."""
    vehicle, q, _, _ = state
    G, omega = vehicle.metric(q), vehicle.constraints(q)
    Gi = np.linalg.inv(G)
    Pp = Gi @ omega.T @ np.linalg.solve(omega @ Gi @ omega.T, omega)
    np.testing.assert_allclose(engine.projections(vehicle, q)[1], Pp, atol=1e-9)


def test_disk_projection_matches_corrected_5_4_4():
    """(5.4.4) with ERRATA item 2: entry (θ, θ) is 1, and P_D⊥ matches (5.4.5)."""
    from dynamics.vehicles import RollingDisk

    m, rho, J = 2.0, 0.7, 0.3
    d = RollingDisk(m=m, rho=rho, J_spin=1.3, J_roll=J)
    th = 0.9
    c, s = np.cos(th), np.sin(th)
    M = m * rho**2 + J
    P_expected = (
        np.array(
            [
                [m * rho**2 * c * c, m * rho**2 * c * s, 0, rho * J * c],
                [m * rho**2 * c * s, m * rho**2 * s * s, 0, rho * J * s],
                [0, 0, M, 0],
                [m * rho * c, m * rho * s, 0, J],
            ]
        )
        / M
    )
    Pp_expected = (
        np.array(
            [
                [J + m * rho**2 * s * s, -m * rho**2 * c * s, 0, -rho * J * c],
                [-m * rho**2 * c * s, J + m * rho**2 * c * c, 0, -rho * J * s],
                [0, 0, 0, 0],
                [-m * rho * c, -m * rho * s, 0, m * rho**2],
            ]
        )
        / M
    )
    P, Pp = engine.projections(d, np.array([1.0, 2.0, th, 3.0]))
    np.testing.assert_allclose(P, P_expected, atol=1e-14)
    np.testing.assert_allclose(Pp, Pp_expected, atol=1e-14)


@given(vehicle_states())
def test_constrained_acceleration_respects_differentiated_constraint(state):
    vehicle, q, qdot, tau = state
    acc = engine.constrained_acceleration(vehicle, q, qdot, vehicle.input_matrix() @ tau)
    omega = vehicle.constraints(q)
    domega = complex_step_jacobian(vehicle.constraints, q)
    residual = omega @ acc.qddot + np.einsum("ajk,j,k->a", domega, qdot, qdot)
    np.testing.assert_allclose(residual, 0, atol=1e-8 * (1 + np.max(np.abs(acc.qddot))))
    # and the equation of motion itself: G q̈ = F + Ωᵀλ (constant metric: no Christoffel terms)
    lhs = vehicle.metric(q) @ acc.qddot
    np.testing.assert_allclose(
        lhs, vehicle.input_matrix() @ tau + omega.T @ acc.lam, atol=1e-8 * (1 + np.max(abs(lhs)))
    )


def chaplygin_sleigh(m=1.3, b=0.6, J=0.4):
    """A knife edge at (x, y) whose centre of mass sits b ahead: metric depends on θ."""

    def metric(q):
        th = q[2]
        s, c = np.sin(th), np.cos(th)
        return np.array(
            [
                [m, 0 * th, -m * b * s],
                [0 * th, m + 0 * th, m * b * c],
                [-m * b * s, m * b * c, J + m * b**2 + 0 * th],
            ]
        )

    def constraints(q):
        th = q[2]
        return np.array([[-np.sin(th), np.cos(th), 0 * th]])

    return GenericSystem(("x", "y", "theta"), metric, constraints), (m, b, J)


def test_christoffel_terms_on_a_configuration_dependent_metric():
    """The Chaplygin sleigh's known reduced equations: v̇ = b ω², (J + m b²) ω̇ = −m b v ω."""
    sleigh, (m, b, J) = chaplygin_sleigh()
    rng = np.random.default_rng(3)
    for _ in range(20):
        th, v, w = rng.uniform(-3, 3, 3)
        q = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), th])
        qdot = np.array([v * np.cos(th), v * np.sin(th), w])
        acc = engine.constrained_acceleration(sleigh, q, qdot, np.zeros(3)).qddot
        vdot = np.cos(th) * acc[0] + np.sin(th) * acc[1]
        assert abs(vdot - b * w**2) < 1e-12
        assert abs(acc[2] + m * b * v * w / (J + m * b**2)) < 1e-12


def test_free_particle_in_polar_coordinates_moves_on_a_straight_line():
    """Unconstrained, G = diag(1, r²): the engine's Christoffel terms give straight lines."""
    polar = GenericSystem(
        ("r", "vartheta"),
        lambda q: np.array([[1 + 0 * q[0], 0 * q[0]], [0 * q[0], q[0] ** 2]]),
        lambda q: np.zeros((0, 2)),
    )
    y0 = np.array([1.0, 0.0, 0.0, 1.0])  # at (1, 0) moving with velocity (0, 1)
    sol = solve(generic_rhs(polar, lambda t, q, qd: np.zeros(2)), (0, 2), y0, t_eval=[2.0])
    r, vt = sol.y[-1, :2]
    np.testing.assert_allclose([r * np.cos(vt), r * np.sin(vt)], [1.0, 2.0], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(vehicle_states())
def test_energy_is_conserved_without_forces(state):
    vehicle, q, qdot, _ = state
    f = generic_rhs(vehicle, lambda t, q, qd: np.zeros(vehicle.n))
    sol = solve(f, (0.0, 3.0), np.concatenate([q, qdot]), t_eval=[3.0])
    qe, qde = sol.y[-1, : vehicle.n], sol.y[-1, vehicle.n :]
    e0 = engine.kinetic_energy(vehicle, q, qdot)
    assert abs(engine.kinetic_energy(vehicle, qe, qde) - e0) <= 1e-8 * (1 + e0)


def test_energy_is_conserved_on_the_sleigh():
    sleigh, _ = chaplygin_sleigh()
    th, v, w = 0.3, 1.0, 2.0
    y0 = np.array([0, 0, th, v * np.cos(th), v * np.sin(th), w])
    sol = solve(generic_rhs(sleigh, lambda t, q, qd: np.zeros(3)), (0, 10), y0)
    e = [engine.kinetic_energy(sleigh, y[:3], y[3:]) for y in sol.y]
    assert np.ptp(e) < 1e-8
    assert max(engine.constraint_residual(sleigh, y[:3], y[3:]) for y in sol.y) < 1e-8


def test_kinetic_energy_and_residual():
    from dynamics.vehicles import RollingDisk

    d = RollingDisk(m=2, rho=0.5, J_spin=3, J_roll=4)
    q = np.array([0.0, 0.0, 0.0, 0.0])
    assert engine.kinetic_energy(d, q, np.array([1.0, 0, 1.0, 2.0])) == 0.5 * (2 + 3 + 16)
    assert engine.constraint_residual(d, q, np.array([1.0, 0, 0, 2.0])) == 0.0
    assert engine.constraint_residual(d, q, np.array([1.0, 1.0, 0, 2.0])) == 1.0
