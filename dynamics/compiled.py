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
(6.2.7) in closed form, :func:`dynamics.loop_tables.vehicle_row`) and M the inverse of its
reduced inertia ((5.4.9) with ψ̈_L as corrected in ERRATA item 1). τ* is (6.4.2) with its
saturation and fade, a heading potential −K_θ sin(θ − θ_f) (conclusion 4), or the path heading
law of :class:`dynamics.control.PathHeading` (its sin(θ − θ_d) by the angle addition formulas).

**cos θ and sin θ** of each stage's θ are :func:`dynamics.trig.sincos`'s (fdlibm's polynomials,
within 1 ulp of libm's, which the reference evaluates: libm's calls cannot be vectorized), and
are carried beside θ in the state (the switches and the conversion to (q, q̇) read them).

**Surfaces** are tables of terms (:func:`dynamics.loop_tables.term_table`): goal bowls, line
troughs, path troughs PT-1 and PT-2, drives, Gaussian bumps (truncated as
:class:`surfaces.surface.ObstacleIndex` truncates them), keep-out barriers, and the curve
terms (a trough and an eased drive along a smooth curve), summed in the order
:class:`surfaces.surface.Surface` sums them. A curve's closest point is found as
:class:`surfaces.curve.Curve` finds it for one point: Newton from the vehicle's last answer
where a bound certifies that it gives the global search's answer, else from the nearest dense
sample (:func:`_closest`); each vehicle keeps its own warm starts. The path heading law reads
the same closest point. Moving barriers (the other vehicles of a fleet, the movers) are rows
whose centres :func:`_fleet` sets before each step (:func:`dynamics.loop_tables.fleet_law`).

The file is long because the kernel's parts (gradient, torques, rates, RK4, switches, the
loop) are compiled together and are read together; the tables it reads are
:mod:`dynamics.loop_tables`.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.loop_tables import LAW, U1, U2, WARM, WIDTH, Law, X, Y, pack, unpack, vehicle_row
from dynamics.loop_tables import law_for as law_for
from dynamics.loop_tables import translational_mass as translational_mass
from dynamics.trig import exp, sincos
from dynamics.vehicles import RollingDisk

MAX_ABS = 1e8
"""|state| beyond which a vehicle has blown up (as :data:`dynamics.integrate.MAX_ABS`)."""

BLOCK = 256
"""Vehicles a thread steps together: each operation runs over a block in a row, which the
compiler turns into vector instructions."""

REGROUP = 50
"""Steps after which a long call forms its blocks again by phase (vehicles that switched)."""

BISECTIONS = 40
"""Halvings of the step that locate a switch (the reference's count)."""


# -- the kernel (compiled by :func:`_build`) --------------------------------------------------
_sincos = sincos
"""(sin, cos) of one number: :func:`dynamics.trig.sincos` (libm's are not vectorized)."""
_exp = exp
"""e^x: :func:`dynamics.trig.exp` (libm's is not vectorized)."""


