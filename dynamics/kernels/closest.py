"""The compiled closest point on a curve (:mod:`dynamics.compiled`'s kernels): where Newton
starts (the vehicle's warm start where a bound certifies it, else the global search over the
dense samples, which skips the chunks that cannot hold a nearer one), Newton's steps and the
closest point's numbers, as :class:`surfaces.curve.Curve` finds them for one point; for one
vehicle (:func:`closest_point`), every lane of a block (:func:`closest_block`) and a batch of
points (:func:`distances`). The tables are :meth:`surfaces.curve.Curve.kernel_tables`.

The file is long because the one-point path and the block's vectorized rounds share every
step of the arithmetic (so that a lane in a block is, bit for bit, the vehicle stepped alone)
and are read together.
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
    Q, q = j // CC, j // C  # the chunks of j (divided once: an integer division costs ~25 cycles)
    while j < b:
        q_end = min(b, Q * CC + CC)
        if _beyond(flat, os + 3 * Q, px, py, reach):
            j = q_end
        while j < q_end:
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
            q += 1
        Q += 1
        q = Q * C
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

    ``warm[c]`` = (u, x₀, y₀, r, k, the curve at u, i₀, d_far) is the vehicle's last answer and
    its anchor: within r of (x₀, y₀), or where :func:`_recertify` holds, Newton starts from u
    (r < 0: none yet) on its piece k, the curve there already known (as
    ``Curve._closest_scalar`` keeps it); else from the nearest dense sample (the global
    search), k = −1, and r, i₀, d_far become that search's (``Curve._start_u``)."""
    ex, ey = px - warm[c, 1], py - warm[c, 2]
    dd = ex * ex + ey * ey
    if warm[c, 3] >= 0.0 and (
        dd < warm[c, 3] * warm[c, 3] or _recertify(curves, c, flat, warm, px, py, dd)
    ):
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
    # (from at − at: an int, where the literal 0 would compile a second _scan for itself)
    best, i = _scan(curves, c, flat, at - at, m, px, py, _reach(_d2(flat, od, at, px, py)))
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
    warm[c, 11], warm[c, 12] = i, math.sqrt(far)
    return flat[od + 3 * i + 2]


def _recertify(curves, c, flat, warm, px, py, dd):
    """Whether the warm start ``warm[c]`` still holds at (px, py), ``dd`` the squared distance
    from its anchor, beyond its radius (:func:`_recheck`); then (px, py) is the anchor, with
    the bound as its d_far, as ``Curve._start_u`` decides."""
    holds, r, bound = _recheck(curves, c, flat, int(warm[c, 11]), warm[c, 12], px, py, dd)
    if holds:
        warm[c, 1], warm[c, 2] = px, py
        warm[c, 3], warm[c, 12] = r, bound
    return holds


def _recheck(curves, c, flat, i0, d_far, px, py, dd):
    """(holds, its new radius, its new d_far) of a warm start whose last global search found
    the dense sample i0 nearest and d_far beyond its window, at (px, py), ``dd`` the squared
    distance from its anchor: it holds if the nearest sample within the window about i0 is
    nearer than the bound d_far − √dd on every sample outside it (each distance is
    1-Lipschitz). The window is read as one or two runs of samples (no index taken modulo m:
    an integer division a sample, ~0.6 µs a check on the figure-eight's 157)."""
    bound = d_far - math.sqrt(dd)
    if not bound > 0.0:
        return False, 0.0, 0.0
    window, m, od = int(curves[c, 2]), int(curves[c, 8]), int(curves[c, 9])
    lo, hi = i0 - window, i0 + window + 1  # (2 window + 1 ≤ m: at most one end is passed)
    best = _least_d2(flat, od, max(lo, 0), min(hi, m), px, py, math.inf)
    if curves[c, 0] != 0.0:  # a closed curve's window goes on round its seam
        if lo < 0:
            best = _least_d2(flat, od, lo + m, m, px, py, best)
        if hi > m:
            best = _least_d2(flat, od, 0, hi - m, px, py, best)
    d_in = math.sqrt(best)
    if not d_in < bound:
        return False, 0.0, 0.0
    return True, 0.5 * (bound - d_in), bound


