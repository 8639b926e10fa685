"""What a scenario is: a vehicle, its start, a strategy, surface terms, and more vehicles.

Everything here is an immutable value. A strategy spec knows its own goal, its gains and how to
build the :mod:`dynamics` strategy it describes (through :mod:`app.scenario.build`), so that no
other module branches on strategy kinds. Ranges and labels of every field are in
:mod:`app.scenario.fields`; reading and writing files is :mod:`app.scenario.toml`.

The file is long because it holds one spec class per strategy kind (five, each with its
defaults, its gains, the terms it uses and its build) beside the scenario itself: splitting them
would scatter what a reader compares side by side.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from app.scenario import build
from dynamics.control import Gains
from dynamics.engine import project_velocity
from dynamics.fleet import Separation
from dynamics.strategies import Descent, Strategy
from dynamics.vehicles import VEHICLES, RollingDisk, TwoWheeledRobot, lift
from surfaces import Surface
from surfaces.moving import Mover

Points = tuple[tuple[float, float], ...]
Goal = tuple[float, float]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or built; the message names the field, value, range."""


# -- strategies ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class StrategySpec:
    """A strategy as a scenario states it (the ``[strategy]`` table of a file).

    Subclasses are frozen dataclasses whose fields are the file's keys; a field holding
    :class:`Gains` is a nested table (``[strategy.orient]``), unless it is named in ``FLAT``,
    whose gains sit in the table itself.
    """

    kind: ClassVar[str] = ""
    FLAT: ClassVar[tuple[str, ...]] = ()
    NEEDS_PATH: ClassVar[bool] = False
    """The surface must hold a curve path (``curve`` or ``curve_drive``) to follow."""
    DESCRIPTION: ClassVar[str] = ""

    @property
    def goal(self) -> Goal | None:
        """The point the strategy drives to, when it has one."""
        x_f, y_f = getattr(self, "x_f", None), getattr(self, "y_f", None)
        return None if x_f is None or y_f is None else (x_f, y_f)

    @property
    def has_pose(self) -> bool:
        """Whether it has a goal pose that the GUI's gizmo moves."""
        return self.goal is not None

    def phase_gains(self) -> dict[str | None, Gains]:
        """Its :class:`Gains` by phase (``None`` for the one set of a single-phase strategy)."""
        out: dict[str | None, Gains] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Gains):
                out[None if f.name in self.FLAT else f.name] = value
        return out

    def with_gain(self, phase: str | None, name: str, value: Any) -> StrategySpec:
        """The same strategy with gain ``name`` of ``phase`` set to ``value``."""
        phases = self.phase_gains()
        if phase not in phases:
            allowed = " or ".join(repr(p) for p in phases) or "nothing (it has no such gains)"
            raise ScenarioError(f"phase = {phase!r}: must be {allowed}")
        key = self.FLAT[0] if phase is None else phase
        return replace(self, **{key: replace(getattr(self, key), **{name: value})})

    USES: ClassVar[tuple[str, ...] | None] = None
    """The kinds of the scenario's terms it builds on (None: all of them). Strategies that lay
    their own surfaces toward a goal pose keep only the obstacles and barriers."""

    def terms_of(self, scenario: Scenario) -> tuple:
        """The scenario's terms this strategy builds on."""
        if self.USES is None:
            return scenario.terms
        return tuple(t for t in scenario.terms if t.kind in self.USES)

    def numbers(self) -> tuple[str, ...]:
        """Its own numeric parameters (everything but the gains), in file order."""
        return tuple(f.name for f in fields(self) if not isinstance(getattr(self, f.name), Gains))

    @classmethod
    def default_for(cls, scenario: Scenario) -> StrategySpec:
        """This kind of strategy for ``scenario`` when the user switches to it (same goal)."""
        raise NotImplementedError

    @staticmethod
    def pose_of(scenario: Scenario) -> tuple[float, float, float]:
        """(x_f, y_f, θ_f) the scenario aims at now: its goal (else the origin), its heading."""
        x_f, y_f = scenario.goal() or (0.0, 0.0)
        return x_f, y_f, getattr(scenario.strategy, "theta_f", 0.0)

    def build(self, scenario: Scenario) -> Strategy:
        """The :mod:`dynamics` strategy on the scenario's surface terms."""
        raise NotImplementedError


