"""The compiled closed loop: both vehicles, every phase of a strategy, N vehicles at once.

One RK4 loop, compiled with numba, steps the closed loop of the virtual-surface controller on D
for a block of vehicles (one for the live app, thousands for a basin map), each in its own
phase of the strategy, with each phase's switch located inside the step by bisection as the
reference :class:`dynamics.simulate.Stepper` locates it.

**Both vehicles, one form.** On D each vehicle's state is (x, y, θ, a₁, a₂, u₁, u₂): the disk's
u = (θ̇, φ̇) (a₂ = φ), the robot's u = (ψ̇_R, ψ̇_L) (a = (ψ_R, ψ_L)). Its velocity along the
heading and its turn rate are linear in u, v = P_v·u and ω = P_ω·u (disk: v = ρ φ̇ (5.4.3),
ω = θ̇; robot: v = ρ(ψ̇_R + ψ̇_L)/2, ω = ρ(ψ̇_R − ψ̇_L)/d (5.2.10)); ẋ = v cos θ, ẏ = v sin θ. The
controller's two torques are linear in G = ∇V*·(cos θ, sin θ), in τ* and in u:

    τ_i = c_G,i G + c_T,i τ* − a u_i,    u̇ = M τ,

disk: τ = (τ_θ, τ_φ) with c_G = (0, −ρ), c_T = (1, 0), M = diag(1/J_spin, 1/(J_roll + mρ²))
((6.3.1)-(6.3.2) with (5.4.6)); robot: c_G = (−ρ/2, −ρ/2), c_T = (ρ/d, −ρ/d) (the matching
(6.2.7) in closed form, :mod:`dynamics.fastloop`) and M the inverse of its reduced inertia
((5.4.9) with ψ̈_L as corrected in ERRATA item 1). τ* is (6.4.2) with its saturation and fade,
or a heading potential −K_θ sin(θ − θ_f) (conclusion 4).

**cos θ and sin θ, exactly.** The reference evaluates cos θ at every stage; eight libm calls a
step would cap the loop. Here cos θ and sin θ are carried beside θ and moved by the angle
addition formulas with cos δ, sin δ of the step's (or a stage's) increment δ from their Taylor
series where |δ| ≤ 1/2 (to 1 ulp: the first term left out is below 2e-17), libm beyond. So
they stay cos θ and sin θ to rounding (a test holds them to libm's after whole runs), not a
discretisation of their own.

**Surfaces** are tables of terms (:func:`term_table`): goal bowls, line troughs, path troughs
PT-1 and PT-2, drives, Gaussian bumps (truncated as :class:`surfaces.surface.ObstacleIndex`
truncates them) and keep-out barriers, summed in the order :class:`surfaces.surface.Surface`
sums them. Curves, path heading laws, moving barriers and the other vehicles are not in the
table yet: :func:`law_for` returns None for them and the caller takes the Python loop.

The file is long because the kernel's parts (gradient, torques, rates, RK4, switches, the
loop) are compiled together and are read together; the tables it reads are
:mod:`dynamics.loop_tables`.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.loop_tables import LAW, U1, U2, WIDTH, Law, X, Y, pack, unpack, vehicle_row
from dynamics.loop_tables import law_for as law_for
from dynamics.loop_tables import translational_mass as translational_mass
from dynamics.vehicles import RollingDisk

MAX_ABS = 1e8
"""|state| beyond which a vehicle has blown up (as :data:`dynamics.integrate.MAX_ABS`)."""

BLOCK = 256
"""Vehicles a thread steps together: each operation runs over a block in a row, which the
compiler turns into vector instructions."""

BISECTIONS = 40
"""Halvings of the step that locate a switch (the reference's count)."""


# -- the kernel (compiled by :func:`_build`) --------------------------------------------------
def prange(n: int) -> range:
    """``numba.prange`` once compiled (the plain ``range`` before)."""
    return range(n)


_S3, _S5, _S7, _S9, _S11, _S13 = ((-1) ** k / math.factorial(2 * k + 1) for k in range(1, 7))
_C2, _C4, _C6, _C8, _C10, _C12, _C14 = ((-1) ** k / math.factorial(2 * k) for k in range(1, 8))
"""Taylor coefficients of sin and cos: with |δ| ≤ 1/2 the first left out is below 2e-17."""


def _cos_sin(d):
    """(cos δ, sin δ) to 1 ulp: Taylor series for |δ| ≤ 1/2, libm beyond."""
    if abs(d) > 0.5:
        return math.cos(d), math.sin(d)
    d2 = d * d
    s = d * (1.0 + d2 * (_S3 + d2 * (_S5 + d2 * (_S7 + d2 * (_S9 + d2 * (_S11 + d2 * _S13))))))
    c = 1.0 + d2 * (
        _C2 + d2 * (_C4 + d2 * (_C6 + d2 * (_C8 + d2 * (_C10 + d2 * (_C12 + d2 * _C14)))))
    )
    return c, s


def _gradient(terms, lo, hi, x, y):
    """∇V* of the table's rows lo to hi at one point, term by term in the table's order."""
    gx = 0.0
    gy = 0.0
    for r in range(lo, hi):
        kind = int(terms[r, 0])
        p1, p2, p3, p4, p5 = terms[r, 1], terms[r, 2], terms[r, 3], terms[r, 4], terms[r, 5]
        if kind == 0:  # goal bowl (x_f, y_f, w, max_slope)
            dx, dy = x - p1, y - p2
            if p4 == 0.0:
                gx += p3 * dx
                gy += p3 * dy
            else:
                d = p4 / p3
                k = p3 / math.sqrt(1.0 + (dx * dx + dy * dy) / (d * d))
                gx += k * dx
                gy += k * dy
        elif kind == 1:  # line trough (x_f, y_f, w, max_slope, -, sin β, cos β)
            s, c = terms[r, 6], terms[r, 7]
            n = (y - p2) * c - (x - p1) * s
            if p4 == 0.0:
                dV = p3 * n
            else:
                d = p4 / p3
                dV = p3 * n / math.sqrt(1.0 + (n / d) ** 2)
            gx += -dV * s
            gy += dV * c
        elif kind == 2:  # PT-1 (y0, w)
            gy += p2 * (y - p1)
        elif kind == 3:  # PT-2 (y0, A, k, w)
            e = y - p1 - p2 * math.sin(p3 * x)
            gx += -p4 * e * p2 * p3 * math.cos(p3 * x)
            gy += p4 * e
        elif kind == 4:  # drive (its gradient)
            gx += p1
            gy += p2
        elif kind == 5:  # Gaussian bump (x_o, y_o, amp, beta, R²)
            dx, dy = x - p1, y - p2
            r2 = dx * dx + dy * dy
            if r2 < p5:
                g = -2.0 * p3 / p4 * math.exp(-r2 / p4)
                gx += g * dx
                gy += g * dy
        else:  # keep-out barrier (x_o, y_o, R, width, strength)
            dx, dy = x - p1, y - p2
            rr = math.hypot(dx, dy)
            if rr < p3 + p4 and rr != 0.0:
                u = max(rr - p3, 1e-3 * p4)
                inv = 1.0 / u - 1.0 / p4
                k = -2.0 * p5 * inv / (u * u) / rr
                gx += k * dx
                gy += k * dy
    return gx, gy


def _torques(veh, terms, start, laws, p, x, y, th, c, s, u1, u2):
    """(τ₁, τ₂) of phase ``p``'s law at one state."""
    Vx, Vy = _gradient(terms, start[p], start[p + 1], x, y)
    law = laws[p]
    if law[4] == 0.0:  # τ* of (6.4.2)
        if law[2] != 0.0:
            k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
            tau = law[0] * (s * (Vx * k) - c * (Vy * k))
        else:
            tau = law[0] * (
                s * (Vx / math.sqrt(Vx * Vx + 1.0)) - c * (Vy / math.sqrt(Vy * Vy + 1.0))
            )
        if law[3] != 0.0:
            g2 = Vx * Vx + Vy * Vy
            tau = tau * (g2 / (g2 + law[3]))
    else:  # a heading potential: −K_θ sin(θ − θ_f)
        tau = -law[5] * math.sin(th - law[6])
    G = Vx * c + Vy * s
    a = law[1]
    return veh[4] * G + veh[6] * tau - a * u1, veh[5] * G + veh[7] * tau - a * u2


def _rates(veh, terms, start, laws, p, x, y, th, c, s, u1, u2):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) at one state under phase ``p``."""
    t1, t2 = _torques(veh, terms, start, laws, p, x, y, th, c, s, u1, u2)
    v = veh[0] * u1 + veh[1] * u2
    return (
        v * c,
        v * s,
        veh[2] * u1 + veh[3] * u2,
        veh[8] * t1 + veh[9] * t2,
        veh[10] * t1 + veh[11] * t2,
    )


def _rk4(veh, terms, start, laws, p, z, h, out):
    """One RK4 step of size h of the state ``z`` (9 rows) under phase ``p``, into ``out``."""
    x, y, th, a1, a2, u1, u2, c, s = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8]
    h2 = 0.5 * h
    ax, ay, at, a1r, a2r = _rates(veh, terms, start, laws, p, x, y, th, c, s, u1, u2)
    cd, sd = _cos_sin(h2 * at)
    b1, b2 = u1 + h2 * a1r, u2 + h2 * a2r
    bx, by, bt, b1r, b2r = _rates(
        veh,
        terms,
        start,
        laws,
        p,
        x + h2 * ax,
        y + h2 * ay,
        th + h2 * at,
        c * cd - s * sd,
        s * cd + c * sd,
        b1,
        b2,
    )
    cd, sd = _cos_sin(h2 * bt)
    c1, c2 = u1 + h2 * b1r, u2 + h2 * b2r
    cx, cy, ct, c1r, c2r = _rates(
        veh,
        terms,
        start,
        laws,
        p,
        x + h2 * bx,
        y + h2 * by,
        th + h2 * bt,
        c * cd - s * sd,
        s * cd + c * sd,
        c1,
        c2,
    )
    cd, sd = _cos_sin(h * ct)
    d1, d2 = u1 + h * c1r, u2 + h * c2r
    dx, dy, dt, d1r, d2r = _rates(
        veh,
        terms,
        start,
        laws,
        p,
        x + h * cx,
        y + h * cy,
        th + h * ct,
        c * cd - s * sd,
        s * cd + c * sd,
        d1,
        d2,
    )
    q = h / 6.0
    dth = q * (at + 2.0 * (bt + ct) + dt)
    out[0] = x + q * (ax + 2.0 * (bx + cx) + dx)
    out[1] = y + q * (ay + 2.0 * (by + cy) + dy)
    out[2] = th + dth
    out[3] = a1 + q * (u1 + 2.0 * (b1 + c1) + d1)
    out[4] = a2 + q * (u2 + 2.0 * (b2 + c2) + d2)
    out[5] = u1 + q * (a1r + 2.0 * (b1r + c1r) + d1r)
    out[6] = u2 + q * (a2r + 2.0 * (b2r + c2r) + d2r)
    cd, sd = _cos_sin(dth)
    cn, sn = c * cd - s * sd, s * cd + c * sd
    r = 1.0 / math.sqrt(cn * cn + sn * sn)
    out[7] = cn * r
    out[8] = sn * r


def _switch(veh, laws, p, z):
    """g of phase ``p``'s switch at the state ``z`` (−1 where it has none)."""
    law = laws[p]
    kind = int(law[8])
    if kind == 0:
        return -1.0
    c, s = z[7], z[8]
    if kind == 1:  # Orient-Settle: cos(θ − θ_f) − cos ε
        return c * law[9] + s * law[10] - law[11]
    if kind == 2:  # park's approach: on the line and stopped
        off = abs((z[1] - law[10]) * law[11] - (z[0] - law[9]) * law[12]) / law[13]
        v = veh[0] * z[5] + veh[1] * z[6]
        return 1.0 - max(off, math.hypot(v * c, v * s) / law[14])
    # park's turn: aligned and still
    e = (z[2] - law[9] + math.pi) % (2.0 * math.pi) - math.pi
    w = veh[2] * z[5] + veh[3] * z[6]
    return 1.0 - max(abs(e) / law[10], abs(w) / law[11])


