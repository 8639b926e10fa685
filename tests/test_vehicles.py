"""The vehicles' closed forms (5.4.6), (5.4.9) against the generic engine, and their parameters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from dynamics import engine
from dynamics.vehicles import DEFAULT_PARTS, RobotParts, RollingDisk, TwoWheeledRobot
from tests.strategies import disks, robots, vehicle_states


@given(vehicle_states())
def test_closed_form_matches_generic_engine(state):
    vehicle, q, qdot, tau = state
    generic = engine.constrained_acceleration(vehicle, q, qdot, vehicle.input_matrix() @ tau)
    closed = vehicle.accelerations(q, qdot, tau)
    scale = 1 + np.max(np.abs(generic.qddot))
    np.testing.assert_allclose(closed, generic.qddot, rtol=0, atol=1e-12 * scale)


@given(vehicle_states(robots()))
def test_robot_psi_L_row_is_not_the_printed_copy_of_psi_R(state):
    """ERRATA item 1: with τ_R ≠ τ_L the two wheel accelerations differ."""
    vehicle, q, qdot, _ = state
    tau = np.array([1.0, -1.0])
    acc = vehicle.accelerations(q, qdot, tau)
    assert acc[3] == pytest.approx(-acc[4], rel=1e-12)
    assert acc[3] != pytest.approx(acc[4])


@given(vehicle_states(disks))
def test_disk_rolling_depends_on_m_and_J_roll_only_through_their_sum(state):
    d, q, qdot, tau = state
    M = d.m * d.rho**2 + d.J_roll
    other = RollingDisk(m=M / d.rho**2 / 2, rho=d.rho, J_spin=d.J_spin, J_roll=M / 2)
    np.testing.assert_allclose(
        d.accelerations(q, qdot, tau), other.accelerations(q, qdot, tau), rtol=1e-12, atol=1e-12
    )


def test_closed_forms_are_vectorized():
    rng = np.random.default_rng(0)
    for vehicle in (RollingDisk(), TwoWheeledRobot()):
        n = vehicle.n
        q = rng.normal(size=(7, 3, n))
        qd = rng.normal(size=(7, 3, n))
        tau = rng.normal(size=(7, 3, 2))
        batch = vehicle.accelerations(q, qd, tau)
        assert batch.shape == (7, 3, n)
        np.testing.assert_array_equal(
            batch[4, 1], vehicle.accelerations(q[4, 1], qd[4, 1], tau[4, 1])
        )


@pytest.mark.parametrize("cls", [RollingDisk, TwoWheeledRobot])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_parameters_must_be_positive_and_finite(cls, bad):
    with pytest.raises(ValueError, match=r"rho = .*must be a finite number > 0"):
        cls(rho=bad)


def test_defaults_are_the_errata_conventions():
    """The disk's are the report's unit set; the robot's are a robot that can be built, with
    the unit set's accelerations (see the test below)."""
    assert RollingDisk() == RollingDisk(m=1, rho=1, J_spin=1, J_roll=1)
    assert TwoWheeledRobot() == TwoWheeledRobot(m=2, rho=1, I_body=1.25, J_roll=0.5, d=1)


@given(vehicle_states())
def test_connection_form_reproduces_the_constrained_velocities(state):
    """Group velocity v_g = −T_eL_g A(x) ẋ (Examples 5.3.9, 5.3.10) equals the one in D."""
    vehicle, q, qdot, _ = state
    v_base = qdot[list(vehicle.base)]
    v_group = -vehicle.left_translation(q) @ vehicle.connection(q) @ v_base
    np.testing.assert_allclose(
        v_group, qdot[list(vehicle.group)], atol=1e-9 * (1 + np.max(np.abs(qdot)))
    )


