"""The closed loops of the disk and of the robot in plain floats: the live loop's fast path.

:class:`DiskLoop`: the same equations as :func:`dynamics.control.disk_torques` with
:meth:`RollingDisk.accelerations` ((6.3.1)-(6.3.2), (6.4.2), (5.4.6)), written for one state in
Python floats (numpy's per-call cost dominates at this size) and reduced to D: RK4 on
(x, y, θ, φ, θ̇, φ̇) with ẋ = ρ cos θ φ̇, ẏ = ρ sin θ φ̇. Tests hold its rates to the generic
engine to 1e-12 and its trajectories to a tight adaptive solve.

:class:`RobotLoop`: the robot's matching (6.2.7) in closed form and its accelerations (5.4.9, ψ̈_L
as corrected in ERRATA item 1), reduced to D: RK4 on (x, y, θ, ψ_R, ψ_L, ψ̇_R, ψ̇_L). On D,
P_D(G⁻¹ B τ) = P_D(G⁻¹ F) holds exactly when (Bτ)(X_b) = F(X_b) for the frame X1, X2 of D
(5.2.10); B^T X1 = (1, 0) and B^T X2 = (0, 1), so τ_R = F(X1) and τ_L = F(X2):

    τ_R = −(ρ/2)(V_x cos θ + V_y sin θ) + (ρ/d) τ* − a ψ̇_R,
    τ_L = −(ρ/2)(V_x cos θ + V_y sin θ) − (ρ/d) τ* − a ψ̇_L,

with F = −dV* + τ* dθ − a(ψ̇_R dψ_R + ψ̇_L dψ_L) the virtual force (:func:`virtual_force`). A
property test holds both to :func:`matched_torques` and the generic engine to 1e-10.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics.control import Gains, HeadingLaw
from dynamics.vehicles import RollingDisk, TwoWheeledRobot

GradientAt = Callable[[float, float], tuple[float, float]]


class _HeadingTorque:
    """τ* of (6.4.2) (or a heading law's) for one state, in plain floats."""

    def __init__(self, gradient_at: GradientAt, gains: Gains, heading: HeadingLaw | None):
        self.gradient_at = gradient_at
        self.K = gains.K_star
        self.a = gains.a
        self.norm_saturation = gains.saturation == "norm"
        self.fade2 = gains.fade * gains.fade
        self.heading = heading

    def tau_star(self, x, yy, th, c, s, Vx, Vy, speed, thd) -> float:
        if self.heading is not None:
            return self.heading.torque_at(x, yy, th, speed, thd)
        if self.norm_saturation:
            k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
            sx, sy = Vx * k, Vy * k
        else:
            sx, sy = Vx / math.sqrt(Vx * Vx + 1.0), Vy / math.sqrt(Vy * Vy + 1.0)
        tau_star = self.K * (s * sx - c * sy)
        if self.fade2:
            g2 = Vx * Vx + Vy * Vy
            tau_star *= g2 / (g2 + self.fade2)
        return tau_star


class DiskLoop(_HeadingTorque):
    """RK4 steps of the disk under the virtual-surface controller, for one state."""

    def __init__(
        self,
        disk: RollingDisk,
        gradient_at: GradientAt,
        gains: Gains,
        heading: HeadingLaw | None = None,
    ):
        super().__init__(gradient_at, gains, heading)
        self.rho = disk.rho
        self.J_spin = disk.J_spin
        self.M = disk.rolling_inertia()
        self.m_rho = disk.m * disk.rho
        self.J_roll = disk.J_roll

    def torques(self, y) -> tuple[float, float]:
        """(τ_θ, τ_φ) at an 8-state (x, y, θ, φ, ẋ, ẏ, θ̇, φ̇)."""
        th = y[2]
        return self._torques(y[0], y[1], th, math.cos(th), math.sin(th), y[6], y[7])

    def _torques(self, x, yy, th, c, s, thd, phd) -> tuple[float, float]:
        Vx, Vy = self.gradient_at(x, yy)
        tau_phi = -self.a * phd - self.rho * (Vx * c + Vy * s)
        return -self.a * thd + self.tau_star(x, yy, th, c, s, Vx, Vy, self.rho * phd, thd), tau_phi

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


class RobotLoop(_HeadingTorque):
    """RK4 steps of the two-wheeled robot under the virtual-surface controller, for one state
    y = (x, y, θ, ψ_R, ψ_L, ẋ, ẏ, θ̇, ψ̇_R, ψ̇_L)."""

    def __init__(
        self,
        robot: TwoWheeledRobot,
        gradient_at: GradientAt,
        gains: Gains,
        heading: HeadingLaw | None = None,
    ):
        super().__init__(gradient_at, gains, heading)
        m, rho, Ib, J, d = robot.m, robot.rho, robot.I_body, robot.J_roll, robot.d
        self.half_rho, self.k = 0.5 * rho, rho / d
        den = 2 * (m * rho**2 + 2 * J) * (2 * Ib * rho**2 + J * d**2)
        self.A = (4 * J * d**2 + rho**2 * (m * d**2 + 4 * Ib)) / den
        self.B = rho**2 * (m * d**2 - 4 * Ib) / den

    def torques(self, y) -> tuple[float, float]:
        """(τ_R, τ_L) at a 10-state."""
        th = y[2]
        return self._torques(y[0], y[1], th, math.cos(th), math.sin(th), y[8], y[9])

    def _torques(self, x, yy, th, c, s, wR, wL) -> tuple[float, float]:
        Vx, Vy = self.gradient_at(x, yy)
        hr, k = self.half_rho, self.k
        push = -hr * (Vx * c + Vy * s)
        tau_star = self.tau_star(x, yy, th, c, s, Vx, Vy, hr * (wR + wL), k * (wR - wL))
        a = self.a
        return push + k * tau_star - a * wR, push - k * tau_star - a * wL

    def rates(self, x, yy, th, wR, wL):
        """(ẋ, ẏ, θ̇, ψ̈_R, ψ̈_L) on D: (5.2.10) and (5.4.9) with ψ̈_L corrected."""
        c, s = math.cos(th), math.sin(th)
        tR, tL = self._torques(x, yy, th, c, s, wR, wL)
        v = self.half_rho * (wR + wL)
        return (
            v * c,
            v * s,
            self.k * (wR - wL),
            self.A * tR - self.B * tL,
            self.A * tL - self.B * tR,
        )

    def step(self, y, h: float) -> list[float]:
        """One RK4 step of size h of the reduced state (x, y, θ, ψ_R, ψ_L, ψ̇_R, ψ̇_L) on D;
        the returned 10-state has ẋ, ẏ, θ̇ filled in from the constraints."""
        f = self.rates
        x, yy, th, pR, pL, wR, wL = y[0], y[1], y[2], y[3], y[4], y[8], y[9]
        h2 = 0.5 * h
        ax, ay, at, aR, aL = f(x, yy, th, wR, wL)
        R1, L1 = wR + h2 * aR, wL + h2 * aL
        bx, by, bt, bR, bL = f(x + h2 * ax, yy + h2 * ay, th + h2 * at, R1, L1)
        R2, L2 = wR + h2 * bR, wL + h2 * bL
        cx, cy, ct, cR, cL = f(x + h2 * bx, yy + h2 * by, th + h2 * bt, R2, L2)
        R3, L3 = wR + h * cR, wL + h * cL
        dx, dy, dt, dR, dL = f(x + h * cx, yy + h * cy, th + h * ct, R3, L3)
        q = h / 6.0
        x += q * (ax + 2.0 * (bx + cx) + dx)
        yy += q * (ay + 2.0 * (by + cy) + dy)
        th += q * (at + 2.0 * (bt + ct) + dt)
        pR += q * (wR + 2.0 * (R1 + R2) + R3)
        pL += q * (wL + 2.0 * (L1 + L2) + L3)
        wR += q * (aR + 2.0 * (bR + cR) + dR)
        wL += q * (aL + 2.0 * (bL + cL) + dL)
        v = self.half_rho * (wR + wL)
        return [x, yy, th, pR, pL, v * math.cos(th), v * math.sin(th), self.k * (wR - wL), wR, wL]