def _least_d2(flat, od, a, b, px, py, best):
    """The least of ``best`` and the squared distances from (px, py) to dense samples a to b − 1."""
    for j in range(a, b):
        best = min(best, _d2(flat, od, j, px, py))
    return best


def _poly(ax, bx, cx_, dx_, ay, by, cy_, dy_, h):
    """A cubic piece (a, b, c, d per axis) at h: (c_x, c_y, c'_x, c'_y, c''_x, c''_y), by
    Horner."""
    cx = ((ax * h + bx) * h + cx_) * h + dx_
    cy = ((ay * h + by) * h + cy_) * h + dy_
    dx1 = (3 * ax * h + 2 * bx) * h + cx_
    dy1 = (3 * ay * h + 2 * by) * h + cy_
    return cx, cy, dx1, dy1, 6 * ax * h + 2 * bx, 6 * ay * h + 2 * by


def _at(curves, c, flat, u, k):
    """Curve c at u: (k, c_x, c_y, c'_x, c'_y, c''_x, c''_y) on its piece k (the argument a
    guess of it)."""
    nk, ok, op = int(curves[c, 5]), int(curves[c, 6]), int(curves[c, 7])
    k = _piece(flat, ok, nk, u, k)
    b = op + 8 * k
    a0, a1, a2, a3 = flat[b], flat[b + 1], flat[b + 2], flat[b + 3]
    a4, a5, a6, a7 = flat[b + 4], flat[b + 5], flat[b + 6], flat[b + 7]
    cx, cy, dx1, dy1, dx2, dy2 = _poly(a0, a1, a2, a3, a4, a5, a6, a7, u - flat[ok + k])
    return k, cx, cy, dx1, dy1, dx2, dy2


def _newton(closed, u_end, h_max, tol, u, left, extra, prev, px, py, cx, cy, dx1, dy1, dx2, dy2):
    """One Newton step on c'(u)·(c(u) − p) = 0 from u (the curve there given), at most one
    dense spacing (h_max) long: (u, left, extra, moved, stop, final). ``left`` Newton steps and
    ``extra`` clipped ones remain; stop: it did not move; final: it has converged (one more
    evaluation, at the new u), as ``Curve._closest_scalar`` decides. (The curve's numbers come
    as arguments: in a block's loop they stay in registers.)"""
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


def _arc_table(curves, c):
    """Where curve c's arc-length spline lies in ``flat``: (knots, their offset, the pieces'
    offset, knots per unit of u); its knots are the dense samples' u, evenly spaced."""
    ns = int(curves[c, 10])
    return ns, int(curves[c, 11]), int(curves[c, 12]), (ns - 1) / curves[c, 1]


def _arc_piece(flat, ns, osk, osc, per_u, u):
    """The arc-length spline's piece at u (its table by :func:`_arc_table`): (h, a, b, c, d),
    s(u) = ((a h + b) h + c) h + d."""
    j = min(int(u * per_u), ns - 2)
    j = _piece(flat, osk, ns, u, j)
    b = osc + 4 * j
    return u - flat[osk + j], flat[b], flat[b + 1], flat[b + 2], flat[b + 3]