def _mark(switch_t, i, p, t, z):
    """Vehicle i entered phase p at time t, at the state z: (t, x, y) into switch_t[i, p]."""
    switch_t[i, p, 0] = t
    switch_t[i, p, 1] = z[0]
    switch_t[i, p, 2] = z[1]


def _bad(z):
    for j in range(9):
        if not abs(z[j]) <= 1e8:  # MAX_ABS; NaN fails this too
            return True
    return False


def _advance(veh, terms, start, laws, state, phase, status, t0, h, count, switch_t, lanes):
    """``count`` steps of size h of the vehicles ``lanes`` of ``state`` (ROWS, N), each in
    its own phase; a phase's switch inside a step is located by bisection on the step's time,
    the next phase entered there (its time into ``switch_t``) and the step completed in it.
    A vehicle whose state would leave the finite or pass MAX_ABS stops where it was, with its
    status set to the number of the step that would have (counted from 1)."""
    n = lanes.shape[0]
    nphase = laws.shape[0]
    for q in prange(n):
        i = lanes[q]
        if status[i] != 0:
            continue
        z = np.empty(9)
        new = np.empty(9)
        mid = np.empty(9)
        for j in range(9):
            z[j] = state[j, i]
        p = phase[i]
        for k in range(count):
            _rk4(veh, terms, start, laws, p, z, h, new)
            if p < nphase - 1 and _switch(veh, laws, p, new) > 0.0:
                lo, hi = 0.0, h
                for _ in range(40):
                    m = 0.5 * (lo + hi)
                    _rk4(veh, terms, start, laws, p, z, m, mid)
                    if _switch(veh, laws, p, mid) > 0.0:
                        hi = m
                    else:
                        lo = m
                _rk4(veh, terms, start, laws, p, z, hi, mid)
                p += 1
                _mark(switch_t, i, p, t0 + k * h + hi, mid)
                while p < nphase - 1 and _switch(veh, laws, p, mid) > 0.0:
                    p += 1  # a new phase may end at once too
                    _mark(switch_t, i, p, t0 + k * h + hi, mid)
                _rk4(veh, terms, start, laws, p, mid, h - hi, new)
            if _bad(new):
                status[i] = k + 1
                break
            for j in range(9):
                z[j] = new[j]
            while p < nphase - 1 and _switch(veh, laws, p, z) > 0.0:
                p += 1  # as the reference checks after each step
                _mark(switch_t, i, p, t0 + (k + 1) * h, z)
        for j in range(9):
            state[j, i] = z[j]
        phase[i] = p


