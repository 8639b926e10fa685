"""Many disks at once: the closed loop vectorized over a batch (basin maps, sweeps, benchmarks).

The same equations as the live loop — (5.4.6) with the torques (6.3.1)-(6.3.2), τ* of (6.4.2)
or a heading potential, Rayleigh dissipation — advanced by the same RK4 step, for N disks in
one set of numpy operations. Two changes of variables make it fast, neither changes the
dynamics:

* On D the velocities ẋ = ρ cos θ φ̇ and ẏ = ρ sin θ φ̇ follow from φ̇ (the constraint
  (5.4.3) solved), so the state is (x, y, θ, φ, θ̇, φ̇): nothing to project back onto D.
* cos θ and sin θ are carried as two more states, d/dt (cos θ, sin θ) = θ̇ (−sin θ, cos θ),
  renormalised after every step, so that no RK4 stage calls ``np.sin``/``np.cos`` (on these
  machines the eight float64 trig calls alone cap a naive vectorized RK4 near 7.7 million
  disk-steps per second).

The state is an (8, N) array with rows ``X, Y, TH, PHI, THD, PHD, C, S``. Each disk has its own
phase of the strategy; a phase ends for a disk at the first step after which its switching
function is positive (the live loop locates that time by bisection, the batch to one step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics import compiled, simulate
from dynamics.control import HeadingPotential, SurfaceLike, fade_factor
from dynamics.integrate import BlowUpError
from dynamics.numba_batch import kernel_for
from dynamics.vehicles import RollingDisk

X, Y, TH, PHI, THD, PHD, C, S = range(8)
ROWS = 8


def pack(y: NDArray) -> NDArray:
    """Batch state (8, N) from live-loop states (N, 8) = (x, y, θ, φ, ẋ, ẏ, θ̇, φ̇)."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    out = np.empty((ROWS, y.shape[0]))
    out[X], out[Y], out[TH], out[PHI] = y[:, 0], y[:, 1], y[:, 2], y[:, 3]
    out[THD], out[PHD] = y[:, 6], y[:, 7]
    out[C], out[S] = np.cos(y[:, 2]), np.sin(y[:, 2])
    return out


def unpack(b: NDArray, rho: float) -> NDArray:
    """Live-loop states (N, 8) from a batch state; ẋ, ẏ from φ̇ (they lie on D)."""
    out = np.empty((b.shape[1], 8))
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = b[X], b[Y], b[TH], b[PHI]
    out[:, 4], out[:, 5] = rho * b[C] * b[PHD], rho * b[S] * b[PHD]
    out[:, 6], out[:, 7] = b[THD], b[PHD]
    return out


@dataclass
class _PhaseLaw:
    """One phase's torques on a batch: its surface's gradient and its τ* law."""

    surface: SurfaceLike
    K_star: float
    a: float
    norm: bool
    heading: Any
    fade: float = 0.0

    def tau_star(self, b: NDArray, Vx: NDArray, Vy: NDArray, rho: float) -> NDArray:
        h = self.heading
        c, s = b[C], b[S]
        if h is None:  # (6.4.2)
            if self.norm:
                k = 1.0 / np.sqrt(Vx * Vx + Vy * Vy + 1.0)
                sx, sy = Vx * k, Vy * k
            else:
                sx, sy = Vx / np.sqrt(Vx * Vx + 1.0), Vy / np.sqrt(Vy * Vy + 1.0)
            tau = self.K_star * (s * sx - c * sy)
            return tau if self.fade == 0.0 else tau * fade_factor(Vx, Vy, self.fade)
        if isinstance(h, HeadingPotential):  # −K_θ sin(θ − θ_f), by the angle difference
            cf, sf = math.cos(h.theta_f), math.sin(h.theta_f)
            return -h.K_theta * (s * cf - c * sf)
        speed = rho * b[PHD]
        if getattr(h, "frames", None) is not None:  # a path's law, vectorized
            return h.torque_batch(b[X], b[Y], b[TH], speed, b[THD])
        # any other heading law: one call per disk
        return np.array(
            [
                h.torque_at(xi, yi, ti, vi, wi)
                for xi, yi, ti, vi, wi in zip(
                    b[X].tolist(),
                    b[Y].tolist(),
                    b[TH].tolist(),
                    speed.tolist(),
                    b[THD].tolist(),
                    strict=True,
                )
            ]
        )


