"""From a scenario's specs to the objects of :mod:`dynamics` and :mod:`surfaces`.

Each function takes plain values (a vehicle, terms, gains) and returns a strategy of
:mod:`dynamics.strategies`: the report's Orient-Settle (section 6.5.1), plain descent of V*
(section 6.4), Park, path following with the path heading law, and navigate (plan a route,
follow it). The spec classes of :mod:`app.scenario.model` call them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dynamics.control import Gains, HeadingPotential, PathHeading
from dynamics.fleet import Fleet
from dynamics.simulate import LIVE_DT, Stepper
from dynamics.strategies import Descent, OrientSettle, Park, Phase
from surfaces import CurveDrive, CurveTrough, GoalBowl, LineTrough, Surface
from surfaces.curve import Curve
from surfaces.moving import MovingBarriers
from surfaces.planner import densify, plan_route

Points = tuple[tuple[float, float], ...]


def path_heading(curve: Curve, K_theta: float, b: float, k_n: float, a: float) -> PathHeading:
    """The path heading law on ``curve``: tangent, lean back toward it, curvature feed-forward."""
    return PathHeading(curve.frame_at, K_theta, b, k_n, a, frames=curve.frames)


def follow(
    path: CurveTrough | CurveDrive, terms: Sequence, K_theta: float, b: float, k_n: float, a: float
) -> Descent:
    """Descend ``terms`` with the path heading law on ``path``'s curve in place of τ*."""
    law = path_heading(path.curve, K_theta, b, k_n, a)
    return Descent(Surface(tuple(terms)), Gains(0.0, a), law)


def follow_waypoints(
    waypoints: Points,
    closed: bool,
    c: float,
    extra: Sequence,
    K_theta: float,
    b: float,
    k_n: float,
    a: float,
) -> Descent:
    """A trough and a drive along ``waypoints``, followed with the path heading law."""
    path = (CurveTrough(waypoints, closed), CurveDrive(waypoints, closed, c))
    return follow(path[0], (*path, *extra), K_theta, b, k_n, a)


def navigate(
    start: tuple[float, float],
    goal: tuple[float, float],
    extra: Sequence,
    c: float,
    K_theta: float,
    b: float,
    k_n: float,
    a: float,
) -> Descent:
    """Plan a route with clearance around the keep-out barriers in ``extra`` (grid A*), lay a
    trough and a drive along it, follow it; the barriers stay in V*."""
    disks = [(t.x_o, t.y_o, t.radius) for t in extra if t.kind == "barrier"]
    route = plan_route(start, goal, disks)
    if route is None:
        route = np.array([start, goal])
    waypoints = tuple((float(x), float(y)) for x, y in densify(route, 1.0))
    return follow_waypoints(waypoints, False, c, extra, K_theta, b, k_n, a)


def park(
    x_f: float,
    y_f: float,
    theta_f: float,
    rho: float,
    extra: Sequence,
    *,
    max_speed: float,
    k_line: float,
    a: float,
    K_star: float,
    K_theta: float,
    a_turn: float,
) -> Park:
    """Reach the line through the goal, turn to θ_f on it, roll along it.

    ``max_speed`` > 0 caps the troughs' slopes so that the rolling speed stays below about that
    value (the terminal speed on a slope S is ρ²S/a); 0 means no cap.
    """
    slope = max_speed * a / rho**2
    line = LineTrough(x_f, y_f, theta_f, k_line, slope)
    across = LineTrough(x_f, y_f, theta_f + math.pi / 2, k_line, slope)
    hold = HeadingPotential(theta_f, K_theta)
    return Park(
        Phase("approach", Surface((line, *extra)), Gains(K_star, a)),
        Phase("turn", Surface((line, *extra)), Gains(0.0, a_turn), hold),
        Phase("roll", Surface((line, across, *extra)), Gains(0.0, a), hold),
        x_f,
        y_f,
        theta_f,
    )


def orient_settle(
    x_f: float,
    y_f: float,
    theta_f: float,
    epsilon: float,
    orient: Gains,
    settle: Gains,
    extra: Sequence,
) -> OrientSettle:
    """The report's Orient-Settle (section 6.5.1): V_O = a trough along θ_f, then V_S across."""
    V_O = Surface((LineTrough(x_f, y_f, theta_f), *extra))
    V_S = Surface((LineTrough(x_f, y_f, theta_f + math.pi / 2), *extra))
    return OrientSettle(
        Phase("orient", V_O, orient), Phase("settle", V_S, settle), theta_f, epsilon
    )


def goal_descent(goal: tuple[float, float], max_slope: float, gains: Gains, extra: Sequence):
    """Descend a goal bowl whose slope is at most ``max_slope`` (plus the ``extra`` terms)."""
    return Descent(Surface((GoalBowl(goal[0], goal[1], 1.0, max_slope), *extra)), gains)


def run_for(
    scenario, strategy, y: NDArray, others_y=None, t: float = 0.0
) -> tuple[Stepper, Fleet | None]:
    """(the vehicle's stepper, the fleet or None) for a scenario of :mod:`app.scenario.model`
    under ``strategy``: a fleet when there are others or movers."""
    if not scenario.is_fleet:
        return Stepper(scenario.vehicle, strategy, y, dt=LIVE_DT, t=t), None
    members = [(scenario.vehicle, strategy, y), *scenario.other_members()]
    if others_y is not None:
        members[1:] = [(v, g, yy) for (v, g, _), yy in zip(members[1:], others_y, strict=True)]
    fleet = Fleet(members, MovingBarriers, scenario.movers, scenario.separation, dt=LIVE_DT, t=t)
    return fleet.steppers[0], fleet
