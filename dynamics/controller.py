"""The virtual-surface controller as an object for any plant: ``tau = ctl(t, q, qdot)``.

A :class:`Controller` holds a vehicle's strategy (its phases, section 6.5) and the phase it is
in. Each call is shown the plant's state: it first enters the next phase for as long as the
phase's switch holds on that state (one-way, as the live loop checks after each step), then
returns the phase's torques, (6.2.7) with τ* of (6.4.2) or the phase's heading law, and the
Rayleigh dissipation. The torques come from the compiled loop's kernel where it writes the
strategy and is ready (:mod:`dynamics.compiled`), else from the reference
:class:`dynamics.control.VirtualSurfaceController`; the two agree to rounding.

The same object keeps the phase of :func:`dynamics.simulate.simulate`, the live
:class:`dynamics.simulate.Stepper` and each member of a :class:`dynamics.fleet.Fleet`. Outside
them (MuJoCo, a real robot) it is the whole controller::

    ctl = Controller(scenario)          # or Controller(vehicle, strategy)
    tau = ctl(t, q, qdot)               # every control period
    ctl.phase_name, ctl.switches        # where it is, and when it switched
    ctl.reset()                         # back to the first phase

It reads of q̇ only the rates of the base variables (the disk's θ̇, φ̇; the robot's ψ̇_R, ψ̇_L,
its wheels' rates), as the closed loop on D does; a plant that slips a little off D is read by
its wheels.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dynamics import compiled
from dynamics.control import VirtualSurfaceController
from dynamics.loop_tables import ROWS, column
from dynamics.vehicles import RollingDisk

ENGINES = ("compiled", "reference")
ENGINE = "compiled"
"""The engine a :class:`Controller` (and so a :class:`dynamics.simulate.Stepper`) takes unless
told (``engine="reference"`` runs it on the reference path, as ``--engine reference`` does on
the command line)."""


def controllers(vehicle, strategy) -> list[VirtualSurfaceController]:
    """The reference controller of each of ``strategy``'s phases."""
    return [
        VirtualSurfaceController(vehicle, p.surface, p.gains, heading=p.heading)
        for p in strategy.phases
    ]


class Controller:
    """A strategy's controller for any plant, with its own phase and switches.

    ``Controller(scenario)`` takes a scenario's vehicle and strategy (anything with
    ``vehicle`` and ``strategy_object()``, as :class:`app.scenario.Scenario`);
    ``Controller(vehicle, strategy)`` takes them directly. ``engine`` is "compiled" (the
    compiled kernel's torques where it writes the strategy, the reference's until it is ready)
    or "reference"; None takes :data:`ENGINE`.
    """

    def __init__(self, vehicle, strategy=None, *, engine: str | None = None, phase: int = 0):
        if strategy is None:
            if not hasattr(vehicle, "strategy_object"):
                raise TypeError(
                    "Controller(scenario) or Controller(vehicle, strategy): "
                    f"got {type(vehicle).__name__} and no strategy"
                )
            vehicle, strategy = vehicle.vehicle, vehicle.strategy_object()
        engine = ENGINE if engine is None else engine
        if engine not in ENGINES:
            raise ValueError(f"Controller.engine = {engine!r}: must be one of {ENGINES}")
        self.vehicle, self.strategy, self.engine = vehicle, strategy, engine
        self.controllers = controllers(vehicle, strategy)
        """The reference controller of each phase (:class:`VirtualSurfaceController`)."""
        self.law = compiled.law_for(vehicle, strategy) if engine == "compiled" else None
        """The compiled loop's tables of this strategy (None: it runs on the reference)."""
        self._warm: NDArray | None = None
        self._lane = np.zeros(1, dtype=np.int64)
        self._phase = np.zeros(1, dtype=np.int64)
        self._b = np.zeros((ROWS, 1))
        self._out = np.empty((2, 1))
        self._disk = isinstance(vehicle, RollingDisk)
        self._key: tuple = ()
        self.reset(phase)

    def reset(self, phase: int = 0) -> None:
        """Back to ``phase`` (the first by default), with no switches recorded."""
        if not 0 <= phase < len(self.strategy.phases):
            raise ValueError(
                f"Controller.phase = {phase!r}: the strategy has phases 0.."
                f"{len(self.strategy.phases) - 1}"
            )
        self.phase = int(phase)
        self.switches: list[tuple[float, str]] = []
        """(t, name of the phase that starts) for every switch, in order."""
        self.switch_points: list[tuple[float, float]] = []
        """(x, y) where each switch happened."""
        if self.law is not None:
            self._warm = self.law.warm_starts(1)

    @property
    def phase_name(self) -> str:
        return self.strategy.phases[self.phase].name

    @property
    def controller(self) -> VirtualSurfaceController:
        """The reference controller of the phase now."""
        return self.controllers[self.phase]

    def switch_function(self, phase: int | None = None):
        """g(q, q̇) whose rise ends ``phase`` (the phase now by default); None for the last."""
        return self.strategy.switch_function(self.phase if phase is None else phase)

    def due(self, q: NDArray, qdot: NDArray) -> bool:
        """Whether the phase now ends at the state (q, q̇): its switch holds there (the
        compiled kernel's switch where it steps, else the strategy's g)."""
        law = self.law
        if law is not None and self._fast(q):
            z = self._load(q, qdot)
            return compiled.switch_at(law, int(law.first[0]) + self.phase, z) > 0
        g = self.switch_function()
        return g is not None and bool(g(q, qdot) > 0)

    def _fast(self, q) -> bool:
        """Whether the compiled kernel gives the torques and switches at a state q."""
        return self.law is not None and np.ndim(q) == 1 and compiled.prepare(True)

    def _load(self, q, qdot) -> NDArray:
        """The kernel's state column of (q, q̇), kept for the torques at the same state."""
        key = (*q.tolist(), *qdot.tolist())
        if key != self._key:
            self._key = key
            self._b[:, 0] = column(self._disk, list(key))
        return self._b[:, 0]

    def enter_next(self, t: float, where: tuple[float, float]) -> None:
        """Enter the next phase at time t, at the point ``where`` (x, y)."""
        self.phase += 1
        self.switches.append((float(t), self.phase_name))
        self.switch_points.append((float(where[0]), float(where[1])))

    def observe(self, t: float, q: NDArray, qdot: NDArray) -> bool:
        """Enter the next phase while the switch of the phase now holds at (q, q̇); whether it
        switched."""
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        switched = False
        while self.due(q, qdot):
            self.enter_next(t, (q[0], q[1]))
            switched = True
        return switched

    def torques(self, q: NDArray, qdot: NDArray) -> NDArray:
        """The phase's torques at (q, q̇), with no switch: (k,) for one state; the reference's
        for a batch of states (..., n)."""
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        law, warm = self.law, self._warm
        if law is not None and warm is not None and self._fast(q):
            self._load(q, qdot)
            self._phase[0] = law.first[0] + self.phase
            compiled.torques_into(law, warm, self._b, self._phase, self._lane, self._out)
            return self._out[:, 0].copy()
        return self.controller.torques(q, qdot)

    def __call__(self, t: float, q: NDArray, qdot: NDArray) -> NDArray:
        """The torques at time t for the plant's state (q, q̇), after any switch it shows."""
        self.observe(t, q, qdot)
        return self.torques(q, qdot)

    @property
    def loop(self) -> str:
        """Which torques it gives: "compiled", "reference", or "reference (compiling)"."""
        if self.law is None:
            return "reference"
        return "compiled" if compiled.ready() else "reference (compiling)"
