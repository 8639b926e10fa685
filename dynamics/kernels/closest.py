"""The compiled closest point on a curve (:mod:`dynamics.compiled`'s kernels): where Newton
starts (the vehicle's warm start where a bound certifies it, else the global search over the
dense samples, which skips the chunks that cannot hold a nearer one), Newton's steps and the
closest point's numbers, as :class:`surfaces.curve.Curve` finds them for one point; for one
vehicle (:func:`closest_point`), every lane of a block (:func:`closest_block`) and a batch of
points (:func:`distances`). The tables are :meth:`surfaces.curve.Curve.kernel_tables`.
"""

from __future__ import annotations

import math

import numpy as np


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


def closest_all(curves, flat, warm, x, y, cp):
    """Every curve's closest point to (x, y) into the rows of ``cp`` (the path terms and the
    path heading law of a stage all read them)."""
    for c in range(curves.shape[0]):
        _closest(curves, c, flat, warm, x, y, cp)


def distances(curves, flat, warm, lanes, x, y, out):
    """The distance of each point j to curve 0, its closest point found by :func:`_closest`
    from the point's own warm start ``warm[lanes[j]]`` (as the loop finds a vehicle's)."""
    cp = np.empty((1, 9))
    for j in range(lanes.size):
        _closest(curves, 0, flat, warm[lanes[j]], x[j], y[j], cp)
        ex, ey = x[j] - cp[0, 1], y[j] - cp[0, 2]
        out[j] = math.sqrt(ex * ex + ey * ey)


def closest_block(curves, flat, warm, ids, x, y, cpb, work, m):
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


KERNELS = {
    "_piece": "inline",
    "_beyond": "inline",
    "_reach": "inline",
    "_d2": "inline",
    "_scan": "inline",
    "_nearest": "inline",
    "_start": "inline",
    "_global": "kernel",
    "_at": "inline",
    "_newton": "inline",
    "_answer": "inline",
    "_closest": "kernel",
    "closest_all": "kernel",
    "distances": "nogil",
    "closest_block": "kernel",
}
"""How :func:`dynamics.compiled.prepare` compiles each function here: inlined into its callers,
or a kernel of its own (nogil: run in threads without the GIL)."""
