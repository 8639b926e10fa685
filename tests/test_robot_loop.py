"""The robot's plain-float closed loop: its torques are the matching (6.2.7) solved by the generic
engine, its rates are the engine's constrained accelerations, its steps are RK4 of them, to 1e-10."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import engine
from dynamics.control import Gains, VirtualSurfaceController, matched_torques, virtual_force
from dynamics.fastloop import RobotLoop
from dynamics.integrate import rk4_step, vehicle_rhs
from dynamics.simulate import Stepper, fast_loop
from dynamics.strategies import Descent
from dynamics.vehicles import TwoWheeledRobot
from surfaces import CurveDrive, CurveTrough, GaussianObstacle, GoalBowl, PathTrough, Surface

finite = st.floats(-5.0, 5.0, allow_nan=False)
positive = st.floats(0.2, 3.0, allow_nan=False)


def on_D(robot, q, base_rates):
    qd = engine.project_velocity(robot, q, np.concatenate([[0.0, 0.0, 0.0], base_rates]))
    return np.concatenate([q, qd])


@given(
    q=st.lists(finite, min_size=5, max_size=5),
    w=st.lists(finite, min_size=2, max_size=2),
    grad=st.lists(finite, min_size=2, max_size=2),
    params=st.lists(positive, min_size=5, max_size=5),
    K=st.floats(-10.0, 10.0),
    a=st.floats(0.0, 10.0),
    saturation=st.sampled_from(["componentwise", "norm"]),
    fade=st.sampled_from([0.0, 0.2]),
)
def test_the_closed_form_matching_is_the_engines(q, w, grad, params, K, a, saturation, fade):
    robot = TwoWheeledRobot(*params)
    gains = Gains(K, a, saturation, fade)
    Vx, Vy = grad
    loop = RobotLoop(robot, lambda x, y: (Vx, Vy), gains)
    y = on_D(robot, np.array(q), np.array(w))
    F = virtual_force(robot, y[:5], y[5:], Vx, Vy, K, a, saturation, None, fade)
    expected = matched_torques(robot, y[:5], F)
    np.testing.assert_allclose(loop.torques(y), expected, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("saturation, fade", [("componentwise", 0.0), ("norm", 0.2)])
def test_its_rates_and_steps_are_the_generic_engines(saturation, fade):
    wp = ((-5.0, 0.0), (0.0, 2.0), (5.0, -1.0))
    surface = Surface(
        (PathTrough("sine"), CurveTrough(wp), CurveDrive(wp), GaussianObstacle(1, 1, 4, 0.7))
    )
    robot = TwoWheeledRobot(m=1.5, rho=0.7, I_body=0.4, J_roll=1.3, d=0.9)
    gains = Gains(5.0, 1.5, saturation, fade)
    loop = RobotLoop(robot, surface.gradient_at, gains)
    f = vehicle_rhs(robot, VirtualSurfaceController(robot, surface, gains))
    rng = np.random.default_rng(5)
    for _ in range(30):
        y = on_D(robot, rng.uniform(-4, 4, 5), rng.normal(size=2))
        d = f(0.0, y)
        rates = loop.rates(y[0], y[1], y[2], y[8], y[9])
        np.testing.assert_allclose(rates, [d[0], d[1], d[2], d[8], d[9]], rtol=1e-10, atol=1e-10)
        generic = rk4_step(f, 0.0, y, 0.01)
        generic[5:] = engine.project_velocity(robot, generic[:5], generic[5:])
        np.testing.assert_allclose(loop.step(y.tolist(), 0.01), generic, rtol=1e-10, atol=1e-10)


def test_the_stepper_takes_it_for_the_robot_and_runs_as_the_generic_path():
    robot = TwoWheeledRobot()
    strategy = Descent(Surface((GoalBowl(3.0, 1.0),)), Gains(4.0, 2.0, "norm", 0.2))
    y0 = on_D(robot, np.array([-4.0, 2.0, 0.5, 0.0, 0.0]), np.array([0.3, -0.1]))
    fast = Stepper(robot, strategy, y0)
    slow = Stepper(robot, strategy, y0)
    assert isinstance(fast_loop(robot, fast.controller), RobotLoop)
    slow.use_generic()  # the numpy RK4 of the engine's rates with P_D after each step
    fast.step(500)
    slow.step(500)
    np.testing.assert_allclose(fast.y, slow.y, rtol=0, atol=1e-9)
    assert abs(robot.heading_invariant(fast.y[:5]) - robot.heading_invariant(y0[:5])) < 1e-9