def _piece(flat, off, n, u, guess):
    """``bisect_right(knots, u) − 1`` clipped to the pieces, knots ``flat[off : off + n]``:
    ``guess`` if u lies in its piece (Newton's next u mostly does), else by bisection."""
    if 0 <= guess <= n - 2:
        if (guess == 0 or flat[off + guess] <= u) and (guess == n - 2 or u < flat[off + guess + 1]):
            return guess
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if u < flat[off + mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    if k < 0:
        return 0
    if k > n - 2:
        return n - 2
    return k


def _beyond(flat, o, px, py, reach):
    """Whether every sample of the chunk whose bounding circle is ``flat[o : o + 3]`` is
    farther from (px, py) than ``reach`` (:func:`_reach`): no square root per chunk."""
    ex, ey = flat[o] - px, flat[o + 1] - py
    lim = flat[o + 2] + reach
    return ex * ex + ey * ey > lim * lim


def _reach(best):
    """The distance whose square is ``best``, rounded up (room for the rounding of the
    chunk test: a chunk is skipped only if it cannot hold a sample as near as ``best``)."""
    return math.sqrt(best) * (1.0 + 1e-9) + 1e-300


def _d2(flat, od, j, px, py):
    """The squared distance from (px, py) to dense sample j."""
    ex, ey = flat[od + 3 * j] - px, flat[od + 3 * j + 1] - py
    return ex * ex + ey * ey


def _scan(curves, c, flat, a, b, px, py, reach):
    """The dense sample of curve ``c`` among a to b − 1 nearest to (px, py): (its squared
    distance, its index), the first of equals as a scan of every sample in order finds it;
    (inf, −1): none as near as ``reach``. Every CHUNK² samples and every CHUNK of them whose
    bounding circle is farther than the nearest so far (or than ``reach``) are skipped."""
    m, od, C = int(curves[c, 8]), int(curves[c, 9]), int(curves[c, 17])
    oc, os = int(curves[c, 18]), int(curves[c, 19])
    CC = C * C
    best = math.inf
    i = -1
    j = max(a, 0)
    b = min(b, m)
    while j < b:
        Q = j // CC
        q_end = min(b, Q * CC + CC)
        if _beyond(flat, os + 3 * Q, px, py, reach):
            j = q_end
            continue
        while j < q_end:
            q = j // C
            end = min(q_end, q * C + C)
            if not _beyond(flat, oc + 3 * q, px, py, reach):
                was = best
                for k in range(j, end):
                    d2 = _d2(flat, od, k, px, py)
                    if d2 < best:
                        best, i = d2, k
                if best < was:
                    reach = min(reach, _reach(best))
            j = end
    return best, i


def _nearest(curves, c, flat, a, b, px, py):
    """The least squared distance from (px, py) to the dense samples a to b − 1 (inf: none),
    the range's end samples bounding it from the start (so that few chunks are read)."""
    od = int(curves[c, 9])
    j = max(a, 0)
    if j >= b:
        return math.inf
    reach = _reach(min(_d2(flat, od, j, px, py), _d2(flat, od, b - 1, px, py)))
    return _scan(curves, c, flat, j, b, px, py, reach)[0]


def _start(curves, c, flat, warm, px, py):
    """Where Newton starts on curve ``c`` (header ``curves[c]``, numbers ``flat``, see
    :meth:`surfaces.curve.Curve.kernel_tables`) for (px, py): (u, k), k a guess of u's piece.

    ``warm[c]`` = (u, x₀, y₀, r, k) is the vehicle's last answer and where its last global
    search was: within r of (x₀, y₀) Newton starts from u (r < 0: none yet), with its piece k
    as the first guess of :func:`_piece` (which checks it: any guess gives the same piece);
    else from the nearest dense sample (the global search), and r becomes the certified radius
    of that search (``Curve._start_u``)."""
    ex, ey = px - warm[c, 1], py - warm[c, 2]
    if warm[c, 3] >= 0.0 and ex * ex + ey * ey < warm[c, 3] * warm[c, 3]:
        return warm[c, 0], int(warm[c, 4])
    return _global(curves, c, flat, warm, px, py), -1


def _global(curves, c, flat, warm, px, py):
    """:func:`_start`'s global search (a kernel of its own, called by few closest points, so
    that its loops are compiled once): the u of the nearest dense sample, and ``warm[c]``'s
    anchor and certified radius."""
    closed, window = curves[c, 0] != 0.0, int(curves[c, 2])
    m, od = int(curves[c, 8]), int(curves[c, 9])
    # the sample at the last answer bounds the least distance from the start (the chunk
    # holding the nearest is never skipped: the same i as a scan of every sample)
    at = min(max(int(warm[c, 0] * ((m - 1) / curves[c, 1]) + 0.5), 0), m - 1)
    best, i = _scan(curves, c, flat, 0, m, px, py, _reach(_d2(flat, od, at, px, py)))
    if i < 0:  # (rounding: not seen)
        best, i = _d2(flat, od, at, px, py), at
    lo, hi = i - window, i + window  # the window about i (2 window + 1 ≤ m)
    if closed and lo < 0:
        far = _nearest(curves, c, flat, hi + 1, lo + m, px, py)
    elif closed and hi >= m:
        far = _nearest(curves, c, flat, hi - m + 1, lo, px, py)
    else:
        far = _nearest(curves, c, flat, 0, lo, px, py)
        far = min(far, _nearest(curves, c, flat, hi + 1, m, px, py))
    warm[c, 1], warm[c, 2] = px, py
    warm[c, 3] = 0.5 * (math.sqrt(far) - math.sqrt(best))
    return flat[od + 3 * i + 2]


def _at(curves, c, flat, u, k):
    """Curve c at u: (k, c_x, c_y, c'_x, c'_y, c''_x, c''_y) by Horner on its piece k (the
    argument a guess of it)."""
    nk, ok, op = int(curves[c, 5]), int(curves[c, 6]), int(curves[c, 7])
    k = _piece(flat, ok, nk, u, k)
    h = u - flat[ok + k]
    b = op + 8 * k
    ax, bx, cx_, dx_ = flat[b], flat[b + 1], flat[b + 2], flat[b + 3]
    ay, by, cy_, dy_ = flat[b + 4], flat[b + 5], flat[b + 6], flat[b + 7]
    cx = ((ax * h + bx) * h + cx_) * h + dx_
    cy = ((ay * h + by) * h + cy_) * h + dy_
    dx1 = (3 * ax * h + 2 * bx) * h + cx_
    dy1 = (3 * ay * h + 2 * by) * h + cy_
    return k, cx, cy, dx1, dy1, 6 * ax * h + 2 * bx, 6 * ay * h + 2 * by


def _newton(curves, c, u, left, extra, prev, px, py, cx, cy, dx1, dy1, dx2, dy2):
    """One Newton step on c'(u)·(c(u) − p) = 0 from u (the curve there given), at most one
    dense spacing long: (u, left, extra, moved, stop, final). ``left`` Newton steps and
    ``extra`` clipped ones remain; stop: it did not move; final: it has converged (one more
    evaluation, at the new u), as ``Curve._closest_scalar`` decides."""
    closed, u_end, h_max, tol = curves[c, 0] != 0.0, curves[c, 1], curves[c, 3], curves[c, 4]
    ex, ey = cx - px, cy - py
    F = dx1 * ex + dy1 * ey
    dF = dx1 * dx1 + dy1 * dy1 + dx2 * ex + dy2 * ey
    step = F / dF if dF > 0 else 0.0
    if step > h_max or step < -h_max:  # a long way to go along the stretch
        step = h_max if step > 0 else -h_max
        if extra:
            extra -= 1
        else:
            left -= 1
    else:
        left -= 1
    if closed:  # (u − step) mod u_end, as Python's % gives it (|step| ≤ h_max < u_end)
        u = u - step
        if u < 0.0:
            u += u_end
        elif u >= u_end:
            u -= u_end
        moved = abs(step)
    else:
        new = u - step
        new = 0.0 if new < 0.0 else u_end if new > u_end else new
        moved, u = abs(new - u), new
    final = moved < tol or (
        moved <= 1e-3 * prev and prev < h_max and moved * moved * moved < tol * prev * prev
    )
    return u, left, extra, moved, moved == 0.0, final


def _answer(curves, c, flat, u, px, py, cx, cy, dx1, dy1, dx2, dy2):
    """The closest point's numbers from u and the curve there: (u, c_x, c_y, t_x, t_y,
    arc-gradient scale, κ, signed offset, s)."""
    closed, u_end = curves[c, 0] != 0.0, curves[c, 1]
    speed2 = dx1 * dx1 + dy1 * dy1
    denom = speed2 + dx2 * (cx - px) + dy2 * (cy - py)
    scale = speed2 / denom if denom > 0.5 * speed2 else 2.0
    if not closed:
        if u >= u_end:
            scale = 0.0
        elif u <= 0.0:
            scale = 1.0
    speed = math.sqrt(speed2)
    tx, ty = dx1 / speed, dy1 / speed
    if not closed and u <= 0.0:  # behind the start s runs on along the start's tangent
        s = (px - curves[c, 13]) * curves[c, 15] + (py - curves[c, 14]) * curves[c, 16]
    else:
        ns, osk, osc = int(curves[c, 10]), int(curves[c, 11]), int(curves[c, 12])
        j = min(int(u * ((ns - 1) / u_end)), ns - 2)  # (s's knots: the dense samples' u, evenly)
        j = _piece(flat, osk, ns, u, j)
        h = u - flat[osk + j]
        b = osc + 4 * j
        s = ((flat[b] * h + flat[b + 1]) * h + flat[b + 2]) * h + flat[b + 3]
    kappa = (dx1 * dy2 - dy1 * dx2) / (speed2 * speed)
    offset = (px - cx) * -ty + (py - cy) * tx  # along the left normal (−t_y, t_x)
    return u, cx, cy, tx, ty, scale, kappa, offset, s


NEWTON = 6
"""Newton steps of a closest point (clipped ones besides), as ``Curve.nearest_at`` takes."""


def _closest(curves, c, flat, warm, px, py, cp):
    """The closest point on curve ``c`` to (px, py) into ``cp[c]`` (:func:`_answer`'s
    numbers), as ``Curve._closest_scalar`` finds it: Newton from :func:`_start`, each step
    :func:`_newton`, until it stops or has converged; ``warm[c]`` keeps the answer."""
    u, k = _start(curves, c, flat, warm, px, py)
    left, extra = NEWTON, 2 * int(curves[c, 2])
    final = False
    prev = 0.0
    while True:
        k, cx, cy, dx1, dy1, dx2, dy2 = _at(curves, c, flat, u, k)
        if final or left == 0:
            break
        u, left, extra, moved, stop, final = _newton(
            curves, c, u, left, extra, prev, px, py, cx, cy, dx1, dy1, dx2, dy2
        )
        if stop:  # held at an end (or F = 0): the curve there is the one just found
            break
        prev = moved
    warm[c, 0] = u
    warm[c, 4] = k
    r = _answer(curves, c, flat, u, px, py, cx, cy, dx1, dy1, dx2, dy2)
    for j in range(9):
        cp[c, j] = r[j]


def _closest_all(curves, flat, warm, x, y, cp):
    """Every curve's closest point to (x, y) into the rows of ``cp`` (the path terms and the
    path heading law of a stage all read them)."""
    for c in range(curves.shape[0]):
        _closest(curves, c, flat, warm, x, y, cp)


def _distances(curves, flat, warm, lanes, x, y, out):
    """The distance of each point j to curve 0, its closest point found by :func:`_closest`
    from the point's own warm start ``warm[lanes[j]]`` (as the loop finds a vehicle's)."""
    cp = np.empty((1, 9))
    for j in range(lanes.size):
        _closest(curves, 0, flat, warm[lanes[j]], x[j], y[j], cp)
        ex, ey = x[j] - cp[0, 1], y[j] - cp[0, 2]
        out[j] = math.sqrt(ex * ex + ey * ey)


def _gradient(terms, lo, hi, x, y, cp):
    """∇V* of the table's rows lo to hi at one point, term by term in the table's order
    (``cp``: the curves' closest points to it, by :func:`_closest_all`)."""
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
            sn, cs = _sincos(p3 * x)
            e = y - p1 - p2 * sn
            gx += -p4 * e * p2 * p3 * cs
            gy += p4 * e
        elif kind == 4:  # drive (its gradient)
            gx += p1
            gy += p2
        elif kind == 5:  # Gaussian bump (x_o, y_o, amp, beta, R²)
            dx, dy = x - p1, y - p2
            r2 = dx * dx + dy * dy
            if r2 < p5:
                g = -2.0 * p3 / p4 * _exp(-r2 / p4)
                gx += g * dx
                gy += g * dy
        elif kind == 7:  # curve trough (curve, w): w (p − c(p))
            c = int(p1)
            gx += p2 * (x - cp[c, 1])
            gy += p2 * (y - cp[c, 2])
        elif kind == 8:  # curve drive (curve, −w c, ease, where easing starts, a u short of it)
            c = int(p1)
            k = p2 * cp[c, 5]
            if p3 > 0.0 and cp[c, 0] >= p5:
                w = (cp[c, 8] - p4) / p3
                if w > 0.0:
                    w = min(w, 1.0)
                    k *= 1.0 - w * w
            gx += k * cp[c, 3]
            gy += k * cp[c, 4]
        elif kind == 9:  # a moving barrier (R, R + w, 10⁻³ w, 1/w, −2 strength, centre)
            dx, dy = x - terms[r, 6], y - terms[r, 7]
            r2 = dx * dx + dy * dy
            if r2 < p2 * p2 and r2 != 0.0:  # as MovingBarriers.gradient_at
                rr = math.sqrt(r2)
                if rr < p2:
                    u = max(rr - p1, p3)
                    f = p5 * (1.0 / u - p4) / (u * u) / rr
                    gx += f * dx
                    gy += f * dy
        else:  # keep-out barrier (x_o, y_o, R, width, strength)
            dx, dy = x - p1, y - p2
            rr = math.sqrt(dx * dx + dy * dy)  # (hypot is a call: not vectorized)
            if rr < p3 + p4 and rr != 0.0:
                u = max(rr - p3, 1e-3 * p4)
                inv = 1.0 / u - 1.0 / p4
                k = -2.0 * p5 * inv / (u * u) / rr
                gx += k * dx
                gy += k * dy
    return gx, gy


def _torques(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2):
    """(τ₁, τ₂) of phase ``p``'s law at one state (``warm``: the vehicle's warm starts on the
    curves, ``cp`` room for their closest points)."""
    if curves.shape[0]:
        _closest_all(curves, flat, warm, x, y, cp)
    Vx, Vy = _gradient(terms, start[p], start[p + 1], x, y, cp)
    if laws[p, 4] == 0.0:  # τ* of (6.4.2)
        if laws[p, 2] != 0.0:
            k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
            tau = laws[p, 0] * (s * (Vx * k) - c * (Vy * k))
        else:
            tau = laws[p, 0] * (
                s * (Vx / math.sqrt(Vx * Vx + 1.0)) - c * (Vy / math.sqrt(Vy * Vy + 1.0))
            )
        if laws[p, 3] != 0.0:
            g2 = Vx * Vx + Vy * Vy
            tau = tau * (g2 / (g2 + laws[p, 3]))
    elif laws[p, 4] == 1.0:  # a heading potential: −K_θ sin(θ − θ_f)
        tau = -laws[p, 5] * _sincos(th - laws[p, 6])[0]
    else:  # the path heading law on curve laws[p, 16] (K_θ, b, k_n, a at 5, 17, 18, 19)
        k = int(laws[p, 16])
        kappa = cp[k, 6]
        directed = True
        if curves[k, 0] == 0.0 and cp[k, 0] >= curves[k, 1]:  # past an open path's end
            kappa = 0.0
            directed = False
        rate = (veh[0] * u1 + veh[1] * u2) * kappa
        # sin(θ − θ_d), θ_d = θ_t − atan(k_n n), by the angle addition formulas: with
        # (cos θ_t, sin θ_t) = t and cos atan z = 1/√(1 + z²), sin atan z = z/√(1 + z²)
        tx, ty = cp[k, 3], cp[k, 4]
        z = laws[p, 18] * cp[k, 7]
        r = 1.0 / math.sqrt(1.0 + z * z)
        sin_t, cos_t = s * tx - c * ty, c * tx + s * ty  # of θ − θ_t
        sin_e = (sin_t + cos_t * z) * r
        if not directed and cos_t - sin_t * z < 0.0:  # aiming at a point: either way will do
            sin_e = -sin_e  # (the error wrapped to [−π/2, π/2) is off by π)
        w = veh[2] * u1 + veh[3] * u2
        tau = -laws[p, 5] * sin_e - laws[p, 17] * (w - rate) + laws[p, 19] * rate
    G = Vx * c + Vy * s
    a = laws[p, 1]
    return veh[4] * G + veh[6] * tau - a * u1, veh[5] * G + veh[7] * tau - a * u2


def _rates(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) at one state under phase ``p``."""
    t1, t2 = _torques(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2)
    return _motion(veh, t1, t2, c, s, u1, u2)


def _motion(veh, t1, t2, c, s, u1, u2):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) on D under the torques (τ₁, τ₂)."""
    v = veh[0] * u1 + veh[1] * u2
    return (
        v * c,
        v * s,
        veh[2] * u1 + veh[3] * u2,
        veh[8] * t1 + veh[9] * t2,
        veh[10] * t1 + veh[11] * t2,
    )


def _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, h, out):
    """One RK4 step of size h of the state ``z`` (9 rows) under phase ``p``, into ``out``.

    The four stages are one loop around one call of the rates (compiled once, not four
    times); the sums are the classic formula's, term for term."""
    x, y, th, a1, a2, u1, u2, c, s = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8]
    h2 = 0.5 * h
    X, Y_, T, U1_, U2_, C_, S_ = x, y, th, u1, u2, c, s  # the stage's point
    ax = ay = at = a1r = a2r = bx = by = bt = b1r = b2r = 0.0
    cx = cy = ct = c1r = c2r = dx = dy = dt = d1r = d2r = 0.0
    b1 = b2 = c1 = c2 = d1 = d2 = 0.0
    for k in range(4):
        rx, ry, rt, r1, r2 = _rates(
            veh, terms, start, laws, curves, flat, warm, cp, p, X, Y_, T, C_, S_, U1_, U2_
        )
        f = h2 if k < 2 else h  # the next stage's reach
        if k == 0:
            ax, ay, at, a1r, a2r = rx, ry, rt, r1, r2
        elif k == 1:
            bx, by, bt, b1r, b2r = rx, ry, rt, r1, r2
        elif k == 2:
            cx, cy, ct, c1r, c2r = rx, ry, rt, r1, r2
        else:
            dx, dy, dt, d1r, d2r = rx, ry, rt, r1, r2
            break
        X, Y_, T = x + f * rx, y + f * ry, th + f * rt
        U1_, U2_ = u1 + f * r1, u2 + f * r2
        S_, C_ = _sincos(T)
        if k == 0:
            b1, b2 = U1_, U2_
        elif k == 1:
            c1, c2 = U1_, U2_
        else:
            d1, d2 = U1_, U2_
    q = h / 6.0
    out[0] = x + q * (ax + 2.0 * (bx + cx) + dx)
    out[1] = y + q * (ay + 2.0 * (by + cy) + dy)
    out[2] = th + q * (at + 2.0 * (bt + ct) + dt)
    out[3] = a1 + q * (u1 + 2.0 * (b1 + c1) + d1)
    out[4] = a2 + q * (u2 + 2.0 * (b2 + c2) + d2)
    out[5] = u1 + q * (a1r + 2.0 * (b1r + c1r) + d1r)
    out[6] = u2 + q * (a2r + 2.0 * (b2r + c2r) + d2r)
    out[8], out[7] = _sincos(out[2])


