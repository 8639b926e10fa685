"""Closed-loop runs of a vehicle under a strategy: accurate (adaptive, with events) and live.

:func:`simulate` samples the trajectory at t = k·dt exactly, from scipy's adaptive integrator,
with each phase switch located by event detection. :class:`Stepper` advances the same closed
loop by fixed RK4 steps for the live app, checking the switch after every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynamics import compiled, engine
from dynamics.control import VirtualSurfaceController
from dynamics.fastloop import DiskLoop, RobotLoop
from dynamics.integrate import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    MAX_ABS,
    BlowUpError,
    rk4_step,
    solve,
    vehicle_rhs,
)
from dynamics.strategies import Strategy
from dynamics.vehicles import RollingDisk, TwoWheeledRobot, Vehicle


@dataclass(frozen=True)
class Trajectory:
    """A sampled closed-loop run."""

    vehicle: Vehicle
    t: NDArray
    """Sample times (N,), exactly k·dt."""
    y: NDArray
    """States (N, 2n): q then q̇."""
    tau: NDArray
    """Torques (N, k) applied at each sample."""
    phase: NDArray
    """Index of the strategy phase at each sample (N,)."""
    switches: tuple[tuple[float, str], ...] = ()
    """(time, name of the phase that starts) for every switch."""

    @property
    def q(self) -> NDArray:
        return self.y[:, : self.vehicle.n]

    @property
    def qdot(self) -> NDArray:
        return self.y[:, self.vehicle.n :]

    def header(self) -> list[str]:
        names = list(self.vehicle.coordinates)
        return ["t", *names, *(f"{c}dot" for c in names), *self.vehicle.torques]

    def table(self) -> NDArray:
        return np.column_stack([self.t, self.y, self.tau])

    def constraint_residual(self) -> NDArray:
        omega = np.array([self.vehicle.constraints(q) for q in self.q])
        return np.linalg.norm(np.einsum("naj,nj->na", omega, self.qdot), axis=1)


def controllers(vehicle, strategy) -> list[VirtualSurfaceController]:
    return [
        VirtualSurfaceController(vehicle, p.surface, p.gains, heading=p.heading)
        for p in strategy.phases
    ]


def simulate(
    vehicle,
    strategy,
    y0: NDArray,
    t_end: float = 20.0,
    sample_dt: float = 0.01,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> Trajectory:
    """Run the closed loop from y0 to t_end; samples at t = k·sample_dt for k = 0..⌊t_end/dt⌋."""
    n_samples = int(np.floor(t_end / sample_dt + 1e-9)) + 1
    t_samples = np.arange(n_samples) * sample_dt
    ctrls = controllers(vehicle, strategy)
    ts, ys, taus, phases = [], [], [], []
    switches: list[tuple[float, str]] = []
    t0, y = 0.0, np.asarray(y0, dtype=float)
    n = vehicle.n
    phase = 0
    last_sample = -np.inf
    while True:
        ctrl = ctrls[phase]
        g = strategy.switch_function(phase)
        events = None
        if g is not None:
            if g(y[:n], y[n:]) > 0:  # already met when the phase starts: switch now
                phase += 1
                switches.append((t0, strategy.phases[phase].name))
                continue

            def event(t, yy, g=g):
                return g(yy[:n], yy[n:])

            event.terminal = True  # type: ignore[attr-defined]
            event.direction = 1.0  # type: ignore[attr-defined]
            events = [event]
        t_eval = t_samples[(t_samples >= t0) & (t_samples > last_sample)]
        if t_end > t0:
            sol = solve(
                vehicle_rhs(vehicle, ctrl),
                (t0, t_end),
                y,
                t_eval=t_eval,
                events=events,
                rtol=rtol,
                atol=atol,
            )
            ts.append(sol.t)
            ys.append(sol.y)
            taus.append(ctrl.torques(sol.y[:, :n], sol.y[:, n:]) if len(sol.t) else sol.y[:, :0])
            phases.append(np.full(len(sol.t), phase))
            if len(sol.t):
                last_sample = sol.t[-1]
        if events is None or t_end <= t0 or not sol.terminated:
            break
        t0 = float(sol.t_events[0][0])
        y = sol.y_events[0][0]
        phase += 1
        switches.append((t0, strategy.phases[phase].name))
    k = vehicle.input_matrix().shape[1]
    return Trajectory(
        vehicle=vehicle,
        t=np.concatenate(ts) if ts else np.zeros(0),
        y=np.concatenate(ys) if ys else np.zeros((0, 2 * n)),
        tau=np.concatenate(taus) if taus else np.zeros((0, k)),
        phase=np.concatenate(phases).astype(int) if phases else np.zeros(0, dtype=int),
        switches=tuple(switches),
    )


def simulate_fixed(
    vehicle,
    strategy,
    y0: NDArray,
    t_end: float = 20.0,
    sample_dt: float = 0.01,
    max_dt: float = 0.005,
) -> Trajectory:
    """The same run by fixed RK4 steps (the live integrator), sampled at t = k·sample_dt.

    For right-hand sides the adaptive integrator cannot step across, such as the closest-point
    jump where a path crosses itself.
    """
    per = max(1, math.ceil(sample_dt / max_dt - 1e-9))
    st = Stepper(vehicle, strategy, y0, dt=sample_dt / per)
    n_samples = int(np.floor(t_end / sample_dt + 1e-9)) + 1
    ys, taus, phases = [st.y.copy()], [st.torques()], [st.phase]
    for _ in range(n_samples - 1):
        st.step(per)
        ys.append(st.y.copy())
        taus.append(st.torques())
        phases.append(st.phase)
    return Trajectory(
        vehicle,
        np.arange(n_samples) * sample_dt,
        np.array(ys),
        np.array(taus),
        np.array(phases),
        tuple(st.switches),
    )


ENGINES = ("compiled", "reference")
ENGINE = "compiled"
"""The engine a :class:`Stepper` takes unless told (``Stepper(..., engine="reference")``
runs one on the reference path; a command-line flag for it is still to come)."""

LIVE_DT = 0.01
"""The live loop's RK4 step (s): within 1e-6 of a tight adaptive solve over 20 s on the report's
scenarios and the demo (10x smaller than that on ``line``), and a 1000x-real-time budget."""


def fast_loop(vehicle: Vehicle, c: VirtualSurfaceController) -> DiskLoop | RobotLoop | None:
    """The plain-float closed loop for ``vehicle`` under ``c``, when there is one: the disk's
    closed form, the robot's matching (6.2.7) in closed form; None for anything else."""
    if not hasattr(c.surface, "gradient_at"):
        return None
    if isinstance(vehicle, RollingDisk) and c.resolved_method == "closed":
        return DiskLoop(vehicle, c.surface.gradient_at, c.gains, c.heading)
    if isinstance(vehicle, TwoWheeledRobot) and c.resolved_method == "matching":
        return RobotLoop(vehicle, c.surface.gradient_at, c.gains, c.heading)
    return None