def test_a_robot_from_its_parts_is_the_lumped_robot_and_its_metric_is_the_parts_kinetic_energy():
    """m = m_c + 2 m_w, I_body = I_c + 2 (J_d + m_w d²/4), J_roll = J_s: the kinetic energy of
    the chassis and the two wheels (each a rigid body at ±d/2 on the axle, spinning at ψ̇ and
    yawing with θ̇), summed part by part, equals ½ q̇ᵀ G q̇ of the lumped metric (5.4.7)."""
    parts = RobotParts(
        chassis_mass=3.0,
        chassis_inertia=0.7,
        wheel_mass=0.4,
        wheel_spin_inertia=0.05,
        wheel_diameter_inertia=0.03,
        rho=0.4,
        d=0.9,
    )
    robot = TwoWheeledRobot.from_parts(parts)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qdot = rng.normal(size=5), rng.normal(size=5)
        th, thd = q[2], qdot[2]
        energy = 0.5 * 3.0 * qdot[:2] @ qdot[:2] + 0.5 * 0.7 * thd**2
        for side, spin in ((-1, qdot[3]), (+1, qdot[4])):  # centres at ±(d/2)(−sin θ, cos θ)
            v = qdot[:2] + side * 0.45 * thd * np.array([-np.cos(th), -np.sin(th)])
            energy += 0.5 * 0.4 * v @ v + 0.5 * 0.05 * spin**2 + 0.5 * 0.03 * thd**2
        assert np.isclose(energy, 0.5 * qdot @ robot.metric(q) @ qdot, rtol=1e-12)


def test_a_lumped_robot_that_no_rigid_robot_has_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"J_roll = 1 with m = 1, rho = 1: no rigid robot"):
        TwoWheeledRobot(m=1.0, I_body=1.0, J_roll=1.0)
    with pytest.raises(ValueError, match=r"I_body = 0.6: no rigid robot.*at least .* = 0.75"):
        TwoWheeledRobot(I_body=0.6)
    with pytest.raises(ValueError, match=r"wheel_spin_inertia = 2: a wheel of mass 0.5"):
        RobotParts(wheel_spin_inertia=2.0)
    with pytest.raises(ValueError, match=r"wheel_diameter_inertia = 0.1: .* at least half"):
        RobotParts(wheel_diameter_inertia=0.1)
    assert TwoWheeledRobot() == TwoWheeledRobot.from_parts(DEFAULT_PARTS)


def test_the_default_robot_moves_as_the_unit_set_did():
    """The defaults (a buildable robot) keep mρ² + 2J_roll = 3 and 2I_body ρ² + J_roll d² = 3,
    the unit set's (m = I_body = J_roll = 1): the same accelerations under any torques."""
    robot = TwoWheeledRobot()
    m, rho, Ib, J, d = 1.0, 1.0, 1.0, 1.0, 1.0  # the unit set, in the closed form (5.4.9)
    rng = np.random.default_rng(5)
    q, qdot, tau = rng.normal(size=(4, 5)), rng.normal(size=(4, 5)), rng.normal(size=(4, 2))
    acc = robot.accelerations(q, qdot, tau)
    fwd = rho / (m * rho**2 + 2 * J) * (tau[:, 0] + tau[:, 1])
    thdd = rho * d / (2 * Ib * rho**2 + J * d**2) * (tau[:, 0] - tau[:, 1])
    den = 2 * (m * rho**2 + 2 * J) * (2 * Ib * rho**2 + J * d**2)
    A, B = 4 * J * d**2 + rho**2 * (m * d**2 + 4 * Ib), rho**2 * (m * d**2 - 4 * Ib)
    assert np.allclose(acc[:, 2], thdd, atol=1e-14)
    assert np.allclose(acc[:, 3], (A * tau[:, 0] - B * tau[:, 1]) / den, atol=1e-14)
    assert np.allclose(acc[:, 4], (A * tau[:, 1] - B * tau[:, 0]) / den, atol=1e-14)
    assert np.allclose(
        acc[:, 0],
        np.cos(q[:, 2]) * fwd
        - rho * qdot[:, 2] * 0.5 * (qdot[:, 3] + qdot[:, 4]) * np.sin(q[:, 2]),
        atol=1e-14,
    )
