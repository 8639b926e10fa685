"""The compiled closed loop a block at a time (:mod:`dynamics.compiled`'s kernels): vehicles
of one phase stepped together, each operation one loop over the block (which the compiler turns
into vector instructions); a vehicle whose switch fires or that would blow up leaves its block
and goes on lane by lane (:func:`dynamics.kernels.stepping.lane`).
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.kernels import closest, slope, stepping
from dynamics.kernels.closest import LANES, ROWS, SECTION, WARM
from dynamics.trig import sincos

_sincos = sincos


def _rates_block(veh, terms, start, laws, curves, flat, work, one, cpb, p, z, g, out, m):
    """:func:`_rates` of phase ``p`` at the block's stage points ``z`` (rows x, y, θ, u₁, u₂,
    cos θ, sin θ) into ``out`` (rows ẋ, ẏ, θ̇, u̇₁, u̇₂); ``g`` (3 rows) is room to work in,
    ``cpb`` room for the lanes' closest points, ``work`` their warm starts and room for their
    Newton steps, ``one`` for one lane's (:func:`dynamics.kernels.closest.closest_block`)."""
    x, y, th, u1, u2, c, s = z[0], z[1], z[2], z[3], z[4], z[5], z[6]
    Vx, Vy, tau = g[0], g[1], g[2]
    if curves.shape[0]:
        closest.closest_block(curves, flat, work, x, y, cpb, one, m)
    slope.gradient_block(terms, start[p], start[p + 1], x, y, cpb, Vx, Vy, m)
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
    # (one row a loop: with three stores and four rows read, the compiler's checks that the
    # rows do not overlap were too many, and the loop stayed scalar)
    for i in range(m):
        rx[i] = (v0 * u1[i] + v1 * u2[i]) * c[i]
    for i in range(m):
        ry[i] = (v0 * u1[i] + v1 * u2[i]) * s[i]
    for i in range(m):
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
    h,
    count,
    order,
    lo,
    hi,
    skip,
):
    """``count`` steps of the vehicles ``order[lo:hi]`` (all in one phase p that
    :func:`_blockable` says a block can step) together: :func:`_rk4`'s arithmetic, each
    operation over the block. After each step, a vehicle whose switch fires or that would
    blow up leaves the block: its state and warm starts go back to those before that step and
    ``skip[i]`` becomes that step's number, from which the engine steps it lane by lane
    (:func:`dynamics.kernels.stepping.advance`, which locates the switch), so its numbers are
    a single run's. (The lane kernel is not called here: this kernel's machine code would
    hold a copy of it. Nor is it called by a kernel looping over the blocks: the compiler
    would inline it there and optimise its whole body again, ~8 s of a first compile; the
    engine calls it once a block, in threads, without the GIL.)"""
    m = hi - lo
    p = phase[order[lo]]
    ids = np.empty(m, dtype=np.int64)
    y, new = np.empty((9, m)), np.empty((9, m))
    st = np.empty((3, 7, m))  # the inputs of stages 2 to 4
    R = np.empty((4, 5, m))  # the four stages' rates
    g = np.empty((3, m))
    y0 = np.empty((7, m))  # the first stage's inputs, in the stages' row order
    flag = np.empty(m)  # a vehicle that would blow up at this step
    zz = np.empty(9)
    nc = curves.shape[0]
    cpb = np.empty((nc, 9, m))  # the lanes' closest points at a stage
    work = np.empty((nc, SECTION))  # their warm starts (lane by lane) and Newton steps
    one = np.empty((nc, WARM))  # one lane's warm starts
    saved = np.empty((nc, WARM, m))  # the lanes' warm starts before this step
    for j in range(m):
        ids[j] = order[lo + j]
        for r in range(9):
            y[r, j] = state[r, ids[j]]
    for c in range(nc):
        for r in range(WARM):
            dst = work[c, r * LANES : r * LANES + m]
            for j in range(m):
                dst[j] = warm[ids[j], c, r]
        closest.no_pieces(work[c], m)
    h2 = 0.5 * h
    q = h / 6.0
    watch = laws[p, 8] != 0.0
    for step in range(count):
        if m == 0:
            break
        for j in range(m):
            y0[0, j], y0[1, j], y0[2, j] = y[0, j], y[1, j], y[2, j]
            y0[3, j], y0[4, j], y0[5, j], y0[6, j] = y[5, j], y[6, j], y[7, j], y[8, j]
        for c in range(nc):
            for r in range(WARM):
                dst, src = saved[c, r], work[c, r * LANES : r * LANES + m]
                for j in range(m):
                    dst[j] = src[j]
        for k in range(4):
            zin = y0 if k == 0 else st[k - 1]
            _rates_block(veh, terms, start, laws, curves, flat, work, one, cpb, p, zin, g, R[k], m)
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
                leave = stepping.switch(veh, laws, p, zz) > 0.0
            if not leave:
                j += 1
                continue
            for r in range(9):
                state[r, i] = y[r, j]
            for c in range(nc):  # its warm starts as they were before the step
                for r in range(WARM):
                    warm[i, c, r] = saved[c, r, j]
            skip[i] = step  # it goes on lane by lane from here (the engine)
            m -= 1
            if j < m:  # the last one takes its place
                ids[j] = ids[m]
                flag[j] = flag[m]
                for r in range(9):
                    y[r, j] = y[r, m]
                    new[r, j] = new[r, m]
                for c in range(nc):
                    for r in range(WARM):
                        saved[c, r, j] = saved[c, r, m]
                    for r in range(ROWS):
                        work[c, r * LANES + j] = work[c, r * LANES + m]
        for r in range(9):
            a, dst = new[r], y[r]
            for j in range(m):
                dst[j] = a[j]
    for j in range(m):
        for r in range(9):
            state[r, ids[j]] = y[r, j]
    for c in range(nc):
        for r in range(WARM):
            src = work[c, r * LANES : r * LANES + m]
            for j in range(m):
                warm[ids[j], c, r] = src[j]


def _any(flag, m):
    for j in range(m):
        if flag[j] != 0.0:
            return True
    return False


KERNELS = {
    "_sincos": "inline",
    "_rates_block": "inline",
    "_block": "nogil",
    "_any": "inline",
}
"""How :func:`dynamics.compiled.prepare` compiles each function here: inlined into its callers,
or a kernel of its own (nogil: run in threads without the GIL)."""
