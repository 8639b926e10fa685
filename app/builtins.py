"""The built-in scenarios: each reproduces one figure of the report exactly as stated.

Common to all (report chapter 6): m = ρ = J_spin = J_roll = 1 and the start
(x, y, θ, φ) = (−6, 4, π/3, 0) at rest.
"""

from __future__ import annotations

import math

from app.scenario import DescentSpec, OrientSettleSpec, Scenario
from dynamics.control import Gains
from dynamics.vehicles import RollingDisk
from surfaces import Drive, GaussianObstacle, GoalBowl, PathTrough

REPORT_START = (("x", -6.0), ("y", 4.0), ("theta", math.pi / 3), ("phi", 0.0),
                ("thetadot", 0.0), ("phidot", 0.0))  # fmt: skip


def _report(name, description, strategy, terms, duration):
    return Scenario(name, description, RollingDisk(), REPORT_START, strategy, terms, duration)


BUILTINS: dict[str, Scenario] = {
    s.name: s
    for s in (
        _report(
            "bowl",
            "Fig 6.4: V* = (x^2 + y^2)/2, a = 1, K* = 1 (slow to the origin; theta never settles)",
            DescentSpec(Gains(K_star=1.0, a=1.0)),
            (GoalBowl(0.0, 0.0),),
            60.0,
        ),
        _report(
            "orient-settle",
            "Fig 6.7: orient on y^2/2 (a = 2, K* = 6), settle on x^2/2 (a = 2, K* = 0), eps = 0.05",
            OrientSettleSpec(0.0, 0.0, 0.0, 0.05, Gains(6.0, 2.0), Gains(0.0, 2.0)),
            (),
            60.0,
        ),
        _report(
            "line",
            "Fig 6.8 (PT-1): V* = y^2/2 - x, a = 2, K* = 6",
            DescentSpec(Gains(K_star=6.0, a=2.0)),
            (PathTrough("line"), Drive(1.0)),
            40.0,
        ),
        _report(
            "sine",
            "Fig 6.9 (PT-2): V* = (y - sin x)^2/2 - x, a = 2, K* = 6",
            DescentSpec(Gains(K_star=6.0, a=2.0)),
            (PathTrough("sine"), Drive(1.0)),
            40.0,
        ),
        _report(
            "obstacles",
            "Fig 6.10: bumps 1/2 exp(-r^2) at (10, 1), (20, -1), (30, 1) on V* = -x, a = 2, K* = 6",
            DescentSpec(Gains(K_star=6.0, a=2.0)),
            (
                Drive(1.0),
                GaussianObstacle(10.0, 1.0),
                GaussianObstacle(20.0, -1.0),
                GaussianObstacle(30.0, 1.0),
            ),
            100.0,
        ),
    )
}


def resolve(name_or_path: str) -> Scenario:
    """A built-in by name, else a scenario file by path."""
    from app.scenario import load

    if name_or_path in BUILTINS:
        return BUILTINS[name_or_path]
    return load(name_or_path)
