"""Shared hypothesis strategies: random vehicles and admissible states."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from dynamics.engine import project_velocity
from dynamics.vehicles import RobotParts, RollingDisk, TwoWheeledRobot

positive = st.floats(min_value=0.05, max_value=20.0, allow_nan=False, allow_infinity=False)
coordinate = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
angle = st.floats(min_value=-2 * np.pi, max_value=2 * np.pi, allow_nan=False)

disks = st.builds(RollingDisk, m=positive, rho=positive, J_spin=positive, J_roll=positive)
fraction = st.floats(min_value=0.05, max_value=1.0, allow_nan=False)


@st.composite
def robots(draw):
    """A robot that can be built: a chassis and two wheels (:class:`RobotParts`), each wheel's
    spin inertia a fraction of m_w ρ², its diameter inertia at least half of that."""
    m_w, rho = draw(positive), draw(positive)
    J_s = draw(fraction) * m_w * rho**2
    parts = RobotParts(
        chassis_mass=draw(positive),
        chassis_inertia=draw(positive),
        wheel_mass=m_w,
        wheel_spin_inertia=J_s,
        wheel_diameter_inertia=J_s / 2 + draw(positive) * draw(fraction),
        rho=rho,
        d=draw(positive),
    )
    return TwoWheeledRobot.from_parts(parts)


vehicles = st.one_of(disks, robots())


@st.composite
def vehicle_states(draw, vehicle_strategy=vehicles):
    """A vehicle, an admissible state (q, q̇ in D_q) and torques."""
    vehicle = draw(vehicle_strategy)
    n = vehicle.n
    q = np.array(draw(st.lists(coordinate, min_size=n, max_size=n)))
    q[2] = draw(angle)
    raw = np.array(draw(st.lists(coordinate, min_size=n, max_size=n)))
    qdot = project_velocity(vehicle, q, raw)
    tau = np.array(draw(st.lists(coordinate, min_size=2, max_size=2)))
    return vehicle, q, qdot, tau
