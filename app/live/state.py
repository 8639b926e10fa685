"""The live app's state, without any viser: one scenario, one running simulation, one lock.

Every change goes through a method of :class:`AppState`, which takes the lock, checks each value
against the table of fields (:mod:`app.scenario.fields`), builds the new immutable
:class:`Scenario` and only then swaps it in: a bad value raises :class:`EditError` (one line: the
field, the value, what is allowed) and changes nothing. The loop calls :meth:`AppState.advance`
under the same lock, so it never sees half an edit. Viewers read a consistent :class:`Snapshot`
and the few read-only views below (:meth:`AppState.terms`, :meth:`AppState.mesh_source`, ...).

The file is long because every edit the GUI can make is one method here, each validating its
values and swapping in the new scenario under the one lock; split, the lock would be shared.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

from numpy.typing import NDArray

from app.experiments.basins import BasinError, BasinMap
from app.live.display import Display, centre_lines, drive_is_a_wall
from app.live.jobs import BasinJob
from app.live.live_basins import LiveBasins
from app.live.simulation import BlowUp, Moment, Simulation, columns_of
from app.live.snapshot import Marks, MeshSource, Snapshot, Versions
from app.live.study import GainStudy
from app.scenario import edits, guide
from app.scenario.fields import (
    FIELDS,
    MAX_GHOSTS,
    MAX_TERMS,
    MAX_VEHICLES,
    STRATEGIES,
    TERM_LABELS,
    TERMS,
    VEHICLE_KINDS,
    FieldError,
    check_cost,
    check_start,
    choices,
    field,
    start_field,
)
from app.scenario.model import (
    Bookmark,
    GhostSpec,
    OtherSpec,
    Scenario,
    ScenarioError,
    StrategySpec,
)
from dynamics.engine import project_velocity
from dynamics.geometry import controllability
from surfaces import CurveDrive, CurveTrough, GaussianObstacle, Surface
from surfaces.moving import Mover, MovingBarriers


@functools.lru_cache(maxsize=32)
def controllability_text(vehicle) -> str:
    """What the Lie algebra rank check finds for ``vehicle`` (exact brackets), as markdown."""
    r = controllability(vehicle.vector_fields(), vehicle.coordinates)
    claim = vehicle.report_rank_claim
    said = "as the report says" if claim == r.rank else f"the report says {claim}: see ERRATA"
    text = f"**Controllability (LARC):** rank {r.rank} of dim Q = {r.dimension} ({said}).  \n"
    if r.controllable:
        return text + "Every configuration can be reached: small-time locally controllable."
    kept = ", ".join(str(c) for c in r.conserved) or "a non-linear quantity"
    return text + (
        f"Conserved by every motion: **{kept}**; the vehicle moves on its "
        f"{r.rank}-dimensional level sets."
    )


class EditError(FieldError):
    """A refused edit; nothing was changed."""


def check(owner: str, name: str, value: Any, label: str | None = None) -> Any:
    """``value`` checked by the table of fields (``owner.name``), else :class:`EditError` whose
    message names the field as the GUI labels it ("K*", not "K_star")."""
    spec = field(owner, name)
    return spec.parse(value, label or spec.label, EditError)


def goal_to(
    s: Scenario, point: tuple[float, float], only_at: tuple[float, float] | None = None
) -> tuple[Scenario, str]:
    """``s`` with its goal moved to ``point`` (goal bowls, and a strategy's goal pose), and a
    note saying so; with ``only_at``, only a goal that sat there (within 1e-6) moves."""
    x, y = float(point[0]), float(point[1])

    def there(gx: float, gy: float) -> bool:
        return only_at is None or math.hypot(gx - only_at[0], gy - only_at[1]) < 1e-6

    terms = tuple(
        replace(t, x_f=x, y_f=y) if t.kind == "goal" and there(t.x_f, t.y_f) else t for t in s.terms
    )
    strategy = s.strategy
    if strategy.goal is not None and there(*strategy.goal):
        strategy = replace(strategy, **{"x_f": x, "y_f": y})  # the specs with a goal have both
    if terms == s.terms and strategy == s.strategy:
        return s, ""
    return replace(s, terms=terms, strategy=strategy), f"; the goal moved to its end ({x:g}, {y:g})"


MAX_UNDO = 50
FOLLOWS_PATHS = ("follow", "navigate")
"""Strategies that steer along a path (the others cut across a drawn one)."""
NOTICE_SECONDS = 8.0
"""How long the status line shows what an edit did (a condition, such as a pause or the end
message, stays until the next edit)."""
STATUS_CHARS = 200
MAX_REACHED = 8
"""Times the region grows to keep the vehicle in view, at most, between loads."""
FAR = 1e3
"""A vehicle farther than this from the origin (m) is not followed: it has left the scene."""
"""The most characters of a status line (the panel keeps its height)."""
"""Edits that undo can take back."""


def with_K_star(spec, K: float):
    """``spec`` with τ*'s gain K* set: its one set of gains, its own K*, or every phase's
    that turns the heading (a phase with K* = 0 keeps it)."""
    phases = spec.phase_gains()
    if None in phases:
        return spec.with_gain(None, "K_star", K)
    if hasattr(spec, "K_star"):
        return replace(spec, K_star=K)
    turning = [p for p, g in phases.items() if g.K_star != 0]
    if not turning:
        raise EditError(f"ghost K*: the {spec.kind} strategy has no K* to set")
    for p in turning:
        spec = spec.with_gain(p, "K_star", K)
    return spec


class AppState:
    """The scenario being edited and the simulation running on it."""

    def __init__(self, scenario: Scenario, *, resolution: int = 128, trail_length: int = 600):
        self._reached: tuple[tuple[float, float], ...] = ()
        """Where the vehicle went near the region's edge since the load (the region holds them)."""
        self.lock = threading.RLock()
        self.display = Display(resolution)
        self._next_id = 1
        self.default_alpha = 10.0
        self.default_beta = 1.0
        self.speed = 1.0
        self.playing = True
        self.loop = False
        """At the scenario's duration, start again (for lectures) instead of stopping."""
        self.restart_on_edit = True
        """A drawn path, a new goal or a new strategy starts the run again from the start."""
        self.ended = False
        self.waiting = False
        """Paused until the first browser connects (then t = 0 and it plays)."""
        self.clock = time.monotonic
        """The clock notices expire by (a test sets it)."""
        self._status, self._status_at, self._held = "", 0.0, False
        self.structure_version = 0  # terms added/removed, scenario or strategy replaced
        self.obstacle_version = 0  # obstacle set or parameters changed
        self.surface_version = 0  # V* or its display changed: the mesh must be redrawn
        self.edit_version = 0  # the scenario changed: autosave it, redraw the markers
        self.basin: BasinMap | None = None  # the last basin map and the edit it is for
        self.basin_edit = -1
        self.basin_status = "no basin map yet"
        self.basin_job: BasinJob | None = None
        self.live_basins = LiveBasins(self)
        self.study = GainStudy(self, EditError)
        """The app's two-gain study (K*, a) of the scenario as it is."""
        self._strategy_memory: dict[str, Any] = {}
        """The spec of each strategy kind as last used (its gains, its goal) in this scenario."""
        self._undo: list[tuple[Scenario, tuple[int, ...], str]] = []
        self._redo: list[tuple[Scenario, tuple[int, ...], str]] = []
        self.warnings: dict[str, str] = {}
        """Problems that stay in the status line until they are over (e.g. autosave failing)."""
        self._scrub: tuple[float, int] | None = None
        """(time, the run's generation) the timeline shows, while looking back."""
        self._moment: tuple[tuple, Moment] | None = None
        self.bookmark: int | None = None
        """The bookmark gone to (or made) last: Next goes on from it, Add puts one after it."""
        self.sim = Simulation(trail_length=trail_length)
        self.load(scenario)

    # -- read-only views -----------------------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        return self.sim.scenario

    @property
    def stepper(self):
        return self.sim.stepper

    @property
    def fleet(self):
        return self.sim.fleet

    @property
    def versions(self) -> Versions:
        return Versions(
            self.structure_version, self.obstacle_version, self.surface_version, self.edit_version
        )

    @property
    def trail_length(self) -> int:
        """Points the trail holds (a fixed window)."""
        return self.sim.trail.size

    def history(self, n: int = 2000, vehicle: int = 0):
        """The run so far of a vehicle (0: the main one), at most about ``n`` rows spread over
        all of it (a copy): columns :meth:`columns`; and the (t, what) marks of phase switches
        and edits."""
        with self.lock:
            records = self.sim.run_records
            rec = records[vehicle if 0 <= vehicle < len(records) else 0]
            m = self.moment()
            last = None if m is None else m.index
            return rec.decimated(n, last), list(self.sim.run_record.marks)

    def ghost_history(self, n: int = 2000) -> list[tuple[str, Any, NDArray, list[str]]]:
        """(label, vehicle, rows, columns) of each ghost run up to the time shown, about ``n``
        rows spread over it."""
        with self.lock:
            m = self.moment()
            out = []
            for g in self.sim.ghosts:
                last = None if m is None else g.record.index_at(m.t)
                rows = g.record.decimated(n, last)
                out.append((g.label, g.scenario.vehicle, rows, columns_of(g.scenario.vehicle)))
            return out

    def marks_so_far(self) -> list[tuple[float, str, str]]:
        """(t, what, kind) of the run's phase switches and edits (a copy)."""
        with self.lock:
            return list(self.sim.run_record.marks)

    def columns(self) -> list[str]:
        with self.lock:
            return self.sim.columns()

    def phase_names(self) -> tuple[str, ...]:
        """The names of the running strategy's phases (one for a strategy that never switches)."""
        with self.lock:
            return tuple(p.name for p in self.sim.stepper.strategy.phases)

    def csv(self, vehicle: int = 0) -> str:
        """The run so far of a vehicle as CSV, with the columns of ``virtual-surfaces simulate``."""
        with self.lock:
            return self.sim.csv(vehicle if 0 <= vehicle < len(self.sim.run_records) else 0)

    def hit_point(self, origin, direction):
        """Where a ray meets the displayed surface (x, y, z), or None."""
        with self.lock:
            return self.display.hit_point(origin, direction)

    def mesh_source(self) -> MeshSource:
        """The height field and its display shape now (new arrays: safe after the lock)."""
        with self.lock:
            d = self.display
            hf = d.heightfield
            basin = self.basin if self.basin_current else None  # a stale map is not drawn
            return MeshSource(d.grid, hf.V, hf.gradient, d.shape, basin, self.surface_version)

    def marks(self) -> Marks:
        """Where the obstacles, the goal, the start, the goal pose and the switches are."""
        with self.lock:
            s = self.scenario
            st = s.strategy
            pose = None
            if st.has_pose:
                pose = (st.x_f, st.y_f, getattr(st, "theta_f", 0.0))  # type: ignore[attr-defined]
            return Marks(
                obstacles=tuple((i, t.x_o, t.y_o) for i, t in self.obstacles()),
                goal=s.goal(),
                start=s.start_xy,
                pose=pose,
                switch_points=tuple(map(tuple, self.stepper.switch_points)),
                paths=tuple(centre_lines(self.display_surface().terms, self.display.grid)),
                rings=tuple((t.x_o, t.y_o, t.radius) for t in s.terms if t.kind == "barrier"),
                stuck_at=self.sim.stuck_at,
            )

    def display_surface(self) -> Surface:
        """The surface the vehicle is on now: the current phase's (strategies switch surfaces).

        Without the barriers that move (other vehicles, movers): they are drawn as markers. And
        without a drive along a closed loop: −c s has no single-valued height there (s jumps
        by the loop's length at its seam), nor one along an open path that bends back on itself
        (where two parts are equally near, s jumps): drawn, either would be a wall that is not
        a force; the vehicle's force arrow shows the drive.
        """
        terms = self.sim.phase_surface.terms
        grid = getattr(self.display, "grid", None)
        keep = tuple(
            t
            for t in terms
            if not isinstance(t, MovingBarriers)
            and not (
                getattr(t, "kind", "") == "curve_drive"
                and (t.closed or (grid is not None and drive_is_a_wall(t, grid)))
            )
        )
        return self.sim.phase_surface if len(keep) == len(terms) else Surface(keep)

    # -- whole-scenario changes ----------------------------------------------------------------
    def load(self, scenario: Scenario) -> None:
        """Replace everything by ``scenario`` and start it from its start state."""
        with self.lock:
            if len(scenario.terms) > MAX_TERMS:
                raise EditError(
                    f"{scenario.name}: {len(scenario.terms)} terms; at most {MAX_TERMS} allowed"
                )
            before = getattr(self.sim, "scenario", None), getattr(self, "term_ids", ())
            try:
                self.sim.start(scenario)
            except ValueError as exc:
                raise EditError(f"{scenario.name}: {exc}") from None
            if before[0] is not None:
                self._remember(before[0], before[1], f"load {scenario.name}")
            self._next_id = 1  # ids count from 1 in every scenario
            self.bookmark = None
            self._reached = ()
            self._strategy_memory = {}
            self.term_ids = tuple(self._new_id() for _ in scenario.terms)
            self.ended = False
            self._fit()
            self.status = f"loaded {scenario.name}"
            self.structure_version += 1
            self.obstacle_version += 1
            self._edited()

    def _edited(self) -> None:
        """The scenario moved on: a basin map computed for it is no longer current, and the
        mesh is drawn again without its colours (never shown as if current)."""
        self.edit_version += 1
        if self.basin is not None:
            self.surface_version += 1

    def _fit(self) -> None:
        self.display.fit(self.scenario, self.display_surface(), self._reached)
        self.surface_version += 1

    def keep_in_view(self, x: float, y: float) -> bool:
        """Grow the region shown when the vehicle at (x, y) nears its edge (a run that leaves
        the fitted region, as the report's Orient-Settle does); True if it grew. The points
        are kept until the next load, so the region does not shrink back on Reset."""
        if not (math.isfinite(x) and math.isfinite(y)) or not self.display.near_edge(x, y):
            return False  # (each frame asks: no lock for the answer of nearly every frame)
        with self.lock:
            if not self.display.near_edge(x, y):
                return False
            if len(self._reached) >= MAX_REACHED or max(abs(x), abs(y)) > FAR:
                return False  # a run gone far away is not followed for ever
            self._reached += ((float(x), float(y)),)
            self._fit()
            return True

    def _sync_display(self) -> None:
        if self.display.sync(self.display_surface()):
            self.surface_version += 1

    def set_height_mode(self, mode: str) -> None:
        """How V* becomes the mesh's height: compress, clip or linear (HEIGHT_MODES)."""
        with self.lock:
            self.display.mode = check("run", "height_mode", mode, "height")
            self.surface_version += 1

    def set_exaggeration(self, value) -> None:
        with self.lock:
            self.display.exaggeration = check("run", "exaggeration", value, "vertical exaggeration")
            self.surface_version += 1

    def refit(self) -> None:
        """Fit the region and the display scale to the scenario as it is now."""
        with self.lock:
            self._fit()

    def set_resolution(self, n) -> None:
        """Vertices per side of the mesh: 64, 128, 192 or 256 (a number, or its text)."""
        if isinstance(n, int) and not isinstance(n, bool):
            n = str(n)
        n = int(check("run", "resolution", n))
        with self.lock:
            self.display.resolution = n
            self._fit()

    def reset(self) -> None:
        """Back to the scenario's start state (keeps every edit)."""
        with self.lock:
            self.ended = False
            self.sim.start(self.scenario)
            self._sync_display()
            self.status = "reset to the start"

    def _apply(
        self,
        scenario: Scenario,
        ids: tuple[int, ...] | None = None,
        *,
        structure=False,
        obstacles=False,
        restart=False,
        what: str | None = "edit",
    ) -> None:
        """Swap in an edited scenario; the running motion continues on the new surface.

        The scenario it replaces goes on the undo stack (an undo or redo passes ``what=None``).
        """
        previous, previous_ids = self.scenario, self.term_ids
        try:
            check_cost(scenario.terms, scenario.others)  # the caps and checks a file has
            check_start(scenario.start, scenario.terms)
            strategy = scenario.strategy_object()
            if restart:
                self.sim.restart(scenario, strategy)
            else:
                y = self.sim.stepper.y.copy()
                if scenario.vehicle != self.scenario.vehicle:
                    n = scenario.vehicle.n
                    y[n:] = project_velocity(scenario.vehicle, y[:n], y[n:])
                self.sim.carry_on(scenario, strategy, y)
        except ValueError as exc:
            raise EditError(str(exc)) from None
        if ids is not None:
            self.term_ids = ids
        if self._held:  # a pause's or the end's message was of the scenario before the edit
            self.status = f"edited: {what}" if what and what != "edit" else "edited"
        if what is not None:
            self._remember(previous, previous_ids, what)
        self.sim.run_record.mark(self.sim.stepper.t, what or "undo")
        self._edited()
        self._sync_display()
        if scenario.strategy.kind != previous.strategy.kind:  # another surface altogether
            self.display.fit_range()
            self.surface_version += 1
        if obstacles:
            self.obstacle_version += 1
        if structure:
            self.structure_version += 1

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    # -- undo and redo -----------------------------------------------------------------------------
    def _remember(self, scenario: Scenario, ids: tuple[int, ...], what: str) -> None:
        self._undo.append((scenario, ids, what))
        del self._undo[:-MAX_UNDO]
        self._redo.clear()

    @property
    def can_undo(self) -> int:
        return len(self._undo)

    @property
    def can_redo(self) -> int:
        return len(self._redo)

    def undo(self) -> None:
        """Put back the scenario as it was before the last edit (up to MAX_UNDO edits)."""
        with self.lock:
            if not self._undo:
                raise EditError("undo: nothing to undo")
            self._step_history(self._undo, self._redo, "undid")

    def redo(self) -> None:
        """Make again the last edit undone."""
        with self.lock:
            if not self._redo:
                raise EditError("redo: nothing to redo")
            self._step_history(self._redo, self._undo, "redid")

    def _step_history(self, source: list, target: list, verb: str) -> None:
        scenario, ids, what = source[-1]
        now = (self.scenario, self.term_ids, what)
        restart = (
            scenario.vehicle_kind != self.scenario.vehicle_kind
            or scenario.strategy.kind != self.scenario.strategy.kind
            or scenario.name != self.scenario.name
        )
        self._apply(scenario, ids, structure=True, obstacles=True, restart=restart, what=None)
        self._next_id = max(self._next_id, max(ids, default=0) + 1)
        source.pop()
        target.append(now)
        if scenario.name != now[0].name:
            self._fit()
        self.status = f"{verb} {what}"

    # -- vehicle, gains, strategy, start -----------------------------------------------------------
    def set_vehicle_kind(self, kind: str) -> None:
        if kind not in VEHICLE_KINDS:
            raise EditError(f"vehicle = {kind!r}: must be one of {choices(VEHICLE_KINDS)}")
        with self.lock:
            if kind == self.scenario.vehicle_kind:
                return
            self._apply(self.scenario.with_vehicle_kind(kind), structure=True, restart=True)

    def set_vehicle_param(self, name: str, value) -> None:
        with self.lock:
            v = self.scenario.vehicle
            if name not in {f.name for f in fields(v)}:
                raise EditError(f"vehicle parameter {name!r}: not a parameter of the {v.name}")
            new = replace(v, **{name: check(self.scenario.vehicle_kind, name, value)})
            self._apply(replace(self.scenario, vehicle=new))

    def set_gain(self, name: str, value, phase: str | None = None) -> None:
        """K_star, a or saturation of the descent gains, or of phase 'orient'/'settle'."""
        with self.lock:
            st = self.scenario.strategy
            if name not in ("K_star", "a", "saturation", "fade"):
                raise EditError(f"gain {name!r}: must be K_star, a, saturation or fade")
            new_value = check(st.kind, name, value)
            try:
                spec = st.with_gain(phase, name, new_value)
            except ScenarioError as exc:
                raise EditError(str(exc)) from None
            self._apply(replace(self.scenario, strategy=spec))

    def adopt_strategy(self, spec: StrategySpec, still: Callable[[Scenario], bool]) -> None:
        """The strategy ``spec`` (a study's cell: its gains) as one edit, if ``still`` holds of
        the scenario as it is; else an EditError (the study is out of date)."""
        with self.lock:
            if not still(self.scenario):
                raise EditError("the scenario changed since this study: run the study again")
            if type(spec) is not type(self.scenario.strategy):
                raise EditError(
                    f"strategy {spec.kind}: the scenario's is {self.scenario.strategy.kind}"
                )
            self._apply(replace(self.scenario, strategy=spec))

    def set_strategy_kind(self, kind: str) -> None:
        with self.lock:
            st = self.scenario.strategy
            if kind == st.kind:
                return
            cls = STRATEGIES.get(kind) if isinstance(kind, str) else None
            if cls is None:
                raise EditError(f"strategy = {kind!r}: must be one of {choices(STRATEGIES)}")
            if cls.NEEDS_PATH and self.scenario.path() is None:
                raise EditError(
                    f"strategy {kind}: draw a path first (Run tab, click mode 'draw path') "
                    "or add a curve trough on the Surface tab"
                )
            # each kind's gains and goal as last set are remembered; else its default here
            spec = self._strategy_memory.get(kind) or cls.default_for(self.scenario)
            self._apply(
                replace(self.scenario, strategy=spec),
                structure=True,
                restart=self.restart_on_edit,
                what=f"strategy {kind}",
            )
            self._strategy_memory[st.kind] = st
            unused = sorted(
                {TERM_LABELS[t.kind] for t in self.scenario.terms}
                - {TERM_LABELS[t.kind] for t in spec.terms_of(self.scenario)}
            )
            self.status = f"strategy {kind}" + (
                f": it lays its own surfaces toward its goal and keeps only the obstacles and "
                f"barriers; not used now: {', '.join(unused)} (kept in the scenario: switch "
                "back, or undo, to use them)"
                if unused
                else ""
            )

    def set_strategy_param(self, name: str, value) -> None:
        """A number of the strategy: a goal pose, ε, or Park's, follow's, navigate's parameters."""
        with self.lock:
            st = self.scenario.strategy
            allowed = st.numbers()
            if not allowed:
                raise EditError(
                    f"{name}: plain descent has no goal pose; choose orient-settle or park"
                )
            if name not in allowed:
                raise EditError(
                    f"{name}: not a parameter of {st.kind}; one of {', '.join(sorted(allowed))}"
                )
            spec = replace(st, **{name: check(st.kind, name, value)})
            self._apply(replace(self.scenario, strategy=spec))

    def set_goal_pose(self, x: float, y: float, theta: float) -> None:
        """Move the goal pose of Orient-Settle, Park or navigate (one edit: the gizmo drags all)."""
        with self.lock:
            st = self.scenario.strategy
            if not st.has_pose:
                raise EditError("goal pose: only orient-settle, park and navigate have one")
            goal = {"x_f": check(st.kind, "x_f", x), "y_f": check(st.kind, "y_f", y)}
            if "theta_f" in st.numbers():
                theta = check(st.kind, "theta_f", theta)
                goal["theta_f"] = math.atan2(math.sin(theta), math.cos(theta))
            self._apply(replace(self.scenario, strategy=replace(st, **goal)))

    def set_goal(self, x: float, y: float) -> None:
        """Move the goal to (x, y), whatever holds it: the strategy's goal pose (θ_f kept), the
        goal bowl, or the end of an open path (its last waypoint, trough and drive together);
        with no goal at all, add a goal bowl there and say so."""
        with self.lock:
            x, y = check("goal", "x_f", x, "goal x"), check("goal", "y_f", y, "goal y")
            s = self.scenario
            goal = s.goal()
            if goal is not None and (
                s.strategy.goal is not None or any(t.kind == "goal" for t in s.terms)
            ):
                moved, _ = goal_to(s, (x, y), only_at=goal)
                self._apply(moved, restart=self.restart_on_edit, what="set goal")
                self.status = f"goal set at ({x:.3g}, {y:.3g})"
                return
            at = [i for i, t in enumerate(s.terms) if t.kind == "curve_drive" and not t.closed]
            if at:
                path = s.terms[at[0]]
                pts = (*path.waypoints[:-1], (x, y))
                self.update_term(self.term_ids[at[0]], waypoints=pts)
                self.status = f"the path now ends at the goal ({x:.3g}, {y:.3g})"
                return
            self.add_term("goal", x_f=x, y_f=y, weight=0.1, max_slope=1.0)
            self.status = (
                f"added a goal bowl at ({x:.3g}, {y:.3g}) (weight 0.1, slope at most 1): this "
                "scenario had no goal"
            )

    def set_path(self, waypoints, closed: bool, speed: float = 1.0) -> None:
        """Replace the scenario's path by a smooth curve through ``waypoints``: its trough and a
        drive along it whose slope gives about ``speed`` (the terminal speed is ρ²c/a)."""
        with self.lock:
            pts = check("curve", "waypoints", list(waypoints), "path")
            closed = check("curve", "closed", closed, "path closed")
            need = 3 if closed else 2
            if len(pts) < need:
                raise EditError(
                    f"path: {len(pts)} waypoints; a {'closed' if closed else 'open'} "
                    f"path needs at least {need}"
                )
            st = self.scenario.strategy
            gains = next(iter(st.phase_gains().values()), None)
            a = getattr(st, "a", None) or (gains.a if gains else 2.0) or 2.0
            c = check("run", "path_speed", speed, "path speed") * a / self.scenario.vehicle.rho**2
            try:
                new = (CurveTrough(pts, closed=closed), CurveDrive(pts, closed=closed, c=c))
            except ValueError as exc:
                raise EditError(f"path: {exc}") from None
            keep = [
                (i, t)
                for i, t in self.terms()
                if t.kind not in ("curve", "curve_drive", "path", "drive")
            ]
            ids = (*(i for i, _ in keep), self._new_id(), self._new_id())
            scenario = self.scenario.with_terms((*(t for _, t in keep), *new))
            moved = ""
            if not closed:  # the goal follows the path's end
                scenario, moved = goal_to(scenario, pts[-1])
            switched = ""
            if st.kind not in FOLLOWS_PATHS:  # it would cut across: follow steers along it
                spec = self._strategy_memory.get("follow") or STRATEGIES["follow"].default_for(
                    scenario
                )
                scenario = replace(scenario, strategy=spec)
                self._strategy_memory[st.kind] = st
                switched = f"; strategy follow ({st.kind} would cut across it; undo to keep it)"
            self._apply(
                scenario, ids, structure=True, restart=self.restart_on_edit, what="draw a path"
            )
            self.status = (
                f"path of {len(pts)} waypoints set ({'closed' if closed else 'open'})"
                + moved
                + switched
            )

    def set_start(self, **values) -> None:
        """Set start coordinates (x, y, theta, phi); the run restarts from the new start."""
        with self.lock:
            start = dict(self.scenario.start)
            for k, v in values.items():
                if k not in start:
                    raise EditError(f"start.{k}: unknown; one of {', '.join(start)}")
                start[k] = start_field(k).parse(v, f"start.{k}", EditError)
            self._apply(replace(self.scenario, start=tuple(start.items())), restart=True)
            self.status = "start set"

    # -- more vehicles and movers ----------------------------------------------------------------
    def add_other(self, x: float | None = None, y: float | None = None) -> int:
        """Add a vehicle (of the main one's kind) bound for the main goal's mirror image, or for
        the region's far side; returns its index among the others. The run restarts."""
        with self.lock:
            s = self.scenario
            if len(s.others) >= MAX_VEHICLES:
                raise EditError(f"others: {MAX_VEHICLES} vehicles already; at most {MAX_VEHICLES}")
            g = self.display.grid
            cx, cy = (g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2
            x = cx + 0.3 * (g.x_max - g.x_min) if x is None else x
            y = cy - 0.3 * (g.y_max - g.y_min) if y is None else y
            other = OtherSpec(
                x=check("others", "x", x),
                y=check("others", "y", y),
                x_f=2 * cx - x,
                y_f=2 * cy - y,
                theta=math.atan2(cy - y, cx - x),
            )
            k = self._add_member("others", other, "add a vehicle")
            self.status = f"vehicle {k + 2} added at ({x:.3g}, {y:.3g})"
            return k

    def update_other(self, k: int, **params) -> None:
        """Set parameters of other vehicle ``k`` (its start x, y, theta, its goal x_f, y_f...)."""
        with self.lock:
            s = self.scenario
            if not 0 <= k < len(s.others):
                raise EditError(f"vehicle {k + 2}: no such vehicle (there are {len(s.others) + 1})")
            old = s.others[k]
            names = {f.name for f in fields(old)}
            clean = {}
            for name, value in params.items():
                if name not in names:
                    raise EditError(f"others.{name}: unknown; one of {', '.join(sorted(names))}")
                clean[name] = check("others", name, value, f"vehicle {k + 2} {name}")
            others = list(s.others)
            others[k] = replace(old, **clean)
            self._apply(replace(s, others=tuple(others)), restart=True, what="move a vehicle")

    def remove_other(self, k: int) -> None:
        """Remove other vehicle ``k`` (vehicle k + 2: the main one is vehicle 1)."""
        self._remove_member("others", k, f"vehicle {k + 2}")

    def _add_member(self, group: str, member, what: str) -> int:
        """Append ``member`` to the scenario's ``others`` or ``movers``; the run restarts.
        Returns its index there."""
        s = self.scenario
        members = getattr(s, group)
        grown: Any = (*members, member)
        self._apply(replace(s, **{group: grown}), structure=True, restart=True, what=what)
        return len(members)

    def _remove_member(self, group: str, k: int, name: str) -> None:
        """Remove entry ``k`` of the scenario's ``others`` or ``movers``; the run restarts."""
        with self.lock:
            s = self.scenario
            members = getattr(s, group)
            if not 0 <= k < len(members):
                raise EditError(f"{name}: none by that number (there are {len(members)})")
            kept = members[:k] + members[k + 1 :]
            self._apply(
                replace(s, **{group: kept}), structure=True, restart=True, what=f"remove {name}"
            )
            self.status = f"{name} removed"

    def add_ghost(self, strategy: str = "same", vehicle: str = "same", K_star=None) -> int:
        """Compare with a ghost: the vehicle from the same start under another ``strategy``
        (a kind, or "same"), with another ``K_star`` (τ*'s gain), or as the other ``vehicle``.
        Both start again from the start. Returns the ghost's index."""
        with self.lock:
            s = self.scenario
            if len(s.ghosts) >= MAX_GHOSTS:
                raise EditError(f"compare: {MAX_GHOSTS} ghosts already; remove one first")
            spec, said = None, []
            if strategy != "same":
                cls = STRATEGIES.get(strategy) if isinstance(strategy, str) else None
                if cls is None:
                    raise EditError(
                        f"ghost strategy = {strategy!r}: must be 'same' or one of "
                        f"{choices(STRATEGIES)}"
                    )
                if cls.NEEDS_PATH and s.path() is None:
                    raise EditError(f"ghost strategy {strategy}: the surface has no path")
                spec = s.strategy if strategy == s.strategy.kind else cls.default_for(s)
                said.append(strategy)
            if K_star is not None:
                K = check("gains", "K_star", K_star, "ghost K*")
                spec = with_K_star(spec or s.strategy, K)
                said.append(f"K* = {K:g}")
            if vehicle != "same":
                vehicle = check("compare", "vehicle", vehicle, "ghost vehicle")
                if vehicle == s.vehicle_kind:
                    vehicle = ""
                else:
                    said.append(vehicle)
            else:
                vehicle = ""
            if not said:
                raise EditError(
                    "compare: choose another strategy, K* or vehicle for the ghost (the same "
                    "as the vehicle, it would run on top of it)"
                )
            label = ", ".join(said)
            ghosts = (*s.ghosts, GhostSpec(label, vehicle, spec))
            self._apply(replace(s, ghosts=ghosts), structure=True, restart=True, what=label)
            self.status = f"comparing with ghost {label!r}: both started again from the start"
            return len(ghosts) - 1

    def remove_ghost(self, k: int) -> None:
        with self.lock:
            s = self.scenario
            if not (isinstance(k, int) and 0 <= k < len(s.ghosts)):
                raise EditError(f"ghost {k!r}: no such ghost; there are {len(s.ghosts)}")
            label = s.ghosts[k].label
            kept = s.ghosts[:k] + s.ghosts[k + 1 :]
            self._apply(replace(s, ghosts=kept), structure=True, what=f"remove ghost {label}")
            self.status = f"removed ghost {label!r}"

    def add_mover(self, points) -> int:
        """Add a mover going to and fro along ``points`` (a keep-out disk of radius 1.2)."""
        with self.lock:
            s = self.scenario
            if len(s.movers) >= MAX_VEHICLES:
                raise EditError(f"movers: {MAX_VEHICLES} already; at most {MAX_VEHICLES}")
            pts = check("movers", "waypoints", list(points), "mover waypoints")
            try:
                mover = Mover(waypoints=pts, speed=0.8, radius=1.2, width=2.0)
            except ValueError as exc:
                raise EditError(f"mover: {exc}") from None
            k = self._add_member("movers", mover, "add a mover")
            self.status = f"mover {k + 1} added along {len(pts)} points"
            return k

    def remove_mover(self, k: int) -> None:
        self._remove_member("movers", k, f"mover {k + 1}")

    # -- surface terms -------------------------------------------------------------------------
    def _index(self, term_id: int) -> int:
        try:
            return self.term_ids.index(term_id)
        except ValueError:
            raise EditError(f"term #{term_id}: no such term (it may have been removed)") from None

    def terms(self) -> list[tuple[int, Any]]:
        with self.lock:
            return list(zip(self.term_ids, self.scenario.terms, strict=True))

    def add_term(self, kind: str, **params) -> int:
        if not isinstance(kind, str) or kind not in TERMS:
            raise EditError(f"term kind = {kind!r}: must be one of {', '.join(TERMS)}")
        with self.lock:
            if len(self.term_ids) >= MAX_TERMS:
                raise EditError(f"surface: {MAX_TERMS} terms already; at most {MAX_TERMS}")
            term = self._validated(self._default_term(kind), params)
            new_id = self._new_id()
            self._apply(
                self.scenario.with_terms((*self.scenario.terms, term)),
                (*self.term_ids, new_id),
                structure=kind != "obstacle",
                obstacles=kind == "obstacle",
            )
            return new_id

    def _default_term(self, kind: str):
        g = self.display.grid
        cx, cy = (g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2
        if kind == "goal":
            return TERMS[kind](cx, cy, 0.1)
        if kind in ("curve", "curve_drive"):
            w = ((g.x_min + 3, cy), (cx, cy + 3), (g.x_max - 3, cy))
            return TERMS[kind](w)
        if kind == "obstacle":
            return GaussianObstacle(cx, cy, self.default_alpha, self.default_beta)
        return TERMS[kind]()

    @staticmethod
    def _validated(term, params: dict):
        names = {f.name for f in fields(term)}
        clean = {}
        for k, v in params.items():
            if k not in names:
                raise EditError(f"{term.kind}.{k}: unknown; one of {', '.join(sorted(names))}")
            clean[k] = check(term.kind, k, v, f"{term.kind}.{k}")
        try:
            return replace(term, **clean)
        except ValueError as exc:
            raise EditError(f"{term.kind}: {exc}") from None

    def update_term(self, term_id: int, **params) -> None:
        """Change a term's parameters. A path is one object: its trough and its drive share
        the waypoints and ``closed``, so editing those in one edits both, and the goal follows
        the end of an open path."""
        with self.lock:
            i = self._index(term_id)
            old = self.scenario.terms[i]
            term = self._validated(old, params)
            terms = list(self.scenario.terms)
            terms[i] = term
            moved = ""
            shape = {k: v for k, v in params.items() if k in ("waypoints", "closed")}
            if old.kind in ("curve", "curve_drive") and shape:
                for j, t in enumerate(terms):
                    if j == i or t.kind not in ("curve", "curve_drive"):
                        continue
                    if (t.waypoints, t.closed) == (old.waypoints, old.closed):
                        terms[j] = self._validated(t, shape)
            scenario = self.scenario.with_terms(terms)
            if shape and not term.closed and getattr(old, "waypoints", None):
                end = old.waypoints[-1]
                scenario, moved = goal_to(scenario, term.waypoints[-1], only_at=end)
            self._apply(scenario, obstacles=old.kind == "obstacle", structure=bool(moved))
            if moved:
                self.status = f"path changed{moved}"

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
        return [(i, t) for i, t in self.terms() if t.kind == "obstacle"]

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
            keep = [(i, t) for i, t in self.terms() if t.kind != "obstacle"]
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
                self.default_alpha = check("obstacle", "alpha", alpha, "default alpha")
            if beta is not None:
                self.default_beta = check("obstacle", "beta", beta, "default beta")

    # -- basins of attraction ----------------------------------------------------------------
    def start_basins(self, n: int, t_end: float) -> None:
        """Compute the basin map of the scenario as it is now, in a background process."""
        n = int(check("run", "basin_grid", n, "basin grid"))
        t_end = check("run", "basin_t_end", t_end, "basin duration")
        with self.lock:
            if self.live_basins.on:
                raise EditError("the live basin map is on: it maps every edit already")
            if self.basins_running:
                raise EditError("a basin map is already being computed: wait or cancel it")
            g, edit = self.display.grid, self.edit_version
            span = (g.x_min, g.x_max, g.y_min, g.y_max)

            def progress(f: float) -> None:
                self.basin_status = f"basin map: {100 * f:.0f} % of {t_end:g} s simulated"

            def done(result: BasinMap | None, error: str | None) -> None:
                with self.lock:
                    if result is None:
                        self.basin_status = f"basin map failed: {error}"
                        return
                    self.surface_version += 1  # first: who sees the map sees it drawn
                    self.basin_status = result.summary()
                    self.basin, self.basin_edit = result, edit

            try:
                self.basin_job = BasinJob(self.scenario, n, t_end, span, progress, done)
            except BasinError as exc:
                raise EditError(str(exc)) from None
            self.basin_status = f"basin map: {n} x {n} starts, starting"

    @property
    def basins_running(self) -> bool:
        """A basin map is being computed (its Compute button waits, its Cancel can act)."""
        job = self.basin_job
        return job is not None and job.running

    def cancel_basins(self) -> None:
        """Stop the map under way (and the live map, if it is on)."""
        self.live_basins.set(False)
        job = self.basin_job
        if job is not None and job.running:
            job.cancel()
            self.basin_status = "basin map cancelled"

    @property
    def basin_current(self) -> bool:
        """Whether the basin map is for the scenario as it is now."""
        return self.basin is not None and self.basin_edit == self.edit_version

    # -- the timeline ----------------------------------------------------------------------------
    @property
    def scrubbed(self) -> float | None:
        """The time the timeline shows while looking back, else None (the run as it goes)."""
        s = self._scrub
        if s is None or s[1] != self.sim.generation or not self.sim.run_record.count:
            return None
        return s[0]

    def moment(self) -> Moment | None:
        """Every vehicle at the time the timeline shows, or None when it shows the run now."""
        with self.lock:
            t = self.scrubbed
            if t is None:
                return None
            key = (t, self.sim.generation, self.sim.run_record.count)
            if self._moment is None or self._moment[0] != key:
                self._moment = (key, self.sim.moment(t))
            return self._moment[1]

    @property
    def recorded_until(self) -> float:
        """The last recorded time of the run (the timeline's end)."""
        with self.lock:
            return self.sim.run_record.t_end

    def scrub(self, t) -> None:
        """Pause and show the run as it was at time ``t`` (the last recorded row at or before)."""
        t = check("run", "timeline", t)
        with self.lock:
            if not self.sim.run_record.count:
                raise EditError("timeline: nothing recorded yet")
            m = self.sim.moment(t)
            self.playing = self.waiting = False
            self._scrub = (m.t, self.sim.generation)
            self.status = (
                f"looking back at t = {m.t:.2f} s (the run reached {self.recorded_until:.2f} s): "
                "'Resume from here' continues from this state on the surface as it is now; "
                "'Play' goes back to where the run was"
            )

    def resume_from_here(self) -> None:
        """Continue from the time the timeline shows (the run after it is dropped); not
        looking back, play."""
        with self.lock:
            t = self.scrubbed
            if t is None:
                self.set_playing(True)
                return
            t0 = self.sim.resume_at(t)
            self.sim.run_record.mark(t0, "resumed")
            self._scrub = None
            self.ended = False
            self._sync_display()
            self.playing = True
            self.status = f"resumed from t = {t0:.2f} s"

    # -- running -------------------------------------------------------------------------------
    def set_playing(self, playing: bool) -> None:
        """Play or pause; play after the run ended starts it again from the start; play while
        looking back goes back to where the run was."""
        with self.lock:
            if playing and self.scrubbed is not None:
                self._scrub = None
                self.status = f"back to t = {self.stepper.t:.2f} s"
            if playing and self.ended:
                self.reset()
            self.playing = bool(playing)
            self.waiting = False
            if playing:
                self.sim.reset_clock()

    # -- bookmarks: a lesson's steps -------------------------------------------------------------
    def add_bookmark(self, camera=(), title: str | None = None) -> int:
        """Bookmark the run's time now (the timeline's, while looking back) seen from
        ``camera``, after the bookmark gone to last (else at the end): one undoable edit.
        Returns its index."""
        with self.lock:
            s = self.scenario
            t = self.scrubbed if self.scrubbed is not None else self.stepper.t
            at = self.bookmark if self.bookmark is not None else None
            title = f"step {len(s.bookmarks) + 1}" if title in (None, "") else title
            try:
                b = edits.new_bookmark(title, round(t, 6), camera)
                new = edits.add_bookmark(s, b, at)
            except FieldError as exc:
                raise EditError(str(exc)) from None
            k = len(s.bookmarks) if at is None else at + 1
            self._apply(new, structure=True, what="add a bookmark")
            self.bookmark = k
            self.status = f"bookmark {k + 1} of {len(new.bookmarks)} added: t = {b.t:.2f} s"
            return k

    def update_bookmark(self, k: int, camera=None, title: str | None = None) -> None:
        """Bookmark ``k`` to the time now and ``camera`` (None: its own), or only retitled."""
        with self.lock:
            s = self.scenario
            try:
                old = s.bookmarks[edits.bookmark_index(s, k)]
                if title is not None and camera is None:  # a new title only
                    b = edits.new_bookmark(title, old.t, old.camera)
                else:
                    t = self.scrubbed if self.scrubbed is not None else self.stepper.t
                    b = edits.new_bookmark(title or old.title, round(t, 6), camera or ())
                new = edits.replace_bookmark(s, k, b)
            except FieldError as exc:
                raise EditError(str(exc)) from None
            self._apply(new, structure=True, what="change a bookmark")
            self.bookmark = k
            self.status = f"bookmark {k + 1} now: t = {b.t:.2f} s"

    def remove_bookmark(self, k: int) -> None:
        with self.lock:
            try:
                new = edits.remove_bookmark(self.scenario, k)
            except FieldError as exc:
                raise EditError(str(exc)) from None
            self._apply(new, structure=True, what="remove a bookmark")
            self.bookmark = min(k, len(new.bookmarks) - 1) if new.bookmarks else None
            self.status = f"bookmark {k + 1} removed ({len(new.bookmarks)} left)"

    def go_to_bookmark(self, k: int) -> Bookmark:
        """Run the scenario as it is from its start to bookmark ``k``'s time and pause there
        (the same state every time); returns the bookmark (the viewer puts the camera)."""
        with self.lock:
            s = self.scenario
            try:
                b = s.bookmarks[edits.bookmark_index(s, k)]
            except FieldError as exc:
                raise EditError(str(exc)) from None
            self.sim.start(s)
            self._scrub, self.ended, self.waiting, self.playing = None, False, False, False
            until = min(b.t, s.duration)

            def run() -> str | None:
                said = None
                while self.stepper.t < until - 1e-9:
                    t = self.stepper.t
                    said = self.sim.advance(1 / 30, 1.0, math.inf, until) or said
                    if self.stepper.t <= t:
                        break
                return said

            self._guarded(run)
            self._sync_display()
            self.bookmark = k
            if self._held and self._status.startswith("paused: the simulation blew up"):
                return b
            late = f" (the run ends at {s.duration:g} s)" if b.t > s.duration else ""
            self.hold(
                f"bookmark {k + 1} of {len(s.bookmarks)}, '{b.title[:60]}': t = "
                f"{self.stepper.t:.2f} s{late}; press Play to go on"
            )
            return b

    def rename(self, name: str) -> None:
        """The scenario's name (a Save as under another file name): one undoable edit."""
        with self.lock:
            if name != self.scenario.name:
                self._apply(replace(self.scenario, name=name), what=f"rename to {name!r}")

    def set_loop(self, loop: bool) -> None:
        with self.lock:
            self.loop = check("run", "loop", loop)

    def set_restart_on_edit(self, on: bool) -> None:
        with self.lock:
            self.restart_on_edit = check("run", "restart_on_edit", on)

    def wait_for_viewer(self) -> None:
        """Hold the run at t = 0 until :meth:`viewer_connected` (the first browser)."""
        with self.lock:
            self.playing, self.waiting = False, True
            self.hold("waiting for a browser: the run starts when the first one connects")

    def hold_paused(self) -> None:
        """Hold the run at t = 0 until Play is pressed (``--paused``: for a lecture, or a
        machine whose browser takes seconds to draw the first frame)."""
        with self.lock:
            self.playing, self.waiting = False, False
            self.hold(f"{self.scenario.name}: paused at t = 0; press Play to start")

    def viewer_connected(self) -> None:
        """A browser connected: the first one starts the run from t = 0."""
        with self.lock:
            if not self.waiting:
                return
            self.waiting = False
            self.sim.start(self.scenario)
            self._sync_display()
            self.playing = True
            self.status = f"{self.scenario.name}: started at t = 0 when this page connected"

    def _end(self) -> None:
        """At the duration: loop, or pause and say what happened."""
        caveat = guide.caveat(self.scenario)
        if self.loop:
            said = self.sim.end_message()
            self.sim.start(self.scenario)
            self._sync_display()
            self.status = f"looped ({said})"
            return
        self.playing, self.ended = False, True
        self.hold(self.sim.end_message(caveat))

    def set_speed(self, speed) -> None:
        with self.lock:
            self.speed = check("run", "speed", speed)
            self.sim.reset_clock()

    def step_once(self) -> None:
        """Pause and advance by one display frame's worth (1/30 s of simulated time)."""
        with self.lock:
            self.playing = False
            self._scrub = None
            self._guarded(lambda: self.sim.run_steps(max(1, round((1 / 30) / self.stepper.dt))))
            self.sim.record()

    def advance(self, wall_dt: float, budget: float = 0.02) -> None:
        """Advance by wall_dt × speed of simulated time (at most ``budget`` s of compute)."""
        with self.lock:
            if not self.playing:
                return
            until = self.scenario.duration
            speed = self.speed
            self._guarded(lambda: self.sim.advance(wall_dt, speed, budget, until))
            self.warn("spin", self.sim.check_spin())
            if self.playing and self.sim.stepper.t >= until - 1e-9:
                self._end()

    def advance_exactly(self, dt: float) -> None:
        """Advance by ``dt`` of simulated time whatever it costs (recordings: no wall clock)."""
        with self.lock:
            speed, self.speed = self.speed, 1.0
            try:
                self.advance(dt, budget=math.inf)
            finally:
                self.speed = speed

    def _guarded(self, run) -> None:
        """Run steps; say what happened; on a blow-up pause with its message."""
        phase = self.sim.stepper.phase
        try:
            result = run()
        except BlowUp as exc:
            self.playing = False
            self.hold(str(exc))
            return
        finally:
            if self.sim.stepper.phase != phase:
                self._sync_display()
        message = result[1] if isinstance(result, tuple) else result
        if message and self.sim.stuck:
            self.hold(message)  # a condition: it stays while the vehicle is held there
        elif message:
            self.status = message
        elif self._held and self._status.startswith("stuck (") and not self.sim.stuck:
            self.status = "moving toward the goal again"

    @property
    def status(self) -> str:
        """The last thing said: what an edit did (a notice, shown for :data:`NOTICE_SECONDS`)
        or a condition that holds (:meth:`hold`: a pause, the end), shown until the next."""
        return self._status

    @status.setter
    def status(self, text: str) -> None:
        self._status, self._status_at, self._held = text, self.clock(), False

    def hold(self, text: str) -> None:
        """Say ``text`` until something else is said (a condition, not a notice)."""
        self.status = text
        self._held = True

    def warn(self, key: str, message: str | None) -> None:
        """Show ``message`` in the status line until it is cleared (``None``)."""
        with self.lock:
            if message is None:
                self.warnings.pop(key, None)
            else:
                self.warnings[key] = message

    def fault(self, message: str) -> None:
        """Something failed outside the user's edits: pause and say what, in one short line."""
        with self.lock:
            self.playing = False
            line = " ".join(message.split())
            self.hold(f"paused: {line[:300]}")

    @property
    def stuck(self) -> bool:
        return self.sim.stuck

    def snapshot(self) -> Snapshot:
        with self.lock:
            sim = self.sim
            st = sim.stepper
            n = self.scenario.vehicle.n
            x, y = float(st.y[0]), float(st.y[1])
            surface = st.controller.surface
            fleet = sim.fleet
            m = self.moment()
            if m is not None:  # looking back: the recorded state, on the surface of its phase
                return self._snapshot_at(m)
            return Snapshot(
                t=st.t,
                y=st.y.copy(),
                tau=st.torques(),
                V_grad=surface.gradient_at(x, y),
                V=float(surface.value(x, y)),
                phase=st.strategy.phases[st.phase].name,
                playing=self.playing,
                status=self._status_lines(),
                trail=sim.trail.rows(),
                speed_requested=self.speed,
                speed_actual=sim.actual_speed(),
                versions=self.versions,
                others=tuple(o.y[:n].copy() for o in fleet.steppers[1:]) if fleet else (),
                movers=fleet.mover_centres() if fleet else None,
                switches=len(st.switch_points),
                ghosts=tuple(g.q.copy() for g in sim.ghosts),
                ghost_trails=tuple(g.trail.rows() for g in sim.ghosts),
                loop=fleet.loop if fleet else st.loop,
            )

    def _status_lines(self) -> str:
        """Two lines, always: what was said (while it holds: a condition, or a notice for
        :data:`NOTICE_SECONDS`), then the comparison with the ghosts (the end message has its
        own) and the first warning (with how many there are); each at most :data:`STATUS_CHARS`."""
        fresh = self._held or self.clock() - self._status_at < NOTICE_SECONDS
        said = self._status if fresh else ""
        more = []
        if self.sim.ghosts and not self.ended:
            more.append(" · ".join(self.sim.compare_text().splitlines()))
        warnings = list(self.warnings.values())
        if warnings:
            count = f"({len(warnings)} warnings) " if len(warnings) > 1 else ""
            more.append(f"⚠ {count}{warnings[0]}")
        lines = [" ".join(said.split()), " · ".join(more)]
        cut = [t if len(t) <= STATUS_CHARS else t[: STATUS_CHARS - 1] + "…" for t in lines]
        return "  \n".join(t or "\u00a0" for t in cut)  # (an empty line keeps its height)

    def _snapshot_at(self, m: Moment) -> Snapshot:
        sim, st = self.sim, self.stepper
        n = self.scenario.vehicle.n
        phase = st.strategy.phases[min(m.phases[0], len(st.strategy.phases) - 1)]
        x, y = float(m.ys[0][0]), float(m.ys[0][1])
        fleet = sim.fleet
        return Snapshot(
            t=m.t,
            y=m.ys[0].copy(),
            tau=m.torques.copy(),
            V_grad=phase.surface.gradient_at(x, y),
            V=float(phase.surface.value(x, y)),
            phase=phase.name,
            playing=False,
            status=self._status_lines(),
            trail=m.trail.copy(),
            speed_requested=self.speed,
            speed_actual=0.0,
            versions=self.versions,
            others=tuple(yy[:n].copy() for yy in m.ys[1:]),
            movers=fleet.mover_centres(m.t) if fleet else None,
            switches=len(st.switch_points),
            ghosts=tuple(y[: len(y) // 2].copy() for y in m.ghosts),
            ghost_trails=m.ghost_trails,
            other_trails=m.other_trails,
        )


__all__ = ["FIELDS", "AppState", "EditError", "controllability_text"]
