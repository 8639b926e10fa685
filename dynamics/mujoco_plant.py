"""A MuJoCo plant for either vehicle: its MJCF made from our parameters, rolling held by friction.

MuJoCo knows nothing of our constraints: each vehicle is free bodies on joints, and rolling
without slipping comes only from the contact friction of its wheels with the floor. Where the
model and the contact settings are right, MuJoCo's motion converges to our equations as its
step shrinks (``tests/test_mujoco.py``), so it checks our mechanics from outside, and it is a
plant on which any controller of ours (:class:`dynamics.controller.Controller`) can be run as
on a real robot: shown the state every control period, its torques held in between.

**Models.** The disk is a carrier on slide joints x, y, z and a yaw hinge θ, with a child wheel
on a hinge φ about its axle (the carrier's y). The robot is a chassis on slides x, y, z and a
yaw hinge θ, with two wheels on hinges ψ_R (at y = −d/2) and ψ_L (at +d/2). No pitch or roll
joints: nothing tips. A wheel's collision shape is a thin ellipsoid (one contact point; a
cylinder's two points keep it from pivoting). Inertias are set explicitly so that MuJoCo's
mass matrix on our coordinates is our metric G (5.4.3), (5.4.7): the disk's wheel carries m,
J_spin about each diameter and J_roll about its axle (what a body of revolution cannot hold,
J_roll > 2 J_spin, is the hinge's armature); the robot's wheels are its :class:`RobotParts`
(or, from a lumped set, rings of the least mass, m_w = J_roll/ρ²), the chassis the rest.

**Contact settings that converge to our equations** (measured, ``../shared/notes``): Euler,
elliptic cones, condim 3, friction 10, 5 noslip iterations, solimp (0.99, 0.999) and a solref
time constant of two steps. MuJoCo's default solref (0.02 s) leaves a floor of 5-7 cm in 10 s.

The torques are motors with gear 1 on the actuated joints (the disk's θ and φ, the robot's
wheels), in our units.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from dynamics.simulate import Trajectory
from dynamics.vehicles import RobotParts, RollingDisk, TwoWheeledRobot

EXTRA = "pip install 'virtual-surfaces[mujoco]'"


def _mujoco():
    """MuJoCo, an optional extra, imported where a plant is made."""
    try:
        import mujoco
    except ImportError:
        raise ImportError(f"the MuJoCo plant needs the mujoco package: {EXTRA}") from None
    return mujoco


TIMESTEP = 0.001
"""s: MuJoCo's step (the controller is shown the state once a step by default)."""
GRAVITY = 9.81
FRICTION = 10.0
SETTLE = 0.5
"""s of MuJoCo at rest that settle the contact before a run starts."""
CARRIER = 0.1
"""The disk's share of m and J_spin on its carrier body (MuJoCo wants mass on each moving body)."""
WHEEL_THICKNESS = 0.02
"""The wheel's ellipsoid half-thickness, as a fraction of ρ."""


def wheel_parts(robot: TwoWheeledRobot) -> RobotParts:
    """A chassis and two wheels with ``robot``'s lumped parameters: ring wheels of the least
    mass that holds J_roll (m_w = J_roll/ρ², J_d = J_roll/2), the chassis the rest."""
    m_w = robot.J_roll / robot.rho**2
    J_d = robot.J_roll / 2
    return RobotParts(
        chassis_mass=max(robot.m - 2 * m_w, 0.0),
        chassis_inertia=max(robot.I_body - 2 * (J_d + m_w * robot.d**2 / 4), 0.0),
        wheel_mass=m_w,
        wheel_spin_inertia=robot.J_roll,
        wheel_diameter_inertia=J_d,
        rho=robot.rho,
        d=robot.d,
    )


def _options(timestep: float) -> str:
    return (
        f'<option timestep="{timestep!r}" integrator="Euler" cone="elliptic" '
        f'noslip_iterations="5" gravity="0 0 {-GRAVITY!r}"/>'
        '<default><geom condim="3" solimp="0.99 0.999 0.001" '
        f'solref="{2 * timestep!r} 1" friction="{FRICTION!r} 0.005 0.0001"/></default>'
    )