@dataclass
class Stepper:
    """Fixed-step RK4 of the closed loop for the live app, with latched phase switching.

    After each step the velocity is put back onto D (P_D q̇), which keeps the constraint
    residual at rounding level for any step size. The disk under the closed-form controller
    takes the plain-float path of :mod:`dynamics.fastloop`; a step that would leave the state
    non-finite or past ``MAX_ABS`` raises :class:`BlowUpError` and leaves the state as it was.
    """

    vehicle: Vehicle
    strategy: Strategy
    y: NDArray
    dt: float = LIVE_DT
    t: float = 0.0
    phase: int = 0
    switches: list = field(default_factory=list)
    """(time, name of the phase that starts) for every switch."""
    switch_points: list = field(default_factory=list)
    """(x, y) where each switch happened, for markers."""
    engine: str = field(default_factory=lambda: ENGINE)
    """"compiled": steps by :mod:`dynamics.compiled` where it writes the strategy (else as
    "reference"); "reference": the generic engine (or its plain-float closed form), for
    checking. :data:`ENGINE` is the default."""

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"Stepper.engine = {self.engine!r}: must be one of {ENGINES}")
        self.y = np.array(self.y, dtype=float)
        self._law = (
            compiled.law_for(self.vehicle, self.strategy) if self.engine == "compiled" else None
        )
        self._compiled: compiled.Engine | None = None
        self._left: tuple = ()
        """(y, t, phase) as the compiled loop left them: unless they were set since, it goes on
        from its own state (no conversion)."""
        self._ctrls = controllers(self.vehicle, self.strategy)
        self._rhs = [vehicle_rhs(self.vehicle, c) for c in self._ctrls]
        self._fast = [fast_loop(self.vehicle, c) for c in self._ctrls]
        self._plain = [
            f is not None and self.strategy.switch_function(k) is None
            for k, f in enumerate(self._fast)
        ]
        """By phase: closed form and no switch to watch (the tight loop of :meth:`step`)."""
        self._check_switch()

    def use_generic(self) -> None:
        """Step by the generic engine from now on (numpy RK4 of its rates, P_D after each
        step) instead of the plain-float loop: the baseline the benchmarks and tests compare."""
        self._fast = [None] * len(self._fast)
        self._plain = [False] * len(self._plain)
        self._law = None

    @property
    def loop(self) -> str:
        """Which closed loop steps this run: "compiled", "reference", or "reference
        (compiling)" while the compiled one is being prepared."""
        if self._law is None:
            return "reference"
        return "compiled" if compiled.ready() else "reference (compiling)"

    @property
    def controller(self) -> VirtualSurfaceController:
        return self._ctrls[self.phase]

    def _check_switch(self) -> None:
        n = self.vehicle.n
        g = self.strategy.switch_function(self.phase)
        while g is not None and g(self.y[:n], self.y[n:]) > 0:
            self.phase += 1
            self.switches.append((self.t, self.strategy.phases[self.phase].name))
            self.switch_points.append((float(self.y[0]), float(self.y[1])))
            g = self.strategy.switch_function(self.phase)

    def _advance(self, y: NDArray | list[float], h: float) -> NDArray | list[float]:
        fast = self._fast[self.phase]
        if fast is not None:
            out = fast.step(y, h)  # plain floats in and out: no numpy call per step
            if not sum(map(abs, out)) <= MAX_ABS:  # NaN fails this too; then look closer
                if not all(map(math.isfinite, out)):
                    raise BlowUpError(self.t + h, np.array(y), "non-finite state")
                if max(map(abs, out)) > MAX_ABS:
                    raise BlowUpError(self.t + h, np.array(y), f"|state| exceeded {MAX_ABS:g}")
            return out
        n = self.vehicle.n
        y = np.asarray(y, dtype=float)
        new = rk4_step(self._rhs[self.phase], self.t, y, h)
        new[n:] = engine.project_velocity(self.vehicle, new[:n], new[n:])
        if not np.all(np.isfinite(new)):
            raise BlowUpError(self.t + h, y, "non-finite state")
        if np.max(np.abs(new)) > MAX_ABS:
            raise BlowUpError(self.t + h, y, f"|state| exceeded {MAX_ABS:g}")
        return new

    def step(self, count: int = 1) -> None:
        """Advance ``count`` steps; a switch inside a step is located by bisection on its time.

        Under a closed form the steps run in plain floats (no numpy call per step), watching
        the phase's switch in plain floats too (:attr:`Switch.of_floats`) where it has them; the
        step in which it fires is taken again with the switch located.
        """
        if self._law is not None and count > 0 and compiled.prepare(background=True):
            self._step_compiled(count)
            return
        left = count
        while left > 0:
            fast = self._fast[self.phase]
            if self._plain[self.phase]:  # one phase, closed form: the tight loop
                self._run_floats(left, None)
                return
            g = self.strategy.switch_function(self.phase)
            watch = getattr(g, "of_floats", None)
            if fast is not None and watch is not None:
                left -= self._run_floats(left, watch)
                if left == 0:
                    return
            self._step_locating_switch()
            left -= 1

    def _step_compiled(self, count: int) -> None:
        """``count`` steps of the compiled loop from the state, time and phase now (whoever set
        them last); a step that would blow up is taken again here, which raises."""
        law = self._law
        assert law is not None
        eng = self._compiled
        if eng is None:
            eng = self._compiled = compiled.Engine(self.vehicle, law, self.y[None, :], self.dt)
        left = self._left
        if left != (self.y.tolist(), self.t, self.phase):
            eng.load(self.y, self.t, self.phase)  # set since: go on from there
        phase = self.phase
        eng.advance(count)
        if eng.phase[0] != phase:
            for p in range(phase + 1, int(eng.phase[0]) + 1):
                t, x, y = eng.switch_t[0, p]
                self.switches.append((float(t), self.strategy.phases[p].name))
                self.switch_points.append((float(x), float(y)))
            self.phase = int(eng.phase[0])
        self.y = eng.y1()
        bad = int(eng.status[0])
        self.t = self.t + (bad - 1 if bad else count) * self.dt
        self._left = (self.y.tolist(), self.t, self.phase)
        if bad:  # the reference's step from the last good state says why, and raises
            self._law = None
            try:
                self._step_locating_switch()
            finally:
                self._law = law

    def _run_floats(self, count: int, watch) -> int:
        """Up to ``count`` plain-float steps, stopping before one at whose end ``watch`` (the
        switch, if any) fires; returns the number taken."""
        y, t, f, h, n = self.y.tolist(), self.t, self._advance, self.dt, self.vehicle.n
        taken = 0
        try:
            while taken < count:
                self.t = t
                new = f(y, h)
                if watch is not None and watch(new, n) > 0:
                    break
                y, t, taken = new, t + h, taken + 1
        finally:
            self.y = np.array(y)
            self.t = t
        return taken

    def _step_locating_switch(self) -> None:
        """One step; if the phase's switch fires in it, its time is located by bisection, the
        next phase entered there and the step completed in it."""
        n = self.vehicle.n
        t0, y0 = self.t, self.y
        y = np.asarray(self._advance(y0, self.dt))
        g = self.strategy.switch_function(self.phase)
        if g is not None and g(y[:n], y[n:]) > 0:
            lo, hi = 0.0, self.dt
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                ym = np.asarray(self._advance(y0, mid))
                lo, hi = (lo, mid) if g(ym[:n], ym[n:]) > 0 else (mid, hi)
            self.y, self.t = np.asarray(self._advance(y0, hi)), t0 + hi
            self._check_switch()  # enters the next phase at the located time
            y = np.asarray(self._advance(self.y, self.dt - hi))
        self.y, self.t = y, t0 + self.dt
        self._check_switch()

    def torques(self) -> NDArray:
        n = self.vehicle.n
        return self.controller.torques(self.y[:n], self.y[n:])
