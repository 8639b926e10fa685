"""Closed-loop runs of the report's scenarios: sampling, accuracy, and what the re-run confirms."""

from __future__ import annotations

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS, REPORT_SCENARIOS
from dynamics.simulate import Stepper, simulate
from dynamics.strategies import wrap_angle


def run(name, t_end=None, **kw):
    s = BUILTINS[name]
    return s, simulate(s.vehicle, s.strategy_object(), s.initial_state(), t_end or s.duration, **kw)


def test_samples_are_exactly_k_dt():
    _, tr = run("line", 3.0, sample_dt=0.01)
    assert len(tr.t) == 301
    assert np.array_equal(tr.t, np.arange(301) * 0.01)
    _, tr = run("orient-settle", 3.0, sample_dt=0.01)  # a switch in between keeps the grid
    assert np.array_equal(tr.t, np.arange(301) * 0.01)
    assert tr.header() == [
        "t",
        "x",
        "y",
        "theta",
        "phi",
        "xdot",
        "ydot",
        "thetadot",
        "phidot",
        "tau_theta",
        "tau_phi",
    ]


def test_a_last_sample_a_rounding_past_the_end_is_the_end():
    """Round 3, item 12: ``simulate line --t-end 0.3 --sample-dt 0.1`` ended in scipy's
    "Values in t_eval are not within t_span" (3 · 0.1 = 0.30000000000000004 > 0.3)."""
    _, tr = run("line", 0.3, sample_dt=0.1)
    assert len(tr.t) == 4 and tr.t[-1] == 0.3 and np.allclose(tr.t, [0.0, 0.1, 0.2, 0.3])


@pytest.mark.parametrize("name", REPORT_SCENARIOS)
def test_default_tolerances_agree_with_1000x_tighter_over_100_s(name):
    _s, a = run(name, 100.0)
    _, b = run(name, 100.0, rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(a.y - b.y)) < 1e-7
    assert a.constraint_residual().max() < 1e-8  # the constraint holds along every run


def test_pt1_converges_to_the_line():
    _, tr = run("line", 40.0)
    assert abs(tr.q[-1, 1]) < 1e-6  # y -> 0
    assert abs(wrap_angle(tr.q[-1, 2])) < 1e-6  # heading along +x
    assert tr.qdot[-1, 0] == pytest.approx(0.5, abs=1e-5)  # terminal speed rho*c/a = 1/2


def test_pt2_tracks_with_a_persistent_lag():
    _, tr = run("sine", 40.0)
    late = tr.t > 20
    err = tr.q[late, 1] - np.sin(tr.q[late, 0])
    assert 0.05 < np.sqrt(np.mean(err**2)) < 1.0


def test_orient_settle_switches_at_epsilon_and_misses_the_goal():
    """ERRATA: the switch fires while the disk is far from the line; it settles far from (0, 0)."""
    _s, tr = run("orient-settle", 60.0)
    assert len(tr.switches) == 1
    t_s, name = tr.switches[0]
    assert name == "settle" and 0.5 < t_s < 2.0
    # at the located switching time the heading error is exactly ε
    _, just = run("orient-settle", t_s, sample_dt=t_s)
    assert abs(abs(wrap_angle(just.q[-1, 2])) - 0.05) < 1e-8
    assert np.hypot(*tr.q[-1, :2]) > 1.0
    assert np.all(tr.phase[tr.t > t_s] == 1) and np.all(tr.phase[tr.t < t_s] == 0)


def test_bowl_heads_home_slowly_and_theta_keeps_turning():
    _, tr = run("bowl", 60.0)
    r = np.hypot(tr.q[:, 0], tr.q[:, 1])
    assert r[-1] < 0.2 and r[-1] > 1e-3  # near, but not exponentially fast
    assert abs(tr.q[-1, 2] - tr.q[3000, 2]) > 1.0  # θ still turning in the second half


def test_report_obstacles_are_never_in_the_way():
    s, tr = run("obstacles", 100.0)
    for o in s.surface().obstacles:
        assert np.min(np.hypot(tr.q[:, 0] - o.x_o, tr.q[:, 1] - o.y_o)) > 2.5


@pytest.mark.parametrize("name", ["line", "orient-settle"])
def test_live_stepper_agrees_with_the_accurate_run(name):
    s, tr = run(name, 10.0)
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=0.005)
    st.step(2000)
    assert st.t == pytest.approx(10.0)
    assert st.phase == tr.phase[-1]
    np.testing.assert_allclose(st.y, tr.y[-1], atol=1e-5)


