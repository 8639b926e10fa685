"""Closed-loop runs of a vehicle under a strategy: accurate (adaptive, with events) and live.

:func:`simulate` samples the trajectory at t = k·dt exactly, from scipy's adaptive integrator,
with each phase switch located by event detection. :class:`Stepper` advances the same closed
loop by fixed RK4 steps for the live app, checking the switch after every step. Both keep the
phase in the strategy's :class:`dynamics.controller.Controller`. ``simulate(vehicle,
torques=f, ...)`` runs open loop. The file is long because the three runners (accurate,
open-loop, live) share the trajectory they fill and the switch rules they follow.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynamics import compiled, controller
from dynamics.control import VirtualSurfaceController
from dynamics.controller import Controller
from dynamics.controller import controllers as controllers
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
from dynamics.vehicles import Vehicle, lift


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


SWITCH_WATCH = 0.005
"""s: :func:`simulate` looks for a phase's switch at least this often inside each of its
integrator's steps (half the live loop's step), not only at the steps' ends: a switching
condition that holds for a window of 5 ms or more is found at its first rise, where the live
loop, which checks after each 10 ms step, finds it too."""


def simulate(
    vehicle,
    strategy=None,
    y0: NDArray | None = None,
    t_end: float = 20.0,
    sample_dt: float = 0.01,
    *,
    torques: Callable[[float, NDArray, NDArray], NDArray] | None = None,
    breakpoints: Sequence[float] = (),
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Run from y0 to t_end; samples at t = k·sample_dt for k = 0..⌊t_end/dt⌋.

    Closed loop: ``strategy`` (its controller's torques, each phase switch located by event
    detection). Open loop: ``torques=f`` instead, f(t, q, q̇) returning the torques (k,), with
    the integrator's steps ending exactly at each of ``breakpoints`` (where f may jump), so no
    step straddles a jump. y0 defaults to the vehicle at rest at the origin.

    ``progress(t)`` is told the integrator's time about every 0.2 s of computing (it reads
    the right-hand side's calls: the steps are the same with it or without)."""
    if (strategy is None) == (torques is None):
        raise TypeError(
            "simulate: give a strategy (closed loop) or torques=f (open loop), not both"
        )
    y0 = np.zeros(2 * vehicle.n) if y0 is None else np.asarray(y0, dtype=float)
    n_samples = int(np.floor(t_end / sample_dt + 1e-9)) + 1
    # (k·dt can pass t_end by a rounding: 3 · 0.1 > 0.3; the last sample is then t_end itself)
    t_samples = np.minimum(np.arange(n_samples) * sample_dt, t_end)
    if torques is not None:
        return _open_loop(vehicle, torques, y0, t_samples, breakpoints, rtol, atol, progress)
    if breakpoints:
        raise TypeError("simulate: breakpoints are for torques=f (a strategy's switches are found)")
    ctl = Controller(vehicle, strategy, engine="reference")
    ts, ys, taus, phases = [], [], [], []
    t0, y = 0.0, np.asarray(y0, dtype=float)
    n = vehicle.n
    last_sample = -np.inf
    while True:
        phase, ref = ctl.phase, ctl.controller
        g = ctl.switch_function()
        events = None
        if g is not None:
            if ctl.observe(t0, y[:n], y[n:]):  # already met when the phase starts: switch now
                continue

            def event(t, yy, g=g):
                return g(yy[:n], yy[n:])

            event.terminal = True  # type: ignore[attr-defined]
            event.direction = 1.0  # type: ignore[attr-defined]
            events = [event]
        t_eval = t_samples[(t_samples >= t0) & (t_samples > last_sample)]
        if t_end > t0:
            sol = solve(
                _told(vehicle_rhs(vehicle, ref), progress),
                (t0, t_end),
                y,
                t_eval=t_eval,
                events=events,
                rtol=rtol,
                atol=atol,
                watch=SWITCH_WATCH,
            )
            ts.append(sol.t)
            ys.append(sol.y)
            taus.append(ref.torques(sol.y[:, :n], sol.y[:, n:]) if len(sol.t) else sol.y[:, :0])
            phases.append(np.full(len(sol.t), phase))
            if len(sol.t):
                last_sample = sol.t[-1]
        if events is None or t_end <= t0 or not sol.terminated:
            break
        t0 = float(sol.t_events[0][0])
        y = sol.y_events[0][0]
        ctl.enter_next(t0, (y[0], y[1]))
    k = vehicle.input_matrix().shape[1]
    return Trajectory(
        vehicle=vehicle,
        t=np.concatenate(ts) if ts else np.zeros(0),
        y=np.concatenate(ys) if ys else np.zeros((0, 2 * n)),
        tau=np.concatenate(taus) if taus else np.zeros((0, k)),
        phase=np.concatenate(phases).astype(int) if phases else np.zeros(0, dtype=int),
        switches=tuple(ctl.switches),
    )


