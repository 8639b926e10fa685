"""Scenario files: vehicle, gains, start state, surface terms and strategy, in TOML.

Loading is strict and all-or-nothing: an unknown key, a wrong type, a non-finite number or a
value out of range raises one :class:`ScenarioError` whose message names the field, the value
and what is allowed; nothing is half-loaded. Files are data: nothing in them is evaluated.
Saving writes TOML that loads back to an equal :class:`Scenario` (floats are written with
``repr``, which round-trips exactly).

Layout::

    name = "line"
    description = "PT-1: ..."
    duration = 40.0                # default run length in seconds

    [vehicle]                      # kind = "disk" | "robot", then its parameters
    kind = "disk"
    m = 1.0

    [start]                        # the configuration, and rates of the base variables
    x = -6.0
    theta = 1.0471975511965976

    [strategy]                     # kind = "descent" | "orient-settle"
    kind = "descent"
    K_star = 6.0
    a = 2.0

    [[surface]]                    # one table per term; kind = goal, line, path, drive, ...
    kind = "path"
    shape = "line"

    [[others]]                     # more vehicles of the same kind (optional, any number)
    x = 8.0                        # start (x, y, theta) and a goal (x_f, y_f) ...
    y = 0.0
    x_f = -8.0
    y_f = 0.0                      # ... or waypoints = [[x, y], ...] to follow instead

    [[movers]]                     # keep-out disks that move (optional)
    x_o = 0.0                      # at (v_x, v_y) from (x_o, y_o), or along waypoints at speed
    y_o = -6.0
    v_y = 0.5
    radius = 1.5

    [separation]                   # the keep-out barrier around each vehicle (optional)
    radius = 2.5
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.control import SATURATIONS, Gains, HeadingPotential, PathHeading
from dynamics.engine import project_velocity
from dynamics.fleet import Separation
from dynamics.strategies import Descent, OrientSettle, Park, Phase
from dynamics.vehicles import VEHICLES, RollingDisk, TwoWheeledRobot
from surfaces import TERM_KINDS, CurveDrive, CurveTrough, GoalBowl, LineTrough, Surface
from surfaces.moving import Mover


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; the message names the field, the value, what is allowed."""


_MISSING = object()


# -- field readers -------------------------------------------------------------------------------


def _where(path: str, key) -> str:
    """A field's name as a reader would write it: a.b, or a['odd key'] for keys that are odd."""
    if not (isinstance(key, str) and re.fullmatch(r"[A-Za-z_][\w-]*", key)):
        return f"{path}[{key!r}]"
    return f"{path}.{key}" if path else key


def _unknown_keys(table: dict, allowed: set[str], path: str) -> None:
    extra = sorted(set(table) - allowed, key=repr)
    if extra:
        raise ScenarioError(
            f"{_where(path, extra[0])}: unknown key; allowed here: {', '.join(sorted(allowed))}"
        )


def _table(doc: dict, key: str, path: str = "", default: Any = _MISSING) -> dict:
    value = doc.get(key, _MISSING)
    if value is _MISSING:
        if default is _MISSING:
            raise ScenarioError(f"{_where(path, key)}: missing; a table is required")
        return default
    if not isinstance(value, dict):
        raise ScenarioError(f"{_where(path, key)} = {value!r}: must be a table")
    return value


def _number(
    table: dict,
    key: str,
    path: str,
    default: Any = _MISSING,
    *,
    low=None,
    high=None,
    low_open=False,
    what="",
) -> float:
    """A finite real number (ints accepted), optionally within [low, high] or (low, high]."""
    value = table.get(key, _MISSING)
    where = _where(path, key)
    if value is _MISSING:
        if default is _MISSING:
            raise ScenarioError(f"{where}: missing; a number is required")
        return default
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where} = {value!r}: must be a number")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"{where} = {value!r}: must be a finite number")
    bad = (low is not None and (x <= low if low_open else x < low)) or (
        high is not None and x > high
    )
    if bad:
        lo = "" if low is None else (f"> {low:g}" if low_open else f">= {low:g}")
        hi = "" if high is None else f"<= {high:g}"
        allowed = " and ".join(s for s in (lo, hi) if s)
        raise ScenarioError(f"{where} = {value!r}: must be {what or 'a number'} {allowed}".strip())
    return x


