"""The virtual-surface controller: closed form (6.3.1)-(6.4.2), projection matching (6.2.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import engine
from dynamics.control import (
    Gains,
    VirtualSurfaceController,
    disk_torques,
    heading_torque,
    matched_torques,
    rolling_energy,
    virtual_force,
)
from dynamics.integrate import generic_rhs, solve, vehicle_rhs
from dynamics.vehicles import RollingDisk, TwoWheeledRobot
from surfaces import Drive, GaussianObstacle, GoalBowl, PathTrough, Surface
from tests.strategies import disks, robots, vehicle_states

grad = st.floats(-20, 20, allow_nan=False)
gain = st.floats(0, 10, allow_nan=False)


def test_disk_torques_by_hand():
    """A fixed state, computed by hand from (6.3.1), (6.3.2), (6.4.2)."""
    disk = RollingDisk(rho=0.5)
    th, thd, phd = math.pi / 6, 0.4, -1.2
    q = np.array([1.0, 2.0, th, 0.0])
    qd = np.array([0.0, 0.0, thd, phd])
    Vx, Vy, K, a = 3.0, -4.0, 2.0, 0.7
    tau_star = -K * (-0.5 * 3 / math.sqrt(10) + (math.sqrt(3) / 2) * (-4) / math.sqrt(17))
    tau_theta = -a * thd + tau_star
    tau_phi = -a * phd - 0.5 * (3 * math.sqrt(3) / 2 + (-4) * 0.5)
    out = disk_torques(disk, q, qd, Vx, Vy, K, a)
    assert out[0] == pytest.approx(tau_theta, rel=1e-14)
    assert out[1] == pytest.approx(tau_phi, rel=1e-14)


def test_heading_torque_turns_the_heading_downhill():
    # V* = -x: downhill is +x (θ = 0); a heading above it is turned back down and vice versa
    for th in (0.3, 1.0, 2.5):
        assert heading_torque(th, -1.0, 0.0, 6.0) < 0
        assert heading_torque(-th, -1.0, 0.0, 6.0) > 0
    assert heading_torque(0.0, -1.0, 0.0, 6.0) == 0


def test_norm_saturation_keeps_the_downhill_direction_on_slanted_slopes():
    g = 5.0 * np.array([math.cos(0.4), math.sin(0.4)])  # uphill at 0.4 rad; downhill at 0.4 - π
    downhill = 0.4 - math.pi
    assert abs(heading_torque(downhill, *g, 1.0, "norm")) < 1e-15
    assert abs(heading_torque(downhill, *g, 1.0, "componentwise")) > 1e-3


def test_fade_lets_tau_star_go_only_where_the_slope_vanishes():
    from dynamics.control import fade_factor

    theta, K = 0.3, 6.0
    for saturation in ("componentwise", "norm"):
        # on a slope (|grad V*| = 2 >> fade) tau* is the report's to 1 %
        plain = heading_torque(theta, 0.0, 2.0, K, saturation)
        assert heading_torque(theta, 0.0, 2.0, K, saturation, 0.2) == pytest.approx(plain, rel=0.01)
        # at a goal (|grad V*| = 1e-3) it is 4e-5 of the report's: the heading is let go
        tiny = heading_torque(theta, 1e-3, 0.0, K, saturation)
        faded = heading_torque(theta, 1e-3, 0.0, K, saturation, 0.2)
        assert abs(faded) < 5e-5 * abs(tiny) and abs(tiny) > 1e-4
    assert fade_factor(0.6, 0.8, 0.0) == 1.0 and fade_factor(0.0, 0.0, 0.1) == 0.0
    assert fade_factor(0.06, 0.08, 0.1) == pytest.approx(0.5)  # |grad| = fade: halved
    with pytest.raises(ValueError, match="fade"):
        Gains(fade=-1.0)


@given(vehicle_states(disks), grad, grad, gain, gain, st.floats(0.0, 2.0))
def test_matching_with_fade_reproduces_the_closed_form(state, Vx, Vy, K, a, fade):
    disk, q, qd, _ = state
    F = virtual_force(disk, q, qd, Vx, Vy, K, a, fade=fade)
    closed = disk_torques(disk, q, qd, Vx, Vy, K, a, fade=fade)
    np.testing.assert_allclose(
        matched_torques(disk, q, F), closed, rtol=1e-10, atol=1e-10 * (1 + np.abs(closed).max())
    )


@given(vehicle_states(disks), grad, grad, gain, gain)
def test_projection_matching_reproduces_the_disk_closed_form(state, Vx, Vy, K, a):
    """(6.2.7) solved numerically gives exactly (6.3.1)-(6.3.2) for the disk."""
    disk, q, qd, _ = state
    F = virtual_force(disk, q, qd, Vx, Vy, K, a)
    matched = matched_torques(disk, q, F)
    closed = disk_torques(disk, q, qd, Vx, Vy, K, a)
    np.testing.assert_allclose(matched, closed, rtol=1e-10, atol=1e-10 * (1 + np.abs(closed).max()))


@given(vehicle_states(robots()), grad, grad, gain, gain)
def test_robot_torques_satisfy_the_matching_condition(state, Vx, Vy, K, a):
    robot, q, qd, _ = state
    F = virtual_force(robot, q, qd, Vx, Vy, K, a)
    tau = matched_torques(robot, q, F)
    G = robot.metric(q)
    P_D, _ = engine.projections(robot, q)
    lhs = P_D @ np.linalg.solve(G, robot.input_matrix() @ tau)
    rhs = P_D @ np.linalg.solve(G, F)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * (1 + np.abs(rhs).max()))


def test_robot_heading_torque_reaches_the_wheels():
    """τ* dθ is no actuator force of the robot; through P_D it becomes opposite wheel torques."""
    robot = TwoWheeledRobot()
    q, _qd = np.zeros(5), np.zeros(5)
    F = np.zeros(5)
    F[2] = 1.0
    tau = matched_torques(robot, q, F)
    assert tau[0] == pytest.approx(-tau[1]) and tau[0] > 0


def test_bowl_closed_loop_is_the_printed_6_4_3():
    """With a = K* = 1 on the bowl, the closed loop equals (6.4.3) as printed."""
    disk = RollingDisk(m=1.3, rho=0.8, J_spin=0.6, J_roll=0.9)
    ctrl = VirtualSurfaceController(disk, Surface((GoalBowl(),)), Gains(1.0, 1.0))
    rng = np.random.default_rng(0)
    M = disk.rolling_inertia()
    for _ in range(20):
        x, y, th, phi, thd, phd = rng.uniform(-3, 3, 6)
        q = np.array([x, y, th, phi])
        qd = np.array([disk.rho * phd * np.cos(th), disk.rho * phd * np.sin(th), thd, phd])
        acc = disk.accelerations(q, qd, ctrl.torques(q, qd))
        common = phd + disk.rho * (x * np.cos(th) + y * np.sin(th))
        printed = [
            -disk.rho * np.cos(th) / M * common - disk.rho * thd * phd * np.sin(th),
            -disk.rho * np.sin(th) / M * common + disk.rho * thd * phd * np.cos(th),
            -(thd + (-np.sin(th) * x / np.sqrt(x * x + 1) + np.cos(th) * y / np.sqrt(y * y + 1)))
            / disk.J_spin,
            -common / M,
        ]
        np.testing.assert_allclose(acc, printed, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "surface",
    [
        Surface((PathTrough("sine"), Drive(1.0))),
        Surface((Drive(1.0), GaussianObstacle(2, 1, 3.0, 0.5), GaussianObstacle(0, -2, 2, 1))),
    ],
)
def test_closed_loop_matches_the_generic_engine(surface):
    disk = RollingDisk(J_spin=0.5, J_roll=2.0)
    ctrl = VirtualSurfaceController(disk, surface, Gains(6.0, 2.0))
    y0 = np.array([-3.0, 1.0, 0.5, 0, 0, 0, 0, 0])
    f_closed = vehicle_rhs(disk, ctrl)
    f_generic = generic_rhs(disk, lambda t, q, qd: disk.input_matrix() @ ctrl.torques(q, qd))
    a = solve(f_closed, (0, 15), y0, t_eval=[15.0]).y[-1]
    b = solve(f_generic, (0, 15), y0, t_eval=[15.0]).y[-1]
    np.testing.assert_allclose(a, b, atol=1e-7)


def test_rolling_energy_decreases_at_rate_a_phidot_squared():
    """dW/dt = −a φ̇² for any τ* (ERRATA): W(T) − W(0) = −a ∫ φ̇² dt."""
    disk = RollingDisk(J_spin=0.3)
    surface = Surface((PathTrough("sine"), Drive(1.0), GaussianObstacle(1, 0, 2, 1)))
    a = 1.7
    ctrl = VirtualSurfaceController(disk, surface, Gains(8.0, a))
    f = vehicle_rhs(disk, ctrl)
    # augment with ∫ φ̇² dt
    sol = solve(
        lambda t, y: np.append(f(t, y[:8]), y[7] ** 2),
        (0, 20),
        np.array([-3, 2, 2.0, 0, 0, 0, 1.0, 0, 0]),
    )
    W = rolling_energy(disk, surface, sol.y[:, :4], sol.y[:, 4:8])
    np.testing.assert_allclose(W - W[0], -a * sol.y[:, 8], atol=1e-7)
    assert np.all(np.diff(W) <= 1e-9)


def test_controller_is_vectorized_for_batches():
    disk = RollingDisk()
    ctrl = VirtualSurfaceController(disk, Surface((PathTrough(), Drive())), Gains(6, 2))
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    batch = ctrl.torques(q, qd)
    assert batch.shape == (5, 2)
    np.testing.assert_allclose(batch[3], ctrl.torques(q[3], qd[3]))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"a": -1.0}, "Gains.a = -1.0: must be >= 0"),
        ({"K_star": float("nan")}, "Gains.K_star = nan: must be a finite number"),
        ({"saturation": "soft"}, "Gains.saturation = 'soft'"),
    ],
)
def test_bad_gains_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        Gains(**kwargs)