def _open_loop(vehicle, f, y0, t_samples, breakpoints, rtol, atol, progress) -> Trajectory:
    """:func:`simulate` under the torques f(t, q, q̇), its steps ending at each breakpoint."""
    n, k = vehicle.n, vehicle.input_matrix().shape[1]
    t_end = float(t_samples[-1]) if len(t_samples) else 0.0

    def tau(t, q, qdot):
        out = np.asarray(f(t, q, qdot), dtype=float)
        if out.shape != (k,):
            raise ValueError(
                f"simulate: torques(t, q, qdot) returned shape {out.shape}: need ({k},), "
                f"the torques {', '.join(vehicle.torques)}"
            )
        return out

    cuts = sorted({float(b) for b in breakpoints if 0.0 < float(b) < t_end})
    rhs = _told(vehicle_rhs(vehicle, tau), progress)
    ts, ys = [t_samples[:1]], [y0[None, :]]
    y, taken = y0, 1
    pieces = zip([0.0, *cuts], [*cuts, t_end], strict=True) if t_end > 0 else []
    for a, b in pieces:
        upto = int(np.searchsorted(t_samples, b, side="right"))
        at = np.append(t_samples[taken:upto], b)  # the samples in (a, b], then b itself
        sol = solve(rhs, (a, b), y, t_eval=at, rtol=rtol, atol=atol)
        y = sol.y[-1]
        ts.append(sol.t[:-1])
        ys.append(sol.y[:-1])
        taken = upto
    t, Y = np.concatenate(ts), np.concatenate(ys)
    T = np.array([tau(ti, yi[:n], yi[n:]) for ti, yi in zip(t, Y, strict=True)]).reshape(-1, k)
    return Trajectory(vehicle, t, Y, T, np.zeros(len(t), dtype=int))


def _told(rhs: Callable, progress: Callable[[float], None] | None) -> Callable:
    """``rhs``, telling ``progress`` its time t at most every 0.2 s of computing."""
    if progress is None:
        return rhs
    last = [time.monotonic()]

    def told(t, y):
        now = time.monotonic()
        if now - last[0] > 0.2:
            last[0] = now
            progress(float(t))
        return rhs(t, y)

    return told