def _answer_of(closed, u_end, x0, y0, t0x, t0y, u, px, py, cx, cy, dx1, dy1, dx2, dy2, arc):
    """The closest point's numbers from u, the curve there and its arc-length piece ``arc``
    (:func:`_arc_piece`): (u, c_x, c_y, t_x, t_y, arc-gradient scale, κ, signed offset, s);
    (x0, y0), (t0x, t0y): an open curve's start and its tangent there."""
    speed2 = dx1 * dx1 + dy1 * dy1
    denom = speed2 + dx2 * (cx - px) + dy2 * (cy - py)
    scale = speed2 / denom if denom > 0.5 * speed2 else 2.0
    if not closed:
        if u >= u_end:
            scale = 0.0
        elif u <= 0.0:
            scale = 1.0
    speed = math.sqrt(speed2)
    inv = 1.0 / speed  # (one division for t and κ, not three: a few ulps from the reference's)
    tx, ty = dx1 * inv, dy1 * inv
    if not closed and u <= 0.0:  # behind the start s runs on along the start's tangent
        s = (px - x0) * t0x + (py - y0) * t0y
    else:
        h, a, b, c_, d = arc
        s = ((a * h + b) * h + c_) * h + d
    kappa = (dx1 * dy2 - dy1 * dx2) * (inv * inv * inv)
    offset = (px - cx) * -ty + (py - cy) * tx  # along the left normal (−t_y, t_x)
    return u, cx, cy, tx, ty, scale, kappa, offset, s


def _answer(curves, c, flat, u, px, py, cx, cy, dx1, dy1, dx2, dy2):
    """:func:`_answer_of` for curve c."""
    closed, u_end = curves[c, 0] != 0.0, curves[c, 1]
    ns, osk, osc, per_u = _arc_table(curves, c)
    arc = _arc_piece(flat, ns, osk, osc, per_u, u)
    x0, y0, t0x, t0y = curves[c, 13], curves[c, 14], curves[c, 15], curves[c, 16]
    return _answer_of(closed, u_end, x0, y0, t0x, t0y, u, px, py, cx, cy, dx1, dy1, dx2, dy2, arc)


NEWTON = 6
"""Newton steps of a closest point (clipped ones besides), as ``Curve.nearest_at`` takes."""


def _closest(curves, c, flat, warm, px, py, cp):
    """The closest point on curve ``c`` to (px, py) into ``cp[c]`` (:func:`_answer`'s
    numbers), as ``Curve._closest_scalar`` finds it: Newton from :func:`_start` (from a warm
    start, the curve at u is the one kept), each step :func:`_newton`, until it stops or has
    converged; ``warm[c]`` keeps the answer and the curve there."""
    u, k = _start(curves, c, flat, warm, px, py)
    if k >= 0:
        cx, cy, dx1, dy1 = warm[c, 5], warm[c, 6], warm[c, 7], warm[c, 8]
        dx2, dy2 = warm[c, 9], warm[c, 10]
    else:
        k, cx, cy, dx1, dy1, dx2, dy2 = _at(curves, c, flat, u, k)
    closed, u_end, h_max, tol = curves[c, 0] != 0.0, curves[c, 1], curves[c, 3], curves[c, 4]
    left, extra = NEWTON, 2 * int(curves[c, 2])
    final = False
    prev = 0.0
    while not final and left != 0:
        u, left, extra, moved, stop, final = _newton(
            closed, u_end, h_max, tol, u, left, extra, prev, px, py, cx, cy, dx1, dy1, dx2, dy2
        )
        if stop:  # held at an end (or F = 0): the curve there is the one just found
            break
        prev = moved
        k, cx, cy, dx1, dy1, dx2, dy2 = _at(curves, c, flat, u, k)
    warm[c, 0] = u
    warm[c, 4] = k
    warm[c, 5], warm[c, 6], warm[c, 7], warm[c, 8], warm[c, 9], warm[c, 10] = (
        cx,
        cy,
        dx1,
        dy1,
        dx2,
        dy2,
    )
    r = _answer(curves, c, flat, u, px, py, cx, cy, dx1, dy1, dx2, dy2)
    # (one store each: a loop indexing the tuple costs ~45 ns here, a third of the whole)
    cp[c, 0], cp[c, 1], cp[c, 2], cp[c, 3], cp[c, 4] = r[0], r[1], r[2], r[3], r[4]
    cp[c, 5], cp[c, 6], cp[c, 7], cp[c, 8] = r[5], r[6], r[7], r[8]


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


