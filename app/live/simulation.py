"""The running simulation: steps in real time, a record of it, and what went wrong when it did.

:class:`Simulation` owns the vehicle's :class:`~dynamics.simulate.Stepper` (or the
:class:`~dynamics.fleet.Fleet` when the scenario has more vehicles or movers), the trail and the
plotted history, the pacing against the wall clock, and the detection of a vehicle that stopped
away from its goal, the timeline's moments and resuming from one, and the ghost runs stepped
with the vehicle. It knows nothing of locks or GUIs: :class:`app.live.state.AppState` calls it
under its lock.

The file is long because stepping, recording, the timeline and the end-of-run checks all read
and write the same run (its stepper, fleet, ghosts, records and trail): apart, each would reach
into the others' state.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from numpy.typing import NDArray

from app.live.diagnose import cancels, likely_cause, why_stuck
from app.live.ghosts import Ghost, compare_text
from app.live.history import (
    GOAL_TOLERANCE,
    Moment,
    RunRecord,
    moved_enough,
    reached_goal,
    trail_points,
)
from app.live.snapshot import RingBuffer
from app.scenario.build import run_for
from app.scenario.model import Scenario
from dynamics.control import rolling_energy, total_energy
from dynamics.fleet import Fleet
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, Stepper
from dynamics.strategies import Strategy
from dynamics.vehicles import RollingDisk

DT = LIVE_DT
"""The live integrator's step in seconds (RK4; within 1e-6 of a tight adaptive run)."""
ENERGIES = ("E", "W")
"""After t, the state y = (q, q̇) and the torques, each record row ends with the total energy
V* + kinetic and the disk's rolling energy W (NaN for other vehicles)."""
STUCK_SPEED = 1e-3
STUCK_TIME = 2.0
STALL_TIME = 8.0
STALL_SHARE = 0.02
"""No nearer the goal by STALL_SHARE of the distance in STALL_TIME seconds, about a point where
the terms' slopes cancel (rocking in a local minimum of V*; :func:`cancels`), is stuck too: a
slow creep down one slope (the bowl's) is not."""
SPIN_TIME = 5.0
SPIN_TURNS = 2.0
SPIN_DISTANCE = 2.0
"""More than SPIN_TURNS whole turns of the heading in SPIN_TIME seconds while moving less than
SPIN_DISTANCE metres is spinning in place."""


def wrapped(angle: float) -> float:
    """``angle`` wrapped to (−π, π]."""
    w = math.remainder(angle, 2 * math.pi)
    return math.pi if w == -math.pi else w


def columns_of(vehicle) -> list[str]:
    """A record's columns for ``vehicle``: t, the coordinates, their rates, the torques, E, W."""
    names = list(vehicle.coordinates)
    return ["t", *names, *(f"{c}dot" for c in names), *vehicle.torques, *ENERGIES]


