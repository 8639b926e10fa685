"""One table of every field a user can set, from a file, the command line or the GUI.

Each :class:`Field` gives the allowed range, a label, a unit, a one-line hint (with the report's
equation number where there is one) and the widget that edits it. The loader
(:mod:`app.scenario.toml`), the live state's edits (:mod:`app.live.state`) and the GUI panels all
read this table, so a value a file may hold is exactly a value the GUI can show.

A field is looked up by its owner and name (:func:`field`): ``"line.beta"`` (a line trough's
angle) before ``"beta"`` (a Gaussian obstacle's width). Owners are vehicle kinds, strategy kinds,
term kinds, and ``start``, ``others``, ``movers``, ``separation``, ``compare``, ``scenario``,
``run``.

The registries at the bottom map each strategy kind and term kind to its spec class: adding a
kind means one spec class and one entry here.

The file is long because it is the one table: split, a field's range would be looked for in two
places.
"""

from __future__ import annotations

import math
import re
import reprlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from app.scenario.model import (
    DescentSpec,
    FollowSpec,
    NavigateSpec,
    OrientSettleSpec,
    ParkSpec,
    ScenarioError,
    StrategySpec,
)
from dynamics.control import SATURATIONS
from dynamics.vehicles import VEHICLES
from surfaces import TERM_KINDS

MAX_MESSAGE = 200
"""Characters of a refused value shown in a message (longer values are cut short)."""

MAX_WAYPOINTS = 500
MAX_TERMS = 5000
"""Surface terms in one scenario, from a file or made in the GUI (clicks add obstacles)."""
MAX_VEHICLES = 50
MAX_GHOSTS = 4
"""Ghost runs a scenario may compare with (each is stepped with the vehicle)."""
"""Entries of ``[[others]]`` and of ``[[movers]]``."""
MAX_NUMBERS = 16
"""Numbers in a list of numbers (a bookmark's camera)."""
MAX_TEXT = 2000
"""Characters of a name or a description."""
MAX_CURVE_POINTS = 2000
"""Waypoints of all curve terms together (each costs the live loop's closest-point search)."""
MAX_BOOKMARKS = 50
"""Bookmarks (a lesson's steps) in one scenario."""
MAX_BARRIERS = 200
"""Keep-out barriers in one scenario (each is in every step's V* and the route planner's map)."""


class FieldError(ValueError):
    """A value that a field does not allow; the message names the field, the value, the range."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple = 3, 4, 6, 6
_REPR.maxstring, _REPR.maxother = 80, 80


def shown(value: Any) -> str:
    """``value`` as a short repr: nesting, long lists and long strings cut (a message stays one
    short line whatever the value; a 1000-deep table costs three levels)."""
    text = _REPR.repr(value)
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


def where(path: str, key: Any) -> str:
    """A field's name as a reader would write it: a.b, or a['odd key'] for keys that are odd."""
    if not (isinstance(key, str) and re.fullmatch(r"[A-Za-z_][\w-]*", key) and len(key) < 64):
        return f"{path}[{shown(key)}]"
    return f"{path}.{key}" if path else key


Widget = Literal["number", "slider", "checkbox", "dropdown", "points", "text", "numbers"]


