"""The built-in scenarios: the report's figures exactly as stated, and the app's demo.

The report's (chapter 6): m = ρ = J_spin = J_roll = 1 and the start (x, y, θ, φ) = (−6, 4, π/3, 0)
at rest. The demo (the app's default) adds a path with obstacles in the way and a goal.
"""

from __future__ import annotations

import math
from dataclasses import replace

from app.scenario.model import (
    DescentSpec,
    FollowSpec,
    GhostSpec,
    NavigateSpec,
    OrientSettleSpec,
    OtherSpec,
    ParkSpec,
    Scenario,
)
from app.scenario.toml import load
from dynamics.control import Gains
from dynamics.vehicles import RollingDisk
from surfaces import (
    BarrierObstacle,
    CurveDrive,
    CurveTrough,
    Drive,
    GaussianObstacle,
    GoalBowl,
    PathTrough,
)
from surfaces.moving import Mover

REPORT_START = (
    ("x", -6.0),
    ("y", 4.0),
    ("theta", math.pi / 3),
    ("phi", 0.0),
    ("thetadot", 0.0),
    ("phidot", 0.0),
)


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


CALM = 0.2
"""The app's built-ins let τ* go where |∇V*| < ~0.2 (Gains.fade): at the goal they stop turning."""

DEMO_PATH = ((-14.0, 0.0), (-4.0, 2.0), (6.0, -2.0), (16.0, 0.0))

DEMO = Scenario(
    "demo",
    "Follow a curved path to the goal at its end, around three bumps that sit in the way "
    "(alpha = 8, beta = 1.5: steepest slope 2.8 > the drive's 1 and the goal's pull of 1)",
    RollingDisk(),
    (("x", -14.0), ("y", 3.0), ("theta", 0.0), ("phi", 0.0), ("thetadot", 0.0), ("phidot", 0.0)),
    DescentSpec(Gains(K_star=6.0, a=2.0, fade=CALM)),
    (
        CurveTrough(DEMO_PATH),
        CurveDrive(DEMO_PATH, c=1.0),
        GoalBowl(16.0, 0.0, weight=0.2, max_slope=1.5),
        GaussianObstacle(-8.0, 1.6, alpha=8.0, beta=1.5),
        GaussianObstacle(1.0, -0.4, alpha=8.0, beta=1.5),
        GaussianObstacle(10.0, -1.9, alpha=8.0, beta=1.5),
    ),
    60.0,
)
"""The app's default: the whole idea at once (a path, obstacles in the way, a goal)."""

REPORT_SCENARIOS = tuple(BUILTINS)
"""The built-ins that reproduce the report's figures (the ones defined above)."""

PARK = Scenario(
    "park",
    "What Orient-Settle set out to do: from the report's start, stop at (0, 0) facing theta = 0 "
    "(reach the line, turn on it, roll along it)",
    RollingDisk(),
    REPORT_START,
    ParkSpec(0.0, 0.0, 0.0),
    (),
    40.0,
)
BUILTINS[PARK.name] = PARK

BUILTINS[DEMO.name] = DEMO


def lemniscate(half_width: float = 6.0, n: int = 40) -> tuple[tuple[float, float], ...]:
    """Waypoints of a lemniscate of Bernoulli (a figure eight) of the given half-width."""
    pts = []
    for k in range(n):
        t = 2 * math.pi * k / n
        d = 1 + math.sin(t) ** 2
        pts.append((half_width * math.cos(t) / d, half_width * math.sin(t) * math.cos(t) / d))
    return tuple(pts)


EIGHT = lemniscate()
FIGURE_EIGHT = Scenario(
    "figure-eight",
    "Follow a figure eight at speed 1 (drive c = a v / rho^2) with the path-following heading law",
    RollingDisk(),
    (
        ("x", EIGHT[1][0]),
        ("y", EIGHT[1][1]),
        ("theta", -math.pi / 4),
        ("phi", 0.0),
        ("thetadot", 0.0),
        ("phidot", 0.0),
    ),
    FollowSpec(),
    (CurveTrough(EIGHT, closed=True), CurveDrive(EIGHT, closed=True, c=2.0)),
    60.0,
)
BUILTINS[FIGURE_EIGHT.name] = FIGURE_EIGHT
DEFAULT = DEMO.name


def resolve(name_or_path: str) -> Scenario:
    """A built-in by name, else a scenario file by path."""
    if name_or_path in BUILTINS:
        return BUILTINS[name_or_path]
    return load(name_or_path)