def _string(table: dict, key: str, path: str, choices, default: Any = _MISSING) -> str:
    value = table.get(key, _MISSING)
    where = _where(path, key)
    if value is _MISSING:
        if default is _MISSING:
            raise ScenarioError(f"{where}: missing; one of {', '.join(map(repr, choices))}")
        return default
    if not isinstance(value, str) or value not in choices:
        raise ScenarioError(f"{where} = {value!r}: must be one of {', '.join(map(repr, choices))}")
    return value


def _text(table: dict, key: str, path: str, default: str = "") -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ScenarioError(f"{_where(path, key)} = {value!r}: must be a string")
    if len(value) > 2000:
        raise ScenarioError(f"{_where(path, key)}: {len(value)} characters; at most 2000 allowed")
    return value


def _bool(table: dict, key: str, path: str, default: bool) -> bool:
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{_where(path, key)} = {value!r}: must be true or false")
    return value


def _waypoints(table: dict, key: str, path: str) -> tuple[tuple[float, float], ...]:
    value = table.get(key, _MISSING)
    where = _where(path, key)
    if value is _MISSING:
        raise ScenarioError(f"{where}: missing; a list of [x, y] pairs is required")
    if not isinstance(value, list) or not 2 <= len(value) <= 500:
        raise ScenarioError(f"{where} = {value!r}: must be a list of 2 to 500 [x, y] pairs")
    out = []
    for i, pair in enumerate(value):
        if not (isinstance(pair, list) and len(pair) == 2):
            raise ScenarioError(f"{where}[{i}] = {pair!r}: must be an [x, y] pair of numbers")
        p = {"x": pair[0], "y": pair[1]}
        out.append((_number(p, "x", f"{where}[{i}]"), _number(p, "y", f"{where}[{i}]")))
    return tuple(out)


# -- terms ---------------------------------------------------------------------------------------

# Per term kind: parameter -> reader. Widths, weights and radii must be positive.
_POSITIVE = {"beta", "weight", "radius", "width", "strength"}  # a line trough's beta is its angle


def _read_term(raw: Any, path: str):
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path} = {raw!r}: must be a table")
    kind = _string(raw, "kind", path, tuple(TERM_KINDS))
    cls = TERM_KINDS[kind]
    names = [f.name for f in fields(cls)]
    _unknown_keys(raw, {"kind", *names}, path)
    defaults = cls()
    kwargs: dict[str, Any] = {}
    for name in names:
        default = getattr(defaults, name)
        if name == "waypoints":
            kwargs[name] = _waypoints(raw, name, path)
        elif name == "closed":
            kwargs[name] = _bool(raw, name, path, default)
        elif name == "shape":
            kwargs[name] = _string(raw, name, path, cls.SHAPES, default)
        elif name in _POSITIVE and not (kind == "line" and name == "beta"):
            kwargs[name] = _number(raw, name, path, default, low=0, low_open=True)
        elif name == "max_slope":
            kwargs[name] = _number(raw, name, path, default, low=0)
        else:
            kwargs[name] = _number(raw, name, path, default)
    try:
        return cls(**kwargs)
    except ValueError as exc:  # e.g. a curve's waypoints that coincide
        raise ScenarioError(f"{path}: {exc}") from None


def _write_term(term) -> dict:
    out: dict[str, Any] = {"kind": term.kind}
    for f in fields(term):
        v = getattr(term, f.name)
        out[f.name] = [list(p) for p in v] if f.name == "waypoints" else v
    return out


# -- the scenario --------------------------------------------------------------------------------