@dataclass(frozen=True)
class Field:
    """What one editable value may be and how it is shown.

    ``low``/``high`` bound a number (inclusive); ``choices`` list a choice; ``widget`` is the
    GUI input that edits it; ``step`` its increment.
    """

    label: str
    low: float = -math.inf
    high: float = math.inf
    unit: str = ""
    hint: str = ""
    widget: Widget = "number"
    step: float | None = None
    choices: tuple[str, ...] = ()
    least: float = 0.0
    """A number field whose 0 means "none" (a cap, a limit): the least size of any other value
    (a denormal cap, 5e-324, divided V*'s slope by zero)."""

    @property
    def allowed(self) -> str:
        if self.widget == "checkbox":
            return "true or false"
        if self.choices:
            return "one of " + ", ".join(map(repr, self.choices))
        if self.widget == "points":
            return f"a list of 2 to {MAX_WAYPOINTS} [x, y] pairs in [{self.low:g}, {self.high:g}]"
        if self.widget == "text":
            return f"a string of at most {MAX_TEXT} characters"
        if self.widget == "numbers":
            return f"a list of at most {MAX_NUMBERS} numbers in [{self.low:g}, {self.high:g}]"
        if self.least > 0:
            return f"0 (none) or a number in [{self.least:g}, {self.high:g}]"
        return f"a number in [{self.low:g}, {self.high:g}]"

    def parse(self, value: Any, name: str, error: type[ValueError] = FieldError) -> Any:
        """``value`` checked against this field (a float, bool, str or points), else ``error``."""
        bad = error(f"{name} = {shown(value)}: must be {self.allowed}")
        if self.widget == "checkbox":
            if not isinstance(value, bool):
                raise bad
            return value
        if self.choices:
            if not isinstance(value, str) or value not in self.choices:
                raise bad
            return value
        if self.widget == "text":
            if not isinstance(value, str) or len(value) > MAX_TEXT:
                raise bad
            return value
        if self.widget == "points":
            return self._points(value, name, error)
        if self.widget == "numbers":
            if not isinstance(value, list | tuple) or len(value) > MAX_NUMBERS:
                raise bad
            return tuple(self._number(v, bad) for v in value)
        return self._number(value, bad)

    def _number(self, value: Any, bad: ValueError) -> float:
        # bool is an int in Python, and a 400-digit int is no physical value: both refused
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        if isinstance(value, int) and abs(value) > 1e15:
            raise bad
        x = float(value)
        if not (math.isfinite(x) and self.low <= x <= self.high):
            raise bad
        if x != 0 and abs(x) < self.least:
            raise bad
        return x

    def _points(self, value: Any, name: str, error: type[ValueError]) -> tuple:
        if not isinstance(value, list | tuple) or not 2 <= len(value) <= MAX_WAYPOINTS:
            n = f"{len(value)} points" if isinstance(value, list | tuple) else shown(value)
            raise error(f"{name} = {n}: must be {self.allowed}")
        coordinate = Field("coordinate", self.low, self.high)
        out = []
        for i, pair in enumerate(value):
            if not (isinstance(pair, list | tuple) and len(pair) == 2):
                raise error(f"{name}[{i}] = {shown(pair)}: must be an [x, y] pair of numbers")
            bad = error(
                f"{name}[{i}] = {shown(pair)}: must be an [x, y] pair of numbers "
                f"in [{self.low:g}, {self.high:g}]"
            )
            out.append((coordinate._number(pair[0], bad), coordinate._number(pair[1], bad)))
        return tuple(out)


# -- registries ----------------------------------------------------------------------------------

STRATEGIES: dict[str, type[StrategySpec]] = {
    cls.kind: cls for cls in (DescentSpec, OrientSettleSpec, ParkSpec, FollowSpec, NavigateSpec)
}
"""Every strategy kind (the ``kind`` of a file's ``[strategy]``) and its spec class."""

TERMS: dict[str, Any] = TERM_KINDS
"""Every surface term kind (the ``kind`` of a file's ``[[surface]]``) and its class."""

TERM_LABELS: dict[str, str] = {
    "goal": "goal bowl",
    "line": "line trough",
    "path": "path trough (PT-1/PT-2)",
    "drive": "drive -c x",
    "curve": "curve trough (waypoints)",
    "curve_drive": "drive along curve",
    "barrier": "keep-out barrier",
    "obstacle": "Gaussian obstacle",
}
"""How the GUI names each term kind."""

VEHICLE_KINDS = VEHICLES
"""Every vehicle kind (the ``kind`` of a file's ``[vehicle]``) and its class."""

# -- the table -----------------------------------------------------------------------------------
# Ranges are physical and finite: positive inertias and lengths are bounded away from 0,
# coordinates stay within the region the app can draw and plan on (±500).
XY = 500.0
ANGLE = 20.0  # radians: a few turns either way


def angle(label: str, hint: str) -> Field:
    """A field holding an angle in radians (a few turns either way)."""
    return Field(label, -ANGLE, ANGLE, "rad", hint, step=0.01)


