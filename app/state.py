"""The live app's state, without any viser: one scenario, one running simulation, one lock.

Every change goes through a method of :class:`AppState`, which takes the lock, validates the
change, builds the new immutable :class:`Scenario` and only then swaps it in: a bad value raises
:class:`EditError` (one line: the field, the value, what is allowed) and changes nothing. The
simulation loop calls :meth:`AppState.advance` under the same lock, so it never sees half an
edit. Viewers read a consistent :class:`Snapshot`.
"""

from __future__ import annotations

import functools
import itertools
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, fields, replace

import numpy as np

from app.scenario import (
    DescentSpec,
    FollowSpec,
    NavigateSpec,
    OrientSettleSpec,
    ParkSpec,
    Scenario,
)
from dynamics.control import SATURATIONS, Gains, rolling_energy, total_energy
from dynamics.fleet import Fleet
from dynamics.geometry import controllability
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, Stepper
from dynamics.vehicles import VEHICLES, RollingDisk
from surfaces import (
    TERM_KINDS,
    CurveDrive,
    CurveTrough,
    GaussianObstacle,
    Grid,
    HeightField,
    Surface,
)
from surfaces.moving import MovingBarriers

# Allowed ranges of every number a user can set in the app (GUI and any client).
RANGES: dict[str, tuple[float, float]] = {
    # vehicles
    "m": (0.01, 100.0),
    "rho": (0.05, 10.0),
    "J_spin": (0.001, 100.0),
    "J_roll": (0.001, 100.0),
    "I_body": (0.001, 100.0),
    "d": (0.05, 20.0),
    # gains and strategy
    "K_star": (-50.0, 50.0),
    "a": (0.0, 50.0),
    "epsilon": (0.001, 1.0),
    "x_f": (-500.0, 500.0),
    "y_f": (-500.0, 500.0),
    "theta_f": (-7.0, 7.0),
    "max_speed": (0.0, 20.0),
    "b": (0.0, 100.0),
    "k_n": (0.0, 20.0),
    "k_line": (0.01, 100.0),
    "K_theta": (0.01, 200.0),
    "a_turn": (0.0, 50.0),
    # surface terms
    "x_o": (-500.0, 500.0),
    "y_o": (-500.0, 500.0),
    "alpha": (-100.0, 100.0),
    "beta": (0.01, 100.0),
    "weight": (0.001, 100.0),
    "amplitude": (-20.0, 20.0),
    "wavenumber": (-10.0, 10.0),
    "y0": (-500.0, 500.0),
    "c": (-20.0, 20.0),
    "gamma": (-7.0, 7.0),
    "line_beta": (-7.0, 7.0),
    "max_slope": (0.0, 100.0),
    "radius": (0.05, 50.0),
    "width": (0.05, 50.0),
    "strength": (0.001, 1000.0),
    # start pose
    "x": (-500.0, 500.0),
    "y": (-500.0, 500.0),
    "theta": (-7.0, 7.0),
    "phi": (-1e4, 1e4),
    # run and view
    "speed": (0.1, 10.0),
    "exaggeration": (0.05, 5.0),
    "basin_grid": (10, 200),
    "basin_t_end": (1.0, 300.0),
}
DT = LIVE_DT
"""The live integrator's step in seconds (RK4; within 1e-6 of a tight adaptive run)."""


@functools.lru_cache(maxsize=32)
def controllability_text(vehicle) -> str:
    """What the Lie algebra rank check finds for ``vehicle`` (exact brackets), as markdown."""
    r = controllability(vehicle.vector_fields(), vehicle.coordinates)
    claim = vehicle.report_rank_claim
    said = "as the report says" if claim == r.rank else f"the report says {claim}: see ERRATA"
    text = f"**Controllability (LARC):** rank {r.rank} of dim Q = {r.dimension} ({said}).  \n"
    if r.controllable:
        return text + "Every configuration can be reached: small-time locally controllable."
    kept = ", ".join(c.__str__() for c in r.conserved) or "a non-linear quantity"
    return text + (f"Conserved by every motion: **{kept}**; the vehicle moves on its "
                   f"{r.rank}-dimensional level sets.")  # fmt: skip


class EditError(ValueError):
    """A refused edit; nothing was changed."""