class DiskBatch:
    """N rolling disks under one strategy, each with its own state and phase."""

    def __init__(
        self, disk: RollingDisk, strategy, y0: NDArray, dt: float = 0.005, compiled: bool = False
    ):
        self.disk = disk
        self.strategy = strategy
        self.dt = float(dt)
        self.b = pack(y0)
        self.n = self.b.shape[1]
        self.t = 0.0
        self.phase = np.zeros(self.n, dtype=np.int64)
        self.status = np.zeros(self.n, dtype=np.int64)
        self._work: NDArray | None = None
        self.rho = disk.rho
        self._inv_J = 1.0 / disk.J_spin
        self._inv_M = 1.0 / disk.rolling_inertia()
        self._laws = [
            _PhaseLaw(
                p.surface,
                p.gains.K_star,
                p.gains.a,
                p.gains.saturation == "norm",
                p.heading,
                p.gains.fade,
            )
            for p in strategy.phases
        ]
        self._switch = [strategy.switch_function(k) for k in range(len(self._laws))]
        self._check_switches(np.arange(self.n))
        self.kernel = kernel_for(disk, strategy) if compiled else None
        """The compiled loop (:mod:`dynamics.numba_batch`) when asked for, numba is there and
        it writes this strategy; else None (numpy)."""

    # -- the right-hand side ------------------------------------------------------------------
    def derivative(self, b: NDArray, law: _PhaseLaw, out: NDArray) -> NDArray:
        """d/dt of the batch state under one phase's law, written into ``out``."""
        rho = self.rho
        c, s, thd, phd = b[C], b[S], b[THD], b[PHD]
        Vx, Vy = law.surface.gradient(b[X], b[Y])
        tau_theta = law.tau_star(b, Vx, Vy, rho) - law.a * thd
        tau_phi = -law.a * phd - rho * (Vx * c + Vy * s)
        rphd = rho * phd
        np.multiply(c, rphd, out=out[X])
        np.multiply(s, rphd, out=out[Y])
        out[TH] = thd
        out[PHI] = phd
        np.multiply(tau_theta, self._inv_J, out=out[THD])
        np.multiply(tau_phi, self._inv_M, out=out[PHD])
        np.multiply(s, -thd, out=out[C])
        np.multiply(c, thd, out=out[S])
        return out

    def _rk4(self, b: NDArray, law: _PhaseLaw, h: float) -> NDArray:
        """One RK4 step of the batch ``b``; returns the new state (a buffer of its own)."""
        n = b.shape[1]
        if self._work is None or self._work.shape[2] != n:
            self._work = np.empty((6, ROWS, n))  # reused: large temporaries cost page faults
        k1, k2, k3, tmp, acc, other = self._work
        if np.shares_memory(acc, b):  # the last result is the state now: write to the other
            acc = other
        self.derivative(b, law, k1)
        np.multiply(k1, 0.5 * h, out=tmp)
        tmp += b
        self.derivative(tmp, law, k2)
        np.multiply(k2, 0.5 * h, out=tmp)
        tmp += b
        self.derivative(tmp, law, k3)
        np.add(k2, k3, out=acc)
        acc *= 2.0
        acc += k1
        np.multiply(k3, h, out=tmp)
        tmp += b
        self.derivative(tmp, law, k1)  # k4
        acc += k1
        acc *= h / 6.0
        acc += b
        r = 1.0 / np.sqrt(acc[C] * acc[C] + acc[S] * acc[S])
        acc[C] *= r
        acc[S] *= r
        return acc

    # -- stepping -----------------------------------------------------------------------------
    def step(self, count: int = 1, active: NDArray | None = None) -> None:
        """Advance ``count`` RK4 steps of size ``dt``; only the disks ``active`` (indices) move."""
        if self.kernel is not None:  # one phase: no switches to check
            idx = np.arange(self.n) if active is None else active
            self.kernel.step(self.b, self.dt, count, idx)
            for _ in range(count):
                self.t += self.dt
            return
        for _ in range(count):
            idx = np.arange(self.n) if active is None else active
            if idx.size == 0:
                self.t += self.dt
                continue
            phases = self.phase[idx]
            first = int(phases[0])
            if np.all(phases == first):
                groups = [(first, idx)]
            else:
                groups = [(int(p), idx[phases == p]) for p in np.unique(phases)]
            for p, sub in groups:
                whole = sub.size == self.n
                b = self.b if whole else np.ascontiguousarray(self.b[:, sub])
                new = self._rk4(b, self._laws[p], self.dt)
                if whole:
                    self.b = new
                else:
                    self.b[:, sub] = new
            self.t += self.dt
            self._check_switches(idx)

    def _check_switches(self, idx: NDArray) -> None:
        for p, g in enumerate(self._switch):
            if g is None:
                continue
            sub = idx[self.phase[idx] == p]
            if sub.size == 0:
                continue
            q, qdot = self.q_qdot(sub)
            fire = g(q, qdot) > 0
            if np.any(fire):
                self.phase[sub[fire]] = p + 1
                self._check_switches(sub[fire])  # a new phase may end at once too

    # -- reading ------------------------------------------------------------------------------
    def torques(self, idx: NDArray) -> tuple[NDArray, NDArray]:
        """(τ_θ, τ_φ) now of the disks ``idx``, each under its own phase's law (as
        :meth:`derivative` computes them)."""
        if self.kernel is not None:  # one phase, compiled
            return self.kernel.torques(self.b, idx)
        tau_theta, tau_phi = np.empty(idx.size), np.empty(idx.size)
        phases = self.phase[idx]
        for p in np.unique(phases):
            sel = phases == p
            b = self.b[:, idx[sel]]
            law = self._laws[int(p)]
            Vx, Vy = law.surface.gradient(b[X], b[Y])
            tau_theta[sel] = law.tau_star(b, Vx, Vy, self.rho) - law.a * b[THD]
            tau_phi[sel] = -law.a * b[PHD] - self.rho * (Vx * b[C] + Vy * b[S])
        return tau_theta, tau_phi

    def q_qdot(self, idx: NDArray | None = None) -> tuple[NDArray, NDArray]:
        """(q, q̇) of shape (k, 4) for the disks ``idx`` (all by default)."""
        b = self.b if idx is None else self.b[:, idx]
        q = np.stack([b[X], b[Y], b[TH], b[PHI]], axis=1)
        rphd = self.rho * b[PHD]
        qdot = np.stack([b[C] * rphd, b[S] * rphd, b[THD], b[PHD]], axis=1)
        return q, qdot

    @property
    def y(self) -> NDArray:
        """States (N, 8) in the live loop's coordinates."""
        return unpack(self.b, self.rho)

    # -- as the compiled engine is seen (dynamics.compiled.Engine) ----------------------------
    def advance(self, count: int, lanes: NDArray) -> None:
        """:meth:`step` of the disks ``lanes``; one whose state stops being finite gets a
        nonzero :attr:`status` (as the engine's blown-up vehicles)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            self.step(count, active=lanes)
        bad = ~np.isfinite(self.b[:, lanes]).all(axis=0)
        self.status[lanes[bad]] = 1

    def speed(self, lanes: NDArray) -> NDArray:
        """v = ρ φ̇ of the disks ``lanes``."""
        return self.rho * self.b[PHD, lanes]

    def turn_rate(self, lanes: NDArray) -> NDArray:
        """θ̇ of the disks ``lanes``."""
        return self.b[THD, lanes]


class ReferenceBatch:
    """Many starts, each stepped by its own reference :class:`dynamics.simulate.Stepper` (the
    generic engine's closed loop in plain floats): slow, for checking the compiled engine
    (``--engine reference``). Seen as the engine is seen."""

    def __init__(self, vehicle, strategy, starts: NDArray, dt: float):
        starts = np.atleast_2d(np.asarray(starts, dtype=float))
        self.n = vehicle.n
        self.steppers = [
            simulate.Stepper(vehicle, strategy, y0, dt=dt, engine="reference") for y0 in starts
        ]
        self.y = starts.copy()
        self.phase = np.array([st.phase for st in self.steppers], dtype=np.int64)
        self.status = np.zeros(len(starts), dtype=np.int64)
        self.t = 0.0
        self.dt = float(dt)

    @property
    def b(self) -> NDArray:
        """Rows x, y of every start."""
        return self.y[:, :2].T

    def advance(self, count: int, lanes: NDArray) -> None:
        for i in lanes:
            st = self.steppers[i]
            if self.status[i]:
                continue
            try:
                st.step(count)
            except BlowUpError:
                self.status[i] = 1
            self.y[i], self.phase[i] = st.y, st.phase
        self.t += count * self.dt

    def speed(self, lanes: NDArray) -> NDArray:
        y, n = self.y[lanes], self.n
        return y[:, n] * np.cos(y[:, 2]) + y[:, n + 1] * np.sin(y[:, 2])

    def turn_rate(self, lanes: NDArray) -> NDArray:
        return self.y[lanes, self.n + 2]


def batch_for(vehicle, strategy, starts: NDArray, dt: float, engine: str | None = None):
    """Many starts under one strategy: the compiled engine (either vehicle) where it writes the
    strategy, else the disk's numpy batch; every start on the reference path if ``engine``
    (default :data:`dynamics.simulate.ENGINE`) is "reference". Each has ``b`` (rows x, y first),
    ``phase``, ``status``, ``t``, ``advance(count, lanes)``, ``speed(lanes)`` and
    ``turn_rate(lanes)``."""
    if (engine or simulate.ENGINE) == "reference":
        return ReferenceBatch(vehicle, strategy, starts, dt)
    law = compiled.law_for(vehicle, strategy)
    if law is not None and compiled.prepare():
        return compiled.Engine(vehicle, law, starts, dt)
    return DiskBatch(vehicle, strategy, starts, dt=dt)