FIELDS: dict[str, Field] = {
    # -- vehicles (section 5.4) --
    "m": Field("m", 0.01, 100.0, "kg", "mass m"),
    "rho": Field("rho", 0.05, 10.0, "m", "wheel radius rho"),
    "J_spin": Field("J_spin", 0.001, 100.0, "kg m²", "moment of inertia about the vertical axis"),
    "J_roll": Field("J_roll", 0.001, 100.0, "kg m²", "moment of inertia about the wheel's axle"),
    "I_body": Field("I_body", 0.001, 100.0, "kg m²", "the robot body's inertia about the vertical"),
    "d": Field("d", 0.05, 20.0, "m", "the robot's wheel track (distance between the wheels)"),
    # -- a robot by its parts (dynamics.vehicles.RobotParts; the lumped set is made from them) --
    "chassis_mass": Field("chassis mass", 0.0, 100.0, "kg", "m_c: the chassis without wheels"),
    "chassis_inertia": Field(
        "chassis inertia", 0.0, 100.0, "kg m²", "I_c: the chassis's yaw inertia about the axle"
    ),
    "wheel_mass": Field("wheel mass", 0.01, 100.0, "kg", "m_w: each wheel"),
    "wheel_spin_inertia": Field(
        "wheel spin inertia", 0.001, 100.0, "kg m²", "J_s: each wheel about its axle"
    ),
    "wheel_diameter_inertia": Field(
        "wheel diameter inertia", 0.0005, 100.0, "kg m²", "J_d: each wheel about a diameter"
    ),
    # -- start pose and rates --
    "start.x": Field("start x", -XY, XY, "m", "start position x (also: click mode 'set start')"),
    "start.y": Field("start y", -XY, XY, "m", "start position y"),
    "start.theta": angle("start theta", "start heading theta"),
    "start.phi": Field("start phi", -1e4, 1e4, "rad", "start rolling angle phi"),
    "start.psi_R": Field("start psi_R", -1e4, 1e4, "rad", "start angle of the right wheel"),
    "start.psi_L": Field("start psi_L", -1e4, 1e4, "rad", "start angle of the left wheel"),
    "start.rate": Field("start rate", -100.0, 100.0, "rad/s", "start rate of a base variable"),
    # -- gains (sections 6.2, 6.4) --
    "K_star": Field(
        "K*", -50.0, 50.0, "N m", "gain of the virtual heading torque tau* (6.4.2)", "slider", 0.1
    ),
    "a": Field("a", 0.0, 50.0, "N m s", "Rayleigh dissipation gain a (6.2.7)", "slider", 0.1),
    "saturation": Field(
        "saturation",
        hint="how tau* saturates (6.4.2): each component, or the norm",
        widget="dropdown",
        choices=SATURATIONS,
    ),
    "fade": Field(
        "fade",
        0.0,
        10.0,
        "",
        "tau* (6.4.2) lets go where |grad V*| is below about this, so the heading stops "
        "turning at the goal (0 = the report's law as stated)",
        step=0.01,
    ),
    # -- strategies' goal poses and parameters --
    "x_f": Field("goal x_f", -XY, XY, "m", "goal x"),
    "y_f": Field("goal y_f", -XY, XY, "m", "goal y"),
    "theta_f": angle("goal theta_f", "goal heading (drag the gizmo's ring)"),
    "epsilon": Field(
        "switch epsilon",
        0.001,
        3.14,
        "rad",
        "Orient-Settle switches when |theta - theta_f| < epsilon (6.5.1)",
    ),
    "max_speed": Field(
        "speed limit", 0.0, 20.0, "m/s", "0 = none; caps the troughs' slopes", least=1e-3
    ),
    "k_line": Field("trough weight", 0.01, 100.0, "", "weight of the line troughs"),
    "park.K_star": Field(
        "K* (approach)", -50.0, 50.0, "N m", "tau* gain while approaching (6.4.2)"
    ),
    "park.a": Field("dissipation a", 0.0, 50.0, "N m s", "Rayleigh dissipation gain a (6.2.7)"),
    "K_theta": Field("K_theta", 0.01, 200.0, "N m/rad", "heading stiffness"),
    "a_turn": Field("a (turn)", 0.0, 50.0, "N m s", "dissipation while turning on the line"),
    "b": Field("b", 0.0, 100.0, "N m s", "heading damping of the path law"),
    "k_n": Field("k_n", 0.0, 20.0, "1/m", "lean back toward the path per metre off it"),
    "navigate.c": Field("drive c", 0.01, 20.0, "", "slope of the drive along the planned route"),
    # -- surface terms (section 6.5) --
    "x_o": Field("x_o", -XY, XY, "m", "centre x"),
    "y_o": Field("y_o", -XY, XY, "m", "centre y"),
    "alpha": Field("alpha", -100.0, 100.0, "", "height of the bump alpha exp(-r²/beta)"),
    "beta": Field("beta", 0.01, 100.0, "m²", "width of the bump alpha exp(-r²/beta)"),
    "line.beta": angle("beta", "the line's direction (an angle)"),
    "line.x_f": Field("point x_f", -XY, XY, "m", "x of a point the line passes through"),
    "line.y_f": Field("point y_f", -XY, XY, "m", "y of a point the line passes through"),
    "weight": Field("weight", 0.001, 100.0, "", "the term's weight in V*"),
    "max_slope": Field("max_slope", 0.0, 100.0, "", "cap on the slope (0 = none)", least=1e-6),
    "shape": Field(
        "shape", hint="PT-1 (line) or PT-2 (sine)", widget="dropdown", choices=("line", "sine")
    ),
    "amplitude": Field("amplitude", -20.0, 20.0, "m", "amplitude of the sine path"),
    "wavenumber": Field("wavenumber", -10.0, 10.0, "1/m", "wavenumber of the sine path"),
    "y0": Field("y0", -XY, XY, "m", "offset of the path"),
    "c": Field("c", -20.0, 20.0, "", "slope of the drive -c x"),
    "gamma": angle("gamma", "direction of the drive"),
    "radius": Field("radius", 0.05, 50.0, "m", "keep-out radius R: V* grows without bound there"),
    "width": Field("width", 0.05, 50.0, "m", "the barrier is zero beyond R + width"),
    "strength": Field("strength", 0.001, 1000.0, "", "strength of the barrier"),
    "waypoints": Field(
        "waypoints", -XY, XY, "m", "points the curve passes through", widget="points"
    ),
    "ease": Field(
        "ease",
        0.0,
        100.0,
        "m",
        "the drive eases off to 0 over this arc length before an open path's end",
    ),
    "closed": Field("closed loop", hint="join the last point to the first", widget="checkbox"),
    # -- more vehicles and movers --
    "others.x": Field("x", -XY, XY, "m", "start x"),
    "others.y": Field("y", -XY, XY, "m", "start y"),
    "others.theta": angle("theta", "start heading"),
    "others.max_slope": Field("max_slope", 0.01, 100.0, "", "slope of the goal bowl"),
    "others.c": Field("c", 0.0, 20.0, "", "the path's drive"),
    "v_x": Field("v_x", -50.0, 50.0, "m/s", "velocity x"),
    "v_y": Field("v_y", -50.0, 50.0, "m/s", "velocity y"),
    "movers.speed": Field("speed", 0.0, 20.0, "m/s", "speed along the waypoints"),
    # -- the scenario --
    "vehicle": Field(
        "vehicle",
        hint="the rolling disk (§5.4.1) or the two-wheeled robot (§5.4.2)",
        widget="dropdown",
        choices=tuple(VEHICLES),
    ),
    "strategy": Field(
        "Strategy",
        hint="what drives the vehicle: see the README's strategies",
        widget="dropdown",
        choices=tuple(STRATEGIES),
    ),
    "name": Field(
        "name", widget="text", hint="the scenario's name (the status line; default file names)"
    ),
    "compare.label": Field("label", widget="text", hint="the ghost's name in the status line"),
    "compare.vehicle": Field(
        "ghost vehicle",
        hint="the ghost's vehicle: the scenario's (empty), the disk or the robot",
        widget="dropdown",
        choices=("", *VEHICLE_KINDS),
    ),
    "description": Field(
        "description", widget="text", hint="what it shows: the Guide tab's first paragraph"
    ),
    "bookmarks.title": Field("title", widget="text", hint="the lesson step's name"),
    "bookmarks.t": Field("t", 0.0, 1e4, "s", "the run's time the step shows"),
    "bookmarks.camera": Field(
        "camera",
        -1e6,
        1e6,
        "",
        "the view: position x, y, z and look-at x, y, z in the scene (+z up)",
        widget="numbers",
    ),
    "duration": Field("duration", 0.1, 1e4, "s", "default run length"),
    # -- run and view (the app) --
    "speed": Field(
        "Speed (x real time)", 0.1, 10.0, "", "simulated seconds per second", "slider", 0.1
    ),
    "height_mode": Field(
        "Height",
        hint="compress: V* as it is near the start, goal, path and obstacles, and asinh-"
        "compressed beyond (tall walls stay in view); clip: flat beyond; linear: V* as it is",
        widget="dropdown",
        choices=("compress", "clip", "linear"),
    ),
    "timeline": Field(
        "Timeline",
        0.0,
        1e4,
        "s",
        "drag to look back through the run (it pauses); Resume from here continues from there",
        "slider",
        0.02,
    ),
    "record_seconds": Field(
        "record for", 0.0, 600.0, "s", "how long to record; 0: until Stop (at most 600 s)"
    ),
    "record_format": Field(
        "file",
        hint=".html plays in any browser with no server; .viser is viser's own recording",
        widget="dropdown",
        choices=(".html", ".viser"),
    ),
    "loop": Field(
        "Loop", hint="at the scenario's duration, start again (for lectures)", widget="checkbox"
    ),
    "restart_on_edit": Field(
        "Restart on edit",
        hint="start the run again from the start after a drawn path, a new goal or a new "
        "strategy (not after an obstacle: the vehicle re-routes from where it is)",
        widget="checkbox",
    ),
    "exaggeration": Field(
        "Vertical exaggeration", 0.05, 5.0, "", "height scale of the mesh", "slider", 0.05
    ),
    "path_speed": Field(
        "path speed", 0.1, 3.0, "m/s", "about this speed along a drawn path", "slider", 0.1
    ),
    "resolution": Field(
        "Mesh resolution",
        hint="vertices per side of the surface mesh",
        widget="dropdown",
        choices=("64", "128", "192", "256"),
    ),
    "basin_grid": Field("basin grid", 10, 200, "", "starts per side of the basin map"),
    "study_values": Field("values per gain", 2, 8, "", "values of K* and of a in the study"),
    "study_starts": Field("study starts", 10, 500, "", "seeded random starts per combination"),
    "basin_t_end": Field("basin duration", 1.0, 300.0, "s", "simulated time per start"),
}
"""Every field, by name or by ``owner.name`` where an owner's field differs from the rest."""