@dataclass(frozen=True)
class DescentSpec(StrategySpec):
    """Plain descent of V* with τ* of (6.4.2) and Rayleigh dissipation (section 6.4)."""

    gains: Gains = field(default_factory=Gains)

    kind = "descent"
    FLAT = ("gains",)
    DESCRIPTION = "Roll down V* with the heading torque tau* (6.4.2) and dissipation a."

    @classmethod
    def default_for(cls, scenario: Scenario) -> DescentSpec:
        old = scenario.strategy.phase_gains()
        return cls(next(iter(old.values()), Gains()))

    def build(self, scenario: Scenario) -> Strategy:
        return Descent(scenario.surface(), self.gains)


@dataclass(frozen=True)
class OrientSettleSpec(StrategySpec):
    """The report's Orient-Settle (section 6.5.1): goal pose, ε and the two phases' gains."""

    x_f: float = 0.0
    y_f: float = 0.0
    theta_f: float = 0.0
    epsilon: float = 0.05
    orient: Gains = field(default_factory=lambda: Gains(K_star=6.0, a=2.0))
    settle: Gains = field(default_factory=lambda: Gains(K_star=0.0, a=2.0))

    kind = "orient-settle"
    USES = ("obstacle", "barrier")
    DESCRIPTION = (
        "The report's two phases: orient on a trough along theta_f, switch when "
        "|theta - theta_f| < epsilon, settle on a trough across it (6.5.1)."
    )

    @classmethod
    def default_for(cls, scenario: Scenario) -> OrientSettleSpec:
        return cls(*cls.pose_of(scenario), 0.05)

    def build(self, scenario: Scenario) -> Strategy:
        return build.orient_settle(
            self.x_f,
            self.y_f,
            self.theta_f,
            self.epsilon,
            self.orient,
            self.settle,
            self.terms_of(scenario),
        )


@dataclass(frozen=True)
class ParkSpec(StrategySpec):
    """Stop at the full pose (x_f, y_f, θ_f): reach the line, turn on it, roll along it.

    ``max_speed`` > 0 limits the troughs' slopes so that the rolling speed stays below about
    that value (the terminal speed on a slope S is ρ²S/a); 0 means no limit.
    """

    x_f: float = 0.0
    y_f: float = 0.0
    theta_f: float = 0.0
    max_speed: float = 0.0
    k_line: float = 4.0
    a: float = 5.0
    K_star: float = 6.0
    K_theta: float = 16.0
    a_turn: float = 8.0

    kind = "park"
    USES = ("obstacle", "barrier")
    DESCRIPTION = (
        "Park: reach the line through the goal, turn to theta_f on it, roll along it. "
        "Drag the gizmo at the goal to move it; rotate it about z to set theta_f."
    )

    @classmethod
    def default_for(cls, scenario: Scenario) -> ParkSpec:
        return cls(*cls.pose_of(scenario))

    def build(self, scenario: Scenario) -> Strategy:
        return build.park(
            self.x_f,
            self.y_f,
            self.theta_f,
            scenario.vehicle.rho,
            self.terms_of(scenario),
            max_speed=self.max_speed,
            k_line=self.k_line,
            a=self.a,
            K_star=self.K_star,
            K_theta=self.K_theta,
            a_turn=self.a_turn,
        )


@dataclass(frozen=True)
class FollowSpec(StrategySpec):
    """Follow the scenario's curve path: its trough and drive roll the vehicle along, and a
    heading law (tangent, a lean back toward the path, curvature feed-forward) replaces τ*."""

    a: float = 2.0
    K_theta: float = 100.0
    b: float = 14.0
    k_n: float = 2.0

    kind = "follow"
    NEEDS_PATH = True
    DESCRIPTION = "Follow the curve path with the path heading law (tangent, lean, curvature)."

    @classmethod
    def default_for(cls, scenario: Scenario) -> FollowSpec:
        return cls()

    def build(self, scenario: Scenario) -> Strategy:
        path = scenario.path()
        if path is None:
            raise ScenarioError("strategy follow: the surface needs a curve path term")
        return build.follow(path, scenario.terms, self.K_theta, self.b, self.k_n, self.a)