@dataclass(frozen=True)
class OrientSettleSpec:
    """The report's Orient-Settle (section 6.5.1): goal pose, ε and the two phases' gains."""

    x_f: float = 0.0
    y_f: float = 0.0
    theta_f: float = 0.0
    epsilon: float = 0.05
    orient: Gains = field(default_factory=lambda: Gains(K_star=6.0, a=2.0))
    settle: Gains = field(default_factory=lambda: Gains(K_star=0.0, a=2.0))

    kind = "orient-settle"


@dataclass(frozen=True)
class ParkSpec:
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


@dataclass(frozen=True)
class FollowSpec:
    """Follow the scenario's curve path: its trough and drive roll the vehicle along, and a
    heading law (tangent, a lean back toward the path, curvature feed-forward) replaces τ*."""

    a: float = 2.0
    K_theta: float = 100.0
    b: float = 14.0
    k_n: float = 2.0

    kind = "follow"


@dataclass(frozen=True)
class NavigateSpec:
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


@dataclass(frozen=True)
class DescentSpec:
    gains: Gains = field(default_factory=Gains)

    kind = "descent"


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
    waypoints: tuple[tuple[float, float], ...] = ()
    """A path instead of a goal: followed with the path heading law (as ``follow``)."""
    closed: bool = False
    c: float = 1.0
    """The path's drive (speed along it is about c ρ² / a)."""