def _switch(veh, laws, p, z):
    """g of phase ``p``'s switch at the state ``z`` (−1 where it has none)."""
    kind = int(laws[p, 8])
    if kind == 0:
        return -1.0
    c, s = z[7], z[8]
    if kind == 1:  # Orient-Settle: cos(θ − θ_f) − cos ε
        return c * laws[p, 9] + s * laws[p, 10] - laws[p, 11]
    if kind == 2:  # park's approach: on the line and stopped
        off = (
            abs((z[1] - laws[p, 10]) * laws[p, 11] - (z[0] - laws[p, 9]) * laws[p, 12])
            / laws[p, 13]
        )
        v = veh[0] * z[5] + veh[1] * z[6]
        return 1.0 - max(off, math.hypot(v * c, v * s) / laws[p, 14])
    # park's turn: aligned and still
    e = (z[2] - laws[p, 9] + math.pi) % (2.0 * math.pi) - math.pi
    w = veh[2] * z[5] + veh[3] * z[6]
    return 1.0 - max(abs(e) / laws[p, 10], abs(w) / laws[p, 11])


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


def _lane(
    veh,
    terms,
    start,
    laws,
    curves,
    flat,
    warm,
    last,
    state,
    out,
    phase,
    i,
    t0,
    h,
    count,
    switch_t,
    z,
    new,
    mid,
    cp,
):
    """``count`` steps of size h of vehicle i from ``state[:, i]`` in ``phase[i]`` (up to its
    ``last`` phase) into ``out[:, i]`` and ``phase[i]``; a phase's switch inside a step is
    located by bisection on the step's time, the next phase entered there (its time into
    ``switch_t``) and the step completed in it. Returns 0, or the step (from 1) whose state
    would leave the finite or pass MAX_ABS (then ``out[:, i]`` is the last good one). ``z``,
    ``new``, ``mid`` (9 each) and ``cp`` are room to work in."""
    for j in range(9):
        z[j] = state[j, i]
    p = phase[i]
    bad = 0
    for k in range(count):
        _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, h, new)
        if p < last and _switch(veh, laws, p, new) > 0.0:
            lo, hi = 0.0, h
            for _ in range(40):
                m = 0.5 * (lo + hi)
                _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, m, mid)
                if _switch(veh, laws, p, mid) > 0.0:
                    hi = m
                else:
                    lo = m
            _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, hi, mid)
            p += 1
            _mark(switch_t, i, p, t0 + k * h + hi, mid)
            while p < last and _switch(veh, laws, p, mid) > 0.0:
                p += 1  # a new phase may end at once too
                _mark(switch_t, i, p, t0 + k * h + hi, mid)
            _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, mid, h - hi, new)
        if _bad(new):
            bad = k + 1
            break
        for j in range(9):
            z[j] = new[j]
        while p < last and _switch(veh, laws, p, z) > 0.0:
            p += 1  # as the reference checks after each step
            _mark(switch_t, i, p, t0 + (k + 1) * h, z)
    for j in range(9):
        out[j, i] = z[j]
    phase[i] = p
    return bad