def _torques_now(veh, terms, start, laws, state, phase, lanes, out):
    """(τ₁, τ₂) now of the vehicles ``lanes`` into out (2, len(lanes))."""
    for q in prange(lanes.shape[0]):
        i = lanes[q]
        t1, t2 = _torques(
            veh,
            terms,
            start,
            laws,
            phase[i],
            state[0, i],
            state[1, i],
            state[2, i],
            state[7, i],
            state[8, i],
            state[5, i],
            state[6, i],
        )
        out[0, q] = t1
        out[1, q] = t2


def _rates_now(veh, terms, start, laws, p, z, out):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) at the state ``z`` (9 rows) under phase ``p``, into ``out``."""
    r = _rates(veh, terms, start, laws, p, z[0], z[1], z[2], z[7], z[8], z[5], z[6])
    for j in range(5):
        out[j] = r[j]


_compiled: dict[str, Any] = {}
compile_seconds: float | None = None
"""How long the kernels took to compile or load from numba's cache (None: not yet)."""
_preparing: dict[str, Any] = {}


def _build() -> tuple[Any, Any]:
    """Compile the kernel once per process (numba caches the machine code on disk: another
    process loads it); the time goes to :data:`compile_seconds`."""
    global compile_seconds, prange, _cos_sin, _gradient, _torques, _rates, _rk4, _switch, _bad
    global _advance, _torques_now, _mark, _rates_now
    if "advance" in _compiled:
        return _compiled["advance"], _compiled["torques"]
    import numba

    t0 = time.perf_counter()

    def inlined(f):
        return numba.njit(cache=True, error_model="numpy", inline="always")(f)

    def kernel(f, parallel: bool = False):
        return numba.njit(cache=True, error_model="numpy", parallel=parallel)(f)

    _cos_sin, _gradient, _torques, _rates, _mark = map(
        inlined, (_cos_sin, _gradient, _torques, _rates, _mark)
    )
    _rk4, _switch, _bad, _rates_now = map(kernel, (_rk4, _switch, _bad, _rates_now))
    prange = numba.prange  # type: ignore[assignment]
    serial = kernel(_advance), kernel(_torques_now)  # a few vehicles: no threads to wake
    _advance = kernel(_advance, parallel=True)
    _torques_now = kernel(_torques_now, parallel=True)
    _warm(*serial)
    _warm(_advance, _torques_now)
    compile_seconds = time.perf_counter() - t0
    _compiled["advance"], _compiled["torques"] = _advance, _torques_now
    _compiled["advance_serial"], _compiled["torques_serial"] = serial
    return _advance, _torques_now


