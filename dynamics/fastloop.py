"""The rolling disk's closed loop in plain floats: the live loop's fast path.

The same equations as :func:`dynamics.control.disk_torques` with :meth:`RollingDisk.accelerations`
((6.3.1)-(6.3.2), (6.4.2), (5.4.6)) and the same RK4 step with velocity projection as
:class:`dynamics.simulate.Stepper`, written for one state in Python floats: numpy's per-call cost
dominates at this size. Tests hold it to the vectorized path to 1e-12.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics.control import Gains, HeadingPotential
from dynamics.vehicles import RollingDisk

GradientAt = Callable[[float, float], tuple[float, float]]


class DiskLoop:
    """RK4 steps of the disk under the virtual-surface controller, for one state."""

    def __init__(
        self,
        disk: RollingDisk,
        gradient_at: GradientAt,
        gains: Gains,
        heading: HeadingPotential | None = None,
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
        self.heading = heading

    def torques(self, y) -> tuple[float, float]:
        x, yy, th = y[0], y[1], y[2]
        Vx, Vy = self.gradient_at(x, yy)
        c, s = math.cos(th), math.sin(th)
        if self.heading is not None:
            tau_star = self.heading.torque_at(x, yy, th, self.rho * y[7], y[6])
            return -self.a * y[6] + tau_star, -self.a * y[7] - self.rho * (Vx * c + Vy * s)
        if self.norm_saturation:
            k = 1.0 / math.sqrt(Vx * Vx + Vy * Vy + 1.0)
            sx, sy = Vx * k, Vy * k
        else:
            sx, sy = Vx / math.sqrt(Vx * Vx + 1.0), Vy / math.sqrt(Vy * Vy + 1.0)
        tau_star = -self.K * (-s * sx + c * sy)
        return -self.a * y[6] + tau_star, -self.a * y[7] - self.rho * (Vx * c + Vy * s)

    def derivative(self, y) -> list[float]:
        tau_theta, tau_phi = self.torques(y)
        th, thd, phd = y[2], y[6], y[7]
        c, s = math.cos(th), math.sin(th)
        phdd = tau_phi / self.M
        r = self.rho
        return [
            y[4],
            y[5],
            thd,
            phd,
            r * c * phdd - r * thd * phd * s,
            r * s * phdd + r * thd * phd * c,
            tau_theta / self.J_spin,
            phdd,
        ]

    def step(self, y: list[float], h: float) -> list[float]:
        """One RK4 step of size h, then q̇ put back onto D (P_D q̇, eq. 5.4.4 corrected)."""
        f = self.derivative
        k1 = f(y)
        k2 = f([a + 0.5 * h * b for a, b in zip(y, k1, strict=True)])
        k3 = f([a + 0.5 * h * b for a, b in zip(y, k2, strict=True)])
        k4 = f([a + h * b for a, b in zip(y, k3, strict=True)])
        w = h / 6.0
        out = [
            a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)
        ]
        c, s = math.cos(out[2]), math.sin(out[2])
        phd = (self.m_rho * (c * out[4] + s * out[5]) + self.J_roll * out[7]) / self.M
        out[4], out[5], out[7] = self.rho * c * phd, self.rho * s * phd, phd
        return out