def test_the_two_wheeled_robot_follows_the_line_by_torque_matching():
    from dataclasses import replace

    from dynamics.vehicles import TwoWheeledRobot

    s = replace(
        BUILTINS["line"],
        vehicle=TwoWheeledRobot(),
        start=(("x", -6.0), ("y", 4.0), ("theta", np.pi / 3)),
    )
    tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 40.0)
    assert abs(tr.q[-1, 1]) < 1e-3 and tr.qdot[-1, 0] > 0.1
    assert tr.header()[-2:] == ["tau_R", "tau_L"]
    assert np.ptp(s.vehicle.heading_invariant(tr.q)) < 1e-8


@pytest.mark.parametrize("name", ["line", "sine", "bowl", "demo"])
def test_live_step_stays_within_1e6_of_a_tight_solve_over_20_s(name):
    from dynamics.simulate import LIVE_DT

    s = BUILTINS[name]
    ref = simulate(
        s.vehicle,
        s.strategy_object(),
        s.initial_state(),
        20.0,
        rtol=1e-12,
        atol=1e-13,
        sample_dt=0.1,
    )
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=LIVE_DT)
    per = round(0.1 / LIVE_DT)
    worst = 0.0
    for k in range(1, 201):
        st.step(per)
        worst = max(worst, float(np.max(np.abs(st.y - ref.y[k]))))
    assert worst < 1e-6


def test_stepper_stops_on_blow_up_and_keeps_the_last_good_state():
    from dataclasses import replace

    from app.scenario import DescentSpec
    from dynamics.control import Gains
    from dynamics.integrate import BlowUpError
    from dynamics.vehicles import RollingDisk

    s = replace(
        BUILTINS["line"],
        vehicle=RollingDisk(J_spin=1e-9),
        strategy=DescentSpec(Gains(K_star=1e9, a=0.0)),
    )
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=0.005)
    with pytest.raises(BlowUpError) as err:
        st.step(10_000)
    assert np.all(np.isfinite(st.y)) and np.max(np.abs(st.y)) <= 1e8
    assert err.value.t == pytest.approx(st.t + 0.005)


def test_open_loop_steps_end_at_the_breakpoints_where_the_torques_jump():
    """The disk under τ_φ = 1 until t = 1.234, then −2 (τ_θ = 0), from rest heading along x:
    φ̈ = τ_φ/(J_roll + mρ²) (5.4.6), so φ and x = ρφ are piecewise quadratic. With the jump as
    a breakpoint the run is exact to the integrator's tolerance (4e-12); without, a step
    straddles it and the error is 35x that (1.5e-10)."""
    from dynamics.vehicles import RollingDisk

    disk = RollingDisk(m=2.0, rho=0.5, J_spin=0.3, J_roll=0.2)
    t_b = 1.234

    def torques(t, q, qdot):
        return np.array([0.0, 1.0 if t < t_b else -2.0])

    a1, a2 = 1.0 / (0.2 + 2.0 * 0.25), -2.0 / (0.2 + 2.0 * 0.25)

    def phi(t):
        after = np.maximum(t - t_b, 0.0)
        before = np.minimum(t, t_b)
        return 0.5 * a1 * before**2 + a1 * t_b * after + 0.5 * a2 * after**2

    tight = {"rtol": 1e-12, "atol": 1e-14}
    tr = simulate(disk, torques=torques, t_end=3.0, sample_dt=0.01, breakpoints=[t_b], **tight)
    assert len(tr.t) == 301 and tr.t[-1] == 3.0
    assert np.max(np.abs(tr.q[:, 3] - phi(tr.t))) < 1e-9
    assert np.max(np.abs(tr.q[:, 0] - 0.5 * phi(tr.t))) < 1e-9
    assert np.array_equal(tr.tau[:, 1], np.where(tr.t < t_b, 1.0, -2.0))
    blind = simulate(disk, torques=torques, t_end=3.0, sample_dt=0.01, **tight)
    assert np.max(np.abs(blind.q[:, 3] - phi(blind.t))) > 10.0 * np.max(
        np.abs(tr.q[:, 3] - phi(tr.t))
    )


def test_open_loop_says_what_is_wrong():
    from dynamics.vehicles import TwoWheeledRobot

    robot = TwoWheeledRobot()
    with pytest.raises(ValueError, match=r"returned shape \(3,\): need \(2,\), the torques tau_R"):
        simulate(robot, torques=lambda t, q, qd: np.zeros(3), t_end=1.0)
    with pytest.raises(TypeError, match=r"a strategy \(closed loop\) or torques=f"):
        simulate(robot, t_end=1.0)