PARALLEL_FROM = 64
"""Vehicles from which a call spreads them over the cores (fewer: one thread, no wake-up).
numba's threads (OpenMP here) do not survive a fork: process pools spawn their workers."""


def _kernel(name: str, lanes: int):
    """The kernel ``name`` for a call over ``lanes`` vehicles."""
    return _compiled[f"{name}_serial" if lanes < PARALLEL_FROM else name]


def _warm(advance, torques) -> None:
    """Call both kernels once on one vehicle: numba compiles them (or loads them from its
    cache) for the types every later call has."""
    disk = RollingDisk()
    terms = np.zeros((1, WIDTH))  # a goal bowl at the origin
    terms[0, 3] = 1.0
    row = vehicle_row(disk)
    assert row is not None
    law = Law(row, [terms], [np.zeros(LAW)])
    b = pack(disk, np.zeros((1, 8)))
    one = np.zeros(1, dtype=np.int64)
    phase, status, sw = one.copy(), one.copy(), np.zeros((1, 1, 3))
    advance(law.vehicle, law.terms, law.start, law.laws, b, phase, status, 0.0, 0.01, 1, sw, one)
    torques(law.vehicle, law.terms, law.start, law.laws, b, phase, one, np.empty((2, 1)))
    _rates_now(law.vehicle, law.terms, law.start, law.laws, 0, b[:, 0].copy(), np.empty(5))


