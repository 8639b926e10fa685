"""The running simulation: steps in real time, a record of it, and what went wrong when it did.

:class:`Simulation` owns the vehicle's :class:`~dynamics.simulate.Stepper` (or the
:class:`~dynamics.fleet.Fleet` when the scenario has more vehicles or movers), the trail and the
plotted history, the pacing against the wall clock, and the detection of a vehicle that stopped
away from its goal. It knows nothing of locks or GUIs: :class:`app.live.state.AppState` calls it
under its lock.
"""

from __future__ import annotations

import math
import time
from collections import deque

from numpy.typing import NDArray

from app.live.snapshot import RingBuffer
from app.scenario.model import Scenario
from dynamics.control import rolling_energy, total_energy
from dynamics.fleet import Fleet
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, Stepper
from dynamics.strategies import Strategy
from dynamics.vehicles import RollingDisk
from surfaces.moving import MovingBarriers

DT = LIVE_DT
"""The live integrator's step in seconds (RK4; within 1e-6 of a tight adaptive run)."""
PLOT_COLUMNS = ("t", "x", "y", "theta", "q4", "tau_1", "tau_2", "E", "W")
"""The history's columns: time, x, y, θ, the fourth coordinate (φ or ψ_R), both torques, the
total energy V* + kinetic and the disk's rolling energy W (NaN for other vehicles)."""
STUCK_SPEED = 1e-3
STUCK_TIME = 2.0


def run_for(
    scenario: Scenario, strategy: Strategy, y: NDArray, others_y=None, t: float = 0.0
) -> tuple[Stepper, Fleet | None]:
    """(the vehicle's stepper, the fleet or None): a fleet when there are others or movers."""
    if not scenario.is_fleet:
        return Stepper(scenario.vehicle, strategy, y, dt=DT, t=t), None
    members = [(scenario.vehicle, strategy, y), *scenario.other_members()]
    if others_y is not None:
        members[1:] = [(v, g, yy) for (v, g, _), yy in zip(members[1:], others_y, strict=True)]
    fleet = Fleet(members, MovingBarriers, scenario.movers, scenario.separation, dt=DT, t=t)
    return fleet.steppers[0], fleet


def likely_cause(scenario: Scenario, strategy: Strategy) -> str:
    """What in the scenario most likely made the integration blow up, in words."""
    causes = []
    v = scenario.vehicle
    spin = getattr(v, "J_spin", getattr(v, "I_body", 1.0))
    for g in (p.gains for p in strategy.phases):
        if abs(g.K_star) / max(spin, 1e-12) > 1e4:
            causes.append(f"K* = {g.K_star:g} is large for the spin inertia {spin:g}")
        if g.a / max(spin, 1e-12) > 1e4:
            causes.append(f"a = {g.a:g} is large for the spin inertia {spin:g}")
    for o in scenario.surface().obstacles:
        if abs(o.alpha) / o.beta > 1e3:
            causes.append(f"an obstacle with alpha = {o.alpha:g}, beta = {o.beta:g} is very steep")
            break
    return "; ".join(causes) or "a gain or a surface too steep for the step"


class Simulation:
    """One run of a scenario: stepped, recorded, paced against the wall clock."""

    def __init__(self, *, trail_length: int = 600, history_length: int = 1200):
        """Empty until :meth:`start` gives it a scenario."""
        self.trail = RingBuffer(2, trail_length)
        self.history = RingBuffer(len(PLOT_COLUMNS), history_length)
        self._speed_window: deque = deque(maxlen=60)
        self._carry = 0.0
        self._still_since: float | None = None
        self.stuck = False
        self.scenario: Scenario
        self.stepper: Stepper
        self.fleet: Fleet | None = None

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
        self.scenario, self.stepper, self.fleet = scenario, stepper, fleet

    def restart(self, scenario: Scenario, strategy: Strategy) -> None:
        """On ``scenario`` from its start state (buffers cleared)."""
        self.stepper, self.fleet = run_for(scenario, strategy, scenario.initial_state())
        self.scenario = scenario
        self.clear()

    def clear(self) -> None:
        self.trail.clear()
        self.history.clear()
        self._carry = 0.0
        self._speed_window.clear()

    # -- stepping ------------------------------------------------------------------------------
    @property
    def phase_surface(self):
        """The surface of the phase the vehicle is in now."""
        st = self.stepper
        return st.strategy.phases[st.phase].surface

    def run_steps(self, n: int) -> tuple[int, str | None]:
        """Up to ``n`` steps: (steps done, a message when a phase switched or it blew up).

        A blow-up leaves the state as it was before the failing step and raises nothing.
        """
        done, message = 0, None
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
                    message = f"switched to {name} at t = {t:.3f} s"
                    phase = self.stepper.phase
        except BlowUpError as exc:
            cause = likely_cause(self.scenario, self.stepper.strategy)
            raise BlowUp(
                f"paused: the simulation blew up at t = {exc.t:.3f} s ({exc.reason}); likely "
                f"cause: {cause}. Change it and press reset."
            ) from exc
        return done, message

    def advance(self, wall_dt: float, speed: float, budget: float = 0.02) -> str | None:
        """Advance by wall_dt × speed of simulated time (at most ``budget`` s of compute).

        Behind the clock, the backlog is dropped, not piled up. Returns a message (a switch, or
        a stuck vehicle) or None; raises :class:`BlowUp`.
        """
        self._carry += wall_dt * speed
        n = int(self._carry / DT)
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
        return self.check_stuck() or message

    def actual_speed(self) -> float:
        w = sum(a for a, _ in self._speed_window)
        return sum(b for _, b in self._speed_window) / w if w > 0 else 0.0

    def reset_clock(self) -> None:
        self._speed_window.clear()

    # -- records -------------------------------------------------------------------------------
    def record(self) -> None:
        """Append the state now to the trail and the history."""
        st = self.stepper
        vehicle = self.scenario.vehicle
        n = vehicle.n
        q, qd = st.y[:n], st.y[n:]
        self.trail.append(q[:2])
        surface = st.controller.surface
        tau = st.torques()
        E = float(total_energy(vehicle, surface, q, qd))
        if isinstance(vehicle, RollingDisk):
            W = float(rolling_energy(vehicle, surface, q, qd))
        else:
            W = float("nan")
        self.history.append([st.t, q[0], q[1], q[2], q[3], tau[0], tau[1], E, W])

    def check_stuck(self) -> str | None:
        """A message once the vehicle has stopped away from its goal (a minimum or saddle)."""
        st = self.stepper
        n = self.scenario.vehicle.n
        q, qd = st.y[:n], st.y[n:]
        moving = math.hypot(qd[0], qd[1]) > STUCK_SPEED or abs(qd[2]) > STUCK_SPEED
        goal = self.scenario.goal()
        far = goal is not None and math.hypot(q[0] - goal[0], q[1] - goal[1]) > 0.05
        last_phase = st.phase == len(st.strategy.phases) - 1
        if moving or not far or not last_phase or goal is None:
            self._still_since = None
            self.stuck = False
            return None
        if self._still_since is None:
            self._still_since = st.t
        if not self.stuck and st.t - self._still_since >= STUCK_TIME:
            self.stuck = True
            d = math.hypot(q[0] - goal[0], q[1] - goal[1])
            return (
                f"stuck: stopped at ({q[0]:.2f}, {q[1]:.2f}), {d:.2f} from the goal, at a local "
                "minimum or saddle of V*; move or remove an obstacle, or set another start"
            )
        return None


class BlowUp(RuntimeError):
    """The integration blew up; the message says when, why, and the likely cause."""