_MOVER_KEYS = ("x_o", "y_o", "v_x", "v_y", "waypoints", "closed", "speed", "radius", "width",
               "strength")  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    vehicle: RollingDisk | TwoWheeledRobot
    start: tuple[tuple[str, float], ...]
    """Configuration coordinates and base-variable rates, e.g. (("x", -6.0), ("phidot", 0.0))."""
    strategy: DescentSpec | OrientSettleSpec | ParkSpec | FollowSpec | NavigateSpec
    terms: tuple = ()
    duration: float = 20.0
    others: tuple[OtherSpec, ...] = ()
    """More vehicles, each with its own goal (see :class:`OtherSpec`)."""
    movers: tuple[Mover, ...] = ()
    """Obstacles that move (keep-out barriers at constant velocity or along a path)."""
    separation: Separation = field(default_factory=Separation)
    """The keep-out barrier around each vehicle that the others see."""

    @property
    def vehicle_kind(self) -> str:
        return next(k for k, cls in VEHICLES.items() if isinstance(self.vehicle, cls))

    def surface(self) -> Surface:
        return Surface(self.terms)

    def initial_state(self) -> np.ndarray:
        """y0 = (q, q̇) with q̇ in D: the base rates given, the rest from the constraints."""
        v = self.vehicle
        values = dict(self.start)
        q = np.array([values.get(c, 0.0) for c in v.coordinates])
        # base rates determine q̇; the constrained part follows from the connection
        rates = np.zeros(v.n)
        for i in v.actuated:
            rates[i] = values.get(f"{v.coordinates[i]}dot", 0.0)
        base = np.array([rates[i] for i in v.base])
        qdot = np.zeros(v.n)
        qdot[list(v.group)] = -v.left_translation(q) @ v.connection(q) @ base
        qdot[list(v.base)] = base
        return np.concatenate([q, project_velocity(v, q, qdot)])

    def strategy_object(self):
        """The dynamics strategy this scenario describes (surfaces built here)."""
        s = self.strategy
        if isinstance(s, DescentSpec):
            return Descent(self.surface(), s.gains)
        extra = tuple(self.terms)
        if isinstance(s, NavigateSpec):
            from surfaces.planner import densify, plan_route

            disks = [(t.x_o, t.y_o, t.radius) for t in self.terms if t.kind == "barrier"]
            start = dict(self.start)
            p0 = (start.get("x", 0.0), start.get("y", 0.0))
            route = plan_route(p0, (s.x_f, s.y_f), disks)
            if route is None:
                route = np.array([p0, (s.x_f, s.y_f)])
            wp = tuple(map(tuple, densify(route, 1.0)))
            path = (CurveTrough(wp), CurveDrive(wp, c=s.c))
            c = path[0].curve
            law = PathHeading(c.frame_at, s.K_theta, s.b, s.k_n, s.a, frames=c.frames)
            return Descent(Surface((*path, *extra)), Gains(0.0, s.a), law)
        if isinstance(s, FollowSpec):
            path = next((t for t in self.terms if t.kind in ("curve", "curve_drive")), None)
            if path is None:
                raise ScenarioError("strategy follow: the surface needs a curve path term")
            c = path.curve
            law = PathHeading(c.frame_at, s.K_theta, s.b, s.k_n, s.a, frames=c.frames)
            return Descent(self.surface(), Gains(0.0, s.a), law)
        if isinstance(s, ParkSpec):
            slope = s.max_speed * s.a / self.vehicle.rho**2
            line = LineTrough(s.x_f, s.y_f, s.theta_f, s.k_line, slope)
            across = LineTrough(s.x_f, s.y_f, s.theta_f + math.pi / 2, s.k_line, slope)
            hold = HeadingPotential(s.theta_f, s.K_theta)
            return Park(
                Phase("approach", Surface((line, *extra)), Gains(s.K_star, s.a)),
                Phase("turn", Surface((line, *extra)), Gains(0.0, s.a_turn), hold),
                Phase("roll", Surface((line, across, *extra)), Gains(0.0, s.a), hold),
                s.x_f, s.y_f, s.theta_f,
            )  # fmt: skip
        V_O = Surface((LineTrough(s.x_f, s.y_f, s.theta_f), *extra))
        V_S = Surface((LineTrough(s.x_f, s.y_f, s.theta_f + math.pi / 2), *extra))
        return OrientSettle(
            Phase("orient", V_O, s.orient), Phase("settle", V_S, s.settle), s.theta_f, s.epsilon
        )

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

    def other_members(self) -> list[tuple]:
        """(vehicle, strategy, y0) of every other vehicle, on the scenario's obstacles."""
        shared = tuple(t for t in self.terms if t.kind in ("obstacle", "barrier"))
        out = []
        for o in self.others:
            y0 = replace(self, start=(("x", o.x), ("y", o.y), ("theta", o.theta)),
                         others=()).initial_state()  # fmt: skip
            if o.waypoints:
                path = (CurveTrough(o.waypoints, o.closed), CurveDrive(o.waypoints, o.closed, o.c))
                f, curve = FollowSpec(a=o.a), path[0].curve
                law = PathHeading(curve.frame_at, f.K_theta, f.b, f.k_n, f.a, frames=curve.frames)
                strategy = Descent(Surface((*path, *shared)), Gains(0.0, o.a), law)
            else:
                surface = Surface((GoalBowl(o.x_f, o.y_f, 1.0, o.max_slope), *shared))
                strategy = Descent(surface, Gains(o.K_star, o.a, "norm"))
            out.append((self.vehicle, strategy, y0))
        return out

    def goal(self) -> tuple[float, float] | None:
        """The point the surface is designed to reach, when there is one."""
        if isinstance(self.strategy, OrientSettleSpec | ParkSpec | NavigateSpec):
            return (self.strategy.x_f, self.strategy.y_f)
        for t in self.terms:
            if t.kind == "goal":
                return (t.x_f, t.y_f)
        return None

    def with_terms(self, terms) -> Scenario:
        return replace(self, terms=tuple(terms))


def _read_gains(table: dict, path: str, default: Gains) -> Gains:
    return Gains(
        K_star=_number(table, "K_star", path, default.K_star),
        a=_number(table, "a", path, default.a, low=0, what="a number"),
        saturation=_string(table, "saturation", path, SATURATIONS, default.saturation),
    )


_GAIN_KEYS = {"K_star", "a", "saturation"}