def _advance(
    veh,
    terms,
    start,
    laws,
    curves,
    flat,
    warm,
    last,
    state,
    phase,
    status,
    t0,
    h,
    count,
    switch_t,
    lanes,
):
    """``count`` steps of size h of the vehicles ``lanes`` of ``state`` (ROWS, N), each in its
    own phase (:func:`_lane`); one that would blow up stops where it was, its status set to
    the number of that step."""
    for q in range(lanes.shape[0]):
        i = lanes[q]
        if status[i] != 0:
            continue
        z, new, mid = np.empty(9), np.empty(9), np.empty(9)
        cp = np.empty((curves.shape[0], 9))
        status[i] = _lane(
            veh,
            terms,
            start,
            laws,
            curves,
            flat,
            warm[i],
            last[i],
            state,
            state,
            phase,
            i,
            t0,
            h,
            count,
            switch_t,
            z,
            new,
            mid,
            cp,
        )


def _gradient_block(terms, lo, hi, x, y, cpb, gx, gy, m):
    """∇V* of the table's rows lo to hi at the block's m points into gx, gy: :func:`_gradient`'s
    arithmetic term by term, each term one loop over the block (which the compiler vectorizes;
    ``cpb[c, :, i]``: lane i's closest point on curve c, by :func:`_closest_block`; moving rows
    are not here: such phases step lane by lane)."""
    for i in range(m):
        gx[i] = 0.0
        gy[i] = 0.0
    for r in range(lo, hi):
        kind = int(terms[r, 0])
        p1, p2, p3, p4, p5 = terms[r, 1], terms[r, 2], terms[r, 3], terms[r, 4], terms[r, 5]
        if kind == 0:  # goal bowl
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
        elif kind == 1:  # line trough
            s, c = terms[r, 6], terms[r, 7]
            d = p4 / p3 if p4 != 0.0 else 1.0
            for i in range(m):
                n = (y[i] - p2) * c - (x[i] - p1) * s
                if p4 == 0.0:
                    dV = p3 * n
                else:
                    dV = p3 * n / math.sqrt(1.0 + (n / d) ** 2)
                gx[i] += -dV * s
                gy[i] += dV * c
        elif kind == 2:  # PT-1
            for i in range(m):
                gy[i] += p2 * (y[i] - p1)
        elif kind == 3:  # PT-2
            for i in range(m):
                sn, cs = _sincos(p3 * x[i])
                e = y[i] - p1 - p2 * sn
                gx[i] += -p4 * e * p2 * p3 * cs
                gy[i] += p4 * e
        elif kind == 4:  # drive
            for i in range(m):
                gx[i] += p1
                gy[i] += p2
        elif kind == 5:  # Gaussian bump (every lane's e^(−r²/β), kept where r² < R²)
            near = math.inf  # (a bump no lane is near costs one pass, not an e^x a lane)
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                near = min(near, dx * dx + dy * dy)
            if not near < p5:
                continue
            q = -2.0 * p3 / p4
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                r2 = dx * dx + dy * dy
                g = q * _exp(-r2 / p4)
                g = g if r2 < p5 else 0.0
                gx[i] += g * dx
                gy[i] += g * dy
        elif kind == 7:  # curve trough
            c = int(p1)
            ccx, ccy = cpb[c, 1], cpb[c, 2]
            for i in range(m):
                gx[i] += p2 * (x[i] - ccx[i])
                gy[i] += p2 * (y[i] - ccy[i])
        elif kind == 8:  # curve drive
            c = int(p1)
            cu, cscale, ctx, cty, cs = cpb[c, 0], cpb[c, 5], cpb[c, 3], cpb[c, 4], cpb[c, 8]
            for i in range(m):
                k = p2 * cscale[i]
                if p3 > 0.0 and cu[i] >= p5:
                    w = (cs[i] - p4) / p3
                    if w > 0.0:
                        w = min(w, 1.0)
                        k *= 1.0 - w * w
                gx[i] += k * ctx[i]
                gy[i] += k * cty[i]
        else:  # keep-out barrier
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                rr = math.sqrt(dx * dx + dy * dy)  # (hypot is a call: not vectorized)
                if rr < p3 + p4 and rr != 0.0:
                    u = max(rr - p3, 1e-3 * p4)
                    inv = 1.0 / u - 1.0 / p4
                    k = -2.0 * p5 * inv / (u * u) / rr
                    gx[i] += k * dx
                    gy[i] += k * dy