LANES = 256
"""The most lanes :func:`closest_block` takes (``dynamics.compiled.BLOCK``): the rows of its room
to work in are LANES apart, a constant, so the compiler can see that a lane's numbers never
overlap another's and vectorize the loops over the lanes."""
WARM = 13
"""Numbers a vehicle keeps per curve between closest points: (u, x₀, y₀, r, k), the curve at u
(c, c', c'') and its last global search's (i₀, d_far), in the order of the rows below."""
(U, X0, Y0, R, K, CX, CY, DX1, DY1, DX2, DY2, I0, DFAR) = [r * LANES for r in range(WARM)]
"""The rows of the lanes' warm starts on a curve (a vehicle's ``warm[c]``, lane by lane): the
block keeps them here over its steps, Newton starts from them and leaves its answer in them."""
(LEFT, EXTRA, FINAL, PREV, DONE) = [r * LANES for r in range(13, 18)]
(A0, A1, A2, A3, A4, A5, A6, A7, CK, KNOT, LO, HI) = [r * LANES for r in range(18, 30)]
"""A lane's piece: its coefficients, its index, its first knot and where u lies in it (u in
[LO, HI): this piece, as :func:`_piece` would find it; −∞ and +∞ at the ends, where it clips).
Kept over the block kernel's steps: a lane's next u is mostly in the same piece, so nothing is
gathered (and what they say holds of the curve, whichever lane's they were)."""
(ALO, AHI, AKNOT, S0, S1, S2, S3) = [r * LANES for r in range(30, 37)]
"""The same of the lane's piece of the arc-length spline (:func:`_arc_piece`)."""
OUT = 37 * LANES
"""Where the answers' 9 rows start (:func:`_answer_of`'s order)."""
ROWS = 46
"""The rows of one curve's section of :func:`closest_block`'s room (U to OUT + 8)."""
SECTION = ROWS * LANES


def no_pieces(w, m):
    """A curve's section ``w`` of :func:`closest_block`'s room with no lane's pieces known yet."""
    for j in range(m):
        w[LO + j] = w[ALO + j] = math.inf
        w[HI + j] = w[AHI + j] = -math.inf