@dataclass(frozen=True)
class NavigateSpec(StrategySpec):
    """Reach (x_f, y_f) around the scenario's keep-out barriers: plan a route with clearance
    (grid A*), lay a path trough and a drive along it, follow it with the path heading law. The
    barriers stay in V*, so the keep-out guarantee holds whatever the route."""

    x_f: float = 0.0
    y_f: float = 0.0
    c: float = 1.0
    a: float = 2.0
    K_theta: float = 100.0
    b: float = 14.0
    k_n: float = 2.0

    kind = "navigate"
    USES = ("obstacle", "barrier")
    DESCRIPTION = "Plan a route around the keep-out barriers (grid A*) and follow it."

    @property
    def has_pose(self) -> bool:
        return True

    @classmethod
    def default_for(cls, scenario: Scenario) -> NavigateSpec:
        return cls(*cls.pose_of(scenario)[:2])

    def build(self, scenario: Scenario) -> Strategy:
        return build.navigate(
            scenario.start_xy,
            (self.x_f, self.y_f),
            self.terms_of(scenario),
            self.c,
            self.K_theta,
            self.b,
            self.k_n,
            self.a,
        )


# -- more vehicles -------------------------------------------------------------------------------


@dataclass(frozen=True)
class OtherSpec:
    """One more vehicle (of the scenario's kind) with its own goal or path: ``[[others]]``.

    With a goal it descends a bowl at (x_f, y_f) whose slope is at most ``max_slope``, with τ* of
    (6.4.2) (norm saturation); with ``waypoints`` it follows that path (trough, drive c and the
    path heading law, as the ``follow`` strategy). Either way on the scenario's obstacles and
    barriers, seeing every other vehicle and mover as a keep-out barrier.
    """

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    x_f: float = 0.0
    y_f: float = 0.0
    K_star: float = 6.0
    a: float = 2.0
    max_slope: float = 2.0
    waypoints: Points = ()
    """A path instead of a goal: followed with the path heading law (as ``follow``)."""
    closed: bool = False
    c: float = 1.0
    """The path's drive (speed along it is about c ρ² / a)."""
    fade: float = 0.2
    """τ* lets go where |∇V*| is below about this (:class:`dynamics.control.Gains`): it stops
    turning at its goal."""

    kind: ClassVar[str] = "others"

    @property
    def goal(self) -> Goal:
        """Where it is bound: its goal, or its path's end."""
        return self.waypoints[-1] if self.waypoints else (self.x_f, self.y_f)

    def build(self, shared: tuple) -> Strategy:
        if self.waypoints:
            f = FollowSpec(a=self.a)
            return build.follow_waypoints(
                self.waypoints, self.closed, self.c, shared, f.K_theta, f.b, f.k_n, f.a
            )
        return build.goal_descent(
            (self.x_f, self.y_f),
            self.max_slope,
            Gains(self.K_star, self.a, "norm", self.fade),
            shared,
        )


@dataclass(frozen=True)
class GhostSpec:
    """A ghost run to compare with: ``[[compare]]``. The same start and the same surface terms,
    under another strategy (or the same with other gains) or on the other vehicle; stepped with
    the vehicle, drawn translucent, alone (no other vehicles or movers)."""

    label: str = "ghost"
    vehicle: str = ""
    """"disk" or "robot"; empty: the scenario's vehicle."""
    strategy: StrategySpec | None = None
    """None: the scenario's strategy."""

    kind: ClassVar[str] = "compare"


@dataclass(frozen=True)
class Bookmark:
    """A step of a lesson a teacher made in the app: ``[[bookmarks]]``. A view of the scene
    and a time of the run: going to it runs the scenario from its start to ``t`` (the same
    state every time, on the scenario as it is) and puts the camera there."""

    title: str = "step"
    t: float = 0.0
    """The run's time (s)."""
    camera: tuple[float, ...] = ()
    """(position x, y, z, look-at x, y, z) in the scene, +z up; (): the app's own framing."""

    kind: ClassVar[str] = "bookmarks"

    def __post_init__(self) -> None:
        if len(self.camera) not in (0, 6):
            raise ValueError(
                f"camera: {len(self.camera)} numbers; must be 6 (position x, y, z, then the "
                "look-at point x, y, z) or none"
            )
        if self.camera and self.camera[:3] == self.camera[3:]:
            raise ValueError("camera: the position and the look-at point coincide")