def check_range(field: str, value, key: str | None = None) -> float:
    """``value`` as a float inside RANGES[key or field], else EditError naming the field."""
    lo, hi = RANGES[key or field]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise EditError(f"{field} = {value!r}: must be a number in [{lo:g}, {hi:g}]")
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise EditError(f"{field} = {value!r}: must be a number in [{lo:g}, {hi:g}]")
    return v


def _range_key(term, name: str) -> str:
    return "line_beta" if (term.kind == "line" and name == "beta") else name


def fit_region(s: Scenario, pad: float = 5.0) -> tuple[float, float, float, float]:
    """A rectangle that shows the scenario: start, goal, obstacles, paths, and room to drive."""
    start = dict(s.start)
    xs, ys = [start.get("x", 0.0)], [start.get("y", 0.0)]
    goal = s.goal()
    if goal is not None:
        xs.append(goal[0])
        ys.append(goal[1])
    drive = None
    for t in s.terms:
        if t.kind == "obstacle":
            xs.append(t.x_o)
            ys.append(t.y_o)
        elif t.kind in ("curve", "curve_drive"):
            w = np.array(t.waypoints)
            xs += w[:, 0].tolist()
            ys += w[:, 1].tolist()
        elif t.kind == "drive":
            drive = (math.cos(t.gamma) * np.sign(t.c), math.sin(t.gamma) * np.sign(t.c))
    if drive is not None and goal is None:  # leave room to roll along the drive for a while
        xs.append(xs[0] + 30.0 * drive[0])
        ys.append(ys[0] + 30.0 * drive[1])
    x0, x1 = min(xs) - pad, max(xs) + pad
    y0, y1 = min(ys) - pad, max(ys) + pad
    # not too thin: at least half as tall as wide and vice versa
    w, h = x1 - x0, y1 - y0
    if h < w / 2:
        c = (y0 + y1) / 2
        y0, y1 = c - w / 4, c + w / 4
    if w < h / 2:
        c = (x0 + x1) / 2
        x0, x1 = c - h / 4, c + h / 4
    return x0, x1, y0, y1


@dataclass(frozen=True)
class Snapshot:
    """What a viewer needs for one frame, copied out under the lock."""

    t: float
    y: np.ndarray
    tau: np.ndarray
    V_grad: tuple[float, float]
    phase: str
    playing: bool
    status: str
    trail: np.ndarray
    speed_requested: float
    speed_actual: float
    versions: tuple[int, int, int]