def closest_block(curves, flat, work, x, y, cpb, one, m):
    """Each lane's closest points on every curve into ``cpb[c, :, j]``: :func:`_closest`'s
    steps for each lane, in rounds, from its warm starts, which ``work[c]`` (:data:`SECTION`
    numbers, rows :data:`LANES` apart: a constant, as the compiler must see) holds in its first
    :data:`WARM` rows and keeps for the next call. In a round one loop over the block, with no
    branch a lane could take alone, takes the Newton step where the lane's own run would; each
    lane that moved finds its piece and gathers its coefficients (a loop of loads); one more
    loop evaluates the curve there (the compiler vectorizes both; each lane's numbers are its
    run's, bit for bit). The rounds end when no lane would step again (a round that only ends
    them cost a quarter to a third of the whole: demo 45 against 33-38 ns a lane). A lane
    whose warm start does not hold at once is checked (or searched for) on its own, its warm
    starts copied to ``one`` (curves, WARM) and back."""
    for c in range(curves.shape[0]):
        closed, u_end, h_max, tol = curves[c, 0] != 0.0, curves[c, 1], curves[c, 3], curves[c, 4]
        nk, ok, op = int(curves[c, 5]), int(curves[c, 6]), int(curves[c, 7])
        extra0 = 2.0 * int(curves[c, 2])
        ns, osk, osc, per_u = _arc_table(curves, c)
        w = work[c]
        beyond = 0
        for j in range(m):  # :func:`_start`: within the radius, the warm start holds
            ex, ey, r = x[j] - w[X0 + j], y[j] - w[Y0 + j], w[R + j]
            holds = r >= 0.0 and ex * ex + ey * ey < r * r
            w[DONE + j] = 0.0 if holds else 1.0
            beyond += 0 if holds else 1
        for j in range(m if beyond else 0):  # the others, one by one: recertified, or searched
            if w[DONE + j] == 0.0:
                continue
            px, py = x[j], y[j]
            ex, ey = px - w[X0 + j], py - w[Y0 + j]
            dd = ex * ex + ey * ey
            if w[R + j] >= 0.0:  # (as :func:`_recertify`, in the lane's rows)
                holds, r, bound = _recheck(curves, c, flat, int(w[I0 + j]), w[DFAR + j], px, py, dd)
                if holds:
                    w[X0 + j], w[Y0 + j], w[R + j], w[DFAR + j] = px, py, r, bound
                    continue
            for q in range(WARM):
                one[c, q] = w[q * LANES + j]
            u = _global(curves, c, flat, one, px, py)
            k, cx, cy, dx1, dy1, dx2, dy2 = _at(curves, c, flat, u, -1)
            one[c, 0], one[c, 4] = u, k
            one[c, 5], one[c, 6], one[c, 7] = cx, cy, dx1
            one[c, 8], one[c, 9], one[c, 10] = dy1, dx2, dy2
            for q in range(WARM):
                w[q * LANES + j] = one[c, q]
        for j in range(m):
            w[LEFT + j], w[EXTRA + j] = NEWTON, extra0
            w[FINAL + j] = w[PREV + j] = w[DONE + j] = 0.0
        while True:
            active = 0
            for j in range(m):  # a Newton step (a lane that is done keeps its numbers)
                it = w[DONE + j] == 0.0
                uj, lj, ej, pj = w[U + j], w[LEFT + j], w[EXTRA + j], w[PREV + j]
                cx, cy, dx1, dy1 = w[CX + j], w[CY + j], w[DX1 + j], w[DY1 + j]
                dx2, dy2 = w[DX2 + j], w[DY2 + j]
                ends = w[FINAL + j] != 0.0 or lj == 0.0
                px, py = x[j], y[j]
                u, left, extra, moved, stop, final = _newton(
                    closed, u_end, h_max, tol, uj, lj, ej, pj, px, py, cx, cy, dx1, dy1, dx2, dy2
                )
                step = it and not ends
                goes = step and not stop
                w[U + j] = u if step else uj
                w[LEFT + j] = left if step else lj
                w[EXTRA + j] = extra if step else ej
                w[FINAL + j] = (1.0 if final else 0.0) if goes else w[FINAL + j]
                w[PREV + j] = moved if goes else pj
                w[DONE + j] = 0.0 if goes else 1.0
                active += 1 if goes else 0
            if active == 0:
                break
            out = 0  # (counted first, vectorized: mostly no lane left its piece)
            for j in range(m):
                u = w[U + j]
                out += 1 if w[DONE + j] == 0.0 and not (w[LO + j] <= u < w[HI + j]) else 0
            for j in range(m if out else 0):  # each that left its piece: the new one's numbers
                u = w[U + j]
                if w[DONE + j] == 0.0 and not (w[LO + j] <= u < w[HI + j]):
                    k = _piece(flat, ok, nk, u, int(w[K + j]))
                    o = op + 8 * k
                    w[A0 + j], w[A1 + j] = flat[o], flat[o + 1]
                    w[A2 + j], w[A3 + j] = flat[o + 2], flat[o + 3]
                    w[A4 + j], w[A5 + j] = flat[o + 4], flat[o + 5]
                    w[A6 + j], w[A7 + j] = flat[o + 6], flat[o + 7]
                    w[CK + j], w[KNOT + j] = k, flat[ok + k]
                    w[LO + j] = -math.inf if k == 0 else flat[ok + k]
                    w[HI + j] = math.inf if k == nk - 2 else flat[ok + k + 1]
            for j in range(m):  # the curve there (selects, no branch: vectorized)
                it = w[DONE + j] == 0.0
                a0, a1, a2, a3 = w[A0 + j], w[A1 + j], w[A2 + j], w[A3 + j]
                a4, a5, a6, a7 = w[A4 + j], w[A5 + j], w[A6 + j], w[A7 + j]
                cx, cy, dx1, dy1, dx2, dy2 = _poly(
                    a0, a1, a2, a3, a4, a5, a6, a7, w[U + j] - w[KNOT + j]
                )
                w[K + j] = w[CK + j] if it else w[K + j]
                w[CX + j] = cx if it else w[CX + j]
                w[CY + j] = cy if it else w[CY + j]
                w[DX1 + j] = dx1 if it else w[DX1 + j]
                w[DY1 + j] = dy1 if it else w[DY1 + j]
                w[DX2 + j] = dx2 if it else w[DX2 + j]
                w[DY2 + j] = dy2 if it else w[DY2 + j]
            more = 0  # (a loop of its own: counted in the Newton step's, that ran slower)
            for j in range(m):  # the lanes that step again; with none, a round would only end them
                again = w[DONE + j] == 0.0 and w[FINAL + j] == 0.0 and w[LEFT + j] != 0.0
                more += 1 if again else 0
            if more == 0:
                break
        out = 0  # (counted first, vectorized: mostly no lane left its piece)
        for j in range(m):
            u = w[U + j]
            out += 0 if w[ALO + j] <= u < w[AHI + j] else 1
        for j in range(m if out else 0):  # the arc-length spline's piece of each lane that left it
            u = w[U + j]
            if not (w[ALO + j] <= u < w[AHI + j]):
                i = _piece(flat, osk, ns, u, min(int(u * per_u), ns - 2))
                o = osc + 4 * i
                w[S0 + j], w[S1 + j] = flat[o], flat[o + 1]
                w[S2 + j], w[S3 + j] = flat[o + 2], flat[o + 3]
                w[AKNOT + j] = flat[osk + i]
                w[ALO + j] = -math.inf if i == 0 else flat[osk + i]
                w[AHI + j] = math.inf if i == ns - 2 else flat[osk + i + 1]
        x0, y0, t0x, t0y = curves[c, 13], curves[c, 14], curves[c, 15], curves[c, 16]
        for j in range(m):
            uj = w[U + j]
            arc = (uj - w[AKNOT + j], w[S0 + j], w[S1 + j], w[S2 + j], w[S3 + j])
            cx, cy = w[CX + j], w[CY + j]
            dx1, dy1, dx2, dy2 = w[DX1 + j], w[DY1 + j], w[DX2 + j], w[DY2 + j]
            r = _answer_of(
                closed, u_end, x0, y0, t0x, t0y, uj, x[j], y[j], cx, cy, dx1, dy1, dx2, dy2, arc
            )
            o = OUT + j
            w[o], w[o + LANES], w[o + 2 * LANES] = r[0], r[1], r[2]
            w[o + 3 * LANES], w[o + 4 * LANES], w[o + 5 * LANES] = r[3], r[4], r[5]
            w[o + 6 * LANES], w[o + 7 * LANES], w[o + 8 * LANES] = r[6], r[7], r[8]
        for q in range(9):
            dst, o = cpb[c, q], OUT + q * LANES
            for j in range(m):
                dst[j] = w[o + j]


KERNELS = {
    "_piece": "inline",
    "_beyond": "inline",
    "_reach": "inline",
    "_d2": "inline",
    "_scan": "kernel",
    "_nearest": "inline",
    "_start": "inline",
    "_global": "kernel",
    "_recertify": "inline",
    "_recheck": "kernel",
    "_least_d2": "inline",
    "_poly": "inline",
    "_at": "inline",
    "_newton": "inline",
    "_arc_table": "inline",
    "_arc_piece": "inline",
    "_answer_of": "inline",
    "_answer": "inline",
    "_closest": "kernel",
    "closest_all": "kernel",
    "distances": "nogil",
    "no_pieces": "inline",
    "closest_block": "kernel",
}
"""How :func:`dynamics.compiled.prepare` compiles each function here: inlined into its callers,
or a kernel of its own (nogil: run in threads without the GIL)."""
