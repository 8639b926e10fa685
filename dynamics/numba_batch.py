"""An optional numba kernel for the disk batch: the same loop as :class:`dynamics.batch.DiskBatch`
compiled, in blocks of 256 disks (each operation over a block in a row, which the compiler turns
into vector instructions), the blocks spread over the cores.

Only for what it can write in closed form: plain descent (one phase, τ* of (6.4.2) with either
saturation and the fade) on a surface of goal bowls, line and path troughs (PT-1/PT-2), drives,
Gaussian bumps (truncated as :class:`surfaces.surface.ObstacleIndex` truncates them) and keep-out
barriers. Anything else (curves, heading laws, several phases) is for the numpy batch:
:func:`kernel_for` returns None. numba is an extra (``pip install 'virtual-surfaces[numba]'``),
never required: without it :func:`kernel_for` returns None too. The kernel does the numpy
batch's arithmetic in the same order (no fast-math: FMA contraction would gain ~15 % and leave
1.6e-12 on the bowl after 60 s), so its states equal the batch's bit for bit; a test holds them
to 1e-12 over whole runs.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.loop_tables import WIDTH, term_table
from dynamics.vehicles import RollingDisk

ROWS = 8
"""The batch state's rows as :mod:`dynamics.batch` lays them out (X, Y, TH, PHI, THD, PHD, C, S)."""


_compiled: dict[str, Any] = {}
compile_seconds: float | None = None
"""How long the kernel took to compile (None: not yet)."""


def available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def threads(n: int | None = None) -> int:
    """The number of threads the kernel runs on (set to ``n`` first, if given)."""
    import numba

    if n is not None:
        numba.set_num_threads(n)
    return numba.get_num_threads()


def prange(n: int) -> range:
    """``numba.prange`` once compiled (the plain ``range`` before)."""
    return range(n)


BLOCK = 256
"""Disks a thread steps together: each operation runs over a block's disks in a row, so the
compiler can put four of them in one AVX register (one disk at a time waits on every square root
and division in turn: 9 M disk-steps/s a core). Measured on the line, 10,000 disks, 2 threads:
64 → ~35, 128 → ~52, 256 → ~55, 512 → ~40 M disk-steps/s (a block's 40 rows stay in L2)."""


def _gradient(table, x, y, gx, gy):
    """∇V* of the table's terms at the block's points, into gx, gy (the numpy batch's
    arithmetic, term by term in the table's order)."""
    m = x.shape[0]
    for i in range(m):
        gx[i] = 0.0
        gy[i] = 0.0
    for r in range(table.shape[0]):
        kind = int(table[r, 0])
        p1, p2, p3, p4, p5 = table[r, 1], table[r, 2], table[r, 3], table[r, 4], table[r, 5]
        if kind == 0:  # goal bowl (x_f, y_f, w, max_slope)
            if p4 == 0.0:
                for i in range(m):
                    gx[i] += p3 * (x[i] - p1)
                    gy[i] += p3 * (y[i] - p2)
            else:
                d = p4 / p3
                dd = d * d
                for i in range(m):
                    dx, dy = x[i] - p1, y[i] - p2
                    k = p3 / math.sqrt(1.0 + (dx * dx + dy * dy) / dd)
                    gx[i] += k * dx
                    gy[i] += k * dy
        elif kind == 1:  # line trough (x_f, y_f, w, max_slope, -, sin β, cos β)
            s, c = table[r, 6], table[r, 7]
            d = p4 / p3 if p4 != 0.0 else 1.0
            for i in range(m):
                n = (y[i] - p2) * c - (x[i] - p1) * s
                if p4 == 0.0:
                    dV = p3 * n
                else:
                    dV = p3 * n / math.sqrt(1.0 + (n / d) ** 2)
                gx[i] += -dV * s
                gy[i] += dV * c
        elif kind == 2:  # PT-1 (y0, w)
            for i in range(m):
                gy[i] += p2 * (y[i] - p1)
        elif kind == 3:  # PT-2 (y0, A, k, w)
            for i in range(m):
                e = y[i] - p1 - p2 * math.sin(p3 * x[i])
                gx[i] += -p4 * e * p2 * p3 * math.cos(p3 * x[i])
                gy[i] += p4 * e
        elif kind == 4:  # drive (its gradient)
            for i in range(m):
                gx[i] += p1
                gy[i] += p2
        elif kind == 5:  # Gaussian bump (x_o, y_o, amp, beta, R²)
            g0 = -2.0 * p3 / p4
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                r2 = dx * dx + dy * dy
                if r2 < p5:
                    g = g0 * math.exp(-r2 / p4)
                    gx[i] += g * dx
                    gy[i] += g * dy
        else:  # keep-out barrier (x_o, y_o, R, width, strength)
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                r = math.hypot(dx, dy)
                if r < p3 + p4 and r != 0.0:
                    u = max(r - p3, 1e-3 * p4)
                    inv = 1.0 / u - 1.0 / p4
                    k = -2.0 * p5 * inv / (u * u) / r
                    gx[i] += k * dx
                    gy[i] += k * dy


