"""The vehicles' closed forms (5.4.6), (5.4.9) against the generic engine, and their parameters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from dynamics import engine
from dynamics.vehicles import RollingDisk, TwoWheeledRobot
from tests.strategies import disks, robots, vehicle_states


@given(vehicle_states())
def test_closed_form_matches_generic_engine(state):
    vehicle, q, qdot, tau = state
    generic = engine.constrained_acceleration(vehicle, q, qdot, vehicle.input_matrix() @ tau)
    closed = vehicle.accelerations(q, qdot, tau)
    scale = 1 + np.max(np.abs(generic.qddot))
    np.testing.assert_allclose(closed, generic.qddot, rtol=0, atol=1e-12 * scale)


@given(vehicle_states(robots))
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
    assert RollingDisk() == RollingDisk(m=1, rho=1, J_spin=1, J_roll=1)
    assert TwoWheeledRobot() == TwoWheeledRobot(m=1, rho=1, I_body=1, J_roll=1, d=1)


@given(vehicle_states())
def test_connection_form_reproduces_the_constrained_velocities(state):
    """Group velocity v_g = −T_eL_g A(x) ẋ (Examples 5.3.9, 5.3.10) equals the one in D."""
    vehicle, q, qdot, _ = state
    v_base = qdot[list(vehicle.base)]
    v_group = -vehicle.left_translation(q) @ vehicle.connection(q) @ v_base
    np.testing.assert_allclose(
        v_group, qdot[list(vehicle.group)], atol=1e-9 * (1 + np.max(np.abs(qdot)))
    )
