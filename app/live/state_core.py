"""The live app's state, without any viser: one scenario, one running simulation, one lock.

Every change goes through a method of :class:`app.live.state.AppState`, which takes the lock,
checks each value against the table of fields (:mod:`app.scenario.fields`), builds the new
immutable :class:`Scenario` and only then swaps it in (:meth:`StateCore._apply`, with its undo):
a bad value raises :class:`EditError` (one line: the field, the value, what is allowed) and
changes nothing. The loop calls :meth:`~app.live.state_run.RunState.advance` under the same
lock, so it never sees half an edit. Viewers read a consistent
:class:`~app.live.snapshot.Snapshot` and the few read-only views here.

The state is one object in three floors, each a file: this core (what there is, the swap of a
scenario, undo, the status line), :class:`~app.live.state_run.RunState` (running, the timeline,
jobs, snapshots) and :class:`~app.live.state.AppState` (the edits the GUI makes).

The file is long because what there is (the read-only views), the one swap and its undo, and the
status line that says what each did, are read together.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from numpy.typing import NDArray

from app.experiments.basins import BasinMap
from app.live.display import Display, centre_lines, drive_is_a_wall
from app.live.jobs import BasinJob
from app.live.live_basins import LiveBasins
from app.live.simulation import BlowUp, Moment, Simulation, columns_of
from app.live.snapshot import Marks, MeshSource, Versions
from app.live.study import GainStudy
from app.scenario.fields import (
    MAX_TERMS,
    FieldError,
    check_cost,
    check_start,
    field,
)
from app.scenario.model import (
    Scenario,
)
from dynamics.engine import project_velocity
from surfaces import GaussianObstacle, Surface
from surfaces.moving import MovingBarriers


class EditError(FieldError):
    """A refused edit; nothing was changed."""


def check(owner: str, name: str, value: Any, label: str | None = None) -> Any:
    """``value`` checked by the table of fields (``owner.name``), else :class:`EditError` whose
    message names the field as the GUI labels it ("K*", not "K_star")."""
    spec = field(owner, name)
    return spec.parse(value, label or spec.label, EditError)


MAX_UNDO = 50
"""Edits that undo can take back."""
FOLLOWS_PATHS = ("follow", "navigate")
"""Strategies that steer along a path (the others cut across a drawn one)."""
NOTICE_SECONDS = 8.0
"""How long the status line shows what an edit did (a condition, such as a pause or the end
message, stays until the next edit)."""
STATUS_CHARS = 200
"""The most characters of a status line (the panel keeps its height)."""
MAX_REACHED = 8
"""Times the region grows to keep the vehicle in view, at most, between loads."""
FAR = 1e3
"""A vehicle farther than this from the origin (m) is not followed: it has left the scene."""


class StateCore:
    """The scenario being edited, the simulation running on it, the swap of one for an
    edited one (undoable), and what the status line says."""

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

    @property
    def basin_current(self) -> bool:
        """Whether the basin map is for the scenario as it is now."""
        return self.basin is not None and self.basin_edit == self.edit_version

    def obstacles(self) -> list[tuple[int, GaussianObstacle]]:
        return [(i, t) for i, t in self.terms() if t.kind == "obstacle"]

    def _index(self, term_id: int) -> int:
        try:
            return self.term_ids.index(term_id)
        except ValueError:
            raise EditError(f"term #{term_id}: no such term (it may have been removed)") from None

    def terms(self) -> list[tuple[int, Any]]:
        with self.lock:
            return list(zip(self.term_ids, self.scenario.terms, strict=True))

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
        # the new region first: whether a drive is drawn depends on the grid it is drawn on
        # (on the last scenario's grid, the demo's drive was left out after a load)
        self.display.place(self.scenario, self._reached)
        self.display.draw(self.display_surface())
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

    # -- the status line -----------------------------------------------------------------------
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