def _torques(table, law, z, g, tt, tp):
    """τ_θ (τ* of (6.4.2) less the damping) and τ_φ (the matching of (6.2.7) less the damping)
    at the block's states ``z`` (rows x, y, θ̇, φ̇, cos θ, sin θ) into tt, tp; ∇V* into ``g``."""
    rho, K, a, norm, fade2 = law[0], law[3], law[4], law[5], law[6]
    x, y, thd, phd, c, s = z[0], z[1], z[2], z[3], z[4], z[5]
    Vx, Vy = g[0], g[1]
    _gradient(table, x, y, Vx, Vy)
    if norm != 0.0:  # τ* saturated by |∇V*|, or by each component
        for i in range(x.shape[0]):
            k = 1.0 / math.sqrt(Vx[i] * Vx[i] + Vy[i] * Vy[i] + 1.0)
            tt[i] = K * (s[i] * (Vx[i] * k) - c[i] * (Vy[i] * k))
    else:
        for i in range(x.shape[0]):
            sx = Vx[i] / math.sqrt(Vx[i] * Vx[i] + 1.0)
            sy = Vy[i] / math.sqrt(Vy[i] * Vy[i] + 1.0)
            tt[i] = K * (s[i] * sx - c[i] * sy)
    if fade2 != 0.0:  # τ* fades where the surface is flat
        for i in range(x.shape[0]):
            g2 = Vx[i] * Vx[i] + Vy[i] * Vy[i]
            tt[i] = tt[i] * (g2 / (g2 + fade2))
    for i in range(x.shape[0]):
        tt[i] = tt[i] - a * thd[i]
        tp[i] = -a * phd[i] - rho * (Vx[i] * c[i] + Vy[i] * s[i])


def _rates(table, law, z, g, out):
    """The closed loop's rates at the block's states ``z`` into ``out`` (rows ẋ, ẏ, θ̇, φ̇, θ̈,
    φ̈, (cos θ)˙, (sin θ)˙)."""
    rho, inv_J, inv_M = law[0], law[1], law[2]
    thd, phd, c, s = z[2], z[3], z[4], z[5]
    _torques(table, law, z, g, out[4], out[5])
    for i in range(thd.shape[0]):
        rp = rho * phd[i]
        out[0, i] = c[i] * rp
        out[1, i] = s[i] * rp
        out[2, i] = thd[i]
        out[3, i] = phd[i]
        out[4, i] = out[4, i] * inv_J
        out[5, i] = out[5, i] * inv_M
        out[6, i] = -s[i] * thd[i]
        out[7, i] = c[i] * thd[i]


INPUTS = (0, 1, 4, 5, 6, 7)
"""The batch state's rows the rates depend on (x, y, θ̇, φ̇, cos θ, sin θ), and their rates'."""


def _step(b, table, law, h, count, active):
    """``count`` RK4 steps of the disks ``active`` of ``b``, a block of disks per task."""
    n = active.shape[0]
    blocks = (n + BLOCK - 1) // BLOCK
    for q in prange(blocks):
        lo = q * BLOCK
        m = min(n, lo + BLOCK) - lo
        y = np.empty((ROWS, m))  # the block's states
        z = np.empty((6, m))  # a stage's inputs
        g = np.empty((2, m))  # ∇V* there
        k4 = np.empty((4, ROWS, m))  # the four stages' rates
        for j in range(ROWS):
            for i in range(m):
                y[j, i] = b[j, active[lo + i]]
        for _ in range(count):
            for r in range(6):
                zr, yr = z[r], y[INPUTS[r]]
                for i in range(m):
                    zr[i] = yr[i]
            _rates(table, law, z, g, k4[0])
            for stage in range(1, 4):
                hs = h if stage == 3 else 0.5 * h
                prev = k4[stage - 1]
                for r in range(6):
                    zr, yr, pr = z[r], y[INPUTS[r]], prev[INPUTS[r]]
                    for i in range(m):
                        zr[i] = yr[i] + hs * pr[i]
                _rates(table, law, z, g, k4[stage])
            k = h / 6.0
            for j in range(ROWS):
                yj, a1, a2, a3, a4 = y[j], k4[0, j], k4[1, j], k4[2, j], k4[3, j]
                for i in range(m):
                    yj[i] = yj[i] + k * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])
            c, s = y[6], y[7]
            for i in range(m):
                r = 1.0 / math.sqrt(c[i] * c[i] + s[i] * s[i])
                c[i] = c[i] * r
                s[i] = s[i] * r
        for j in range(ROWS):
            for i in range(m):
                b[j, active[lo + i]] = y[j, i]