class Simulation:
    """One run of a scenario: stepped, recorded, paced against the wall clock."""

    def __init__(self, *, trail_length: int = 600, record_capacity: int = 50_000):
        """Empty until :meth:`start` gives it a scenario."""
        self.trail = RingBuffer(2, trail_length)
        self.record_capacity = record_capacity
        self.run_records: list[RunRecord] = [RunRecord(1, record_capacity)]
        """The whole run of each vehicle (the main one first): rows of :meth:`columns`."""
        self._speed_window: deque = deque(maxlen=60)
        self._carry = 0.0
        self._still_since: float | None = None
        self._best: tuple[float, float] | None = None
        """The nearest the vehicle came to its goal, and when (no progress since: stuck)."""
        self.stuck_at: tuple[float, float] | None = None
        """Where it was when it was found stuck (None: it is not)."""
        self._around = [0.0, 0.0, 0]
        """Σx, Σy and the count of the checks since ``_best``."""
        self.stuck = False
        self.reached: tuple[float, float] | None = None
        """(t, distance) when the vehicle first came within GOAL_TOLERANCE of its goal."""
        self._spin_window: deque = deque()
        self.spinning = False
        self.scenario: Scenario
        self.stepper: Stepper
        self.fleet: Fleet | None = None
        self.ghosts: list[Ghost] = []
        """Runs compared with the vehicle's, stepped with it (the scenario's ``ghosts``)."""
        self.generation = 0
        """Rises each time the record is cleared (a new run: a time on the timeline is void)."""

    # -- replacing the run ---------------------------------------------------------------------
    def start(self, scenario: Scenario) -> None:
        """From the scenario's start state, with fresh buffers (nothing changes if it fails)."""
        self.restart(scenario, scenario.strategy_object())

    def carry_on(self, scenario: Scenario, strategy: Strategy, y: NDArray) -> None:
        """On an edited ``scenario``, from state ``y``: phase, switches and others roll on."""
        st = self.stepper
        keep = None
        if self.fleet is not None and len(scenario.others) == len(self.scenario.others):
            keep = [o.y for o in self.fleet.steppers[1:]]  # the others roll on
        stepper, fleet = run_for(scenario, strategy, y, others_y=keep, t=st.t)
        stepper.phase = min(st.phase, len(strategy.phases) - 1)
        stepper.switches = list(st.switches)
        stepper.switch_points = list(st.switch_points)
        ghosts = []
        for k, spec in enumerate(scenario.ghosts):  # the same ghost rolls on; a new one
            was = next((g for g in self.ghosts if g.spec == spec and g not in ghosts), None)
            if was is not None:
                ghosts.append(was.carried_on(scenario, k))
            else:  # branches from the vehicle now (it cannot start with it)
                ghosts.append(self._new_ghost(scenario, k, y.copy(), st.t))
        self.scenario, self.stepper, self.fleet = scenario, stepper, fleet
        self.ghosts = ghosts
        self._still_since, self._best, self.stuck = None, None, False  # (a new surface)
        self.stuck_at = None

    def restart(self, scenario: Scenario, strategy: Strategy) -> None:
        """On ``scenario`` from its start state (buffers cleared), its ghosts from theirs."""
        self.stepper, self.fleet = run_for(scenario, strategy, scenario.initial_state())
        ghosts = [self._new_ghost(scenario, k) for k in range(len(scenario.ghosts))]
        self.scenario, self.ghosts = scenario, ghosts
        self.clear()

    def _new_ghost(self, scenario: Scenario, k: int, y=None, t: float = 0.0) -> Ghost:
        width = len(columns_of(scenario.ghost(k).vehicle))
        if y is not None and scenario.ghost(k).vehicle != scenario.vehicle:
            y = None  # another vehicle cannot take this one's state: from its start
        return Ghost.start(scenario, k, width, self.record_capacity, y, t)

    # -- the timeline --------------------------------------------------------------------------
    def moment(self, t: float) -> Moment:
        """Every vehicle at the last recorded row at or before ``t``."""
        rec = self.run_record
        k = rec.index_at(t)
        if k < 0:
            raise ValueError("nothing recorded yet")
        n = self.scenario.vehicle.n
        rows = [r.row(min(k, r.count - 1)) for r in self.run_records if r.count]
        t_k = float(rows[0][0])
        phases = tuple(sum(1 for ts, _ in s.switches if ts <= t_k + 1e-9) for s in self.steppers)
        xy = rec.up_to(k)[:, 1:3]
        ghosts, ghost_phases, ghost_trails = [], [], []
        for g in self.ghosts:
            j = g.record.index_at(t_k)
            if j < 0 or g.record.row(j)[0] > t_k + 1e-9:  # not started yet then: where it is
                ghosts.append(g.stepper.y.copy())
                ghost_phases.append(g.stepper.phase)
                ghost_trails.append(g.trail.rows())
                continue
            row = g.record.row(j)
            ghosts.append(row[1 : 1 + 2 * g.scenario.vehicle.n])
            ghost_phases.append(sum(1 for ts, _ in g.stepper.switches if ts <= t_k + 1e-9))
            ghost_trails.append(trail_points(g.record.up_to(j)[:, 1:3])[-g.trail.size :])
        return Moment(
            index=k,
            t=t_k,
            ys=tuple(r[1 : 1 + 2 * n] for r in rows),
            torques=rows[0][1 + 2 * n : -len(ENERGIES)],
            phases=phases,
            trail=trail_points(xy)[-self.trail.size :],
            other_trails=tuple(
                trail_points(r.up_to(min(k, r.count - 1))[:, 1:3])[-self.trail.size :]
                for r in self.run_records[1:]
                if r.count
            ),
            ghosts=tuple(ghosts),
            ghost_phases=tuple(ghost_phases),
            ghost_trails=tuple(ghost_trails),
        )

    def resume_at(self, t: float) -> float:
        """Continue from the recorded state at (or just before) ``t``, on the scenario as it is
        now: the run after it is dropped; phases and switches are as they were then. Returns
        the time resumed from."""
        m = self.moment(t)
        old = self.steppers
        others = list(m.ys[1:]) if len(m.ys) == len(old) and self.fleet is not None else None
        stepper, fleet = run_for(
            self.scenario, self.scenario.strategy_object(), m.ys[0].copy(), others_y=others, t=m.t
        )
        self.stepper, self.fleet = stepper, fleet
        for new, was, phase in zip(self.steppers, old, m.phases, strict=False):
            new.switches = list(was.switches[:phase])
            new.switch_points = list(was.switch_points[:phase])
            new.phase = min(phase, len(new.strategy.phases) - 1)
        for r in self.run_records:
            r.truncate(m.index)
        self.trail.clear()
        for p in m.trail:
            self.trail.append(p)
        for k, g in enumerate(self.ghosts):
            j = g.record.index_at(m.t)
            if j < 0 or g.record.row(j)[0] > m.t + 1e-9:  # it branched later: branch it now
                g.record.clear()
                self.ghosts[k] = self._new_ghost(self.scenario, k, m.ys[0].copy(), m.t)
                self.ghosts[k].record, self.ghosts[k].trail = g.record, g.trail
                g.trail.clear()
                continue
            self.ghosts[k] = g.resumed(self.scenario, k, m.ghosts[k], m.t, m.ghost_phases[k])
            g.record.truncate(j)
            g.trail.clear()
            for p in m.ghost_trails[k]:
                g.trail.append(p)
        self._carry = 0.0
        self._speed_window.clear()
        self._spin_window.clear()
        self.spinning = False
        self._still_since, self._best, self.stuck = None, None, False
        self.stuck_at = None
        if self.reached is not None and self.reached[0] > m.t + 1e-9:
            self.reached = None
        return m.t

    def columns(self) -> list[str]:
        """The record's columns: t, the coordinates, their rates, the torques, E, W."""
        return columns_of(self.scenario.vehicle)

    @property
    def run_record(self) -> RunRecord:
        """The main vehicle's record."""
        return self.run_records[0]

    @property
    def steppers(self) -> list[Stepper]:
        """Every vehicle's stepper, the main one first."""
        return self.fleet.steppers if self.fleet is not None else [self.stepper]

    def csv(self, vehicle: int = 0) -> str:
        """The run so far of a vehicle with the columns of ``virtual-surfaces simulate``."""
        header = self.columns()[: -len(ENERGIES)]
        return self.run_records[vehicle].csv(header, slice(0, len(header)))

    def clear(self) -> None:
        self.generation += 1
        self.trail.clear()
        width, count = len(self.columns()), len(self.steppers)
        if self.run_records[0].width != width or len(self.run_records) != count:
            self.run_records = [RunRecord(width, self.record_capacity) for _ in range(count)]
        for r in self.run_records:
            r.clear()
        for g in self.ghosts:
            g.record.clear()
            g.trail.clear()
            g.reached = None
        self._carry = 0.0
        self._speed_window.clear()
        self.reached = None
        self._spin_window.clear()
        self.spinning = False
        self._still_since, self._best, self.stuck = None, None, False
        self.stuck_at = None

    # -- stepping ------------------------------------------------------------------------------
    @property
    def phase_surface(self):
        """The surface of the phase the vehicle is in now."""
        st = self.stepper
        return st.strategy.phases[st.phase].surface

    def run_steps(self, n: int) -> tuple[int, str | None]:
        """``n`` steps: (steps done, a message when a phase switched).

        A blow-up raises :class:`BlowUp` with its likely cause; the state is the last good one.
        """
        message = None
        switched = len(self.stepper.switches)
        try:  # n steps in one call (the compiled loop steps a whole fleet in one)
            if self.fleet is not None:
                self.fleet.step(n)  # every vehicle, the movers and the barriers between
            else:
                self.stepper.step(n)
            for g in self.ghosts:
                for _ in range(n):
                    g.step()
        except BlowUpError as exc:
            cause = likely_cause(self.scenario, self.stepper.strategy)
            raise BlowUp(
                f"paused: the simulation blew up at t = {exc.t:.3f} s ({exc.reason}); likely "
                f"cause: {cause}. Change it and press reset."
            ) from exc
        finally:
            for t, name in self.stepper.switches[switched:]:
                message = f"switched to {name} at t = {t:.3f} s"
                self.run_record.mark(t, name, "switch")
        return n, message

    def advance(
        self, wall_dt: float, speed: float, budget: float = 0.02, until: float = math.inf
    ) -> str | None:
        """Advance by wall_dt × speed of simulated time (at most ``budget`` s of compute), never
        past ``until``.

        Behind the clock, the backlog is dropped, not piled up. Returns a message (a switch, the
        goal reached, or a stuck vehicle) or None; raises :class:`BlowUp`.
        """
        self._carry += wall_dt * speed
        n = int(self._carry / DT)
        left = until - self.stepper.t
        if left < n * DT:
            n = max(0, round(left / DT))
        t0 = time.perf_counter()
        done, message = 0, None
        try:
            while done < n and time.perf_counter() - t0 < budget:
                k, said = self.run_steps(min(50, n - done))
                done += k
                message = said or message
        finally:
            self._carry = 0.0 if done < n else self._carry - done * DT
            self._speed_window.append((wall_dt, done * DT))
            self.record()
        return self.check_goal() or self.check_stuck() or message

    @property
    def distance_to_goal(self) -> float | None:
        goal = self.scenario.goal()
        if goal is None:
            return None
        y = self.stepper.y
        return math.hypot(y[0] - goal[0], y[1] - goal[1])

    def check_goal(self) -> str | None:
        """A message the first time the vehicle is within GOAL_TOLERANCE of its goal."""
        st = self.stepper
        d = reached_goal(st, self.scenario.goal())
        if self.reached is not None or d is None:
            return None
        self.reached = (st.t, d)
        return f"reached the goal at t = {st.t:.1f} s, error {d:.3f}"

    def check_spin(self) -> str | None:
        """A warning while the vehicle spins in place: over the last SPIN_TIME seconds its
        heading turned more than SPIN_TURNS whole turns while it moved less than SPIN_DISTANCE."""
        st = self.stepper
        w = self._spin_window
        if len(w) < 2 or w[-1][0] - w[0][0] < 0.9 * SPIN_TIME:
            return None
        _, th0, x0, y0 = w[0]
        _, th1, x1, y1 = w[-1]
        turns = abs(th1 - th0) / (2 * math.pi)
        moved = math.hypot(x1 - x0, y1 - y0)
        if turns < SPIN_TURNS or moved > SPIN_DISTANCE:
            self.spinning = False
            return None
        self.spinning = True
        gains = st.strategy.phases[st.phase].gains
        v = self.scenario.vehicle
        spin = getattr(v, "J_spin", getattr(v, "I_body", 1.0))
        return (
            f"spinning in place: {turns:.0f} turns in the last {SPIN_TIME:g} s while moving "
            f"{moved:.2f} m; K* = {gains.K_star:g} is strong against a = {gains.a:g} and the spin "
            f"inertia {spin:g}: lower K* or raise a"
        )

    def end_message(self, caveat: str = "") -> str:
        """What happened, in one line, at the end of the run."""
        st = self.stepper
        head = f"ended at t = {st.t:.1f} s"
        d = self.distance_to_goal
        if d is None:
            text = f"{head} at ({st.y[0]:.2f}, {st.y[1]:.2f}) (no goal)"
        elif self.reached is not None:
            t_r, e = self.reached
            text = (
                f"{head}: reached the goal at t = {t_r:.1f} s (error {e:.3f}), now {d:.3f} from it"
            )
        else:
            text = f"{head}, {d:.2f} from the goal (never within {GOAL_TOLERANCE:g})"
        text = f"{text}. {caveat}" if caveat else text
        if self.scenario.others:
            text = f"{text}  \n{self.fleet_summary()}"
        return f"{text}  \n{self.compare_text(ended=True)}" if self.ghosts else text

    def fleet_summary(self) -> str:
        """How many of the fleet reached their goals (and how far the others ended from
        theirs), and the closest approach of two vehicles over the run, from the run's
        record (all vehicles are recorded at the same times)."""
        s = self.scenario
        goals = [s.goal(), *(o.goal for o in s.others)]
        rows = [r.rows() for r in self.run_records]
        n = min(len(r) for r in rows)
        if n == 0 or len(rows) != len(goals):
            return ""
        xy = np.stack([r[:n, 1:3] for r in rows])  # (vehicles, times, 2)
        missed = []
        for k, goal in enumerate(goals):
            if goal is None:
                continue
            d = np.hypot(xy[k, :, 0] - goal[0], xy[k, :, 1] - goal[1])
            if not d.min() < GOAL_TOLERANCE:
                missed.append(f"vehicle {k + 1} ended {d[-1]:.2f} from it")
        with_goal = sum(g is not None for g in goals)
        text = f"fleet: {with_goal - len(missed)} of {with_goal} reached their goals"
        if missed:
            text += f" ({'; '.join(missed[:4])}{'; ...' if len(missed) > 4 else ''})"
        closest = (math.inf, 0, 0, 0)  # (distance, i, j, row), pair by pair (20 vehicles: 190)
        for i in range(len(xy)):
            for j in range(i + 1, len(xy)):
                d = np.hypot(*(xy[i] - xy[j]).T)
                k = int(np.argmin(d))
                closest = min(closest, (float(d[k]), i, j, k))
        gap, i, j, k = closest
        return (
            f"{text}; closest approach {gap:.2f} m, vehicles {i + 1} and {j + 1} at "
            f"t = {rows[0][k, 0]:.1f} s (keep-out radius {s.separation.radius:g})"
        )

    def compare_text(self, ended: bool = False) -> str:
        """A line per ghost: which reached the goal first, and how far apart they are (ended)."""
        return compare_text(self.stepper, self.reached, self.ghosts, self.scenario.goal(), ended)

    def actual_speed(self) -> float:
        w = sum(a for a, _ in self._speed_window)
        return sum(b for _, b in self._speed_window) / w if w > 0 else 0.0

    def reset_clock(self) -> None:
        self._speed_window.clear()

    # -- records -------------------------------------------------------------------------------
    def record(self) -> None:
        """Append the state now to the trail and (when due) to the record."""
        st = self.stepper
        vehicle = self.scenario.vehicle
        n = vehicle.n
        q = st.y[:n]
        if moved_enough(self.trail, q):
            self.trail.append(q[:2])  # only where it moved: a vehicle at rest keeps its trail
        for g in self.ghosts:
            if moved_enough(g.trail, g.q):
                g.trail.append(g.q[:2])
        w = self._spin_window
        w.append((st.t, float(q[2]), float(q[0]), float(q[1])))
        while w[-1][0] - w[0][0] > SPIN_TIME:
            w.popleft()
        if len(self.run_records) != len(self.steppers):  # the fleet changed under a carry-on
            width = len(self.columns())
            self.run_records = [RunRecord(width, self.record_capacity) for _ in self.steppers]
        if self.run_records[0].due(st.t):
            for rec, s in zip(self.run_records, self.steppers, strict=True):
                rec.append(self._row(vehicle, s))
            for g in self.ghosts:
                g.record.append(self._row(g.scenario.vehicle, g.stepper))

    @staticmethod
    def _row(vehicle, st: Stepper) -> list[float]:
        n = vehicle.n
        q, qd = st.y[:n], st.y[n:]
        surface = st.controller.surface
        E = float(total_energy(vehicle, surface, q, qd))
        if isinstance(vehicle, RollingDisk):
            W = float(rolling_energy(vehicle, surface, q, qd))
        else:
            W = float("nan")
        return [st.t, *st.y, *st.torques(), E, W]

    def check_stuck(self) -> str | None:
        """A message once the vehicle makes no progress toward its goal: stopped away from it
        for STUCK_TIME, or (rocking, circling) no nearer it by STALL_SHARE of the distance for
        STALL_TIME; it names the terms of V* that hold it there (:func:`why_stuck`)."""
        st = self.stepper
        n = self.scenario.vehicle.n
        q, qd = st.y[:n], st.y[n:]
        goal = self.scenario.goal()
        last_phase = st.phase == len(st.strategy.phases) - 1
        d = math.hypot(q[0] - goal[0], q[1] - goal[1]) if goal is not None else 0.0
        if goal is None or not last_phase or d <= 0.05:
            self._still_since, self._best, self.stuck = None, None, False
            self.stuck_at = None
            return None
        moving = math.hypot(qd[0], qd[1]) > STUCK_SPEED or abs(qd[2]) > STUCK_SPEED
        if moving:
            self._still_since = None
        elif self._still_since is None:
            self._still_since = st.t
        if self._best is None or d < self._best[0] * (1.0 - STALL_SHARE):
            self._best, self._around = (d, st.t), [0.0, 0.0, 0]
        a = self._around  # where it has been since: rocking about a point, or creeping
        a[0], a[1], a[2] = a[0] + float(q[0]), a[1] + float(q[1]), a[2] + 1
        stopped = self._still_since is not None and st.t - self._still_since >= STUCK_TIME
        stalled = st.t - self._best[1] >= STALL_TIME and cancels(
            st.controller.surface, a[0] / a[2], a[1] / a[2]
        )
        if not (stopped or stalled):
            self.stuck, self.stuck_at = False, None
            return None
        if self.stuck:
            return None
        self.stuck, self.stuck_at = True, (float(q[0]), float(q[1]))
        why = why_stuck(st.controller.surface, float(q[0]), float(q[1]), goal)
        return (
            f"stuck ({'stopped' if stopped else 'no nearer'}) in a local minimum or saddle of "
            f"V* at ({q[0]:.2f}, {q[1]:.2f}), {d:.1f} from the goal: "
            + (why or "move or remove an obstacle, or set another start")
        )


class BlowUp(RuntimeError):
    """The integration blew up; the message says when, why, and the likely cause."""
