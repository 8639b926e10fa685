"""The parking strategy: stops at full poses; its switches wait for the state to settle."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from app.scenario import ParkSpec, Scenario, dumps, loads
from app.scenario.builtins import BUILTINS
from dynamics.control import HeadingPotential
from dynamics.simulate import Stepper, simulate
from dynamics.strategies import wrap_angle
from dynamics.vehicles import RollingDisk


def park_scenario(start, goal, vehicle=None, **kw):
    x, y, th = start
    s = (("x", x), ("y", y), ("theta", th), ("phi", 0.0), ("thetadot", 0.0), ("phidot", 0.0))
    return Scenario("p", "", vehicle or RollingDisk(), s, ParkSpec(*goal, **kw), ())


CASES = [
    ((-6.0, 4.0, math.pi / 3), (0.0, 0.0, 0.0)),  # the report's own Orient-Settle task
    ((8.0, -9.0, -2.0), (-3.0, 4.0, 2.5)),
    ((0.0, 0.0, 0.0), (0.0, 0.0, math.pi)),  # turn on the spot
    ((4.0, 0.0, math.pi / 2), (-4.0, 0.0, 0.0)),  # start on the line, heading across it
]


@pytest.mark.parametrize("start, goal", CASES)
def test_park_stops_at_the_full_pose(start, goal):
    s = park_scenario(start, goal)
    tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 45.0, 0.05)
    q = tr.q[-1]
    assert math.hypot(q[0] - goal[0], q[1] - goal[1]) < 0.01
    assert abs(wrap_angle(q[2] - goal[2])) < 0.01
    assert np.hypot(*tr.qdot[-1, :2]) < 1e-3
    assert [name for _, name in tr.switches] == ["turn", "roll"]


def test_the_report_strategy_misses_what_park_reaches():
    os_ = BUILTINS["orient-settle"]
    tr = simulate(os_.vehicle, os_.strategy_object(), os_.initial_state(), 45.0, 0.05)
    assert math.hypot(*tr.q[-1, :2]) > 1.0
    pk = BUILTINS["park"]
    tr = simulate(pk.vehicle, pk.strategy_object(), pk.initial_state(), 45.0, 0.05)
    assert math.hypot(*tr.q[-1, :2]) < 0.01


@pytest.mark.parametrize("scale", [{"J_spin": 0.5}, {"J_spin": 2.0}, {"m": 2.0}, {"J_roll": 0.5}])
def test_park_is_robust_to_parameter_changes_without_retuning(scale):
    start, goal = CASES[1]
    s = park_scenario(start, goal, replace(RollingDisk(), **scale))
    tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 60.0, 0.05)
    q = tr.q[-1]
    assert math.hypot(q[0] - goal[0], q[1] - goal[1]) < 0.01
    assert abs(wrap_angle(q[2] - goal[2])) < 0.01


def test_switches_ignore_a_heading_that_only_swings_through_theta_f():
    """Far from the line with θ = θ_f momentarily: Orient-Settle would switch, Park does not."""
    s = park_scenario((0.0, 5.0, 0.0), (0.0, 0.0, 0.0))
    strategy = s.strategy_object()
    y0 = s.initial_state()
    assert strategy.switch_function(0)(y0[:4], y0[4:]) < 0  # θ = θ_f, but 5 from the line
    moving_on_line = np.array([1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5])
    assert strategy.switch_function(0)(moving_on_line[:4], moving_on_line[4:]) < 0  # not stopped
    still_on_line = np.array([1.0, 0.001, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert strategy.switch_function(0)(still_on_line[:4], still_on_line[4:]) > 0
    swinging = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0])
    assert strategy.switch_function(1)(swinging[:4], swinging[4:]) < 0  # θ = θ_f, but turning


def test_speed_limited_park_keeps_the_speed_down():
    start, goal = CASES[1]
    fast = park_scenario(start, goal)
    slow = park_scenario(start, goal, max_speed=1.0)
    v = []
    for s in (fast, slow):
        tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 60.0, 0.02)
        v.append(np.hypot(tr.qdot[:, 0], tr.qdot[:, 1]).max())
        assert math.hypot(tr.q[-1, 0] - goal[0], tr.q[-1, 1] - goal[1]) < 0.01
    assert v[1] <= 1.0 + 1e-3 < v[0]


def test_heading_potential_pulls_to_theta_f_mod_2pi():
    h = HeadingPotential(0.5, 3.0)

    def at(theta):
        return h.torque(np.array([0.0, 0.0, theta, 0.0]), np.zeros(4))

    assert at(0.5) == 0 and at(0.5 + 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert at(0.6) < 0 < at(0.4)
    assert h.torque_at(0.0, 0.0, 0.6, 1.0, 0.0) == at(0.6)


def test_live_stepper_parks_too():
    s = BUILTINS["park"]
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=0.005)
    st.step(int(40 / 0.005))
    assert math.hypot(st.y[0], st.y[1]) < 0.01 and abs(wrap_angle(st.y[2])) < 0.01
    assert [n for _, n in st.switches] == ["turn", "roll"]
    assert len(st.switch_points) == 2


@pytest.mark.parametrize("kind", ["disk", "robot"])
def test_live_stepper_switches_where_the_generic_path_does(kind):
    """The compiled loop's switches (located in the kernel) fall at the reference's located
    times, to the same states (the generic engine's steps, switch watched on arrays)."""
    s = BUILTINS["park"].with_vehicle_kind(kind)
    fast = Stepper(s.vehicle, s.strategy_object(), s.initial_state())
    slow = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), engine="reference")
    fast.step(2500)
    slow.step(2500)
    assert [n for _, n in fast.switches] == ["turn", "roll"]
    assert [n for _, n in slow.switches] == ["turn", "roll"]
    for (ta, _), (tb, _) in zip(fast.switches, slow.switches, strict=True):
        assert ta == pytest.approx(tb, abs=1e-6)
    np.testing.assert_allclose(fast.y, slow.y, rtol=0, atol=1e-7)


def test_park_scenario_round_trips():
    s = park_scenario((1.0, 2.0, 0.3), (4.0, -1.0, 2.0), max_speed=1.5, K_theta=9.0)
    assert loads(dumps(s)) == s


@pytest.mark.parametrize("draw", [7, 8, 14, 18])
def test_the_accurate_run_switches_when_the_live_loop_does(draw):
    """Draws 7, 8, 14 and 18 of the parking sweep: the approach's switching condition holds on
    the trajectory for only 27-99 ms, inside one of the adaptive integrator's steps, which
    saw it ~1.2 s late. Watched inside each step, the switch times equal the live loop's."""
    from app.experiments.parking import _scenario, draws

    s = _scenario("park", "nominal", draws(20, seed=0)[draw])
    tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 14.0, 0.02)
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state())
    st.step(1400)
    assert [n for _, n in tr.switches] == [n for _, n in st.switches] == ["turn", "roll"]
    assert np.allclose([t for t, _ in tr.switches], [t for t, _ in st.switches], atol=1e-3)