def rates(law: Law, phase: int, z: NDArray) -> NDArray:
    """The compiled (ẋ, ẏ, θ̇, u̇₁, u̇₂) of one engine state ``z`` (:data:`ROWS` numbers) under
    ``phase`` of ``law`` (for tests against the generic engine)."""
    _build()
    out = np.empty(5)
    _rates_now(
        law.vehicle,
        law.terms,
        law.start,
        law.laws,
        int(phase),
        np.ascontiguousarray(z, dtype=float),
        out,
    )
    return out


COMPILING = "compiling the closed loop (once: later runs load it from the cache)..."


def ready() -> bool:
    """Whether the kernels are compiled (or loaded) in this process."""
    return "advance" in _compiled


def prepare(background: bool = False, say=None) -> bool:
    """Make the kernels ready; True once they are.

    ``background=False``: now, in this process (a command line; ``say(line)`` is called once
    if it takes over a second, which is a first compile: a later start loads numba's cache).
    ``background=True``: return at once (False until ready) and compile in a child process,
    which writes numba's on-disk cache without holding this process's GIL for the ~20 s of a
    first compile, then load the kernels from that cache here (about a second). The live app
    serves meanwhile on the reference path (:class:`dynamics.simulate.Stepper` takes the
    compiled loop only once :func:`ready`).
    """
    if ready():
        return True
    if not background:
        timer = None
        if say is not None:
            timer = threading.Timer(1.0, say, (COMPILING,))
            timer.daemon = True
            timer.start()
        try:
            _build()
        finally:
            if timer is not None:
                timer.cancel()
        return True
    if "thread" not in _preparing:
        thread = threading.Thread(target=_prepare_in_child, name="compile-loop", daemon=True)
        _preparing["thread"] = thread
        thread.start()
    return False


def cached() -> bool:
    """Whether numba's on-disk cache seems to hold the kernels of this source (an index newer
    than this file): then loading them takes about a second and needs no child process."""
    here = Path(__file__)
    index = list((here.parent / "__pycache__").glob(f"{here.stem}._advance-*.nbi"))
    return any(i.stat().st_mtime >= here.stat().st_mtime for i in index)


def _prepare_in_child() -> None:
    if cached():
        _prepare_here()
        return
    try:
        subprocess.run(
            [sys.executable, "-c", "from dynamics import compiled; compiled.prepare()"],
            check=False,
            capture_output=True,
            timeout=600,
        )
    except (OSError, subprocess.SubprocessError):
        pass  # then it is compiled here
    _prepare_here()


def _prepare_here() -> None:
    try:
        _build()
    except Exception as exc:
        _preparing["error"] = f"{type(exc).__name__}: {exc}"


