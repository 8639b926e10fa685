"""Terms of a virtual surface V*(x, y) (report section 6.5).

Each term is a small immutable value: a ``weight`` and named parameters. Every term gives a
vectorized ``value(x, y)`` and analytic ``gradient(x, y) -> (V_x, V_y)`` over scalars and arrays
alike (inputs broadcast), the same gradient for one point in plain floats, ``gradient_at(x, y)``
(the live loop's fast path), and most give ``hessian(x, y) -> (V_xx, V_xy, V_yy)``. Terms add into a
:class:`surfaces.surface.Surface`.

This module is pure math on the plane: it knows nothing of vehicles.

The file is long because it is the catalogue: every term kind side by side (each short, with
its value, gradient and Hessian), and the registry of kinds at the end.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from surfaces.curve import Curve


def as_xy(x: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray]:
    """x and y as float arrays broadcast to one shape."""
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return bx, by


def check_cap(kind: str, max_slope: float, weight: float) -> None:
    """A slope cap is 0 (none) or large enough that δ = max_slope / weight squared is a normal
    number (a denormal cap, 5e-324, made δ² = 0 and every slope a division by zero)."""
    if not max_slope >= 0:
        raise ValueError(f"{kind}.max_slope = {max_slope!r}: must be >= 0")
    if max_slope > 0 and weight == 0:  # (δ = max_slope / weight: none)
        raise ValueError(f"{kind}.weight = {weight!r}: must be non-zero with a slope cap")
    if max_slope > 0 and not (max_slope / weight) ** 2 >= 1e-300:
        raise ValueError(
            f"{kind}.max_slope = {max_slope!r}: 0 (no cap) or at least 1e-150 × weight "
            f"({weight!r}), or its square underflows"
        )


@dataclass(frozen=True)
class GoalBowl:
    """½ weight |p − p_f|², the bowl of Example 6.4.1 (minimum at the goal).

    ``max_slope`` > 0 makes it a cone far from the goal: weight · δ²(√(1 + r²/δ²) − 1) with
    δ = max_slope / weight, quadratic near the goal and never steeper than ``max_slope`` (a drive
    of constant strength toward the goal). ``max_slope`` = 0 is the plain bowl.
    """

    x_f: float = 0.0
    y_f: float = 0.0
    weight: float = 1.0
    max_slope: float = 0.0

    kind: ClassVar[str] = "goal"

    def __post_init__(self) -> None:
        check_cap("GoalBowl", self.max_slope, self.weight)

    def _scale(self, r2):
        """(V, dV/d(r²)·2 = V'/r, and d/dr of that over r) for the radial profile."""
        w = self.weight
        if self.max_slope == 0:
            return 0.5 * w * r2, w + 0.0 * r2, 0.0 * r2
        d = self.max_slope / w
        root = np.sqrt(1.0 + r2 / (d * d))
        return w * d * d * (root - 1.0), w / root, -w / (d * d * root**3)

    def value(self, x, y):
        x, y = as_xy(x, y)
        return self._scale((x - self.x_f) ** 2 + (y - self.y_f) ** 2)[0]

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        dx, dy = x - self.x_f, y - self.y_f
        if self.max_slope == 0:
            return self.weight * dx, self.weight * dy
        d = self.max_slope / self.weight
        k = self.weight / np.sqrt(1.0 + (dx * dx + dy * dy) / (d * d))  # _scale's V'/r alone
        return k * dx, k * dy

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.x_f, y - self.y_f
        if self.max_slope == 0:
            return self.weight * dx, self.weight * dy
        d = self.max_slope / self.weight
        k = self.weight / math.sqrt(1.0 + (dx * dx + dy * dy) / (d * d))
        return k * dx, k * dy

    def hessian(self, x, y):
        x, y = as_xy(x, y)
        dx, dy = x - self.x_f, y - self.y_f
        _, k, dk = self._scale(dx * dx + dy * dy)
        return k + dk * dx * dx, dk * dx * dy, k + dk * dy * dy


@dataclass(frozen=True)
class LineTrough:
    """½ weight n², n the signed distance to the line through (x_f, y_f) at angle β.

    n = (y − y_f) cos β − (x − x_f) sin β: the singularity-free form of the report's V_O and V_S
    (section 6.5.1; the printed tan form equals sec²β times this and fails at β = ±π/2, ERRATA 7).

    ``max_slope`` > 0 makes it slope-limited: weight · δ²(√(1 + n²/δ²) − 1) with δ = max_slope /
    weight, equal to ½ weight n² near the line and never steeper than ``max_slope`` (a speed
    limit for the vehicle rolling down it). ``max_slope`` = 0 is the plain quadratic.
    """

    x_f: float = 0.0
    y_f: float = 0.0
    beta: float = 0.0
    weight: float = 1.0
    max_slope: float = 0.0

    kind: ClassVar[str] = "line"

    def __post_init__(self) -> None:
        check_cap("LineTrough", self.max_slope, self.weight)

    def signed_distance(self, x, y):
        x, y = as_xy(x, y)
        return (y - self.y_f) * math.cos(self.beta) - (x - self.x_f) * math.sin(self.beta)

    def _profile(self, n):
        """(V(n), V'(n), V''(n)) of the trough's cross-section; works on floats and arrays."""
        w = self.weight
        if self.max_slope == 0:
            return 0.5 * w * n * n, w * n, w + 0.0 * n
        d = self.max_slope / w
        r = np.sqrt(1.0 + (n / d) ** 2)
        return w * d * d * (r - 1.0), w * n / r, w / (r * r * r)

    def value(self, x, y):
        return self._profile(self.signed_distance(x, y))[0]

    def gradient(self, x, y):
        dV = self._profile(self.signed_distance(x, y))[1]
        return -dV * math.sin(self.beta), dV * math.cos(self.beta)

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        s, c = math.sin(self.beta), math.cos(self.beta)
        n = (y - self.y_f) * c - (x - self.x_f) * s
        if self.max_slope == 0:
            dV = self.weight * n
        else:
            d = self.max_slope / self.weight
            dV = self.weight * n / math.sqrt(1.0 + (n / d) ** 2)
        return -dV * s, dV * c

    def hessian(self, x, y):
        d2 = self._profile(self.signed_distance(x, y))[2]
        s, c = math.sin(self.beta), math.cos(self.beta)
        return d2 * s * s, -d2 * s * c, d2 * c * c


@dataclass(frozen=True)
class PathTrough:
    """½ weight (y − f(x))², the path troughs of section 6.5.2.

    ``shape = "line"``: f = y_0 (PT-1 with y_0 = 0); ``shape = "sine"``:
    f = y_0 + amplitude · sin(wavenumber · x) (PT-2 with amplitude = wavenumber = 1, y_0 = 0).
    """

    shape: str = "line"
    amplitude: float = 1.0
    wavenumber: float = 1.0
    y0: float = 0.0
    weight: float = 1.0

    kind: ClassVar[str] = "path"
    SHAPES: ClassVar[tuple[str, ...]] = ("line", "sine")

    def __post_init__(self) -> None:
        if self.shape not in self.SHAPES:
            raise ValueError(f"PathTrough.shape = {self.shape!r}: must be one of {self.SHAPES}")

    def centre(self, x):
        """The centre line y = f(x) (PT-1: a line; PT-2: a sine)."""
        if self.shape == "line":
            return self.y0 + 0.0 * x
        return self.y0 + self.amplitude * np.sin(self.wavenumber * x)

    def centre_line(self, x):
        """f(x) with f' and f''."""
        if self.shape == "line":
            return self.centre(x), 0.0 * x, 0.0 * x
        k, A = self.wavenumber, self.amplitude
        return self.centre(x), A * k * np.cos(k * x), -A * k * k * np.sin(k * x)

    def value(self, x, y):
        x, y = as_xy(x, y)
        return 0.5 * self.weight * (y - self.centre(x)) ** 2

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        f, fp, _ = self.centre_line(x)
        e = y - f
        return -self.weight * e * fp, self.weight * e

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        if self.shape == "line":
            return 0.0, self.weight * (y - self.y0)
        k, A = self.wavenumber, self.amplitude
        e = y - self.y0 - A * math.sin(k * x)
        return -self.weight * e * A * k * math.cos(k * x), self.weight * e

    def hessian(self, x, y):
        x, y = as_xy(x, y)
        f, fp, fpp = self.centre_line(x)
        e, w = y - f, self.weight
        return w * (fp * fp - e * fpp), -w * fp, w * np.ones_like(x)


@dataclass(frozen=True)
class Drive:
    """−c (x cos γ + y sin γ): a constant slope downhill along the angle γ (−c x for γ = 0).

    The report adds −x to the path troughs to keep the disk moving (section 6.5.2).
    """

    c: float = 1.0
    gamma: float = 0.0
    weight: float = 1.0

    kind: ClassVar[str] = "drive"

    def value(self, x, y):
        x, y = as_xy(x, y)
        return -self.weight * self.c * (x * math.cos(self.gamma) + y * math.sin(self.gamma))

    def gradient(self, x, y):
        x, _ = as_xy(x, y)
        gx, gy = self.gradient_at(0.0, 0.0)
        return np.full_like(x, gx), np.full_like(x, gy)

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        k = self.weight * self.c
        return -k * math.cos(self.gamma), -k * math.sin(self.gamma)

    def hessian(self, x, y):
        x, _ = as_xy(x, y)
        z = np.zeros_like(x)
        return z, z, z


TRUNCATION_TOL = 1e-12
"""Absolute error allowed when far obstacles are left out: see :meth:`GaussianObstacle.radius`."""


@functools.lru_cache(maxsize=4096)
def _truncation_radius(h: float, beta: float, tol: float) -> float:
    """R of :meth:`GaussianObstacle.radius` (cached: most obstacles share α and β)."""
    if h <= tol:
        return 0.0
    R = math.sqrt(beta * math.log(h / tol))
    for _ in range(30):
        R = math.sqrt(beta * math.log(h * max(1.0, 2 * R / beta) / tol))
    return max(R, math.sqrt(beta / 2)) * (1 + 1e-9)


@dataclass(frozen=True)
class GaussianObstacle:
    """weight · α/2 · exp(−|p − p_o|²/β), the obstacle bump of section 6.5.3.

    The bump's steepest slope is α e^(−1/2)/√(2β), at r = √(β/2); the report's α = β = 1 gives
    about 0.43, less than the slope 1 of its −x drive, so a disk heading at it rolls over it.
    """

    x_o: float = 0.0
    y_o: float = 0.0
    alpha: float = 1.0
    beta: float = 1.0
    weight: float = 1.0

    kind: ClassVar[str] = "obstacle"

    def __post_init__(self) -> None:
        if not self.beta > 0:
            raise ValueError(f"GaussianObstacle.beta = {self.beta!r}: must be > 0")

    def value(self, x, y):
        x, y = as_xy(x, y)
        r2 = (x - self.x_o) ** 2 + (y - self.y_o) ** 2
        return 0.5 * self.weight * self.alpha * np.exp(-r2 / self.beta)

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        dx, dy = x - self.x_o, y - self.y_o
        g = -(self.weight * self.alpha / self.beta) * np.exp(-(dx * dx + dy * dy) / self.beta)
        return g * dx, g * dy

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.x_o, y - self.y_o
        g = -(self.weight * self.alpha / self.beta) * math.exp(-(dx * dx + dy * dy) / self.beta)
        return g * dx, g * dy

    def hessian(self, x, y):
        x, y = as_xy(x, y)
        dx, dy, b = x - self.x_o, y - self.y_o, self.beta
        e = (self.weight * self.alpha / b) * np.exp(-(dx * dx + dy * dy) / b)
        return e * (2 * dx * dx / b - 1), e * 2 * dx * dy / b, e * (2 * dy * dy / b - 1)

    @property
    def height(self) -> float:
        return 0.5 * self.weight * self.alpha

    def peak_slope(self) -> float:
        """The largest |∇| of the bump: weight α e^(−1/2) / √(2β)."""
        return abs(self.weight * self.alpha) * math.exp(-0.5) / math.sqrt(2 * self.beta)

    def radius(self, tol: float = TRUNCATION_TOL) -> float:
        """A distance R beyond which leaving the bump out costs at most ``tol``.

        For r ≥ R: value ≤ tol and |gradient| ≤ tol. With h = |weight α|/2 and the gradient
        magnitude (2r/β) h e^(−r²/β), which decreases for r > √(β/2), R solves
        h e^(−R²/β) · max(1, 2R/β) = tol (found by a few fixed-point steps, rounded up).
        """
        return _truncation_radius(abs(self.height), self.beta, tol)


def require_positive(term, *names: str) -> None:
    """ValueError naming the first of ``names`` that is not > 0 (NaN included)."""
    for name in names:
        v = getattr(term, name)
        if not v > 0:
            raise ValueError(f"{type(term).__name__}.{name} = {v!r}: must be > 0")


def barrier_profile(r, R: float, w: float, k: float):
    """(V, dV/dr) of the keep-out profile k (1/(r − R) − 1/w)² on R < r < R + w, 0 beyond.

    Inside r < R + ε (ε = 1e-3 w) it continues as its tangent line (see BarrierObstacle).
    """
    e = 1e-3 * w
    u = np.maximum(r - R, e)
    inv = 1.0 / u - 1.0 / w
    V = k * inv * inv
    dV = -2.0 * k * inv / (u * u)
    V = np.where(r - R < e, V + dV * (r - R - e), V)
    out = r >= R + w
    return np.where(out, 0.0, V), np.where(out, 0.0, dV)


@dataclass(frozen=True)
class BarrierObstacle:
    """A keep-out disk of radius R around (x_o, y_o) that no rolling motion can enter.

    V(r) = strength · (1/(r − R) − 1/width)² for R < r < R + width, 0 beyond (C¹ there): it grows
    without bound at the keep-out radius. Along the disk's closed loop W = V* + ½(mρ² + J_roll)φ̇²
    never increases (dW/dt = −aφ̇², ERRATA), so the contact point cannot reach any r where
    V* > W(0): it never enters the keep-out disk, whatever the drive and the start speed. For
    finite arithmetic, inside r < R + ε (ε = 1e-3 · width) V continues as its tangent line (a
    steep outward slope); the guarantee holds while W(0) − (the least of the other terms) stays
    below V(R + ε) ≈ strength · 1e6 / width².
    """

    x_o: float = 0.0
    y_o: float = 0.0
    radius: float = 1.0
    width: float = 1.0
    strength: float = 1.0

    kind: ClassVar[str] = "barrier"

    def __post_init__(self) -> None:
        require_positive(self, "radius", "width", "strength")

    @property
    def eps(self) -> float:
        return 1e-3 * self.width

    def profile(self, r):
        """(V, dV/dr) as functions of the distance r from the centre (arrays)."""
        return barrier_profile(r, self.radius, self.width, self.strength)

    def value(self, x, y):
        x, y = as_xy(x, y)
        return self.profile(np.hypot(x - self.x_o, y - self.y_o))[0]

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        dx, dy = x - self.x_o, y - self.y_o
        r = np.hypot(dx, dy)
        dV = self.profile(r)[1]
        k = np.where(r > 0, dV / np.where(r > 0, r, 1.0), 0.0)
        return k * dx, k * dy

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.x_o, y - self.y_o
        r = math.hypot(dx, dy)
        R, w = self.radius, self.width
        if r >= R + w or r == 0.0:
            return 0.0, 0.0
        u = max(r - R, self.eps)
        inv = 1.0 / u - 1.0 / w
        dV = -2.0 * self.strength * inv / (u * u)
        return dV * dx / r, dV * dy / r

    def peak_value(self) -> float:
        """V at r = R + ε: the energy a motion would need to reach the keep-out disk."""
        return float(self.profile(np.array(self.radius + self.eps))[0])


@lru_cache(maxsize=64)
def shared_curve(waypoints: tuple[tuple[float, float], ...], closed: bool) -> Curve:
    """One curve per distinct path, shared by the path's trough and drive terms."""
    return Curve(np.array(waypoints, dtype=float), closed=closed)


@dataclass(frozen=True)
class _CurveTerm:
    waypoints: tuple[tuple[float, float], ...] = ((0.0, 0.0), (1.0, 0.0))
    closed: bool = False
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "waypoints", tuple((float(a), float(b)) for a, b in self.waypoints)
        )
        _ = self.curve  # validates the waypoints now, not at first use

    @property
    def curve(self) -> Curve:
        # kept on the term: the shared cache hashes every waypoint, and the live loop asks at
        # every stage of every step
        c = self.__dict__.get("_curve")
        if c is None:
            c = shared_curve(self.waypoints, self.closed)
            object.__setattr__(self, "_curve", c)
        return c

    def __getstate__(self) -> dict:
        """Pickled without its curve (a worker rebuilds it from the waypoints)."""
        state = dict(self.__dict__)
        state.pop("_curve", None)
        return state