def _closest_block(curves, flat, warm, ids, x, y, cpb, work, m):
    """Each lane's closest points on every curve, from its own warm starts (``warm[ids[j]]``),
    into ``cpb[c, :, j]``: :func:`_closest`'s steps for each lane, the lanes' Newton steps
    taken in turn (each lane's chain of divisions waits on itself only, so the processor
    overlaps the lanes'); ``work`` (13 rows) is room for the lanes' Newton state."""
    U, K, LEFT, EXTRA = work[0], work[1], work[2], work[3]
    FINAL, PREV, DONE = work[4], work[5], work[6]
    CX, CY, DX1, DY1, DX2, DY2 = work[7], work[8], work[9], work[10], work[11], work[12]
    for c in range(curves.shape[0]):
        for j in range(m):
            U[j], k = _start(curves, c, flat, warm[ids[j]], x[j], y[j])
            K[j] = k
            LEFT[j], EXTRA[j] = NEWTON, 2 * int(curves[c, 2])
            FINAL[j] = PREV[j] = DONE[j] = 0.0
        active = m
        while active > 0:
            for j in range(m):
                if DONE[j] != 0.0:
                    continue
                k, cx, cy, dx1, dy1, dx2, dy2 = _at(curves, c, flat, U[j], int(K[j]))
                K[j], CX[j], CY[j], DX1[j], DY1[j], DX2[j], DY2[j] = k, cx, cy, dx1, dy1, dx2, dy2
                if FINAL[j] != 0.0 or LEFT[j] == 0.0:
                    DONE[j] = 1.0
                    active -= 1
                    continue
                xj, yj, left, extra = x[j], y[j], int(LEFT[j]), int(EXTRA[j])
                u, left, extra, moved, stop, final = _newton(
                    curves, c, U[j], left, extra, PREV[j], xj, yj, cx, cy, dx1, dy1, dx2, dy2
                )
                U[j], LEFT[j], EXTRA[j] = u, left, extra
                if stop:
                    DONE[j] = 1.0
                    active -= 1
                    continue
                FINAL[j] = 1.0 if final else 0.0
                PREV[j] = moved
        for j in range(m):
            i = ids[j]
            warm[i, c, 0] = U[j]
            warm[i, c, 4] = K[j]
            r = _answer(
                curves, c, flat, U[j], x[j], y[j], CX[j], CY[j], DX1[j], DY1[j], DX2[j], DY2[j]
            )
            for q in range(9):
                cpb[c, q, j] = r[q]


def _rates_block(veh, terms, start, laws, curves, flat, warm, ids, cpb, work, p, z, g, out, m):
    """:func:`_rates` of phase ``p`` at the block's stage points ``z`` (rows x, y, θ, u₁, u₂,
    cos θ, sin θ) into ``out`` (rows ẋ, ẏ, θ̇, u̇₁, u̇₂); ``g`` (3 rows) is room to work in,
    ``cpb`` and ``work`` room for the lanes' closest points (:func:`_closest_block`)."""
    x, y, th, u1, u2, c, s = z[0], z[1], z[2], z[3], z[4], z[5], z[6]
    Vx, Vy, tau = g[0], g[1], g[2]
    if curves.shape[0]:
        _closest_block(curves, flat, warm, ids, x, y, cpb, work, m)
    _gradient_block(terms, start[p], start[p + 1], x, y, cpb, Vx, Vy, m)
    K = laws[p, 0]
    if laws[p, 4] == 0.0:  # τ* of (6.4.2)
        if laws[p, 2] != 0.0:
            for i in range(m):
                k = 1.0 / math.sqrt(Vx[i] * Vx[i] + Vy[i] * Vy[i] + 1.0)
                tau[i] = K * (s[i] * (Vx[i] * k) - c[i] * (Vy[i] * k))
        else:
            for i in range(m):
                sx = Vx[i] / math.sqrt(Vx[i] * Vx[i] + 1.0)
                sy = Vy[i] / math.sqrt(Vy[i] * Vy[i] + 1.0)
                tau[i] = K * (s[i] * sx - c[i] * sy)
        if laws[p, 3] != 0.0:
            f2 = laws[p, 3]
            for i in range(m):
                g2 = Vx[i] * Vx[i] + Vy[i] * Vy[i]
                tau[i] = tau[i] * (g2 / (g2 + f2))
    elif laws[p, 4] == 1.0:  # a heading potential
        Kt, tf = laws[p, 5], laws[p, 6]
        for i in range(m):
            tau[i] = -Kt * _sincos(th[i] - tf)[0]
    else:  # the path heading law, as in :func:`_torques`
        k = int(laws[p, 16])
        Kt, b, kn, ka = laws[p, 5], laws[p, 17], laws[p, 18], laws[p, 19]
        open_path, u_end = curves[k, 0] == 0.0, curves[k, 1]
        cu, ctx, cty, ckappa, coff = cpb[k, 0], cpb[k, 3], cpb[k, 4], cpb[k, 6], cpb[k, 7]
        w0, w1, w2, w3 = veh[0], veh[1], veh[2], veh[3]
        for i in range(m):
            kappa = ckappa[i]
            directed = True
            if open_path and cu[i] >= u_end:  # past an open path's end
                kappa = 0.0
                directed = False
            rate = (w0 * u1[i] + w1 * u2[i]) * kappa
            tx, ty = ctx[i], cty[i]
            zn = kn * coff[i]
            r = 1.0 / math.sqrt(1.0 + zn * zn)
            sin_t, cos_t = s[i] * tx - c[i] * ty, c[i] * tx + s[i] * ty
            sin_e = (sin_t + cos_t * zn) * r
            if not directed and cos_t - sin_t * zn < 0.0:
                sin_e = -sin_e
            w = w2 * u1[i] + w3 * u2[i]
            tau[i] = -Kt * sin_e - b * (w - rate) + ka * rate
    a = laws[p, 1]
    rx, ry, rt, r1, r2 = out[0], out[1], out[2], out[3], out[4]
    # the numbers in locals: a store into the block could alias the tables (so each would be
    # loaded again at each vehicle, and the loop not vectorized)
    v0, v1, v2, v3, v4, v5 = veh[0], veh[1], veh[2], veh[3], veh[4], veh[5]
    v6, v7, v8, v9, v10, v11 = veh[6], veh[7], veh[8], veh[9], veh[10], veh[11]
    for i in range(m):
        G = Vx[i] * c[i] + Vy[i] * s[i]
        t1 = v4 * G + v6 * tau[i] - a * u1[i]
        t2 = v5 * G + v7 * tau[i] - a * u2[i]
        r1[i] = v8 * t1 + v9 * t2
        r2[i] = v10 * t1 + v11 * t2
    for i in range(m):
        v = v0 * u1[i] + v1 * u2[i]
        rx[i] = v * c[i]
        ry[i] = v * s[i]
        rt[i] = v2 * u1[i] + v3 * u2[i]


