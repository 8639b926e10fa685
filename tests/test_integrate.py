"""The fixed-step and adaptive integrators: agreement, drift, blow-up detection."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics import engine
from dynamics.integrate import (
    BlowUpError,
    generic_rhs,
    rk4,
    solve,
    vehicle_rhs,
    velocity_projector,
)
from dynamics.vehicles import RollingDisk, TwoWheeledRobot


def forcing(t, q, qd):
    return np.array([0.8 * np.sin(1.3 * t) - 0.3 * qd[2], 0.5 * np.cos(0.7 * t) - 0.2 * qd[3]])


def initial_state(vehicle):
    q = np.zeros(vehicle.n)
    q[:3] = [-1.0, 0.5, 0.4]
    qdot = engine.project_velocity(vehicle, q, np.array([0.0, 0, 0.5, 1.0, 0.2][: vehicle.n]))
    return np.concatenate([q, qdot])


@pytest.mark.parametrize("vehicle", [RollingDisk(J_spin=0.5), TwoWheeledRobot(d=0.8)])
def test_rk4_agrees_with_adaptive_and_generic_with_closed_form(vehicle):
    y0 = initial_state(vehicle)
    f_closed = vehicle_rhs(vehicle, forcing)
    f_generic = generic_rhs(vehicle, lambda t, q, qd: vehicle.input_matrix() @ forcing(t, q, qd))
    t_end = 10.0
    ref = solve(f_closed, (0, t_end), y0, t_eval=[t_end], rtol=1e-12, atol=1e-13).y[-1]
    gen = solve(f_generic, (0, t_end), y0, t_eval=[t_end]).y[-1]
    np.testing.assert_allclose(gen, ref, atol=1e-8)
    _, ys = rk4(f_closed, 0.0, y0, 0.005, 2000)
    np.testing.assert_allclose(ys[-1], ref, atol=1e-7)  # RK4 error ~ dt⁴


@pytest.mark.parametrize("vehicle", [RollingDisk(), TwoWheeledRobot()])
def test_adaptive_constraint_drift_over_100_s_is_below_1e_8(vehicle):
    y0 = initial_state(vehicle)
    sol = solve(vehicle_rhs(vehicle, forcing), (0, 100), y0)
    n = vehicle.n
    drift = max(engine.constraint_residual(vehicle, y[:n], y[n:]) for y in sol.y)
    assert drift < 1e-8


def test_velocity_projection_removes_fixed_step_drift():
    vehicle = RollingDisk()
    y0 = initial_state(vehicle)
    f = vehicle_rhs(vehicle, forcing)
    _, ys = rk4(f, 0.0, y0, 0.01, 2000, project=velocity_projector(vehicle))
    drift = max(engine.constraint_residual(vehicle, y[:4], y[4:]) for y in ys)
    assert drift < 1e-13


def test_rk4_works_on_batches():
    vehicle = RollingDisk()
    y0 = np.stack([initial_state(vehicle), 2 * initial_state(vehicle)])
    f = vehicle_rhs(vehicle, lambda t, q, qd: -0.5 * qd[..., 2:])
    _, ys = rk4(f, 0.0, y0, 0.01, 100)
    _, y1 = rk4(f, 0.0, y0[1], 0.01, 100)
    assert ys.shape == (101, 2, 8)
    np.testing.assert_allclose(ys[:, 1], y1, rtol=1e-14, atol=1e-14)


def exploding(t, y):
    return y**2  # y' = y², finite-time blow-up at t = 1/y0


def test_rk4_stops_on_blow_up_with_time_and_state():
    with pytest.raises(BlowUpError) as err:
        rk4(exploding, 0.0, np.array([1.0]), 0.01, 1000)
    assert 0.9 < err.value.t < 1.1
    assert "blew up at t =" in str(err.value)
    assert np.all(np.isfinite(err.value.state)) or "non-finite" in err.value.reason


def test_adaptive_stops_on_blow_up_and_never_returns_nan():
    with pytest.raises(BlowUpError) as err:
        solve(exploding, (0.0, 5.0), np.array([1.0]))
    assert err.value.t < 1.0 + 1e-6


def test_adaptive_stops_on_a_non_finite_derivative():
    with pytest.raises(BlowUpError, match="non-finite"):
        solve(
            lambda t, y: np.array([np.nan]) if t > 0.5 else np.array([1.0]), (0, 1), np.array([0.0])
        )


def test_events_locate_a_switching_time():
    # y' = 1 from 0: the event y - 0.3 = 0 happens at t = 0.3 exactly
    def event(t, y):
        return y[0] - 0.3

    event.terminal = True
    sol = solve(lambda t, y: np.ones(1), (0, 1), np.zeros(1), events=[event])
    assert sol.terminated
    assert abs(sol.t_events[0][0] - 0.3) < 1e-12


def test_a_condition_that_holds_inside_one_step_is_found_when_watched():
    """y' = 1: the condition 0.01² − (y − 0.5)² > 0 holds only for t in (0.49, 0.51), far inside
    one of the integrator's steps (it steps a linear system in one go). solve_ivp's rule looks
    only at the steps' ends and misses it; watching every 5 ms finds its first rise."""

    def window(t, y):
        return 0.01**2 - (y[0] - 0.5) ** 2

    window.terminal = True
    window.direction = 1.0
    blind = solve(lambda t, y: np.ones(1), (0, 1), np.zeros(1), events=[window])
    assert not blind.terminated and blind.t[-1] == 1.0
    seen = solve(lambda t, y: np.ones(1), (0, 1), np.zeros(1), events=[window], watch=0.005)
    assert seen.terminated
    assert abs(seen.t_events[0][0] - 0.49) < 1e-12
    assert abs(seen.y[-1][0] - 0.49) < 1e-12


def test_samples_and_event_roots_are_solve_ivps():
    """The step loop takes scipy's steps: the same samples and event roots as solve_ivp."""
    import scipy.integrate

    def f(t, y):
        return np.array([y[1], -np.sin(y[0]) - 0.1 * y[1]])

    def ev(t, y):
        return y[0] - 0.5

    ev.terminal = True
    ev.direction = -1.0
    t_eval = np.linspace(0, 20, 201)
    ours = solve(f, (0, 20), np.array([2.0, 0.0]), t_eval=t_eval, events=[ev])
    ref = scipy.integrate.solve_ivp(
        f, (0, 20), [2.0, 0.0], method="DOP853", t_eval=t_eval, events=[ev], rtol=1e-10, atol=1e-12
    )
    assert ours.terminated and ref.status == 1
    assert np.array_equal(ours.t, ref.t)
    assert np.array_equal(ours.y, ref.y.T)
    assert ours.t_events[0][0] == ref.t_events[0][0]