@dataclass(frozen=True)
class CurveTrough(_CurveTerm):
    """½ weight d(p)², d the distance to a smooth curve through waypoints.

    Works for curves that are not graphs y = f(x) (loops, switchbacks). The gradient is
    weight · (p − c(p)), c the closest point (exact where the closest point is unique).
    """

    kind: ClassVar[str] = "curve"

    def value(self, x, y):
        x, y = as_xy(x, y)
        cp = self.curve.closest(x, y)
        return 0.5 * self.weight * ((x - cp.x) ** 2 + (y - cp.y) ** 2)

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        cp = self.curve.closest(x, y)
        return self.weight * (x - cp.x), self.weight * (y - cp.y)

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        _, cx, cy, *_ = self.curve.nearest_at(x, y)
        return self.weight * (x - cx), self.weight * (y - cy)


@dataclass(frozen=True)
class CurveDrive(_CurveTerm):
    """−c · F(s(p)), s the arc length of the closest point: a drive along the path's tangent.

    The report's footnote 5 ("a plane with slope in the direction of the path"). Its gradient is
    −c f(s) ∇s with ∇s = t / (1 − κ d) (t the unit tangent, κ d the curvature times the signed
    offset); the factor is capped at 2 so that the force stays bounded near centres of
    curvature. On an open path the drive eases off over the last ``ease`` of arc length,
    f(s) = 1 − u² with u = (s − (L − ease))/ease, so that F(s) = ∫ f is C¹ and the force falls
    to zero at the end linearly, as a bowl's would (stiffness 2c/ease): the vehicle settles
    there, exponentially, instead of being pushed past a kink
    (``ease = 0`` stops the drive abruptly at the end). On a closed loop s jumps by the loop
    length at the seam, and on any path where two parts are equally near: there the drive is a
    force, not the gradient of a single-valued potential.
    """

    c: float = 1.0
    ease: float = 3.0

    kind: ClassVar[str] = "curve_drive"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.ease >= 0 and math.isfinite(self.ease)):
            raise ValueError(f"CurveDrive.ease = {self.ease!r}: must be a finite number >= 0")

    @property
    def ease_length(self) -> float:
        """The arc length over which the drive eases off (0 on a closed loop); ≤ L/2."""
        return 0.0 if self.closed else min(self.ease, 0.5 * self.curve.length)

    @cached_property
    def _easing(self) -> tuple[float, float, float]:
        """(ease length, the arc length where easing starts, a u short of it), once: the live
        loop asks often, and before that u it need not find the arc length."""
        ease_from = self.curve.length - self.ease_length
        return self.ease_length, ease_from, self.curve.u_short_of(ease_from)

    def _fade(self, s):
        """(F(s), f(s)): the eased arc length and its slope (see the class docstring)."""
        ell, L = self.ease_length, self.curve.length
        if ell == 0.0:
            return s, np.ones_like(s)
        u = np.minimum(np.maximum((s - (L - ell)) / ell, 0.0), 1.0)  # (np.clip costs ~10 µs)
        F = np.where(s < L - ell, s, (L - ell) + ell * (u - u**3 / 3.0))
        return F, 1.0 - u * u

    def value(self, x, y):
        x, y = as_xy(x, y)
        F, _ = self._fade(self.curve.closest(x, y).s)
        return -self.weight * self.c * F

    def gradient(self, x, y):
        x, y = as_xy(x, y)
        cp = self.curve.closest(x, y)
        _, f = self._fade(cp.s)
        k = -self.weight * self.c * cp.arc_gradient_scale * f
        return k * cp.tx, k * cp.ty

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        curve = self.curve
        u, _, _, tx, ty, scale, _, _ = curve.nearest_at(x, y)
        k = -self.weight * self.c * scale
        ell, ease_from, u_from = self._easing
        if ell > 0.0 and u >= u_from:
            w = (curve.arc_of(u, x, y) - ease_from) / ell
            if w > 0.0:
                w = min(w, 1.0)
                k *= 1.0 - w * w
        return k * tx, k * ty


TERM_KINDS = {
    cls.kind: cls
    for cls in (
        GoalBowl,
        LineTrough,
        PathTrough,
        Drive,
        GaussianObstacle,
        BarrierObstacle,
        CurveTrough,
        CurveDrive,
    )
}
"""Every term class by its ``kind`` (the name used in scenario files)."""