def _floor() -> str:
    return '<geom name="floor" type="plane" size="0 0 1"/>'


def _wheel(name: str, y: float, rho: float, mass: float, spin: float, diameter: float) -> str:
    """A wheel body on a hinge about y, its inertia (diameter, spin, diameter); what a body of
    revolution cannot hold (spin > 2 diameter) is the hinge's armature."""
    held = min(spin, 2.0 * diameter)
    armature = spin - held
    w = WHEEL_THICKNESS * rho
    return (
        f'<body name="{name}" pos="0 {y!r} 0">'
        f'<joint name="{name}" type="hinge" axis="0 1 0" armature="{armature!r}"/>'
        f'<inertial pos="0 0 0" mass="{mass!r}" diaginertia="{diameter!r} {held!r} {diameter!r}"/>'
        f'<geom type="ellipsoid" size="{rho!r} {w!r} {rho!r}" mass="0" contype="1" '
        'conaffinity="1"/></body>'
    )


def _carrier(rho: float, inner: str, mass: float, yaw: float) -> str:
    """The body on slides x, y, z and a yaw hinge θ, its centre at the axle's height ρ."""
    if mass <= 0 or yaw <= 0:
        raise ValueError(
            f"mjcf: the carrier's mass {mass:g} and yaw inertia {yaw:g} must be > 0 in MuJoCo"
        )
    # (x and y: no joint turns the carrier about them; half the yaw keeps the triangle rule)
    inertial = (
        f'<inertial pos="0 0 0" mass="{mass!r}" diaginertia="{yaw / 2!r} {yaw / 2!r} {yaw!r}"/>'
    )
    return (
        f'<body name="carrier" pos="0 0 {rho!r}">'
        '<joint name="x" type="slide" axis="1 0 0"/>'
        '<joint name="y" type="slide" axis="0 1 0"/>'
        '<joint name="z" type="slide" axis="0 0 1"/>'
        '<joint name="theta" type="hinge" axis="0 0 1"/>'
        f"{inertial}{inner}</body>"
    )


def mjcf(vehicle, timestep: float = TIMESTEP, parts: RobotParts | None = None) -> str:
    """The MJCF of ``vehicle`` (a robot's ``parts``, if known; else :func:`wheel_parts`)."""
    if isinstance(vehicle, RollingDisk):
        # MuJoCo wants mass on the carrier too: a share of m and of J_spin on it, the rest
        # the wheel's (the sums are the disk's m and J_spin)
        m, J = vehicle.m, vehicle.J_spin
        wheel = _wheel(
            "phi", 0.0, vehicle.rho, (1 - CARRIER) * m, vehicle.J_roll, (1 - CARRIER) * J
        )
        body = _carrier(vehicle.rho, wheel, CARRIER * m, CARRIER * J)
        motors = ("theta", "phi")
    elif isinstance(vehicle, TwoWheeledRobot):
        p = parts or wheel_parts(vehicle)
        if TwoWheeledRobot.from_parts(p) != vehicle:
            raise ValueError(f"mjcf: the parts {p} are not this robot's ({vehicle})")
        half = p.d / 2
        J_s, J_d, m_w = p.wheel_spin_inertia, p.wheel_diameter_inertia, p.wheel_mass
        wheels = _wheel("psi_R", -half, p.rho, m_w, J_s, J_d) + _wheel(
            "psi_L", half, p.rho, m_w, J_s, J_d
        )
        # the chassis's yaw inertia I_c about z (x and y: anything, no joint turns them)
        body = _carrier(p.rho, wheels, p.chassis_mass, p.chassis_inertia)
        motors = ("psi_R", "psi_L")
    else:
        raise TypeError(f"mjcf: no MuJoCo model of {type(vehicle).__name__}")
    actuators = "".join(f'<motor joint="{j}" gear="1"/>' for j in motors)
    return (
        f'<mujoco model="{vehicle.name}">{_options(timestep)}'
        f"<worldbody>{_floor()}{body}</worldbody><actuator>{actuators}</actuator></mujoco>"
    )


