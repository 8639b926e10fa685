"""sin, cos and exp the compiled loop can put in vector instructions, within 1 ulp of libm's.

The compiled loop takes cos θ and sin θ of every RK4 stage's θ (and sin of the heading
potential's and of PT-2's arguments). libm's are calls the compiler cannot vectorize (numba has
no vector maths library here): across a block of vehicles they would cost more than the rest of
a stage. :func:`sincos` is fdlibm's: a Cody-Waite reduction by π/2 in two parts (exact for
|x| < 2²⁰·π/2 ≈ 1.6e6, a few ulps beyond) and its minimax polynomials ``__kernel_sin`` and
``__kernel_cos`` on [−π/4, π/4] with the reduction's tail. Measured against libm on 400,000
points in [−10⁴, 10⁴]: at most 1 ulp apart, equal on 97 %. Plain arithmetic and floors of
binary64s (numba's ``math.floor`` returns an int64, and AVX2 has no packed conversion to one:
a loop of it ran 5.3 against 3.7 ns a lane), no branches the compiler cannot turn into
selects, so a loop of it is vectorized.

:func:`sincos_array` is it for each element of an array (the engine's initial cos θ, sin θ).

:func:`exp` (the Gaussian bumps' e^(−r²/β)) is fdlibm's ``__ieee754_exp``: k = x/ln 2 rounded,
r = x − k ln 2 in two parts, its rational approximation on [−ln 2/2, ln 2/2], and 2^k written
into the exponent's bits, every step of it plain arithmetic on binary64s and their bits (a
loop of it is vectorized: 4.0-4.5 against 4.6-5.0 ns a lane in the bumps' loop for a floor
and a table of 2^k). Measured
against libm on 400,000 points in [−745, 709]: at most 1 ulp apart (tests).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
TWO_OVER_PI = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e00
"""The first 33 bits of π/2 (k·PIO2_1 is exact for |k| < 2²⁰)."""
PIO2_1T = 6.07710050650619224932e-11
"""π/2 − PIO2_1."""


def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x)."""
    k = float(np.floor(x * TWO_OVER_PI + 0.5))  # (math.floor: an int64 in numba, see above)
    r = x - k * PIO2_1
    w = k * PIO2_1T
    hi = r - w
    lo = (r - hi) - w  # x − kπ/2 = hi + lo
    z = hi * hi
    v = z * hi
    sr = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))
    sn = hi - ((z * (0.5 * lo - v * sr) - lo) - v * S1)
    cr = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    hz = 0.5 * z
    ww = 1.0 - hz
    cs = ww + (((1.0 - ww) - hz) + (z * cr - hi * lo))
    q = k - 4.0 * float(np.floor(0.25 * k))  # the quadrant, 0 to 3
    odd = q == 1.0 or q == 3.0
    s = cs if odd else sn
    c = sn if odd else cs
    s = -s if q >= 2.0 else s
    c = -c if (q == 1.0 or q == 2.0) else c
    return s, c


LN2_HI, LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
INV_LN2 = 1.44269504088896338700e00
P1, P2, P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
P4, P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
K_LOW, K_HIGH = -1077.0, 1100.0
"""The k that x ∈ [−746, 762] gives (beyond: 0 and inf, as libm's)."""
ROUND = 6755399441055744.0
"""1.5 · 2⁵²: v + ROUND rounds v (|v| < 2⁵¹) to the nearest integer, which the low bits of its
binary64 then hold (two's complement), and ROUND's own bits are ROUND_BITS."""
ROUND_BITS = 0x4338000000000000


def exp(x: float) -> float:
    """e^x. k is x/ln 2 rounded to the nearest integer by adding ROUND (no floor, no
    conversion to an integer: AVX2 has no packed one for 64 bits, so either would leave the
    loop scalar), and 2^k is written into a binary64's exponent bits from those low bits
    (no table, no gather), as two factors beyond 2^±1000 (as fdlibm scales a result near
    under- or overflow)."""
    v = INV_LN2 * x
    v = v if v > K_LOW else K_LOW  # (NaN too: its result is NaN)
    v = v if v < K_HIGH else K_HIGH
    k = (v + ROUND) - ROUND
    hi = x - k * LN2_HI
    lo = k * LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    k1 = k if k > -1000.0 else -1000.0
    k1 = k1 if k1 < 1000.0 else 1000.0
    # 2^k1 · 2^(k − k1): each k's bits (by ROUND) in the exponent, as a binary64's bits
    e1 = np.float64(k1 + ROUND).view(np.int64) - ROUND_BITS + 1023
    e2 = np.float64(k - k1 + ROUND).view(np.int64) - ROUND_BITS + 1023
    return y * np.int64(e1 << 52).view(np.float64) * np.int64(e2 << 52).view(np.float64)


def sincos_array(x: NDArray) -> tuple[NDArray, NDArray]:
    """:func:`sincos` of every element (the same function: the same bits)."""
    s, c = _each(np.asarray(x, dtype=float))
    return np.asarray(s, dtype=float), np.asarray(c, dtype=float)


_each = np.frompyfunc(sincos, 1, 2)
