"""Ghost runs: copies of the vehicle from the same start, under another strategy, other gains or
on the other vehicle, stepped together with it on the same surface terms (alone: no other
vehicles or movers), each with its own record and trail, so that two runs can be compared.

:class:`app.live.simulation.Simulation` owns the ghosts and steps them with the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from numpy.typing import NDArray

from app.live.history import RunRecord, reached_goal
from app.live.snapshot import RingBuffer
from app.scenario.model import Scenario
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, Stepper

GHOST_COLOURS = ((105, 105, 105), (0, 170, 200), (230, 90, 160), (140, 90, 50))
"""Ghost k's colour is GHOST_COLOURS[k % 4] (in the app, its plots and a video): grey first,
unlike the trail (orange), the heading (blue), the force (magenta) and the goal (yellow)."""


def ghost_colour(k: int) -> tuple[int, int, int]:
    return GHOST_COLOURS[k % len(GHOST_COLOURS)]


def ghost_hex(k: int) -> str:
    return "#{:02x}{:02x}{:02x}".format(*ghost_colour(k))


def compare_text(stepper, reached, ghosts, goal, ended: bool = False) -> str:
    """A line per ghost: which reached the goal first, and how far apart they are (ended)."""
    lines = []
    me = "the vehicle"
    for g in ghosts:
        name = repr(g.label)
        a, b = reached, g.reached
        if a and b:
            first, other = (me, name) if a[0] <= b[0] else (name, me)
            who = f"{first} reached the goal first ({min(a[0], b[0]):.1f} s; {other} at "
            who += f"{max(a[0], b[0]):.1f} s)"
        elif a:
            who = f"{me} reached the goal at {a[0]:.1f} s, {name} has not"
        elif b:
            who = f"{name} reached the goal at {b[0]:.1f} s, {me} has not"
        elif goal is None:
            who = "no goal to reach"
        else:
            who = "neither has reached the goal"
        y, q = stepper.y, g.q
        gap = math.hypot(y[0] - q[0], y[1] - q[1])
        apart = f"{'ended ' if ended else ''}{gap:.2f} m apart"
        lines.append(f"vs ghost {name}: {who}; {apart}" + (f"; {g.stopped}" if g.stopped else ""))
    return "  \n".join(lines)


@dataclass
class Ghost:
    """One ghost run: its scenario (see :meth:`Scenario.ghost`), stepper, record and trail."""

    label: str
    scenario: Scenario
    stepper: Stepper
    record: RunRecord
    trail: RingBuffer
    reached: tuple[float, float] | None = None
    """(t, distance) when it first came within GOAL_TOLERANCE of its goal."""
    stopped: str = ""
    """Why it stopped (it blew up), else empty: a stopped ghost stays where it was."""
    spec: object = field(default=None)

    @classmethod
    def start(
        cls, scenario: Scenario, k: int, width: int, capacity: int, y=None, t: float = 0.0
    ) -> Ghost:
        """Ghost ``k`` of ``scenario`` from its start (or from state ``y`` at time ``t``)."""
        s = scenario.ghost(k)
        y0 = s.initial_state() if y is None else y
        stepper = Stepper(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT, t=t)
        return cls(
            scenario.ghosts[k].label,
            s,
            stepper,
            RunRecord(width, capacity),
            RingBuffer(2, 600),
            spec=scenario.ghosts[k],
        )

    def carried_on(self, scenario: Scenario, k: int) -> Ghost:
        """The same ghost on an edited ``scenario``: its state, phase and switches roll on."""
        old = self.stepper
        return self.resumed(scenario, k, old.y.copy(), old.t, old.phase, keep=True)

    def resumed(
        self, scenario: Scenario, k: int, y, t: float, phase: int, keep: bool = False
    ) -> Ghost:
        """The ghost on ``scenario`` from state ``y`` at time ``t`` in ``phase`` (its first
        ``phase`` switches kept); what it reached or why it stopped after ``t`` is forgotten
        (unless ``keep``)."""
        s = scenario.ghost(k)
        old = self.stepper
        st = Stepper(s.vehicle, s.strategy_object(), y, dt=old.dt, t=t)
        st.phase = min(phase, len(st.strategy.phases) - 1)
        st.switches, st.switch_points = list(old.switches[:phase]), list(old.switch_points[:phase])
        reached = self.reached if keep or (self.reached and self.reached[0] <= t) else None
        return Ghost(
            self.label,
            s,
            st,
            self.record,
            self.trail,
            reached,
            self.stopped if keep else "",
            self.spec,
        )

    def step(self) -> None:
        """One step, unless it stopped; a blow-up stops it (the vehicle goes on)."""
        if self.stopped:
            return
        try:
            self.stepper.step()
        except BlowUpError as exc:
            self.stopped = f"ghost {self.label!r} blew up at t = {exc.t:.3f} s ({exc.reason})"
        if self.reached is None:
            d = reached_goal(self.stepper, self.scenario.goal())
            if d is not None:
                self.reached = (self.stepper.t, d)

    @property
    def q(self) -> NDArray:
        return self.stepper.y[: self.scenario.vehicle.n]
