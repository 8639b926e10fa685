"""Lie brackets, exact nested derivatives and the Lie algebra rank condition."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from dynamics.autodiff import Dual, as_float, dual_jacobian
from dynamics.geometry import controllability, evaluate, lie_bracket
from dynamics.integrate import solve, vehicle_rhs
from dynamics.vehicles import RollingDisk, TwoWheeledRobot
from tests.strategies import angle, disks, robots


def test_nested_dual_derivatives_are_exact():
    # f(x) = sin(x) * x: f'' = 2 cos x - x sin x
    def df(x):
        return dual_jacobian(lambda v: np.sin(v) * v, x)[:, 0]

    x0 = 0.7
    second = as_float(dual_jacobian(df, np.array([x0], dtype=object)))[0, 0]
    assert abs(second - (2 * np.cos(x0) - x0 * np.sin(x0))) < 1e-14
    assert isinstance(Dual(1.0, 1.0, 1) * 2, Dual)


@given(disks, angle)
def test_disk_brackets_match_the_report_up_to_its_sign_convention(disk, th):
    """[X1, X2] = ρ sin θ ∂x − ρ cos θ ∂y (the report prints the opposite sign, ERRATA item 8)."""
    X = disk.vector_fields()
    q = np.array([0.3, -0.2, th, 1.0])
    b12 = lie_bracket(X["X1"], X["X2"])
    r = disk.rho
    np.testing.assert_allclose(
        evaluate(b12, q), [r * np.sin(th), -r * np.cos(th), 0, 0], atol=1e-12 * r
    )
    b2_12 = lie_bracket(X["X2"], b12)
    np.testing.assert_allclose(
        evaluate(b2_12, q), [r * np.cos(th), r * np.sin(th), 0, 0], atol=1e-12 * r
    )
    # antisymmetry
    np.testing.assert_allclose(evaluate(lie_bracket(X["X2"], X["X1"]), q), -evaluate(b12, q))


def test_bracket_of_a_field_with_itself_vanishes():
    X = RollingDisk().vector_fields()["X1"]
    assert np.all(evaluate(lie_bracket(X, X), np.array([1.0, 2.0, 0.4, 0.1])) == 0)


@settings(max_examples=20, deadline=None)
@given(disks)
def test_disk_is_controllable(disk):
    report = controllability(disk.vector_fields(), disk.coordinates)
    assert report.rank == 4 and report.controllable
    assert [b.name for b in report.spanning] == ["X1", "X2", "[X1, X2]", "[X2, [X1, X2]]"]
    assert report.conserved == ()


@settings(max_examples=20, deadline=None)
@given(robots())
def test_robot_rank_is_four_and_the_check_finds_the_conserved_quantity(robot):
    report = controllability(robot.vector_fields(), robot.coordinates)
    assert report.rank == 4 and not report.controllable  # the report claims 5
    assert len(report.conserved) == 1
    k = robot.rho / robot.d
    np.testing.assert_allclose(report.conserved[0].coefficients, [0, 0, 1, -k, k], atol=1e-9)


def test_robot_conserved_quantity_holds_along_a_forced_run():
    robot = TwoWheeledRobot(rho=0.4, d=0.9, I_body=2.0, J_roll=0.1)
    torque = lambda t, q, qd: np.array([np.sin(3 * t), 0.5 * np.cos(t)])  # noqa: E731
    y0 = np.zeros(10)
    y0[2] = 0.3
    sol = solve(vehicle_rhs(robot, torque), (0, 20), y0)
    invariant = robot.heading_invariant(sol.y[:, :5])
    assert np.ptp(invariant) < 1e-8
    assert np.ptp(sol.y[:, 2]) > 0.1  # it did turn


def test_conserved_quantity_prints_readably():
    report = controllability(TwoWheeledRobot().vector_fields(), TwoWheeledRobot.coordinates)
    assert str(report.conserved[0]) == "theta - psi_R + psi_L"
    assert "rank 4 < dim Q = 5" in report.verdict()