KEEP_OUT = Scenario(
    "keep-out",
    "Reach the goal through keep-out disks in the way: a planned route, followed; barriers that "
    "grow without bound at each radius keep the disk out whatever the speed",
    RollingDisk(),
    (("x", -12.0), ("y", 0.0), ("theta", 0.0), ("phi", 0.0), ("thetadot", 0.0), ("phidot", 0.0)),
    NavigateSpec(12.0, 0.0, c=1.0),
    (
        BarrierObstacle(-5.0, 0.3, radius=1.2),
        BarrierObstacle(0.5, -0.4, radius=1.0),
        BarrierObstacle(1.5, 2.4, radius=0.8),
        BarrierObstacle(6.0, 0.2, radius=1.4),
        BarrierObstacle(5.5, -3.0, radius=0.9),
    ),
    80.0,
)
BUILTINS[KEEP_OUT.name] = KEEP_OUT


def _ring(
    name: str, description: str, count: int, radius: float, movers: tuple, duration: float
) -> Scenario:
    """``count`` disks evenly on a circle of ``radius``, each bound for the far side."""
    ends = []
    for k in range(count):
        a = math.pi / 2 + 2 * math.pi * k / count
        b = a + math.pi
        ends.append(
            (
                radius * math.cos(a),
                radius * math.sin(a),
                b,
                radius * math.cos(b),
                radius * math.sin(b),
            )
        )
    x, y, th, x_f, y_f = ends[0]
    others = tuple(OtherSpec(*e) for e in ends[1:])
    return Scenario(
        name,
        description,
        RollingDisk(),
        (("x", x), ("y", y), ("theta", th), ("phi", 0.0), ("thetadot", 0.0), ("phidot", 0.0)),
        DescentSpec(Gains(K_star=6.0, a=2.0, saturation="norm", fade=CALM)),
        (GoalBowl(x_f, y_f, 1.0, 2.0),),
        duration,
        others,
        movers,
    )


def _crossing() -> Scenario:
    """Five disks on a circle of radius 10, each bound for the far side, and a mover between."""
    return _ring(
        "crossing",
        "Five vehicles whose straight paths all cross, each seeing the others as keep-out "
        "barriers (radius 2.5), and a mover going to and fro between them",
        5,
        10.0,
        (Mover(waypoints=((-6.0, -4.0), (6.0, -4.0)), speed=0.8, radius=1.2, width=2.0),),
        120.0,
    )


CROSSING = _crossing()
BUILTINS[CROSSING.name] = CROSSING
SWARM = _ring(
    "swarm",
    "Twenty vehicles on a circle of radius 20, each bound for the far side: every path "
    "crosses every other at the centre, and each vehicle sees the others as keep-out barriers. "
    "They jam in a ring for a minute or more, until the symmetry breaks; all are through by "
    "about 140 s",
    20,
    20.0,
    (),
    150.0,
)
BUILTINS[SWARM.name] = SWARM


# -- comparisons for lectures: the vehicle and a ghost run from the same start ----------------
def _comparisons() -> tuple[Scenario, ...]:
    orient_settle, line = BUILTINS["orient-settle"], BUILTINS["line"]
    descent = DescentSpec(Gains(K_star=6.0, a=2.0, saturation="norm", fade=CALM))
    return (
        replace(
            orient_settle,
            name="compare-park",
            description="The report's Orient-Settle (Fig 6.7) beside park, to the same pose "
            "(0, 0, θ = 0): one switches and stops 4.9 from the goal, the other parks",
            ghosts=(GhostSpec("park", "", PARK.strategy),),
        ),
        replace(
            KEEP_OUT,
            name="compare-keep-out",
            description="Plain descent of a goal bowl beside navigate on the keep-out field: "
            "descent stops behind the first disk, navigate plans a route around them",
            strategy=descent,
            terms=(*KEEP_OUT.terms, GoalBowl(12.0, 0.0, 0.2, max_slope=1.5)),  # as the demo
            ghosts=(GhostSpec("navigate", "", KEEP_OUT.strategy),),
        ),
        replace(
            line,
            name="compare-gains",
            description="The line (Fig 6.8) with K* = 1 beside a ghost with K* = 6: the "
            "stronger heading torque turns the disk onto the line sooner",
            strategy=DescentSpec(Gains(K_star=1.0, a=2.0)),
            ghosts=(GhostSpec("K* = 6", "", line.strategy),),
        ),
    )


COMPARISONS = tuple(s.name for s in _comparisons())
"""Built-ins whose vehicle is the side that does not settle (the report's Orient-Settle, plain
descent behind a disk): their ghosts are park and keep-out's navigate, which do."""
for _s in _comparisons():
    BUILTINS[_s.name] = _s
