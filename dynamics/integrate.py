"""Integration: a fixed-step RK4 for the live loop and batches, solve_ivp for accurate runs.

Both integrate first-order systems y' = f(t, y) with y = (q, q̇). Both stop with a
:class:`BlowUpError` naming the time and the state when the state stops being finite or grows
past ``max_abs``; neither ever returns a trajectory full of NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.optimize
from numpy.typing import NDArray

from dynamics import engine

Rhs = Callable[[float, NDArray], NDArray]

EPS = float(np.finfo(float).eps)

MAX_ABS = 1e8
"""A state component larger than this is treated as a blow-up."""


class BlowUpError(RuntimeError):
    """The integration produced a non-finite or exploding state."""

    def __init__(self, t: float, state: NDArray, reason: str):
        self.t = float(t)
        self.state = np.array(state, dtype=float, copy=True)
        self.reason = reason
        with np.printoptions(precision=4, threshold=20):
            super().__init__(
                f"simulation blew up at t = {self.t:.6g} s ({reason}); state = {state}"
            )


def _check(t: float, y: NDArray, max_abs: float) -> None:
    if not np.all(np.isfinite(y)):
        raise BlowUpError(t, y, "non-finite state")
    if np.max(np.abs(y)) > max_abs:
        raise BlowUpError(t, y, f"|state| exceeded {max_abs:g}")


def rk4_step(f: Rhs, t: float, y: NDArray, dt: float) -> NDArray:
    """One classical Runge-Kutta step; ``y`` may carry leading batch axes."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * dt, y + 0.5 * dt * k1)
    k3 = f(t + 0.5 * dt, y + 0.5 * dt * k2)
    k4 = f(t + dt, y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4(
    f: Rhs,
    t0: float,
    y0: NDArray,
    dt: float,
    n_steps: int,
    *,
    project: Callable[[NDArray], NDArray] | None = None,
    max_abs: float = MAX_ABS,
) -> tuple[NDArray, NDArray]:
    """Integrate ``n_steps`` fixed steps of size ``dt``; return (t, y) at every step, y[0] = y0.

    ``project``, if given, is applied after every step (for example to put q̇ back onto D).
    """
    y = np.array(y0, dtype=float)
    ys = np.empty((n_steps + 1, *y.shape))
    ys[0] = y
    t = t0
    for i in range(n_steps):
        y = rk4_step(f, t, y, dt)
        if project is not None:
            y = project(y)
        t = t0 + (i + 1) * dt
        _check(t, y, max_abs)
        ys[i + 1] = y
    return t0 + dt * np.arange(n_steps + 1), ys


@dataclass(frozen=True)
class Solution:
    """An accurate trajectory from :func:`solve`."""

    t: NDArray
    """Sample times, shape (N,)."""
    y: NDArray
    """States, shape (N, dim)."""
    t_events: list[NDArray]
    y_events: list[NDArray]
    terminated: bool
    """True when a terminal event stopped the run before the end time."""
    nfev: int


DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12


EVALUATIONS_BASE = 10_000
EVALUATIONS_PER_SECOND = 5_000
"""The adaptive integrator's budget of right-hand sides: a step of DOP853 costs 12, so this is
about 400 steps a simulated second (steps of 2.5 ms), far more than any smooth run here needs."""


def solve(
    f: Rhs,
    t_span: tuple[float, float],
    y0: NDArray,
    *,
    t_eval: NDArray | None = None,
    events: Sequence[Callable] | Callable | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    method: str = "DOP853",
    max_abs: float = MAX_ABS,
    max_evaluations: int | None = None,
    watch: float | None = None,
    max_step: float = np.inf,
) -> Solution:
    """Integrate with scipy's adaptive solvers (DOP853 by default); events locate switches.

    The steps are scipy's own, taken one at a time as ``solve_ivp`` takes them, with the same
    samples (the step's dense output at ``t_eval``) and the same event roots (``brentq`` on the
    dense output, to 4 ulp). An event is a function e(t, y) with the attributes ``terminal``
    and ``direction`` of ``solve_ivp``. ``solve_ivp`` looks for a sign change of e only between
    the ends of a step, so a condition that holds for less than a step is missed; with
    ``watch`` = w, e is also evaluated on the dense output every w seconds or less inside each
    step, so any window of at least w is found (at its first rise).

    The right-hand side is guarded: a non-finite derivative or a state past ``max_abs`` raises
    :class:`BlowUpError` at the time it happens, and so does an integration that crawls (more
    than ``max_evaluations`` right-hand sides, as at a discontinuity it keeps straddling, or on a
    system too stiff for an explicit method). By default the budget grows with the simulated
    time (:data:`EVALUATIONS_BASE` + :data:`EVALUATIONS_PER_SECOND` per second), so the cost of
    a simulated second is bounded whatever the system.
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    if max_evaluations is None:
        max_evaluations = int(EVALUATIONS_BASE + EVALUATIONS_PER_SECOND * abs(t1 - t0))
    count = [0]

    def guarded(t, y):
        count[0] += 1
        if count[0] > max_evaluations:
            raise BlowUpError(
                t,
                y,
                f"integrator failed: more than {max_evaluations} evaluations "
                "(a discontinuous right-hand side?)",
            )
        _check(t, y, max_abs)
        dy = f(t, y)
        if not np.all(np.isfinite(dy)):
            raise BlowUpError(t, y, "non-finite derivative")
        return dy

    y0 = np.asarray(y0, dtype=float)
    evs = [] if events is None else [events] if callable(events) else list(events)
    samples = None if t_eval is None else np.sort(np.asarray(t_eval, dtype=float))
    if samples is not None and samples.size and (samples[0] < t0 or samples[-1] > t1):
        raise ValueError(f"t_eval = {samples[0]:g}..{samples[-1]:g}: must be within t_span")
    solver = getattr(scipy.integrate, method)(
        guarded, t0, y0, t1, rtol=rtol, atol=atol, max_step=max_step
    )
    ts: list = [np.array([t0])] if samples is None else []
    ys: list = [y0[None, :]] if samples is None else []
    t_events: list[list[float]] = [[] for _ in evs]
    y_events: list[list[NDArray]] = [[] for _ in evs]
    g = [float(e(t0, y0)) for e in evs]
    next_sample, terminated = 0, False
    while solver.status == "running" and not terminated:
        solver.step()
        if solver.status == "failed":
            raise BlowUpError(solver.t, solver.y, "integrator failed: step size too small")
        t_old, t, y = solver.t_old, solver.t, solver.y
        dense = solver.dense_output()
        if evs:
            t, y, g, terminated = _events(evs, g, dense, t_old, t, y, watch, t_events, y_events)
        if samples is None:
            ts.append(np.array([t]))
            ys.append(y[None, :])
        else:
            upto = int(np.searchsorted(samples, t, side="right"))
            if upto > next_sample:
                ts.append(samples[next_sample:upto])
                ys.append(dense(samples[next_sample:upto]).T)
                next_sample = upto
    return Solution(
        t=np.concatenate(ts) if ts else np.zeros(0),
        y=np.concatenate(ys) if ys else np.zeros((0, y0.size)),
        t_events=[np.array(te) for te in t_events],
        y_events=[np.array(ye).reshape(len(ye), y0.size) for ye in y_events],
        terminated=terminated,
        nfev=solver.nfev,
    )


def _events(evs, g, dense, t_old, t, y, watch, t_events, y_events):
    """The events' roots in the step (t_old, t] as ``solve_ivp`` finds them, looking also every
    ``watch`` seconds inside it: (t, y, g at the end, terminated), t the terminal root if any."""
    pieces = 1 if not watch else max(1, math.ceil((t - t_old) / watch - 1e-9))
    for k in range(1, pieces + 1):
        tb = t if k == pieces else t_old + (t - t_old) * k / pieces
        yb = y if k == pieces else dense(tb)
        gb = [float(e(tb, yb)) for e in evs]
        ta = t_old if k == 1 else t_old + (t - t_old) * (k - 1) / pieces
        roots = []
        for i, e in enumerate(evs):
            d = getattr(e, "direction", 0.0)
            up, down = g[i] <= 0 <= gb[i], g[i] >= 0 >= gb[i]
            if (up and d >= 0) or (down and d <= 0):
                if up and down:  # zero at both ends: the first
                    root = ta
                else:
                    root = scipy.optimize.brentq(
                        lambda s, e=e: e(s, dense(s)), ta, tb, xtol=4 * EPS, rtol=4 * EPS
                    )
                roots.append((root, i))
        for root, i in sorted(roots):
            t_events[i].append(root)
            y_events[i].append(dense(root))
            if getattr(evs[i], "terminal", False):
                return root, dense(root), gb, True
        g = gb
    return t, y, g, False


def generic_rhs(system: engine.MechanicalSystem, force: Callable) -> Rhs:
    """y' = (q̇, q̈) from the generic engine; ``force(t, q, q̇)`` returns the covector F."""
    n = len(system.coordinates)

    def f(t, y):
        q, qdot = y[:n], y[n:]
        acc = engine.constrained_acceleration(system, q, qdot, force(t, q, qdot))
        return np.concatenate([qdot, acc.qddot])

    return f


def vehicle_rhs(vehicle, torque: Callable) -> Rhs:
    """y' = (q̇, q̈) from a vehicle's closed form; ``torque(t, q, q̇)`` returns τ (..., k).

    Works on batches: y of shape (..., 2n).
    """
    n = vehicle.n

    def f(t, y):
        q, qdot = y[..., :n], y[..., n:]
        return np.concatenate([qdot, vehicle.accelerations(q, qdot, torque(t, q, qdot))], axis=-1)

    return f


def velocity_projector(system: engine.MechanicalSystem) -> Callable[[NDArray], NDArray]:
    """Return y -> y with q̇ replaced by P_D q̇ (removes constraint drift in fixed-step runs)."""
    n = len(system.coordinates)

    def project(y):
        y = np.array(y, dtype=float)
        y[n:] = engine.project_velocity(system, y[:n], y[n:])
        return y

    return project