def from_dict(doc: Any) -> Scenario:
    """Build a scenario from parsed TOML; raise :class:`ScenarioError` on anything wrong."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"the document must be a table, not {type(doc).__name__}")
    top = {"name", "description", "duration", "vehicle", "start", "strategy", "surface", "others",
           "movers", "separation"}  # fmt: skip
    _unknown_keys(doc, top, "")
    name = _text(doc, "name", "", "unnamed")
    description = _text(doc, "description", "", "")
    duration = _number(doc, "duration", "", 20.0, low=0, low_open=True, high=1e5)

    vt = _table(doc, "vehicle")
    kind = _string(vt, "kind", "vehicle", tuple(VEHICLES))
    cls = VEHICLES[kind]
    params = [f.name for f in fields(cls)]
    _unknown_keys(vt, {"kind", *params}, "vehicle")
    vehicle = cls(
        **{
            p: _number(vt, p, "vehicle", getattr(cls(), p), low=0, low_open=True, high=1e6)
            for p in params
        }
    )

    st = _table(doc, "start", "", {})
    coords = list(cls.coordinates)
    rate_names = [f"{cls.coordinates[i]}dot" for i in cls.actuated]
    _unknown_keys(st, {*coords, *rate_names}, "start")
    start = tuple(
        (k, _number(st, k, "start", 0.0, low=-1e6, high=1e6)) for k in coords + rate_names
    )

    sg = _table(doc, "strategy", "", {"kind": "descent"})
    skind = _string(
        sg, "kind", "strategy", ("descent", "orient-settle", "park", "follow", "navigate"),
        "descent",
    )  # fmt: skip
    if skind == "navigate":
        names = [f.name for f in fields(NavigateSpec)]
        _unknown_keys(sg, {"kind", *names}, "strategy")
        d = NavigateSpec()
        strategy = NavigateSpec(
            **{n: _number(sg, n, "strategy", getattr(d, n)) if n in ("x_f", "y_f")
               else _number(sg, n, "strategy", getattr(d, n), low=0, low_open=n in ("c", "K_theta"))
               for n in names}
        )  # fmt: skip
    elif skind == "follow":
        names = [f.name for f in fields(FollowSpec)]
        _unknown_keys(sg, {"kind", *names}, "strategy")
        d = FollowSpec()
        strategy = FollowSpec(**{n: _number(sg, n, "strategy", getattr(d, n), low=0,
                                             low_open=n == "K_theta") for n in names})  # fmt: skip
        if not any(t.get("kind") in ("curve", "curve_drive") for t in doc.get("surface", [])
                   if isinstance(t, dict)):  # fmt: skip
            raise ScenarioError("strategy.kind = 'follow': the surface needs a curve path term")
    elif skind == "park":
        names = [f.name for f in fields(ParkSpec)]
        _unknown_keys(sg, {"kind", *names}, "strategy")
        d = ParkSpec()
        nonneg = {"max_speed", "a", "a_turn"}
        positive = {"k_line", "K_theta"}
        strategy = ParkSpec(
            **{
                n: _number(sg, n, "strategy", getattr(d, n), low=0, low_open=n in positive)
                if n in nonneg | positive
                else _number(sg, n, "strategy", getattr(d, n))
                for n in names
            }
        )
    elif skind == "descent":
        _unknown_keys(sg, {"kind", *_GAIN_KEYS}, "strategy")
        strategy: DescentSpec | OrientSettleSpec = DescentSpec(_read_gains(sg, "strategy", Gains()))
    else:
        keys = {"kind", "x_f", "y_f", "theta_f", "epsilon", "orient", "settle"}
        _unknown_keys(sg, keys, "strategy")
        d = OrientSettleSpec()
        phases = {}
        for ph in ("orient", "settle"):
            t = _table(sg, ph, "strategy", {})
            _unknown_keys(t, _GAIN_KEYS, f"strategy.{ph}")
            phases[ph] = _read_gains(t, f"strategy.{ph}", getattr(d, ph))
        strategy = OrientSettleSpec(
            x_f=_number(sg, "x_f", "strategy", d.x_f),
            y_f=_number(sg, "y_f", "strategy", d.y_f),
            theta_f=_number(sg, "theta_f", "strategy", d.theta_f),
            epsilon=_number(sg, "epsilon", "strategy", d.epsilon, low=0, low_open=True, high=3.14),
            **phases,
        )

    raw_terms = doc.get("surface", [])
    if not isinstance(raw_terms, list):
        raise ScenarioError(f"surface = {raw_terms!r}: must be an array of tables [[surface]]")
    if len(raw_terms) > 5000:
        raise ScenarioError(f"surface: {len(raw_terms)} terms; at most 5000 allowed")
    terms = tuple(_read_term(t, f"surface[{i}]") for i, t in enumerate(raw_terms))
    others = tuple(_read_other(t, f"others[{i}]") for i, t in enumerate(_array(doc, "others")))
    movers = tuple(_read_mover(t, f"movers[{i}]") for i, t in enumerate(_array(doc, "movers")))
    sep = _table(doc, "separation", "", {})
    _unknown_keys(sep, {"radius", "width", "strength"}, "separation")
    d = Separation()
    separation = Separation(**{k: _number(sep, k, "separation", getattr(d, k), low=0,
                                          low_open=True, high=1e4)
                               for k in ("radius", "width", "strength")})  # fmt: skip
    return Scenario(name, description, vehicle, start, strategy, terms, duration, others, movers,
                    separation)  # fmt: skip


def _array(doc: dict, key: str, limit: int = 50) -> list:
    raw = doc.get(key, [])
    if not isinstance(raw, list):
        raise ScenarioError(f"{key} = {raw!r}: must be an array of tables [[{key}]]")
    if len(raw) > limit:
        raise ScenarioError(f"{key}: {len(raw)} given; at most {limit} allowed")
    for i, t in enumerate(raw):
        if not isinstance(t, dict):
            raise ScenarioError(f"{key}[{i}] = {t!r}: must be a table")
    return raw


def _read_other(t: dict, path: str) -> OtherSpec:
    names = [f.name for f in fields(OtherSpec)]
    _unknown_keys(t, set(names), path)
    d = OtherSpec()
    need = ("x", "y") if "waypoints" in t else ("x", "y", "x_f", "y_f")
    for k in need:
        if k not in t:
            raise ScenarioError(f"{_where(path, k)}: missing; every other vehicle needs a start "
                                "(x, y) and a goal (x_f, y_f) or a path (waypoints)")  # fmt: skip
    positive = {"max_slope"}
    nonneg = {"a", "c"}
    kw: dict[str, Any] = {
        n: _number(t, n, path, getattr(d, n), low=0, low_open=n in positive, high=1e4)
        if n in positive | nonneg else _number(t, n, path, getattr(d, n), low=-1e6, high=1e6)
        for n in names if n not in ("waypoints", "closed")
    }  # fmt: skip
    kw["closed"] = _bool(t, "closed", path, False)
    if "waypoints" in t:
        kw["waypoints"] = _waypoints(t, "waypoints", path)
        try:
            _curve_check(kw["waypoints"], kw["closed"])
        except ValueError as exc:
            raise ScenarioError(f"{_where(path, 'waypoints')}: {exc}") from None
    return OtherSpec(**kw)


def _curve_check(waypoints, closed: bool) -> None:
    CurveTrough(waypoints, closed).curve  # noqa: B018 (builds it: raises on a bad path)


def _read_mover(t: dict, path: str) -> Mover:
    _unknown_keys(t, set(_MOVER_KEYS), path)
    d = Mover()
    kw: dict[str, Any] = {}
    for k in ("x_o", "y_o", "v_x", "v_y"):
        kw[k] = _number(t, k, path, getattr(d, k), low=-1e6, high=1e6)
    for k in ("radius", "width", "strength", "speed"):
        kw[k] = _number(t, k, path, getattr(d, k), low=0, low_open=k != "speed", high=1e4)
    kw["closed"] = _bool(t, "closed", path, False)
    if "waypoints" in t:
        kw["waypoints"] = _waypoints(t, "waypoints", path)
    try:
        return Mover(**kw)
    except ValueError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def loads(text: str) -> Scenario:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}") from None
    return from_dict(doc)


def load(path: str | Path) -> Scenario:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot read {p}: {exc.strerror}") from None
    if len(raw) > 10_000_000:
        raise ScenarioError(f"{p}: {len(raw)} bytes; at most 10 MB allowed")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start})") from None
    return loads(text)


# -- writing -------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v))
    if isinstance(v, str):  # JSON's escapes are TOML's; TOML also wants DEL escaped
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _gains_lines(g: Gains) -> list[str]:
    return [
        f"K_star = {_toml_value(g.K_star)}",
        f"a = {_toml_value(g.a)}",
        f"saturation = {_toml_value(g.saturation)}",
    ]


def to_dict(s: Scenario) -> dict:
    """The scenario as plain data (what :func:`dumps` writes)."""
    doc: dict[str, Any] = {"name": s.name, "description": s.description, "duration": s.duration}
    params = {f.name: getattr(s.vehicle, f.name) for f in fields(s.vehicle)}
    doc["vehicle"] = {"kind": s.vehicle_kind, **params}
    doc["start"] = dict(s.start)
    g = s.strategy
    if isinstance(g, ParkSpec | FollowSpec | NavigateSpec):
        doc["strategy"] = {"kind": g.kind, **{f.name: getattr(g, f.name) for f in fields(g)}}
    elif isinstance(g, DescentSpec):
        doc["strategy"] = {
            "kind": "descent",
            "K_star": g.gains.K_star,
            "a": g.gains.a,
            "saturation": g.gains.saturation,
        }
    else:
        doc["strategy"] = {
            "kind": "orient-settle",
            "x_f": g.x_f,
            "y_f": g.y_f,
            "theta_f": g.theta_f,
            "epsilon": g.epsilon,
            **{
                ph: {"K_star": gg.K_star, "a": gg.a, "saturation": gg.saturation}
                for ph, gg in (("orient", g.orient), ("settle", g.settle))
            },
        }
    doc["surface"] = [_write_term(t) for t in s.terms]
    doc["others"] = [
        {f.name: ([list(p) for p in v] if f.name == "waypoints" else v)
         for f in fields(o) if (v := getattr(o, f.name)) != ()}
        for o in s.others
    ]  # fmt: skip
    doc["movers"] = [
        {k: ([list(p) for p in v] if k == "waypoints" else v)
         for k in _MOVER_KEYS if (v := getattr(m, k)) != () }
        for m in s.movers
    ]  # fmt: skip
    if s.separation != Separation():
        doc["separation"] = {f.name: getattr(s.separation, f.name) for f in fields(Separation)}
    return doc


def dumps(s: Scenario) -> str:
    doc = to_dict(s)
    lines = [f"{k} = {_toml_value(doc[k])}" for k in ("name", "description", "duration")]
    lines += ["", "[vehicle]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in doc["vehicle"].items()]
    lines += ["", "[start]"] + [f"{k} = {_toml_value(v)}" for k, v in doc["start"].items()]
    lines += ["", "[strategy]"]
    nested = []
    for k, v in doc["strategy"].items():
        if isinstance(v, dict):
            nested += ["", f"[strategy.{k}]"] + [f"{a} = {_toml_value(b)}" for a, b in v.items()]
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    lines += nested
    for table in ("surface", "others", "movers"):
        for t in doc[table]:
            lines += ["", f"[[{table}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    if "separation" in doc:
        lines += ["", "[separation]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in doc["separation"].items()]
    return "\n".join(lines) + "\n"


def save(s: Scenario, path: str | Path) -> None:
    """Write atomically: a temporary file in the same folder, flushed, fsynced, renamed."""
    import os
    import tempfile

    p = Path(path)
    data = dumps(s).encode("utf-8")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent or ".")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
