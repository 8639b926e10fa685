"""An optional numba kernel for the disk batch: the same loop as :class:`dynamics.batch.DiskBatch`
compiled, one disk at a time in plain floats, the disks spread over the cores.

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

from dynamics.vehicles import RollingDisk

ROWS = 8
"""The batch state's rows as :mod:`dynamics.batch` lays them out (X, Y, TH, PHI, THD, PHD, C, S)."""

GOAL, LINE, PATH_LINE, PATH_SINE, DRIVE, BUMP, BARRIER = range(7)
WIDTH = 8
"""Numbers per term in the kernel's table: (kind, then up to seven parameters)."""

_compiled: dict[str, Any] = {}
compile_seconds: float | None = None
"""How long the kernel took to compile (None: not yet)."""


def available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def term_table(surface) -> NDArray | None:
    """The surface's terms as rows of the kernel's table, or None if one is not supported."""
    rows: list[tuple] = []
    for t in surface.terms:
        kind = t.kind
        if kind == "goal":
            rows.append((GOAL, t.x_f, t.y_f, t.weight, t.max_slope, 0.0))
        elif kind == "line":  # sin β, cos β once (as gradient_at computes them)
            b = t.beta
            rows.append((LINE, t.x_f, t.y_f, t.weight, t.max_slope, 0.0, math.sin(b), math.cos(b)))
        elif kind == "path" and t.shape == "line":
            rows.append((PATH_LINE, t.y0, t.weight, 0.0, 0.0, 0.0))
        elif kind == "path":
            rows.append((PATH_SINE, t.y0, t.amplitude, t.wavenumber, t.weight, 0.0))
        elif kind == "drive":  # its constant gradient, as gradient_at computes it
            k = t.weight * t.c
            rows.append((DRIVE, -k * math.cos(t.gamma), -k * math.sin(t.gamma), 0.0, 0.0, 0.0))
        elif kind == "obstacle":  # truncated at the radius the obstacle index uses
            h = abs(t.weight * t.alpha)
            R = type(t)(alpha=2 * h, beta=t.beta).radius()  # its default tolerance, as there
            rows.append((BUMP, t.x_o, t.y_o, 0.5 * t.weight * t.alpha, t.beta, R * R))
        elif kind == "barrier":
            rows.append((BARRIER, t.x_o, t.y_o, t.radius, t.width, t.strength))
        else:
            return None
    out = np.zeros((len(rows), WIDTH))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def prange(n: int) -> range:
    """``numba.prange`` once compiled (the plain ``range`` before)."""
    return range(n)


def _gradient(table, x, y):
    gx = 0.0
    gy = 0.0
    for r in range(table.shape[0]):
        kind = int(table[r, 0])
        p1, p2, p3, p4, p5 = table[r, 1], table[r, 2], table[r, 3], table[r, 4], table[r, 5]
        if kind == 0:  # goal bowl (x_f, y_f, w, max_slope)
            dx, dy = x - p1, y - p2
            if p4 == 0.0:
                k = p3
            else:
                d = p4 / p3
                k = p3 / math.sqrt(1.0 + (dx * dx + dy * dy) / (d * d))
            gx += k * dx
            gy += k * dy
        elif kind == 1:  # line trough (x_f, y_f, w, max_slope, -, sin β, cos β)
            s, c = table[r, 6], table[r, 7]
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
            r = math.hypot(dx, dy)
            if r < p3 + p4 and r != 0.0:
                u = max(r - p3, 1e-3 * p4)
                inv = 1.0 / u - 1.0 / p4
                dV = -2.0 * p5 * inv / (u * u)
                gx += dV * dx / r
                gy += dV * dy / r
    return gx, gy