def simulate_fixed(
    vehicle,
    strategy,
    y0: NDArray,
    t_end: float = 20.0,
    sample_dt: float = 0.01,
    max_dt: float = 0.005,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """The same run by fixed RK4 steps (the live integrator), sampled at t = k·sample_dt.

    For right-hand sides the adaptive integrator cannot step across, such as the closest-point
    jump where a path crosses itself.
    """
    per = max(1, math.ceil(sample_dt / max_dt - 1e-9))
    st = Stepper(vehicle, strategy, y0, dt=sample_dt / per)
    n_samples = int(np.floor(t_end / sample_dt + 1e-9)) + 1
    ys, taus, phases = [st.y.copy()], [st.torques()], [st.phase]
    for k in range(n_samples - 1):
        st.step(per)
        if progress is not None and k % 100 == 99:
            progress(st.t)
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


ENGINES = controller.ENGINES

LIVE_DT = 0.01
"""The live loop's RK4 step (s): within 1e-6 of a tight adaptive solve over 20 s on the report's
scenarios and the demo (10x smaller than that on ``line``), and a 1000x-real-time budget."""


class Stepper:
    """Fixed-step RK4 of the closed loop for the live app, with latched phase switching.

    Two closed loops step it: the compiled one (:mod:`dynamics.compiled`) wherever it writes the
    strategy and is ready, else the reference: the vehicle's accelerations under
    :class:`dynamics.control.VirtualSurfaceController`, by RK4 on D (:meth:`_advance`), which
    keeps the constraint residual at rounding level for any step size. A step that would leave
    the state non-finite or past ``MAX_ABS`` raises :class:`BlowUpError` and leaves the state as
    it was. Its phase and switches are its :class:`dynamics.controller.Controller`'s
    (:attr:`control`), which it shows each state it reaches, as a plant shows its own.

    ``engine``: "compiled" steps by :mod:`dynamics.compiled` where it writes the strategy (else
    as "reference"); "reference": the generic engine, for checking. None takes
    :data:`dynamics.controller.ENGINE`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        strategy: Strategy,
        y: NDArray,
        dt: float = LIVE_DT,
        t: float = 0.0,
        phase: int = 0,
        engine: str | None = None,
    ):
        self.vehicle, self.strategy = vehicle, strategy
        self.y = np.array(y, dtype=float)
        self.dt, self.t = float(dt), float(t)
        self.control = Controller(vehicle, strategy, engine=engine, phase=phase)
        """The strategy's controller: the phase, the switches and the reference's torques."""
        self.engine = self.control.engine
        self._law = self.control.law
        self._compiled: compiled.Engine | None = None
        self._left: tuple = ()
        """(y, t, phase) as the compiled loop left them: unless they were set since, it goes on
        from its own state (no conversion)."""
        self._rhs = [vehicle_rhs(self.vehicle, c) for c in self.control.controllers]
        self._base = list(self.vehicle.base)
        self._check_switch()

    @property
    def phase(self) -> int:
        return self.control.phase

    @phase.setter
    def phase(self, value: int) -> None:
        self.control.phase = int(value)

    @property
    def switches(self) -> list[tuple[float, str]]:
        """(time, name of the phase that starts) for every switch."""
        return self.control.switches

    @switches.setter
    def switches(self, value: list) -> None:
        self.control.switches = list(value)

    @property
    def switch_points(self) -> list[tuple[float, float]]:
        """(x, y) where each switch happened, for markers."""
        return self.control.switch_points

    @switch_points.setter
    def switch_points(self, value: list) -> None:
        self.control.switch_points = list(value)

    @property
    def loop(self) -> str:
        """Which closed loop steps this run: "compiled", "reference", or "reference
        (compiling)" while the compiled one is being prepared."""
        return self.control.loop

    @property
    def controller(self) -> VirtualSurfaceController:
        return self.control.controller

    def _check_switch(self) -> None:
        n = self.vehicle.n
        self.control.observe(self.t, self.y[:n], self.y[n:])

    def _advance(self, y: NDArray, h: float) -> NDArray:
        """One reference RK4 step of size h from y, on D: RK4 of (q, r), r the base variables'
        rates, with q̇ = lift(q, r) (the connection of Examples 5.3.9-5.3.10) and ṙ from the
        vehicle's accelerations under the reference controller. The same discretisation as
        the compiled loop's, so the two agree to rounding (not to O(h⁴)), and q̇ is on D."""
        vehicle, n, base, rhs = self.vehicle, self.vehicle.n, self._base, self._rhs[self.phase]

        def on_D(t: float, z: NDArray) -> NDArray:
            qdot = lift(vehicle, z[:n], z[n:])
            return np.concatenate([qdot, rhs(t, np.concatenate([z[:n], qdot]))[n:][base]])

        z = rk4_step(on_D, self.t, np.concatenate([y[:n], y[n:][base]]), h)
        new = np.concatenate([z[:n], lift(vehicle, z[:n], z[n:])])
        if not np.all(np.isfinite(new)):
            raise BlowUpError(self.t + h, y, "non-finite state")
        if np.max(np.abs(new)) > MAX_ABS:
            raise BlowUpError(self.t + h, y, f"|state| exceeded {MAX_ABS:g}")
        return new

    def step(self, count: int = 1) -> None:
        """Advance ``count`` steps; a switch inside a step is located by bisection on its time."""
        if self._law is not None and count > 0 and compiled.prepare(background=True):
            self._step_compiled(count)
            return
        for _ in range(count):
            self._step_locating_switch()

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
                self.control.enter_next(t, (x, y))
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

    def _step_locating_switch(self) -> None:
        """One step; if the phase's switch fires in it, its time is located by bisection, the
        next phase entered there and the step completed in it."""
        n = self.vehicle.n
        t0, y0 = self.t, self.y
        y = self._advance(y0, self.dt)
        due = self.control.due
        if due(y[:n], y[n:]):
            lo, hi = 0.0, self.dt
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                ym = self._advance(y0, mid)
                lo, hi = (lo, mid) if due(ym[:n], ym[n:]) else (mid, hi)
            self.y, self.t = self._advance(y0, hi), t0 + hi
            self._check_switch()  # enters the next phase at the located time
            y = self._advance(self.y, self.dt - hi)
        self.y, self.t = y, t0 + self.dt
        self._check_switch()

    def torques(self) -> NDArray:
        """The torques now, from its controller (the compiled kernel's where it steps)."""
        n = self.vehicle.n
        return self.control.torques(self.y[:n], self.y[n:])