def _block(
    veh,
    terms,
    start,
    laws,
    curves,
    flat,
    warm,
    last,
    state,
    phase,
    status,
    t0,
    h,
    count,
    switch_t,
    order,
    lo,
    hi,
):
    """``count`` steps of the vehicles ``order[lo:hi]`` (all in one phase p that
    :func:`_blockable` says a block can step) together: :func:`_rk4`'s arithmetic, each
    operation over the block. After each step, a vehicle whose switch fires or that would
    blow up leaves the block: it goes on from the state before that step lane by lane
    (:func:`_lane`, which locates the switch), so its numbers are a single run's."""
    m = hi - lo
    p = phase[order[lo]]
    ids = np.empty(m, dtype=np.int64)
    y, new = np.empty((9, m)), np.empty((9, m))
    st = np.empty((3, 7, m))  # the inputs of stages 2 to 4
    R = np.empty((4, 5, m))  # the four stages' rates
    g = np.empty((3, m))
    y0 = np.empty((7, m))  # the first stage's inputs, in the stages' row order
    flag = np.empty(m)  # a vehicle that would blow up at this step
    z, nw, md, zz = np.empty(9), np.empty(9), np.empty(9), np.empty(9)
    nc = curves.shape[0]
    cp = np.empty((nc, 9))
    cpb = np.empty((nc, 9, m))  # the lanes' closest points at a stage
    work = np.empty((13, m))  # their Newton steps' state
    saved = np.empty((m, nc, WARM))  # their warm starts before this step (a leaver's put back)
    for j in range(m):
        ids[j] = order[lo + j]
        for r in range(9):
            y[r, j] = state[r, ids[j]]
    h2 = 0.5 * h
    q = h / 6.0
    watch = laws[p, 8] != 0.0
    for step in range(count):
        if m == 0:
            break
        for j in range(m):
            y0[0, j], y0[1, j], y0[2, j] = y[0, j], y[1, j], y[2, j]
            y0[3, j], y0[4, j], y0[5, j], y0[6, j] = y[5, j], y[6, j], y[7, j], y[8, j]
        for j in range(m if nc else 0):
            for c in range(nc):
                for r in range(WARM):
                    saved[j, c, r] = warm[ids[j], c, r]
        for k in range(4):
            zin = y0 if k == 0 else st[k - 1]
            _rates_block(
                veh, terms, start, laws, curves, flat, warm, ids, cpb, work, p, zin, g, R[k], m
            )
            if k < 3:
                f = h2 if k < 2 else h
                nxt, rk = st[k], R[k]
                for r in range(5):
                    a, b, dst = y0[r], rk[r], nxt[r]
                    for j in range(m):
                        dst[j] = a[j] + f * b[j]
                th, cc, ss = nxt[2], nxt[5], nxt[6]
                for j in range(m):
                    ss[j], cc[j] = _sincos(th[j])
        for r in range(3):  # x, y, θ
            a, b1, b2, b3, b4, dst = y[r], R[0, r], R[1, r], R[2, r], R[3, r], new[r]
            for j in range(m):
                dst[j] = a[j] + q * (b1[j] + 2.0 * (b2[j] + b3[j]) + b4[j])
        for r in range(2):  # the angles, by the stages' u
            a, u, b2, b3, b4, dst = (
                y[3 + r],
                y[5 + r],
                st[0, 3 + r],
                st[1, 3 + r],
                st[2, 3 + r],
                new[3 + r],
            )
            for j in range(m):
                dst[j] = a[j] + q * (u[j] + 2.0 * (b2[j] + b3[j]) + b4[j])
        for r in range(2):  # u
            a, b1, b2, b3, b4, dst = (
                y[5 + r],
                R[0, 3 + r],
                R[1, 3 + r],
                R[2, 3 + r],
                R[3, 3 + r],
                new[5 + r],
            )
            for j in range(m):
                dst[j] = a[j] + q * (b1[j] + 2.0 * (b2[j] + b3[j]) + b4[j])
        th, cc, ss = new[2], new[7], new[8]
        for j in range(m):
            ss[j], cc[j] = _sincos(th[j])
        for j in range(m):
            flag[j] = 0.0
        for r in range(9):  # |state| past MAX_ABS or not finite (NaN fails the test too)
            a = new[r]
            for j in range(m):
                if not abs(a[j]) <= 1e8:
                    flag[j] = 1.0
        j = 0
        while j < m and (watch or _any(flag, m)):  # who leaves the block at this step
            i = ids[j]
            leave = flag[j] != 0.0
            if not leave and watch and p < last[i]:
                for r in range(9):
                    zz[r] = new[r, j]
                leave = _switch(veh, laws, p, zz) > 0.0
            if not leave:
                j += 1
                continue
            for r in range(9):
                state[r, i] = y[r, j]
            for c in range(nc):  # its warm starts as they were before the step
                for r in range(WARM):
                    warm[i, c, r] = saved[j, c, r]
            bad = _lane(
                veh,
                terms,
                start,
                laws,
                curves,
                flat,
                warm[i],
                last[i],
                state,
                state,
                phase,
                i,
                t0 + step * h,
                h,
                count - step,
                switch_t,
                z,
                nw,
                md,
                cp,
            )
            status[i] = step + bad if bad else 0
            m -= 1
            if j < m:  # the last one takes its place
                ids[j] = ids[m]
                flag[j] = flag[m]
                for r in range(9):
                    y[r, j] = y[r, m]
                    new[r, j] = new[r, m]
                for c in range(nc):
                    for r in range(WARM):
                        saved[j, c, r] = saved[m, c, r]
        for r in range(9):
            a, dst = new[r], y[r]
            for j in range(m):
                dst[j] = a[j]
    for j in range(m):
        for r in range(9):
            state[r, ids[j]] = y[r, j]


def _any(flag, m):
    for j in range(m):
        if flag[j] != 0.0:
            return True
    return False


def _advance_blocks(
    veh,
    terms,
    start,
    laws,
    curves,
    flat,
    warm,
    last,
    state,
    phase,
    status,
    t0,
    h,
    count,
    switch_t,
    order,
    bounds,
):
    """:func:`_block` on each block ``order[bounds[b] : bounds[b + 1]]``, one after the other,
    without the GIL: the engine runs a share of the blocks on each core in threads (numba's
    parallel loop around it would compile for 20 s more)."""
    for b in range(bounds.shape[0] - 1):
        _block(
            veh,
            terms,
            start,
            laws,
            curves,
            flat,
            warm,
            last,
            state,
            phase,
            status,
            t0,
            h,
            count,
            switch_t,
            order,
            bounds[b],
            bounds[b + 1],
        )


def _fleet(
    veh,
    terms,
    start,
    laws,
    curves,
    flat,
    warm,
    last,
    moving,
    centres,
    radii,
    state,
    phase,
    status,
    t0,
    h,
    count,
    switch_t,
    near,
):
    """``count`` steps of a fleet: before each step the moving barriers' centres are set to
    the other vehicles' positions and the movers' ``centres[k]`` (every vehicle sees the
    others where they were at the step's start: zero-order hold, as
    :class:`dynamics.fleet.Fleet`), then every vehicle takes the step. A step in which one
    would blow up is not taken (its status becomes 1) and the steps taken are returned.
    ``near`` = (least squared distance between two vehicles, least clearance to a mover of
    ``radii``) after any step, at the movers' ``centres[k + 1]``."""
    n = state.shape[1]
    out, ph = np.empty_like(state), np.empty_like(phase)
    z, new, mid = np.empty(9), np.empty(9), np.empty(9)
    cp = np.empty((curves.shape[0], 9))
    for k in range(count):
        for r in range(moving.shape[1]):
            row, j = moving[0, r], moving[1, r]
            if j >= 0:
                terms[row, 6], terms[row, 7] = state[0, j], state[1, j]
            else:
                terms[row, 6], terms[row, 7] = centres[k, -1 - j, 0], centres[k, -1 - j, 1]
        ph[:] = phase
        for i in range(n):
            if _lane(
                veh,
                terms,
                start,
                laws,
                curves,
                flat,
                warm[i],
                last[i],
                state,
                out,
                ph,
                i,
                t0 + k * h,
                h,
                1,
                switch_t,
                z,
                new,
                mid,
                cp,
            ):
                status[i] = 1
                return k
        state[:, :] = out
        phase[:] = ph
        for i in range(n):
            for j in range(i + 1, n):
                dx, dy = state[0, i] - state[0, j], state[1, i] - state[1, j]
                near[0] = min(near[0], dx * dx + dy * dy)
        for m in range(radii.shape[0]):
            d2 = math.inf
            for i in range(n):
                dx, dy = state[0, i] - centres[k + 1, m, 0], state[1, i] - centres[k + 1, m, 1]
                d2 = min(d2, dx * dx + dy * dy)
            near[1] = min(near[1], math.sqrt(d2) - radii[m])
    return count


