"""Shared hypothesis strategies: random vehicles and admissible states."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from dynamics.engine import project_velocity
from dynamics.vehicles import RollingDisk, TwoWheeledRobot

positive = st.floats(min_value=0.05, max_value=20.0, allow_nan=False, allow_infinity=False)
coordinate = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
angle = st.floats(min_value=-2 * np.pi, max_value=2 * np.pi, allow_nan=False)

disks = st.builds(RollingDisk, m=positive, rho=positive, J_spin=positive, J_roll=positive)
robots = st.builds(
    TwoWheeledRobot, m=positive, rho=positive, I_body=positive, J_roll=positive, d=positive
)
vehicles = st.one_of(disks, robots)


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