def _torques_now(b, table, law, active, tt, tp):
    """(τ_θ, τ_φ) now of the disks ``active`` of ``b`` into tt, tp (in that order)."""
    n = active.shape[0]
    for q in prange((n + BLOCK - 1) // BLOCK):
        lo = q * BLOCK
        m = min(n, lo + BLOCK) - lo
        z = np.empty((6, m))
        g = np.empty((2, m))
        for r in range(6):
            for i in range(m):
                z[r, i] = b[INPUTS[r], active[lo + i]]
        _torques(table, law, z, g, tt[lo : lo + m], tp[lo : lo + m])


def _build():
    """Compile the kernel (once per process; numba caches the machine code on disk, so another
    process loads it in about a second); the time goes to :data:`compile_seconds`."""
    global compile_seconds, prange, _gradient, _torques, _rates, _step, _torques_now
    if "step" in _compiled:
        return _compiled["step"], _compiled["torques"]
    import numba

    t0 = time.perf_counter()
    prange = numba.prange
    fast = {"cache": True, "error_model": "numpy"}
    _gradient = numba.njit(**fast)(_gradient)
    _torques = numba.njit(**fast)(_torques)
    _rates = numba.njit(**fast)(_rates)
    _step = numba.njit(parallel=True, **fast)(_step)
    _torques_now = numba.njit(parallel=True, **fast)(_torques_now)
    # compile (or load) now, on a one-disk batch, so that the first real call is not the one
    b = np.zeros((ROWS, 1))
    b[6, 0] = 1.0
    one, none = np.zeros(1, dtype=np.int64), np.zeros((0, WIDTH))
    _step(b, none, np.ones(7), 0.01, 1, one)
    _torques_now(b, none, np.ones(7), one, np.empty(1), np.empty(1))
    compile_seconds = time.perf_counter() - t0
    _compiled["step"], _compiled["torques"] = _step, _torques_now
    return _step, _torques_now


class Kernel:
    """The compiled RK4 of one descent law on one surface, for a batch state (8, N)."""

    def __init__(self, disk: RollingDisk, table: NDArray, gains):
        self.step_fn, self.torques_fn = _build()
        self.table = np.ascontiguousarray(table)
        self.law = np.array(
            [
                disk.rho,
                1.0 / disk.J_spin,
                1.0 / disk.rolling_inertia(),
                gains.K_star,
                gains.a,
                1.0 if gains.saturation == "norm" else 0.0,
                gains.fade * gains.fade,
            ]
        )

    def step(self, b: NDArray, h: float, count: int, active: NDArray) -> None:
        """``count`` RK4 steps of size h of the disks ``active`` of ``b``, in place."""
        self.step_fn(b, self.table, self.law, h, count, np.asarray(active, dtype=np.int64))

    def torques(self, b: NDArray, active: NDArray) -> tuple[NDArray, NDArray]:
        """(τ_θ, τ_φ) now of the disks ``active`` of ``b``: the numpy batch's numbers."""
        tt, tp = np.empty(len(active)), np.empty(len(active))
        self.torques_fn(b, self.table, self.law, np.asarray(active, dtype=np.int64), tt, tp)
        return tt, tp


def kernel_for(disk, strategy) -> Kernel | None:
    """The compiled kernel for this disk and strategy, or None (numba missing, or something
    the kernel does not write: several phases, a heading law, curves)."""
    if not available() or not isinstance(disk, RollingDisk):
        return None
    phases: Any = getattr(strategy, "phases", ())
    if len(phases) != 1 or phases[0].heading is not None:
        return None
    table = term_table(phases[0].surface)
    if table is None:
        return None
    return Kernel(disk, table, phases[0].gains)