def _torques_once(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2):
    """:func:`_torques`, compiled on its own (the torques now are not a hot loop)."""
    return _torques(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2)


def _torques_now(veh, terms, start, laws, curves, flat, warm, state, phase, lanes, out):
    """(τ₁, τ₂) now of the vehicles ``lanes`` into out (2, len(lanes))."""
    for q in range(lanes.shape[0]):
        i = lanes[q]
        cp = np.empty((curves.shape[0], 9))
        t1, t2 = _torques_once(
            veh,
            terms,
            start,
            laws,
            curves,
            flat,
            warm[i],
            cp,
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


def _rates_now(veh, terms, start, laws, curves, flat, warm, p, z, out):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) at the state ``z`` (9 rows) under phase ``p``, into ``out``."""
    cp = np.empty((curves.shape[0], 9))
    x, y, th, c, s, u1, u2 = z[0], z[1], z[2], z[7], z[8], z[5], z[6]
    t1, t2 = _torques_once(
        veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2
    )
    r = _motion(veh, t1, t2, c, s, u1, u2)
    for j in range(5):
        out[j] = r[j]


_compiled: dict[str, Any] = {}
compile_seconds: float | None = None
"""How long the kernels took to compile or load from numba's cache (None: not yet)."""
_preparing: dict[str, Any] = {}


def _build() -> tuple[Any, Any]:
    """Compile the kernel once per process (numba caches the machine code on disk: another
    process loads it); the time goes to :data:`compile_seconds`."""
    global compile_seconds, _gradient, _torques, _rates, _rk4, _switch, _bad
    global _advance, _torques_now, _mark, _rates_now, _piece, _closest, _closest_all, _nearest
    global _beyond, _start, _at, _newton, _answer, _d2, _reach, _scan, _global
    global _lane, _fleet, _torques_once, _motion, _sincos, _exp
    global _gradient_block, _rates_block, _block, _advance_blocks, _any, _closest_block
    global _distances
    if "advance" in _compiled:
        return _compiled["advance"], _compiled["torques"]
    import numba

    t0 = time.perf_counter()

    def inlined(f):
        return numba.njit(cache=True, error_model="numpy", inline="always")(f)

    def kernel(f, nogil: bool = False):
        return numba.njit(cache=True, error_model="numpy", nogil=nogil)(f)

    _torques_once = kernel(_torques_once)  # (the torques now: _torques once, not inlined)
    _gradient, _torques, _rates, _mark = map(inlined, (_gradient, _torques, _rates, _mark))
    _motion, _sincos, _exp = inlined(_motion), inlined(_sincos), inlined(_exp)
    _gradient_block, _rates_block = inlined(_gradient_block), inlined(_rates_block)
    _closest_block = kernel(_closest_block)
    _any = inlined(_any)
    _piece, _nearest, _beyond, _d2 = map(inlined, (_piece, _nearest, _beyond, _d2))
    _reach, _scan, _global = inlined(_reach), inlined(_scan), kernel(_global)
    _start, _at, _newton, _answer = map(inlined, (_start, _at, _newton, _answer))
    _closest, _closest_all = map(kernel, (_closest, _closest_all))
    _rk4, _switch, _bad, _rates_now, _lane = map(kernel, (_rk4, _switch, _bad, _rates_now, _lane))
    # one serial kernel each, without the GIL: many vehicles run a share per core in threads
    # (numba's parallel loops compiled for ~15 s more and woke threads for a few vehicles)
    _advance = kernel(_advance, nogil=True)
    _torques_now = kernel(_torques_now, nogil=True)
    _fleet = kernel(_fleet)
    _distances = kernel(_distances, nogil=True)
    _block = kernel(_block)
    _advance_blocks = kernel(_advance_blocks, nogil=True)  # (threads: Engine._advance_blocks)
    _warm()
    compile_seconds = time.perf_counter() - t0
    _compiled["advance"], _compiled["torques"] = _advance, _torques_now
    _compiled["fleet"] = _fleet
    _compiled["blocks"] = _advance_blocks
    _compiled["distances"] = _distances
    return _advance, _torques_now


PARALLEL_FROM = 64
"""Vehicles from which a call spreads them over the cores, in threads (fewer: this thread)."""


def _warm() -> None:
    """Call every kernel once on one vehicle: numba compiles them (or loads them from its
    cache) for the types every later call has."""
    disk = RollingDisk()
    terms = np.zeros((1, WIDTH))  # a goal bowl at the origin
    terms[0, 3] = 1.0
    row = vehicle_row(disk)
    assert row is not None
    law = Law(row, [terms], [np.zeros(LAW)])
    b = pack(disk, np.zeros((1, 8)))
    one = np.zeros(1, dtype=np.int64)
    phase, status, sw, warm = one.copy(), one.copy(), np.zeros((1, 1, 3)), law.warm_starts(1)
    _advance(*law.arrays, warm, law.last, b, phase, status, 0.0, 0.01, 1, sw, one)
    _torques_now(*law.arrays, warm, b, phase, one, np.empty((2, 1)))
    _rates_now(*law.arrays, warm[0], 0, b[:, 0].copy(), np.empty(5))
    order, bounds = np.zeros(1, dtype=np.int64), np.array([0, 1], dtype=np.int64)
    _advance_blocks(*law.arrays, warm, law.last, b, phase, status, 0.0, 0.01, 1, sw, order, bounds)
    centres, radii, near = np.zeros((2, 0, 2)), np.zeros(0), np.zeros(2)
    mv = (law.last, law.moving, centres, radii, b, phase, status)
    _fleet(*law.arrays, warm, *mv, 0.0, 0.01, 1, sw, near)