Vehicle = RollingDisk | TwoWheeledRobot


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    vehicle: Vehicle
    start: tuple[tuple[str, float], ...]
    """Configuration coordinates and base-variable rates, e.g. (("x", -6.0), ("phidot", 0.0))."""
    strategy: StrategySpec
    terms: tuple = ()
    duration: float = 20.0
    others: tuple[OtherSpec, ...] = ()
    """More vehicles, each with its own goal (see :class:`OtherSpec`)."""
    movers: tuple[Mover, ...] = ()
    """Obstacles that move (keep-out barriers at constant velocity or along a path)."""
    separation: Separation = field(default_factory=Separation)
    """The keep-out barrier around each vehicle that the others see."""
    ghosts: tuple[GhostSpec, ...] = ()
    """Runs to compare with, stepped together with the vehicle (see :class:`GhostSpec`)."""
    bookmarks: tuple[Bookmark, ...] = ()
    """A lesson's steps: views and times of the run (see :class:`Bookmark`)."""

    @property
    def vehicle_kind(self) -> str:
        return next(k for k, cls in VEHICLES.items() if isinstance(self.vehicle, cls))

    @property
    def start_xy(self) -> Goal:
        start = dict(self.start)
        return (start.get("x", 0.0), start.get("y", 0.0))

    def surface(self) -> Surface:
        return Surface(self.terms)

    def path(self):
        """The first curve path term (``curve`` or ``curve_drive``), if there is one."""
        return next((t for t in self.terms if t.kind in ("curve", "curve_drive")), None)

    def initial_state(self) -> NDArray:
        """y0 = (q, q̇) with q̇ in D: the base rates given, the rest from the connection."""
        v = self.vehicle
        values = dict(self.start)
        q = np.array([values.get(c, 0.0) for c in v.coordinates])
        rates = {i: values.get(f"{v.coordinates[i]}dot", 0.0) for i in v.actuated}
        qdot = lift(v, q, np.array([rates[i] for i in v.base]))
        return np.concatenate([q, project_velocity(v, q, qdot)])

    def strategy_object(self) -> Strategy:
        """The dynamics strategy this scenario describes (surfaces built here)."""
        return self.strategy.build(self)

    def with_vehicle_kind(self, kind: str) -> Scenario:
        """The same scenario driven by a default vehicle of ``kind`` ("disk" or "robot").

        The start keeps x, y, θ (and any coordinate both share); base rates start at zero.
        """
        if kind not in VEHICLES:
            raise ScenarioError(f"vehicle = {kind!r}: must be one of {', '.join(VEHICLES)}")
        if kind == self.vehicle_kind:
            return self
        cls = VEHICLES[kind]
        old = dict(self.start)
        start = tuple((c, old.get(c, 0.0)) for c in cls.coordinates) + tuple(
            (f"{cls.coordinates[i]}dot", 0.0) for i in cls.actuated
        )
        return replace(self, vehicle=cls(), start=start)

    @property
    def is_fleet(self) -> bool:
        return bool(self.others or self.movers)

    def other_members(self) -> list[tuple[Vehicle, Strategy, NDArray]]:
        """(vehicle, strategy, y0) of every other vehicle, on the scenario's obstacles."""
        shared = tuple(t for t in self.terms if t.kind in ("obstacle", "barrier"))
        out = []
        for o in self.others:
            y0 = replace(
                self, start=(("x", o.x), ("y", o.y), ("theta", o.theta)), others=()
            ).initial_state()
            out.append((self.vehicle, o.build(shared), y0))
        return out

    def ghost(self, k: int) -> Scenario:
        """Ghost ``k`` as a scenario of its own: the same start and terms, its strategy and
        vehicle, alone."""
        g = self.ghosts[k]
        s = replace(self, strategy=g.strategy or self.strategy, others=(), movers=(), ghosts=())
        return s.with_vehicle_kind(g.vehicle) if g.vehicle else s

    def goal(self) -> Goal | None:
        """The point the surface is designed to reach, when there is one: the strategy's goal,
        a goal bowl's centre, or the end of an open path with a drive along it (the drive eases
        off there and the trough holds the vehicle at the end)."""
        goal = self.strategy.goal
        if goal is not None:
            return goal
        for t in self.terms:
            if t.kind == "goal":
                return (t.x_f, t.y_f)
        for t in self.terms:
            if t.kind == "curve_drive" and not t.closed and t.c > 0:
                return t.waypoints[-1]
        return None

    def with_terms(self, terms) -> Scenario:
        return replace(self, terms=tuple(terms))
