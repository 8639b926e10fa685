"""∇V* in the compiled loop (:mod:`dynamics.compiled`'s kernels): the table of terms
(:func:`dynamics.loop_tables.term_table`) summed term by term in the order
:class:`surfaces.surface.Surface` sums them, at one point (:func:`gradient`) or over a block of
lanes, each term one loop the compiler vectorizes (:func:`gradient_block`).
"""

from __future__ import annotations

import math

from dynamics.trig import exp, sincos

_sincos = sincos
"""(sin, cos) of one number: :func:`dynamics.trig.sincos` (libm's are not vectorized)."""
_exp = exp
"""e^x: :func:`dynamics.trig.exp` (libm's is not vectorized)."""


def _barrier(rr, R, e, iw, c):
    """k of a keep-out barrier's gradient k·(dx, dy) at rr from its centre (R < rr < R + w):
    c (1/u − 1/w) / (u² rr), u = max(rr − R, e), c = −2 strength, iw = 1/w. One division,
    1/(u² rr), with 1/u as u rr times it (a few ulps; three divisions were ~a quarter of a
    keep-out batch's time)."""
    u = max(rr - R, e)
    t = 1.0 / (u * u * rr)
    return c * (u * rr * t - iw) * t


def gradient(terms, lo, hi, x, y, cp):
    """∇V* of the table's rows lo to hi at one point, term by term in the table's order
    (``cp``: the curves' closest points to it, by :func:`_closest_all`)."""
    gx = 0.0
    gy = 0.0
    for r in range(lo, hi):
        kind = int(terms[r, 0])
        p1, p2, p3, p4, p5 = terms[r, 1], terms[r, 2], terms[r, 3], terms[r, 4], terms[r, 5]
        if kind == 0:  # goal bowl (x_f, y_f, w, max_slope, 1/δ²)
            dx, dy = x - p1, y - p2
            if p4 == 0.0:
                gx += p3 * dx
                gy += p3 * dy
            else:
                k = p3 / math.sqrt(1.0 + (dx * dx + dy * dy) * p5)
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
        elif kind == 5:  # Gaussian bump (x_o, y_o, amp, β, R², −1/β, −2 amp/β)
            dx, dy = x - p1, y - p2
            r2 = dx * dx + dy * dy
            if r2 < p5:
                g = terms[r, 7] * _exp(r2 * terms[r, 6])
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
                    f = _barrier(rr, p1, p3, p4, p5)
                    gx += f * dx
                    gy += f * dy
        else:  # keep-out barrier (x_o, y_o, R, width, strength)
            dx, dy = x - p1, y - p2
            rr = math.sqrt(dx * dx + dy * dy)  # (hypot is a call: not vectorized)
            if rr < p3 + p4 and rr != 0.0:
                k = _barrier(rr, p3, 1e-3 * p4, 1.0 / p4, -2.0 * p5)
                gx += k * dx
                gy += k * dy
    return gx, gy


FEW_NEAR = 5
"""A block's keep-out barrier is summed over its near lanes alone, one by one, when at most
1/FEW_NEAR of them are near it; else over every lane in one vectorized loop (a square root and
a division a lane, near or not)."""


def gradient_block(terms, lo, hi, x, y, cpb, gx, gy, m):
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
                for i in range(m):
                    dx, dy = x[i] - p1, y[i] - p2
                    k = p3 / math.sqrt(1.0 + (dx * dx + dy * dy) * p5)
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
            near = 0  # (a bump no lane is near costs one pass, not an e^x a lane)
            for i in range(m):  # (a count, vectorized: a running minimum was one chain of
                dx, dy = x[i] - p1, y[i] - p2  # dependent minima, ~10 % of a demo batch)
                near += 1 if dx * dx + dy * dy < p5 else 0
            if near == 0:
                continue
            e, q = terms[r, 6], terms[r, 7]
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                r2 = dx * dx + dy * dy
                g = q * _exp(r2 * e)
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
            reach, e, iw, c = p3 + p4, 1e-3 * p4, 1.0 / p4, -2.0 * p5
            far2 = reach * reach * (1.0 + 1e-9)  # (room for the rounding of √ against ²)
            near = 0  # (a barrier no lane is near costs one pass: a count, vectorized)
            for i in range(m):
                dx, dy = x[i] - p1, y[i] - p2
                near += 1 if dx * dx + dy * dy < far2 else 0
            if near == 0:
                continue
            if near * FEW_NEAR <= m:  # a few near: those alone (a √ and a division each)
                for i in range(m):
                    dx, dy = x[i] - p1, y[i] - p2
                    if dx * dx + dy * dy < far2:
                        rr = math.sqrt(dx * dx + dy * dy)
                        if rr < reach and rr != 0.0:
                            k = _barrier(rr, p3, e, iw, c)
                            gx[i] += k * dx
                            gy[i] += k * dy
                continue
            for i in range(m):  # many near: every lane, vectorized
                dx, dy = x[i] - p1, y[i] - p2
                rr = math.sqrt(dx * dx + dy * dy)  # (hypot is a call: not vectorized)
                if rr < reach and rr != 0.0:
                    k = _barrier(rr, p3, e, iw, c)
                    gx[i] += k * dx
                    gy[i] += k * dy


KERNELS = {
    "_sincos": "inline",
    "_exp": "inline",
    "_barrier": "inline",
    "gradient": "inline",
    "gradient_block": "inline",
}
"""How :func:`dynamics.compiled.prepare` compiles each function here: inlined into its callers,
or a kernel of its own (nogil: run in threads without the GIL)."""