def rates(law: Law, phase: int, z: NDArray) -> NDArray:
    """The compiled (ẋ, ẏ, θ̇, u̇₁, u̇₂) of one engine state ``z`` (:data:`ROWS` numbers) under
    ``phase`` of ``law`` (for tests against the generic engine)."""
    _build()
    out = np.empty(5)
    z = np.ascontiguousarray(z, dtype=float)
    _rates_now(*law.arrays, law.warm_starts(1)[0], int(phase), z, out)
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
        self.first = np.broadcast_to(law.first, (self.n,)).copy()
        self.last = np.broadcast_to(law.last, (self.n,)).copy()
        """Each vehicle's first and last phase (a fleet's law holds every member's)."""
        self.phase = self.first.copy()
        self.status = np.zeros(self.n, dtype=np.int64)
        """0 while a vehicle runs; else the step (from 1) at which it would have blown up."""
        self.switch_t = np.full((self.n, law.phases, 3), np.nan)
        """switch_t[i, p]: (t, x, y) where vehicle i entered phase p (NaN: not yet)."""
        self.warm = law.warm_starts(self.n)
        """Each vehicle's warm start on each curve (see :func:`_closest`)."""
        self._all = np.arange(self.n, dtype=np.int64)
        self.check_switches()

    def load(self, y: NDArray, t: float, phase: int) -> None:
        """One vehicle's state, time and phase, to go on from (the live loop's Stepper)."""
        v = y.tolist()
        th = v[2]
        if self.disk:  # b = (x, y, θ, θ, φ, θ̇, φ̇, cos θ, sin θ)
            col = [v[0], v[1], th, th, v[3], v[6], v[7], *sincos(th)[::-1]]
        else:  # b = (x, y, θ, ψ_R, ψ_L, ψ̇_R, ψ̇_L, cos θ, sin θ)
            col = [v[0], v[1], th, v[3], v[4], v[8], v[9], *sincos(th)[::-1]]
        self.b[:, 0] = col
        self.t0 = self.t = float(t)
        self.steps = 0
        self.phase[:] = self.first + phase
        self.status[:] = 0
        self.switch_t[:] = np.nan
        self.warm[...] = self.law.warm_starts(1)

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
        blocks = idx.size >= PARALLEL_FROM and L.blockable.any()
        # a vehicle whose switch fires leaves its block until the end of the call: in long
        # calls the blocks are formed again every REGROUP steps
        part = REGROUP if blocks and L.phases > 1 else count
        for done in range(0, count, part):
            k = min(part, count - done)
            rest = self._advance_blocks(idx, k) if blocks else idx
            if rest.size:
                args = (
                    *L.arrays,
                    *(self.warm, self.last, self.b, self.phase, self.status),
                    *(float(self.t), float(self.dt), int(k), self.switch_t),
                )
                _spread(_compiled["advance"], args, rest)
            self.steps += k
            self.t = self.t0 + self.steps * self.dt

    def _advance_blocks(self, idx: NDArray, count: int) -> NDArray:
        """Step the vehicles of ``idx`` in a phase a block can step, in blocks of up to
        :data:`BLOCK` of one phase (:func:`_block`); returns the others (and those stopped)."""
        idx = idx[self.status[idx] == 0]
        ph = self.phase[idx]
        ok = self.law.blockable[ph]
        lanes, ph = idx[ok], ph[ok]
        if lanes.size:
            if ph.size > 1 and np.any(ph != ph[0]):
                by = np.argsort(ph, kind="stable")
                lanes, ph = lanes[by], ph[by]
            groups = np.concatenate([[0], np.flatnonzero(np.diff(ph)) + 1, [ph.size]])
            bounds = [b for a, e in itertools.pairwise(groups) for b in range(a, e, BLOCK)]
            bounds.append(ph.size)
            order = np.ascontiguousarray(lanes)
            args = (
                *self.law.arrays,
                *(self.warm, self.last, self.b, self.phase, self.status),
                *(float(self.t), float(self.dt), int(count), self.switch_t, order),
            )
            shares = _shares(bounds)
            if len(shares) == 1:
                _compiled["blocks"](*args, shares[0])
            else:
                list(_pool().map(lambda share: _compiled["blocks"](*args, share), shares))
        return idx[~ok]

    def _settle(self, idx: NDArray) -> None:
        for i in idx:
            while self.phase[i] < self.last[i]:
                g = _switch_py(self.law, int(self.phase[i]), self.b[:, i])
                if g <= 0.0:
                    break
                self.phase[i] += 1
                self.switch_t[i, self.phase[i]] = (self.t, self.b[X, i], self.b[Y, i])

    def advance_fleet(self, count: int, centres: NDArray, radii: NDArray, near: NDArray) -> int:
        """``count`` steps of the vehicles as one fleet (:func:`_fleet`): the movers at
        ``centres`` (count + 1, M, 2) by step, of keep-out ``radii``; ``near`` is updated.
        Returns the steps taken (fewer: a vehicle would have blown up, its status says)."""
        L = self.law
        done = _compiled["fleet"](
            *L.arrays,
            self.warm,
            self.last,
            L.moving,
            np.ascontiguousarray(centres, dtype=float),
            np.ascontiguousarray(radii, dtype=float),
            self.b,
            self.phase,
            self.status,
            float(self.t),
            float(self.dt),
            int(count),
            self.switch_t,
            near,
        )
        self.steps += done
        self.t = self.t0 + self.steps * self.dt
        return int(done)

    def torques(self, lanes: NDArray | None = None) -> NDArray:
        """(N, 2): each vehicle's two torques now (disk (τ_θ, τ_φ), robot (τ_R, τ_L))."""
        idx = self._all if lanes is None else np.asarray(lanes, dtype=np.int64)
        out = np.empty((2, idx.size))
        L = self.law
        _compiled["torques"](*L.arrays, self.warm, self.b, self.phase, idx, out)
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


def _spread(kernel, args: tuple, lanes: NDArray) -> None:
    """``kernel(*args, lanes)``, the lanes cut into a share per core run in threads (the kernel
    holds no GIL) from :data:`PARALLEL_FROM` vehicles."""
    cores = _threads() if lanes.size >= PARALLEL_FROM else 1
    if cores == 1:
        kernel(*args, lanes)
        return
    shares = [np.ascontiguousarray(a) for a in np.array_split(lanes, cores)]
    list(_pool().map(lambda share: kernel(*args, share), shares))


def _shares(bounds: list[int]) -> list[NDArray]:
    """The blocks' bounds cut into one run of whole blocks per core (each its own bounds)."""
    blocks = len(bounds) - 1
    cores = min(_threads(), blocks)
    cuts = [round(k * blocks / cores) for k in range(cores + 1)]
    return [np.array(bounds[a : b + 1], dtype=np.int64) for a, b in itertools.pairwise(cuts)]


def _threads() -> int:
    """The cores to spread over: numba's setting (``NUMBA_NUM_THREADS``, one in a pool's
    worker), read without starting numba's own threads."""
    import numba

    return max(1, int(numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


_executor: list[ThreadPoolExecutor] = []
os.register_at_fork(after_in_child=_executor.clear)  # a forked child makes its own threads


def _pool() -> ThreadPoolExecutor:
    """Threads for the blocks (the kernel holds no GIL), one per numba thread."""
    if not _executor:
        _executor.append(ThreadPoolExecutor(max_workers=_threads(), thread_name_prefix="blocks"))
    return _executor[0]


def _switch_py(law: Law, p: int, z: NDArray) -> float:
    """:func:`_switch` in Python (for the few checks outside the kernel)."""
    _build()
    return float(_switch(law.vehicle, law.laws, p, np.ascontiguousarray(z)))


class CurveDistance:
    """The distance from each of n points to a curve (:class:`surfaces.curve.Curve`), point j's
    closest point found from its last one, as the loop finds a vehicle's (:func:`_closest`):
    a basin map's measure against a path, at the cost of a few Newton steps a point."""

    def __init__(self, curve, n: int):
        _build()
        header, self.flat = curve.kernel_tables()
        self.header = np.ascontiguousarray(header[None, :])
        self.warm = np.zeros((n, 1, WARM))
        self.warm[..., 3] = -1.0  # no answer yet: the first search is global

    def __call__(self, x: NDArray, y: NDArray, lanes: NDArray) -> NDArray:
        """Distances of the points (x[j], y[j]), point j being number ``lanes[j]``."""
        out = np.empty(len(lanes))
        x, y = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float)
        lanes = np.ascontiguousarray(lanes, dtype=np.int64)
        _compiled["distances"](self.header, self.flat, self.warm, lanes, x, y, out)
        return out


def available() -> bool:
    """numba is a core dependency; this says whether it imports here."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True