OURS = {
    RollingDisk: ("x", "y", "theta", "phi"),
    TwoWheeledRobot: ("x", "y", "theta", "psi_R", "psi_L"),
}
"""Our coordinates, by the name of the MuJoCo joint of each."""


class MujocoPlant:
    """One vehicle in MuJoCo: state in and out in our coordinates (q, q̇), torques in.

    ``y0`` is our state (q, q̇); the wheel starts resting on the floor, the contact settled.
    """

    def __init__(
        self,
        vehicle,
        y0: NDArray | None = None,
        timestep: float = TIMESTEP,
        parts: RobotParts | None = None,
    ):
        mujoco = self._mj = _mujoco()
        self.vehicle = vehicle
        self.model = mujoco.MjModel.from_xml_string(mjcf(vehicle, timestep, parts))
        self.data = mujoco.MjData(self.model)
        names = OURS[type(vehicle)]
        jnt = [self.model.joint(n) for n in names]
        self._qpos = np.array([int(j.qposadr[0]) for j in jnt])
        self._dof = np.array([int(j.dofadr[0]) for j in jnt])
        self.timestep = float(timestep)
        self.reset(np.zeros(2 * vehicle.n) if y0 is None else y0)

    def reset(self, y0: NDArray) -> None:
        """Our state y0 = (q, q̇), at time 0, the wheels resting on the floor: the contact is
        first settled at rest under the weight (0.5 s of MuJoCo), then y0 set."""
        n = self.vehicle.n
        y0 = np.asarray(y0, dtype=float)
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos] = y0[:n]
        self._mj.mj_step(self.model, self.data, nstep=round(SETTLE / self.timestep))
        z = int(self.model.joint("z").qposadr[0])
        height = float(self.data.qpos[z])
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[z] = height
        self.data.qpos[self._qpos] = y0[:n]
        self.data.qvel[self._dof] = y0[n:]
        self._mj.mj_forward(self.model, self.data)

    @property
    def t(self) -> float:
        return float(self.data.time)

    def state(self) -> tuple[NDArray, NDArray]:
        """(q, q̇) in our coordinates."""
        return self.data.qpos[self._qpos].copy(), self.data.qvel[self._dof].copy()

    def step(self, tau: NDArray, count: int = 1) -> None:
        """``count`` MuJoCo steps with the torques ``tau`` held."""
        self.data.ctrl[:] = np.asarray(tau, dtype=float)
        self._mj.mj_step(self.model, self.data, nstep=int(count))

    def mass_matrix(self) -> NDArray:
        """MuJoCo's mass matrix on our coordinates (its rows and columns of ``mj_fullM``)."""
        full = np.zeros((self.model.nv, self.model.nv))
        self._mj.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self._dof, self._dof)]


def run(
    plant: MujocoPlant,
    control: Callable[[float, NDArray, NDArray], NDArray],
    t_end: float,
    control_dt: float | None = None,
    sample_dt: float = 0.01,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Run ``control`` (a :class:`dynamics.controller.Controller`, or any f(t, q, q̇) → τ) on
    the plant to t_end: shown the state every ``control_dt`` (a step by default), its torques
    held between; sampled every ``sample_dt``. ``progress(t)`` is told the time every sample."""
    steps = max(1, round((control_dt or plant.timestep) / plant.timestep))
    per_sample = max(1, round(sample_dt / (steps * plant.timestep)))
    calls = math.floor(t_end / (steps * plant.timestep) + 1e-9)
    ts, ys, taus, phases = [], [], [], []
    for k in range(calls + 1):
        q, qdot = plant.state()
        tau = np.asarray(control(plant.t, q, qdot), dtype=float)
        if k % per_sample == 0:
            ts.append(plant.t)
            ys.append(np.concatenate([q, qdot]))
            taus.append(tau)
            phases.append(getattr(control, "phase", 0))
            if progress is not None:
                progress(plant.t)
        if k < calls:
            plant.step(tau, steps)
    return Trajectory(
        plant.vehicle,
        np.array(ts),
        np.array(ys),
        np.array(taus),
        np.array(phases, dtype=int),
        tuple(getattr(control, "switches", ())),
    )
