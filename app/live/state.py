"""The live app's state, without any viser: :class:`AppState`, every edit the GUI makes.

Each edit is one method: it takes the lock, checks each value against the table of fields
(:mod:`app.scenario.fields`), builds the new immutable :class:`Scenario` (pure edits live in
:mod:`app.scenario.edits`) and swaps it in through the core's one ``_apply``, which records the
undo. A bad value raises :class:`EditError` and changes nothing. The floors below:
:mod:`app.live.state_run` (running, the timeline, snapshots) and :mod:`app.live.state_core`.

The file is long because every edit the GUI can make is one short method here, each checking
its values before the one swap.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

from app.live.state_core import FOLLOWS_PATHS, EditError, check
from app.live.state_run import RunState
from app.scenario import edits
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
    choices,
    start_field,
)
from app.scenario.model import (
    GhostSpec,
    OtherSpec,
    Scenario,
    ScenarioError,
    StrategySpec,
)
from surfaces import CurveDrive, CurveTrough, GaussianObstacle
from surfaces.moving import Mover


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


class AppState(RunState):
    """The scenario being edited and the simulation running on it: every edit."""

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
            try:
                new = replace(v, **{name: check(self.scenario.vehicle_kind, name, value)})
            except ValueError as exc:  # a set no rigid robot has
                raise EditError(str(exc)) from None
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


__all__ = ["FIELDS", "AppState", "EditError", "check"]
