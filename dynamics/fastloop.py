"""The rolling disk's closed loop in plain floats: the live loop's fast path.

The same equations as :func:`dynamics.control.disk_torques` with :meth:`RollingDisk.accelerations`
((6.3.1)-(6.3.2), (6.4.2), (5.4.6)), written for one state in Python floats (numpy's per-call cost
dominates at this size) and reduced to D: RK4 on (x, y, θ, φ, θ̇, φ̇) with ẋ = ρ cos θ φ̇,
ẏ = ρ sin θ φ̇. Tests hold its rates to the generic engine to 1e-12 and its trajectories to a
tight adaptive solve.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics.control import Gains, HeadingLaw
from dynamics.vehicles import RollingDisk

GradientAt = Callable[[float, float], tuple[float, float]]


class DiskLoop:
    """RK4 steps of the disk under the virtual-surface controller, for one state."""

    def __init__(
        self,
        disk: RollingDisk,
        gradient_at: GradientAt,
        gains: Gains,
        heading: HeadingLaw | None = None,
    ):
        self.rho = disk.rho
        self.J_spin = disk.J_spin
        self.M = disk.rolling_inertia()
        self.m_rho = disk.m * disk.rho
        self.J_roll = disk.J_roll
        self.gradient_at = gradient_at
        self.K = gains.K_star
        self.a = gains.a
        self.norm_saturation = gains.saturation == "norm"
        self.fade2 = gains.fade * gains.fade
        self.heading = heading

    def torques(self, y) -> tuple[float, float]:
        """(τ_θ, τ_φ) at an 8-state (x, y, θ, φ, ẋ, ẏ, θ̇, φ̇)."""
        th = y[2]
        return self._torques(y[0], y[1], th, math.cos(th), math.sin(th), y[6], y[7])

    def _torques(self, x, yy, th, c, s, thd, phd) -> tuple[float, float]:
        Vx, Vy = self.gradient_at(x, yy)
        tau_phi = -self.a * phd - self.rho * (Vx * c + Vy * s)
        if self.heading is not None:
            return -self.a * thd + self.heading.torque_at(x, yy, th, self.rho * phd, thd), tau_phi
        if self.norm_saturation:
            k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
            sx, sy = Vx * k, Vy * k
        else:
            sx, sy = Vx / math.sqrt(Vx * Vx + 1.0), Vy / math.sqrt(Vy * Vy + 1.0)
        tau_star = self.K * (s * sx - c * sy)
        if self.fade2:
            g2 = Vx * Vx + Vy * Vy
            tau_star *= g2 / (g2 + self.fade2)
        return -self.a * thd + tau_star, tau_phi

    def rates(self, x: float, y: float, th: float, thd: float, phd: float):
        """(ẋ, ẏ, θ̈, φ̈) on D: ẋ = ρ cos θ φ̇, ẏ = ρ sin θ φ̇ (5.4.3), θ̈, φ̈ of (5.4.6)."""
        c, s = math.cos(th), math.sin(th)
        tau_theta, tau_phi = self._torques(x, y, th, c, s, thd, phd)
        rp = self.rho * phd
        return rp * c, rp * s, tau_theta / self.J_spin, tau_phi / self.M

    def step(self, y, h: float) -> list[float]:
        """One RK4 step of size h of the reduced state (x, y, θ, φ, θ̇, φ̇) on D.

        On D the velocities ẋ, ẏ follow from θ and φ̇, so only six states are integrated and
        nothing needs projecting back onto D; the returned 8-state has them filled in.
        """
        f = self.rates
        x, yy, th, ph, w, p = y[0], y[1], y[2], y[3], y[6], y[7]
        h2 = 0.5 * h
        ax, ay, aw, ap = f(x, yy, th, w, p)
        w1, p1 = w + h2 * aw, p + h2 * ap
        bx, by, bw, bp = f(x + h2 * ax, yy + h2 * ay, th + h2 * w, w1, p1)
        w2, p2 = w + h2 * bw, p + h2 * bp
        cx, cy, cw, cp = f(x + h2 * bx, yy + h2 * by, th + h2 * w1, w2, p2)
        w3, p3 = w + h * cw, p + h * cp
        dx, dy, dw, dp = f(x + h * cx, yy + h * cy, th + h * w2, w3, p3)
        k = h / 6.0
        x += k * (ax + 2.0 * (bx + cx) + dx)
        yy += k * (ay + 2.0 * (by + cy) + dy)
        th += k * (w + 2.0 * (w1 + w2) + w3)
        ph += k * (p + 2.0 * (p1 + p2) + p3)
        w += k * (aw + 2.0 * (bw + cw) + dw)
        p += k * (ap + 2.0 * (bp + cp) + dp)
        rp = self.rho * p
        return [x, yy, th, ph, rp * math.cos(th), rp * math.sin(th), w, p]