class RingBuffer:
    """Fixed-size rolling window of rows (bounded memory however long the run)."""

    def __init__(self, width: int, size: int):
        self.data = np.zeros((size, width))
        self.size = size
        self.count = 0
        self.head = 0

    def append(self, row) -> None:
        self.data[self.head] = row
        self.head = (self.head + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def clear(self) -> None:
        self.count = 0
        self.head = 0

    def rows(self) -> np.ndarray:
        if self.count < self.size:
            return self.data[: self.count].copy()
        return np.concatenate([self.data[self.head :], self.data[: self.head]])


class AppState:
    """The scenario being edited and the simulation running on it."""

    PLOT_COLUMNS = ("t", "x", "y", "theta", "phi_or_psi", "tau_1", "tau_2", "E", "W")

    def __init__(self, scenario: Scenario, *, resolution: int = 128, trail_length: int = 600):
        self.lock = threading.RLock()
        self.resolution = resolution
        self.trail = RingBuffer(2, trail_length)
        self.history = RingBuffer(len(self.PLOT_COLUMNS), 1200)
        self._ids = itertools.count(1)
        self.default_alpha = 6.0
        self.default_beta = 1.0
        self.speed = 1.0
        self.exaggeration = 1.0
        self.playing = True
        self.status = ""
        self.structure_version = 0  # terms added/removed, scenario or strategy replaced
        self.obstacle_version = 0  # obstacle set or parameters changed
        self.surface_version = 0  # V* changed: mesh must be redrawn
        self.edit_version = 0  # the scenario changed: autosave it
        self._speed_window: deque = deque(maxlen=60)
        self._carry = 0.0
        self._still_since: float | None = None
        self.stuck = False
        self.basin = None  # the last basin map (app.basins.BasinMap) and the edit it is for
        self.basin_edit = -1
        self.basin_status = "no basin map yet"
        self._basin_job = None
        self.fleet = None
        self.load(scenario)

    # -- whole-scenario changes ----------------------------------------------------------------
    @staticmethod
    def _run_for(scenario: Scenario, strategy, y, others_y=None, t: float = 0.0):
        """(the vehicle's stepper, the fleet or None): a fleet when there are others or movers."""
        if not scenario.is_fleet:
            return Stepper(scenario.vehicle, strategy, y, dt=DT, t=t), None
        members = [(scenario.vehicle, strategy, y), *scenario.other_members()]
        if others_y is not None:
            members[1:] = [(v, g, yy) for (v, g, _), yy in zip(members[1:], others_y, strict=True)]
        fleet = Fleet(members, MovingBarriers, scenario.movers, scenario.separation, dt=DT, t=t)
        return fleet.steppers[0], fleet

    def load(self, scenario: Scenario) -> None:
        """Replace everything by ``scenario`` and start it from its start state."""
        with self.lock:
            stepper, fleet = self._run_for(scenario, scenario.strategy_object(),
                                           scenario.initial_state())  # fmt: skip
            self.scenario = scenario
            self.fleet = fleet
            self.term_ids = tuple(next(self._ids) for _ in scenario.terms)
            self.stepper = stepper
            self._fit()
            self._reset_buffers()
            self.status = f"loaded {scenario.name}"
            self.structure_version += 1
            self.obstacle_version += 1
            self.edit_version += 1

    def _fit(self) -> None:
        x0, x1, y0, y1 = fit_region(self.scenario)
        n = self.resolution
        self.grid = Grid(x0, x1, y0, y1, n, n)
        self.heightfield = HeightField(self.display_surface(), self.grid)
        self._fit_scale()

    def display_surface(self) -> Surface:
        """The surface the vehicle is on now: the current phase's (strategies switch surfaces).

        Without the barriers that move (other vehicles, movers): they are drawn as markers.
        """
        st = self.stepper
        surface = st.strategy.phases[st.phase].surface
        if self.fleet is None:
            return surface
        return Surface(tuple(t for t in surface.terms if not isinstance(t, MovingBarriers)))

    def _sync_display(self) -> None:
        before = self.heightfield.version
        self.heightfield.sync(self.display_surface())
        if self.heightfield.version != before:
            self.surface_version += 1

    def _fit_scale(self) -> None:
        """Display scale: the surface's spread (2nd-98th percentile) as 30 % of the region."""
        V = self.heightfield.V
        lo, hi = np.percentile(V, [2, 98])
        spread = max(hi - lo, 1e-9)
        size = max(self.grid.x_max - self.grid.x_min, self.grid.y_max - self.grid.y_min)
        self.z_scale_base = 0.3 * size / spread
        self.v_ref = float(lo)
        self.v_range = (float(lo), float(hi))
        self.surface_version += 1

    @property
    def z_scale(self) -> float:
        """Display height per unit of V*: the fitted scale times the vertical exaggeration."""
        return self.z_scale_base * self.exaggeration

    def display_z(self, V):
        """Height in the scene of a surface value (the mesh is z = z_scale (V − v_ref))."""
        return self.z_scale * (np.asarray(V) - self.v_ref)

    def set_exaggeration(self, value) -> None:
        with self.lock:
            self.exaggeration = check_range("vertical exaggeration", value, "exaggeration")
            self.surface_version += 1

    def refit(self) -> None:
        """Fit the region and the display scale to the scenario as it is now."""
        with self.lock:
            self._fit()

    def set_resolution(self, n: int) -> None:
        if n not in (64, 128, 192, 256):
            raise EditError(f"resolution = {n!r}: must be one of 64, 128, 192, 256")
        with self.lock:
            self.resolution = n
            self._fit()

    def _reset_buffers(self) -> None:
        self.trail.clear()
        self.history.clear()
        self._carry = 0.0
        self._speed_window.clear()

    def reset(self) -> None:
        """Back to the scenario's start state (keeps every edit)."""
        with self.lock:
            s = self.scenario
            self.stepper, self.fleet = self._run_for(s, s.strategy_object(), s.initial_state())
            self._sync_display()
            self._reset_buffers()
            self.status = "reset to the start"

    def _apply(
        self,
        scenario: Scenario,
        ids: tuple[int, ...] | None = None,
        *,
        structure=False,
        obstacles=False,
        restart=False,
    ) -> None:
        """Swap in an edited scenario; the running motion continues on the new surface."""
        try:
            strategy = scenario.strategy_object()
            if restart:
                stepper, fleet = self._run_for(scenario, strategy, scenario.initial_state())
            else:
                st = self.stepper
                y = st.y.copy()
                if scenario.vehicle != self.scenario.vehicle:
                    from dynamics.engine import project_velocity

                    n = scenario.vehicle.n
                    y[n:] = project_velocity(scenario.vehicle, y[:n], y[n:])
                keep = None
                if self.fleet is not None and len(scenario.others) == len(self.scenario.others):
                    keep = [o.y for o in self.fleet.steppers[1:]]  # the others roll on
                stepper, fleet = self._run_for(scenario, strategy, y, others_y=keep, t=st.t)
                stepper.phase = min(st.phase, len(strategy.phases) - 1)
                stepper.switches = list(st.switches)
                stepper.switch_points = list(st.switch_points)
        except ValueError as exc:
            raise EditError(str(exc)) from None
        self.scenario = scenario
        self.fleet = fleet
        if ids is not None:
            self.term_ids = ids
        self.stepper = stepper
        self.edit_version += 1
        self._sync_display()
        if obstacles:
            self.obstacle_version += 1
        if structure:
            self.structure_version += 1
        if restart:
            self._reset_buffers()

    # -- vehicle, gains, strategy, start -----------------------------------------------------------
    def set_vehicle_kind(self, kind: str) -> None:
        if kind not in VEHICLES:
            raise EditError(f"vehicle = {kind!r}: must be one of {', '.join(VEHICLES)}")
        with self.lock:
            if kind == self.scenario.vehicle_kind:
                return
            self._apply(self.scenario.with_vehicle_kind(kind), structure=True, restart=True)

    def set_vehicle_param(self, name: str, value) -> None:
        with self.lock:
            v = self.scenario.vehicle
            if name not in {f.name for f in fields(v)}:
                raise EditError(f"vehicle parameter {name!r}: not a parameter of the {v.name}")
            new = replace(v, **{name: check_range(name, value)})
            self._apply(replace(self.scenario, vehicle=new))

    def set_gain(self, name: str, value, phase: str | None = None) -> None:
        """K_star, a or saturation of the descent gains, or of phase 'orient'/'settle'."""
        with self.lock:
            st = self.scenario.strategy
            if name == "saturation":
                if value not in SATURATIONS:
                    raise EditError(
                        f"saturation = {value!r}: must be one of {', '.join(SATURATIONS)}"
                    )
                new_value = value
            elif name in ("K_star", "a"):
                new_value = check_range(name, value)
            else:
                raise EditError(f"gain {name!r}: must be K_star, a or saturation")
            if isinstance(st, DescentSpec):
                spec = replace(st, gains=replace(st.gains, **{name: new_value}))
            else:
                if phase not in ("orient", "settle"):
                    raise EditError(f"phase = {phase!r}: must be 'orient' or 'settle'")
                spec = replace(st, **{phase: replace(getattr(st, phase), **{name: new_value})})
            self._apply(replace(self.scenario, strategy=spec))

    STRATEGY_KINDS = ("descent", "orient-settle", "park", "follow", "navigate")

    def set_strategy_kind(self, kind: str) -> None:
        with self.lock:
            st = self.scenario.strategy
            if kind == st.kind:
                return
            goal = self.scenario.goal() or (0.0, 0.0)
            theta_f = getattr(st, "theta_f", 0.0)
            if kind == "descent":
                spec = DescentSpec(st.orient if isinstance(st, OrientSettleSpec) else Gains())
            elif kind == "orient-settle":
                spec = OrientSettleSpec(goal[0], goal[1], theta_f, 0.05)
            elif kind == "park":
                spec = ParkSpec(goal[0], goal[1], theta_f)
            elif kind == "navigate":
                spec = NavigateSpec(goal[0], goal[1])
            elif kind == "follow":
                if not any(t.kind in ("curve", "curve_drive") for t in self.scenario.terms):
                    raise EditError(
                        "strategy follow: draw a path first (Run tab, click mode 'draw path') "
                        "or add a curve trough on the Surface tab"
                    )
                spec = FollowSpec()
            else:
                raise EditError(
                    f"strategy = {kind!r}: must be one of {', '.join(self.STRATEGY_KINDS)}"
                )
            self._apply(replace(self.scenario, strategy=spec), structure=True, restart=True)

    def set_strategy_param(self, name: str, value) -> None:
        """A number of the strategy: Orient-Settle's goal pose and ε, or Park's parameters."""
        with self.lock:
            st = self.scenario.strategy
            allowed = {f.name for f in fields(st)} - {"orient", "settle", "gains"}
            if not allowed:
                raise EditError(
                    f"{name}: plain descent has no goal pose; choose orient-settle or park"
                )
            if name not in allowed:
                raise EditError(
                    f"{name}: not a parameter of {st.kind}; one of {', '.join(sorted(allowed))}"
                )
            spec = replace(st, **{name: check_range(name, value)})
            self._apply(replace(self.scenario, strategy=spec))

    def set_goal_pose(self, x: float, y: float, theta: float) -> None:
        """Move the goal pose of Orient-Settle or Park (one edit: the gizmo drags all three)."""
        with self.lock:
            st = self.scenario.strategy
            if not isinstance(st, OrientSettleSpec | ParkSpec | NavigateSpec):
                raise EditError("goal pose: only orient-settle, park and navigate have one")
            theta = math.atan2(math.sin(theta), math.cos(theta))
            goal = {"x_f": check_range("x_f", x), "y_f": check_range("y_f", y)}
            if hasattr(st, "theta_f"):
                goal["theta_f"] = check_range("theta_f", theta)
            self._apply(replace(self.scenario, strategy=replace(st, **goal)))

    def set_path(self, waypoints, closed: bool, speed: float = 1.0) -> None:
        """Replace the scenario's path by a smooth curve through ``waypoints``: its trough and a
        drive along it whose slope gives about ``speed`` (the terminal speed is ρ²c/a)."""
        with self.lock:
            pts = self._waypoints("path", waypoints)
            need = 3 if closed else 2
            if len(pts) < need:
                raise EditError(f"path: {len(pts)} waypoints; a {'closed' if closed else 'open'} "
                                f"path needs at least {need}")  # fmt: skip
            st = self.scenario.strategy
            a = getattr(st, "a", None) or getattr(getattr(st, "gains", None), "a", 2.0) or 2.0
            c = check_range("path speed", speed, "speed") * a / self.scenario.vehicle.rho**2
            try:
                new = (CurveTrough(pts, closed=closed), CurveDrive(pts, closed=closed, c=c))
            except ValueError as exc:
                raise EditError(f"path: {exc}") from None
            keep = [(i, t) for i, t in zip(self.term_ids, self.scenario.terms, strict=True)
                    if t.kind not in ("curve", "curve_drive", "path", "drive")]  # fmt: skip
            ids = (*(i for i, _ in keep), next(self._ids), next(self._ids))
            self._apply(
                self.scenario.with_terms((*(t for _, t in keep), *new)), ids, structure=True
            )
            self.status = f"path of {len(pts)} waypoints set ({'closed' if closed else 'open'})"

    def set_start(self, **values) -> None:
        """Set start coordinates (x, y, theta, phi); the run restarts from the new start."""
        with self.lock:
            start = dict(self.scenario.start)
            for k, v in values.items():
                if k not in start:
                    raise EditError(f"start.{k}: unknown; one of {', '.join(start)}")
                start[k] = check_range(f"start.{k}", v, k if k in RANGES else "phi")
            self._apply(replace(self.scenario, start=tuple(start.items())), restart=True)
            self.status = "start set"

    # -- surface terms -------------------------------------------------------------------------
    def _index(self, term_id: int) -> int:
        try:
            return self.term_ids.index(term_id)
        except ValueError:
            raise EditError(f"term #{term_id}: no such term (it may have been removed)") from None

    def terms(self) -> list[tuple[int, object]]:
        with self.lock:
            return list(zip(self.term_ids, self.scenario.terms, strict=True))

    def add_term(self, kind: str, **params) -> int:
        if kind not in TERM_KINDS:
            raise EditError(f"term kind = {kind!r}: must be one of {', '.join(TERM_KINDS)}")
        with self.lock:
            defaults = self._default_term(kind)
            term = self._validated(defaults, params)
            new_id = next(self._ids)
            self._apply(
                self.scenario.with_terms((*self.scenario.terms, term)),
                (*self.term_ids, new_id),
                structure=kind != "obstacle",
                obstacles=kind == "obstacle",
            )
            return new_id

    def _default_term(self, kind: str):
        g = self.grid
        cx, cy = (g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2
        if kind == "goal":
            return TERM_KINDS[kind](cx, cy, 0.1)
        if kind in ("curve", "curve_drive"):
            w = ((g.x_min + 3, cy), (cx, cy + 3), (g.x_max - 3, cy))
            return TERM_KINDS[kind](w)
        if kind == "obstacle":
            return GaussianObstacle(cx, cy, self.default_alpha, self.default_beta)
        return TERM_KINDS[kind]()

    def _validated(self, term, params: dict):
        names = {f.name for f in fields(term)}
        clean = {}
        for k, v in params.items():
            if k not in names:
                raise EditError(f"{term.kind}.{k}: unknown; one of {', '.join(sorted(names))}")
            if k == "shape":
                if v not in term.SHAPES:
                    raise EditError(f"{term.kind}.shape = {v!r}: one of {', '.join(term.SHAPES)}")
                clean[k] = v
            elif k == "closed":
                if not isinstance(v, bool):
                    raise EditError(f"{term.kind}.closed = {v!r}: must be true or false")
                clean[k] = v
            elif k == "waypoints":
                clean[k] = self._waypoints(term.kind, v)
            else:
                clean[k] = check_range(f"{term.kind}.{k}", v, _range_key(term, k))
        try:
            return replace(term, **clean)
        except ValueError as exc:
            raise EditError(f"{term.kind}: {exc}") from None

    @staticmethod
    def _waypoints(kind: str, value) -> tuple:
        try:
            pts = [(float(a), float(b)) for a, b in value]
        except (TypeError, ValueError):
            raise EditError(f"{kind}.waypoints: must be a list of (x, y) pairs") from None
        for p in pts:
            for v in p:
                check_range(f"{kind}.waypoints", v, "x")
        if not 2 <= len(pts) <= 500:
            raise EditError(f"{kind}.waypoints: {len(pts)} points; 2 to 500 allowed")
        return tuple(pts)

    def update_term(self, term_id: int, **params) -> None:
        with self.lock:
            i = self._index(term_id)
            old = self.scenario.terms[i]
            term = self._validated(old, params)
            terms = list(self.scenario.terms)
            terms[i] = term
            self._apply(self.scenario.with_terms(terms), obstacles=old.kind == "obstacle")

    def remove_term(self, term_id: int) -> None:
        with self.lock:
            i = self._index(term_id)
            kind = self.scenario.terms[i].kind
            terms = self.scenario.terms[:i] + self.scenario.terms[i + 1 :]
            ids = self.term_ids[:i] + self.term_ids[i + 1 :]
            self._apply(
                self.scenario.with_terms(terms),
                ids,
                structure=kind != "obstacle",
                obstacles=kind == "obstacle",
            )

    # -- obstacles -------------------------------------------------------------------------------
    def obstacles(self) -> list[tuple[int, GaussianObstacle]]:
        with self.lock:
            return [
                (i, t)
                for i, t in zip(self.term_ids, self.scenario.terms, strict=True)
                if t.kind == "obstacle"
            ]

    # -- basins of attraction ----------------------------------------------------------------
    def start_basins(self, n: int, t_end: float) -> None:
        """Compute the basin map of the scenario as it is now, in a background process."""
        from app.basins import BasinError, BasinJob

        n = int(check_range("basin grid", n, "basin_grid"))
        t_end = check_range("basin duration", t_end, "basin_t_end")
        with self.lock:
            if self._basin_job is not None and self._basin_job.running:
                raise EditError("a basin map is already being computed: wait or cancel it")
            g, edit = self.grid, self.edit_version
            span = (g.x_min, g.x_max, g.y_min, g.y_max)

            def progress(f: float) -> None:
                self.basin_status = f"basin map: {100 * f:.0f} % of {t_end:g} s simulated"

            def done(result, error) -> None:
                with self.lock:
                    if error is not None:
                        self.basin_status = f"basin map failed: {error}"
                        return
                    self.basin, self.basin_edit = result, edit
                    self.basin_status = result.summary()
                    self.surface_version += 1

            try:
                self._basin_job = BasinJob(self.scenario, n, t_end, span, progress, done)
            except BasinError as exc:
                raise EditError(str(exc)) from None
            self.basin_status = f"basin map: {n} x {n} starts, starting"

    def cancel_basins(self) -> None:
        job = self._basin_job
        if job is not None and job.running:
            job.cancel()
            self.basin_status = "basin map cancelled"

    @property
    def basin_current(self) -> bool:
        """Whether the basin map is for the scenario as it is now."""
        return self.basin is not None and self.basin_edit == self.edit_version

    def add_obstacle(self, x: float, y: float, alpha=None, beta=None) -> int:
        with self.lock:
            params = {
                "x_o": x,
                "y_o": y,
                "alpha": self.default_alpha if alpha is None else alpha,
                "beta": self.default_beta if beta is None else beta,
            }
            new_id = self.add_term("obstacle", **params)
            self.status = f"obstacle #{new_id} placed at ({x:.3g}, {y:.3g})"
            return new_id

    def remove_obstacle(self, term_id: int) -> None:
        with self.lock:
            self._index(term_id)
            self.remove_term(term_id)
            self.status = f"obstacle #{term_id} removed"

    def clear_obstacles(self) -> int:
        with self.lock:
            keep = [
                (i, t)
                for i, t in zip(self.term_ids, self.scenario.terms, strict=True)
                if t.kind != "obstacle"
            ]
            removed = len(self.term_ids) - len(keep)
            self._apply(
                self.scenario.with_terms(t for _, t in keep),
                tuple(i for i, _ in keep),
                obstacles=True,
            )
            self.status = f"removed {removed} obstacles"
            return removed

    def nearest_obstacle(self, x: float, y: float, within: float | None = None) -> int | None:
        """The obstacle nearest (x, y); None if none is within ``within`` (default 2√β)."""
        with self.lock:
            best, best_d = None, math.inf
            for i, o in self.obstacles():
                d = math.hypot(o.x_o - x, o.y_o - y)
                limit = within if within is not None else 2 * math.sqrt(o.beta)
                if d <= limit and d < best_d:
                    best, best_d = i, d
            return best

    def set_obstacle_defaults(self, alpha=None, beta=None) -> None:
        with self.lock:
            if alpha is not None:
                self.default_alpha = check_range("default alpha", alpha, "alpha")
            if beta is not None:
                self.default_beta = check_range("default beta", beta, "beta")

    # -- running -------------------------------------------------------------------------------
    def set_playing(self, playing: bool) -> None:
        with self.lock:
            self.playing = bool(playing)
            if playing:
                self._speed_window.clear()

    def set_speed(self, speed) -> None:
        with self.lock:
            self.speed = check_range("speed", speed)
            self._speed_window.clear()

    def step_once(self) -> None:
        """Pause and advance by one display frame's worth (1/30 s of simulated time)."""
        with self.lock:
            self.playing = False
            self._run_steps(max(1, round((1 / 30) / DT)))
            self._record()

    def _run_steps(self, n: int) -> int:
        done = 0
        phase = self.stepper.phase
        try:
            for _ in range(n):
                if self.fleet is not None:
                    self.fleet.step()  # every vehicle, the movers and the barriers between
                else:
                    self.stepper.step()
                done += 1
                if self.stepper.phase != phase:
                    t, name = self.stepper.switches[-1]
                    self.status = f"switched to {name} at t = {t:.3f} s"
                    self._sync_display()
                    phase = self.stepper.phase
        except BlowUpError as exc:
            self.playing = False
            self.status = (
                f"paused: the simulation blew up at t = {exc.t:.3f} s ({exc.reason}); likely "
                f"cause: {self._likely_cause()}. Change it and press reset."
            )
        return done

    def _likely_cause(self) -> str:
        s = self.scenario
        causes = []
        gains = [p.gains for p in self.stepper.strategy.phases]
        v = s.vehicle
        spin = getattr(v, "J_spin", getattr(v, "I_body", 1.0))
        for g in gains:
            if abs(g.K_star) / max(spin, 1e-12) > 1e4:
                causes.append(f"K* = {g.K_star:g} is large for the spin inertia {spin:g}")
            if g.a / max(spin, 1e-12) > 1e4:
                causes.append(f"a = {g.a:g} is large for the spin inertia {spin:g}")
        for o in s.surface().obstacles:
            if abs(o.alpha) / o.beta > 1e3:
                causes.append(
                    f"an obstacle with alpha = {o.alpha:g}, beta = {o.beta:g} is very steep"
                )
                break
        return "; ".join(causes) or "a gain or a surface too steep for the step"

    def _record(self) -> None:
        st = self.stepper
        n = self.scenario.vehicle.n
        q, qd = st.y[:n], st.y[n:]
        self.trail.append(q[:2])
        surface = st.controller.surface
        tau = st.torques()
        E = float(total_energy(self.scenario.vehicle, surface, q, qd))
        if isinstance(self.scenario.vehicle, RollingDisk):
            W = float(rolling_energy(self.scenario.vehicle, surface, q, qd))
        else:
            W = float("nan")
        self.history.append([st.t, q[0], q[1], q[2], q[3], tau[0], tau[1], E, W])

    def advance(self, wall_dt: float, budget: float = 0.02) -> None:
        """Advance by wall_dt × speed of simulated time (at most ``budget`` s of compute)."""
        with self.lock:
            if not self.playing:
                return
            self._carry += wall_dt * self.speed
            n = int(self._carry / DT)
            t0 = time.perf_counter()
            done = 0
            while done < n and time.perf_counter() - t0 < budget:
                k = self._run_steps(min(50, n - done))
                done += k
                if not self.playing:
                    break
            self._carry = 0.0 if done < n else self._carry - done * DT  # behind: drop, not pile up
            self._speed_window.append((wall_dt, done * DT))
            self._record()
            self._check_stuck()

    STUCK_SPEED = 1e-3
    STUCK_TIME = 2.0

    def _check_stuck(self) -> None:
        """Say so when the vehicle has stopped away from its goal (a minimum or saddle of V*)."""
        st = self.stepper
        n = self.scenario.vehicle.n
        q, qd = st.y[:n], st.y[n:]
        moving = math.hypot(qd[0], qd[1]) > self.STUCK_SPEED or abs(qd[2]) > self.STUCK_SPEED
        goal = self.scenario.goal()
        far = goal is not None and math.hypot(q[0] - goal[0], q[1] - goal[1]) > 0.05
        last_phase = st.phase == len(st.strategy.phases) - 1
        if moving or not far or not last_phase:
            self._still_since = None
            self.stuck = False
            return
        if self._still_since is None:
            self._still_since = st.t
        if not self.stuck and st.t - self._still_since >= self.STUCK_TIME:
            self.stuck = True
            d = math.hypot(q[0] - goal[0], q[1] - goal[1])
            self.status = (
                f"stuck: stopped at ({q[0]:.2f}, {q[1]:.2f}), {d:.2f} from the goal, at a local "
                "minimum or saddle of V*; move or remove an obstacle, or set another start"
            )

    def actual_speed(self) -> float:
        w = sum(a for a, _ in self._speed_window)
        return sum(b for _, b in self._speed_window) / w if w > 0 else 0.0

    def snapshot(self) -> Snapshot:
        with self.lock:
            st = self.stepper
            n = self.scenario.vehicle.n
            q = st.y[:n]
            return Snapshot(
                t=st.t,
                y=st.y.copy(),
                tau=st.torques(),
                V_grad=st.controller.surface.gradient_at(float(q[0]), float(q[1])),
                phase=st.strategy.phases[st.phase].name,
                playing=self.playing,
                status=self.status,
                trail=self.trail.rows(),
                speed_requested=self.speed,
                speed_actual=self.actual_speed(),
                versions=(self.structure_version, self.obstacle_version, self.surface_version),
            )