def field(owner: str, name: str) -> Field:
    """The field ``name`` of ``owner`` (a kind or a section): its own entry, else the general."""
    spec = FIELDS.get(f"{owner}.{name}") or FIELDS.get(name)
    if spec is None:
        raise KeyError(f"{owner}.{name}: no entry in the table of fields")
    return spec


def start_field(coordinate: str) -> Field:
    """The start coordinate's field, or a base rate's (``thetadot``, ``psi_Rdot``, ...)."""
    return FIELDS.get(f"start.{coordinate}") or FIELDS["start.rate"]


def check_cost(terms: Sequence, others: Sequence = ()) -> None:
    """Refuse what would make a simulated second cost without bound (curves, barriers)."""
    points = sum(len(t.waypoints) for t in terms if t.kind in ("curve", "curve_drive"))
    points += sum(len(o.waypoints) for o in others)
    if points > MAX_CURVE_POINTS:
        raise ScenarioError(
            f"surface: {points} curve waypoints in all; at most {MAX_CURVE_POINTS} allowed"
        )
    barriers = sum(t.kind == "barrier" for t in terms)
    if barriers > MAX_BARRIERS:
        raise ScenarioError(
            f"surface: {barriers} keep-out barriers; at most {MAX_BARRIERS} allowed"
        )


def check_start(start: Sequence, terms: Sequence) -> None:
    """The start must lie outside every keep-out disk (V* is infinite inside)."""
    x, y = dict(start).get("x", 0.0), dict(start).get("y", 0.0)
    for i, t in enumerate(terms):
        if t.kind == "barrier" and (x - t.x_o) ** 2 + (y - t.y_o) ** 2 <= t.radius**2:
            raise ScenarioError(
                f"start ({x:g}, {y:g}) is inside the keep-out disk of "
                f"surface[{i}] (radius {t.radius:g}): start outside it"
            )


def choices(names: Iterable[str]) -> str:
    return ", ".join(map(repr, names))
