"""The reference step (:meth:`dynamics.simulate.Stepper._advance`): RK4 on D of the generic
constrained engine's accelerations (4.4.4) under the reference controller, in the bundle
coordinates (q, base rates) with q̇ = lift(q, r) (Examples 5.3.9-5.3.10); it keeps q̇ on D and,
on the robot, the heading invariant; the compiled loop is the same step."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics import engine
from dynamics.control import Gains, VirtualSurfaceController
from dynamics.integrate import rk4_step
from dynamics.simulate import Stepper
from dynamics.strategies import Descent
from dynamics.vehicles import RollingDisk, TwoWheeledRobot, lift
from surfaces import CurveDrive, CurveTrough, GaussianObstacle, GoalBowl, PathTrough, Surface

WP = ((-5.0, 0.0), (0.0, 2.0), (5.0, -1.0))
SURFACE = Surface(
    (PathTrough("sine"), CurveTrough(WP), CurveDrive(WP), GaussianObstacle(1, 1, 4, 0.7))
)
VEHICLES = [
    RollingDisk(m=1.5, rho=0.7, J_spin=0.4, J_roll=1.3),
    TwoWheeledRobot(m=1.5, rho=0.7, I_body=0.8, J_roll=0.3, d=0.9),
]


@pytest.mark.parametrize("vehicle", VEHICLES, ids=["disk", "robot"])
@pytest.mark.parametrize(("saturation", "fade"), [("componentwise", 0.0), ("norm", 0.2)])
def test_the_reference_step_is_rk4_on_D_of_the_generic_engine(vehicle, saturation, fade):
    gains = Gains(5.0, 1.5, saturation, fade)
    ctl = VirtualSurfaceController(vehicle, SURFACE, gains)
    n, base = vehicle.n, list(vehicle.base)
    B = vehicle.input_matrix()

    def on_D(t, z):  # (q, r) -> (q̇, ṙ) by the generic engine (4.4.4)
        q = z[:n]
        qdot = lift(vehicle, q, z[n:])
        qdd = engine.constrained_acceleration(vehicle, q, qdot, B @ ctl.torques(q, qdot)).qddot
        return np.concatenate([qdot, qdd[base]])

    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-4, 4, n)
        y = np.concatenate([q, lift(vehicle, q, rng.normal(size=2))])
        st = Stepper(vehicle, Descent(SURFACE, gains), y, engine="reference")
        new = st._advance(y, 0.01)
        z = rk4_step(on_D, 0.0, np.concatenate([q, y[n:][base]]), 0.01)
        want = np.concatenate([z[:n], lift(vehicle, z[:n], z[n:])])
        np.testing.assert_allclose(new, want, rtol=1e-10, atol=1e-10)
        assert np.max(np.abs(vehicle.constraints(new[:n]) @ new[n:])) < 1e-12


@pytest.mark.parametrize("which", ["compiled", "reference"])
def test_the_robot_keeps_its_heading_invariant(which):
    robot = TwoWheeledRobot()
    strategy = Descent(Surface((GoalBowl(3.0, 1.0),)), Gains(4.0, 2.0, "norm", 0.2))
    q0 = np.array([-4.0, 2.0, 0.5, 0.0, 0.0])
    y0 = np.concatenate([q0, lift(robot, q0, np.array([0.3, -0.1]))])
    st = Stepper(robot, strategy, y0, engine=which)
    st.step(500)
    assert abs(robot.heading_invariant(st.y[:5]) - robot.heading_invariant(q0)) < 1e-9
    assert st.loop == which
