"""The compiled closed loop vehicle by vehicle (:mod:`dynamics.compiled`'s kernels): the
torques of a phase's law, the rates on D, one RK4 step, the switches located inside a step by
bisection as the reference :class:`dynamics.simulate.Stepper` locates them (:func:`lane`),
many vehicles (:func:`advance`), a fleet whose members are each other's moving barriers
(:func:`fleet`), and the torques and rates now.

The file is long because the step, its switch's bisection and the loops around them are one
closed loop, read in a row.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.kernels import closest, slope
from dynamics.trig import sincos

_sincos = sincos

BISECTIONS = 40
"""Halvings of the step that locate a switch (the reference's count)."""


def _torques(veh, terms, start, laws, curves, flat, warm, cp, p, x, y, th, c, s, u1, u2):
    """(τ₁, τ₂) of phase ``p``'s law at one state (``warm``: the vehicle's warm starts on the
    curves, ``cp`` room for their closest points)."""
    if curves.shape[0]:
        closest.closest_all(curves, flat, warm, x, y, cp)
    Vx, Vy = slope.gradient(terms, start[p], start[p + 1], x, y, cp)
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
    """One RK4 step of size h of the state ``z`` (9 rows) under phase ``p``, into ``out``
    (rows 0 to 8; rows 9 and 10: the torques at ``z``, its first stage's). h < 0: only those
    torques (:func:`torques_now`: no copy of the torques is compiled besides this one).

    The four stages are one loop around one call of the rates (compiled once, not four
    times); the sums are the classic formula's, term for term."""
    x, y, th, a1, a2, u1, u2, c, s = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8]
    h2 = 0.5 * h
    X, Y_, T, U1_, U2_, C_, S_ = x, y, th, u1, u2, c, s  # the stage's point
    ax = ay = at = a1r = a2r = bx = by = bt = b1r = b2r = 0.0
    cx = cy = ct = c1r = c2r = dx = dy = dt = d1r = d2r = 0.0
    b1 = b2 = c1 = c2 = d1 = d2 = 0.0
    for k in range(4):
        t1, t2 = _torques(
            veh, terms, start, laws, curves, flat, warm, cp, p, X, Y_, T, C_, S_, U1_, U2_
        )
        rx, ry, rt, r1, r2 = _motion(veh, t1, t2, C_, S_, U1_, U2_)
        f = h2 if k < 2 else h  # the next stage's reach
        if k == 0:
            out[9], out[10] = t1, t2
            if h < 0.0:
                return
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


def switch(veh, laws, p, z):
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


def lane(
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
        if p < last and switch(veh, laws, p, new) > 0.0:
            lo, hi = 0.0, h
            for _ in range(40):
                m = 0.5 * (lo + hi)
                _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, m, mid)
                if switch(veh, laws, p, mid) > 0.0:
                    hi = m
                else:
                    lo = m
            _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, hi, mid)
            p += 1
            _mark(switch_t, i, p, t0 + k * h + hi, mid)
            while p < last and switch(veh, laws, p, mid) > 0.0:
                p += 1  # a new phase may end at once too
                _mark(switch_t, i, p, t0 + k * h + hi, mid)
            _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, mid, h - hi, new)
        if _bad(new):
            bad = k + 1
            break
        for j in range(9):
            z[j] = new[j]
        while p < last and switch(veh, laws, p, z) > 0.0:
            p += 1  # as the reference checks after each step
            _mark(switch_t, i, p, t0 + (k + 1) * h, z)
    for j in range(9):
        out[j, i] = z[j]
    phase[i] = p
    return bad


def advance(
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
    skip,
    lanes,
):
    """``count`` steps of size h of the vehicles ``lanes`` of ``state`` (ROWS, N), each in its
    own phase (:func:`_lane`), vehicle i from step ``skip[i]`` on (0, or where it left its
    block: :func:`dynamics.kernels.blocked._block`); one that would blow up stops where it
    was, its status set to the number of that step."""
    for q in range(lanes.shape[0]):
        i = lanes[q]
        if status[i] != 0:
            continue
        done = skip[i]
        z, new, mid = np.empty(9), np.empty(11), np.empty(11)
        cp = np.empty((curves.shape[0], 9))
        status[i] = lane(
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
            t0 + done * h,
            h,
            count - done,
            switch_t,
            z,
            new,
            mid,
            cp,
        )
        if status[i] != 0:
            status[i] += done


def fleet(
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
    z, new, mid = np.empty(9), np.empty(11), np.empty(11)
    cp = np.empty((curves.shape[0], 9))
    one = count - count + 1  # (an int, where the literal 1 would compile a second lane)
    for k in range(count):
        for r in range(moving.shape[1]):
            row, j = moving[0, r], moving[1, r]
            if j >= 0:
                terms[row, 6], terms[row, 7] = state[0, j], state[1, j]
            else:
                terms[row, 6], terms[row, 7] = centres[k, -1 - j, 0], centres[k, -1 - j, 1]
        for i in range(n):
            ph[i] = phase[i]
        for i in range(n):
            if lane(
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
                one,
                switch_t,
                z,
                new,
                mid,
                cp,
            ):
                status[i] = 1
                return k
        for i in range(n):  # (loops: an array assignment compiles its shape errors' messages)
            phase[i] = ph[i]
            for r in range(9):
                state[r, i] = out[r, i]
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


def torques_now(veh, terms, start, laws, curves, flat, warm, state, phase, lanes, out):
    """(τ₁, τ₂) now of the vehicles ``lanes`` into out (2, len(lanes)): :func:`_rk4`'s first
    stage."""
    z, r = np.empty(9), np.empty(11)
    cp = np.empty((curves.shape[0], 9))
    for q in range(lanes.shape[0]):
        i = lanes[q]
        for j in range(9):
            z[j] = state[j, i]
        _rk4(veh, terms, start, laws, curves, flat, warm[i], cp, phase[i], z, -1.0, r)
        out[0, q] = r[9]
        out[1, q] = r[10]


def rates_now(veh, terms, start, laws, curves, flat, warm, p, z, out):
    """(ẋ, ẏ, θ̇, u̇₁, u̇₂) at the state ``z`` (9 rows) under phase ``p``, into ``out``."""
    cp = np.empty((curves.shape[0], 9))
    r = np.empty(11)
    _rk4(veh, terms, start, laws, curves, flat, warm, cp, p, z, -1.0, r)
    m = _motion(veh, r[9], r[10], z[7], z[8], z[5], z[6])
    for j in range(5):
        out[j] = m[j]


KERNELS = {
    "_sincos": "inline",
    "_torques": "inline",
    "_motion": "inline",
    "_rk4": "kernel",
    "switch": "kernel",
    "_mark": "inline",
    "_bad": "kernel",
    "lane": "kernel",
    "advance": "nogil",
    "fleet": "kernel",
    "torques_now": "nogil",
    "rates_now": "kernel",
}
"""How :func:`dynamics.compiled.prepare` compiles each function here: inlined into its callers,
or a kernel of its own (nogil: run in threads without the GIL)."""