def _rates(table, law, x, y, thd, phd, c, s):
    rho, inv_J, inv_M, K, a, norm, fade2 = (
        law[0],
        law[1],
        law[2],
        law[3],
        law[4],
        law[5],
        law[6],
    )
    Vx, Vy = _gradient(table, x, y)
    if norm != 0.0:
        k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
        sx, sy = Vx * k, Vy * k
    else:
        sx, sy = Vx / math.sqrt(Vx * Vx + 1.0), Vy / math.sqrt(Vy * Vy + 1.0)
    tau = K * (s * sx - c * sy)
    if fade2 != 0.0:
        g2 = Vx * Vx + Vy * Vy
        tau = tau * (g2 / (g2 + fade2))
    tau_theta = tau - a * thd
    tau_phi = -a * phd - rho * (Vx * c + Vy * s)
    rp = rho * phd
    return c * rp, s * rp, thd, phd, tau_theta * inv_J, tau_phi * inv_M, -s * thd, c * thd


def _step(b, table, law, h, count, active):
    for q in prange(active.shape[0]):
        i = active[q]
        x, y, th, ph, w, p, c, s = (
            b[0, i],
            b[1, i],
            b[2, i],
            b[3, i],
            b[4, i],
            b[5, i],
            b[6, i],
            b[7, i],
        )
        for _ in range(count):
            a1 = _rates(table, law, x, y, w, p, c, s)
            h2 = 0.5 * h
            a2 = _rates(table, law, x + h2 * a1[0], y + h2 * a1[1], w + h2 * a1[4],
                       p + h2 * a1[5], c + h2 * a1[6], s + h2 * a1[7])  # fmt: skip
            a3 = _rates(table, law, x + h2 * a2[0], y + h2 * a2[1], w + h2 * a2[4],
                       p + h2 * a2[5], c + h2 * a2[6], s + h2 * a2[7])  # fmt: skip
            a4 = _rates(table, law, x + h * a3[0], y + h * a3[1], w + h * a3[4],
                       p + h * a3[5], c + h * a3[6], s + h * a3[7])  # fmt: skip
            k = h / 6.0
            x = x + k * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0])
            y = y + k * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1])
            th = th + k * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2])
            ph = ph + k * (a1[3] + 2.0 * (a2[3] + a3[3]) + a4[3])
            w = w + k * (a1[4] + 2.0 * (a2[4] + a3[4]) + a4[4])
            p = p + k * (a1[5] + 2.0 * (a2[5] + a3[5]) + a4[5])
            c = c + k * (a1[6] + 2.0 * (a2[6] + a3[6]) + a4[6])
            s = s + k * (a1[7] + 2.0 * (a2[7] + a3[7]) + a4[7])
            r = 1.0 / math.sqrt(c * c + s * s)
            c, s = c * r, s * r
        b[0, i], b[1, i], b[2, i], b[3, i], b[4, i], b[5, i], b[6, i], b[7, i] = (
            x,
            y,
            th,
            ph,
            w,
            p,
            c,
            s,
        )


def _build():
    """Compile the kernel (once per process; numba caches the machine code on disk, so another
    process loads it in about a second); the time goes to :data:`compile_seconds`."""
    global compile_seconds, prange, _gradient, _rates, _step
    if "step" in _compiled:
        return _compiled["step"]
    import numba

    t0 = time.perf_counter()
    prange = numba.prange
    fast = {"cache": True, "error_model": "numpy"}
    _gradient = numba.njit(inline="always", **fast)(_gradient)
    _rates = numba.njit(inline="always", **fast)(_rates)
    _step = numba.njit(parallel=True, **fast)(_step)
    # compile (or load) now, on a one-disk batch, so that the first real call is not the one
    b = np.zeros((ROWS, 1))
    b[6, 0] = 1.0
    _step(b, np.zeros((0, WIDTH)), np.ones(7), 0.01, 1, np.zeros(1, dtype=np.int64))
    compile_seconds = time.perf_counter() - t0
    _compiled["step"] = _step
    return _step


class Kernel:
    """The compiled RK4 of one descent law on one surface, for a batch state (8, N)."""

    def __init__(self, disk: RollingDisk, table: NDArray, gains):
        self.step_fn = _build()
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