class Engine:
    """N vehicles of one kind under one strategy, stepped by the compiled loop.

    The live app, ghosts and fleets use it with N = 1; basin maps, sweeps and studies with
    thousands. Its numbers are the reference's (:class:`dynamics.simulate.Stepper` on the
    generic engine) to rounding over a step; a test holds whole runs to 1e-9.
    """

    def __init__(self, vehicle, law: Law, y0: NDArray, dt: float, t0: float = 0.0):
        _build()
        self.vehicle, self.law, self.dt = vehicle, law, float(dt)
        self.disk = isinstance(vehicle, RollingDisk)
        self._row = law.vehicle.tolist()
        self.b = pack(vehicle, y0)
        self.n = self.b.shape[1]
        self.t0 = self.t = float(t0)
        self.steps = 0
        self.phase = np.zeros(self.n, dtype=np.int64)
        self.status = np.zeros(self.n, dtype=np.int64)
        """0 while a vehicle runs; else the step (from 1) at which it would have blown up."""
        self.switch_t = np.full((self.n, law.phases, 3), np.nan)
        """switch_t[i, p]: (t, x, y) where vehicle i entered phase p (NaN: not yet)."""
        self._all = np.arange(self.n, dtype=np.int64)
        self.check_switches()

    def load(self, y: NDArray, t: float, phase: int) -> None:
        """One vehicle's state, time and phase, to go on from (the live loop's Stepper)."""
        v = y.tolist()
        th = v[2]
        if self.disk:  # b = (x, y, θ, θ, φ, θ̇, φ̇, cos θ, sin θ)
            col = [v[0], v[1], th, th, v[3], v[6], v[7], math.cos(th), math.sin(th)]
        else:  # b = (x, y, θ, ψ_R, ψ_L, ψ̇_R, ψ̇_L, cos θ, sin θ)
            col = [v[0], v[1], th, v[3], v[4], v[8], v[9], math.cos(th), math.sin(th)]
        self.b[:, 0] = col
        self.t0 = self.t = float(t)
        self.steps = 0
        self.phase[:] = phase
        self.status[:] = 0
        self.switch_t[:] = np.nan

    def speed(self, lanes: NDArray | None = None) -> NDArray:
        """v, each vehicle's velocity along its heading."""
        b = self.b if lanes is None else self.b[:, lanes]
        return self.law.vehicle[0] * b[U1] + self.law.vehicle[1] * b[U2]

    def turn_rate(self, lanes: NDArray | None = None) -> NDArray:
        """ω = θ̇."""
        b = self.b if lanes is None else self.b[:, lanes]
        return self.law.vehicle[2] * b[U1] + self.law.vehicle[3] * b[U2]

    def check_switches(self) -> None:
        """Enter the next phase where a switch already holds (at the start, as the reference)."""
        self.advance(0)

    def advance(self, count: int, lanes: NDArray | None = None) -> None:
        """``count`` steps of the vehicles ``lanes`` (all by default)."""
        idx = self._all if lanes is None else np.asarray(lanes, dtype=np.int64)
        L = self.law
        if count == 0:  # only the switches that hold now
            self._settle(idx)
            return
        _kernel("advance", idx.size)(
            L.vehicle,
            L.terms,
            L.start,
            L.laws,
            self.b,
            self.phase,
            self.status,
            float(self.t),
            float(self.dt),
            int(count),
            self.switch_t,
            idx,
        )
        self.steps += count
        self.t = self.t0 + self.steps * self.dt

    def _settle(self, idx: NDArray) -> None:
        last = self.law.phases - 1
        for i in idx:
            while self.phase[i] < last:
                g = _switch_py(self.law, int(self.phase[i]), self.b[:, i])
                if g <= 0.0:
                    break
                self.phase[i] += 1
                self.switch_t[i, self.phase[i]] = (self.t, self.b[X, i], self.b[Y, i])

    def torques(self, lanes: NDArray | None = None) -> NDArray:
        """(N, 2): each vehicle's two torques now (disk (τ_θ, τ_φ), robot (τ_R, τ_L))."""
        idx = self._all if lanes is None else np.asarray(lanes, dtype=np.int64)
        out = np.empty((2, idx.size))
        L = self.law
        _kernel("torques", idx.size)(
            L.vehicle, L.terms, L.start, L.laws, self.b, self.phase, idx, out
        )
        return out.T

    @property
    def y(self) -> NDArray:
        """(N, 2n): the states in the live loop's coordinates (q, q̇)."""
        return unpack(self.vehicle, self.b, self.law.vehicle)

    def y1(self) -> NDArray:
        """The first vehicle's state (2n,), as :attr:`y` [0] (cheaper: no arrays between)."""
        x, y, th, a1, a2, u1, u2, c, s = self.b[:, 0].tolist()
        r = self._row
        v, w = r[0] * u1 + r[1] * u2, r[2] * u1 + r[3] * u2
        if self.disk:
            return np.array([x, y, th, a2, v * c, v * s, w, u2])
        return np.array([x, y, th, a1, a2, v * c, v * s, w, u1, u2])


def _switch_py(law: Law, p: int, z: NDArray) -> float:
    """:func:`_switch` in Python (for the few checks outside the kernel)."""
    _build()
    return float(_switch(law.vehicle, law.laws, p, np.ascontiguousarray(z)))


def available() -> bool:
    """numba is a core dependency; this says whether it imports here."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True
