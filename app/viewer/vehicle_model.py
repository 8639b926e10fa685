"""Drawings of the vehicles, each owning its scene nodes (as viser's ``ViserUrdf`` does).

``model.update(q, z)`` places the vehicle at configuration q with its contact point at height
z; ``model.remove()`` takes its nodes out of the scene. :func:`vehicle_model` picks the drawing
for a vehicle by its kind. The overlays (virtual force, heading, X1 and X2 of D) are drawn by
:class:`Overlays`.
"""

from __future__ import annotations

import math

import numpy as np
import viser
from numpy.typing import NDArray

from dynamics.vehicles import RollingDisk, TwoWheeledRobot

Quaternion = tuple[float, float, float, float]


def _quat_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


_AXLE = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # Rx(π/2)


def yaw(theta: float) -> Quaternion:
    """Rz(θ) as (w, x, y, z)."""
    return (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))


def wheel_quaternion(theta: float, phi: float) -> Quaternion:
    """Rz(θ)·Rx(π/2)·Rz(−φ): axle horizontal, perpendicular to the heading, rolled by φ.

    Written out on floats: ``viser.transforms.SO3`` costs ~150 µs for these three compositions
    (measured), several wheels are posed every frame, and the frame budget is 2 ms.
    """
    return _quat_mul(_quat_mul(yaw(theta), _AXLE), yaw(-phi))


def add_wheel(scene, path: str, rho: float, width: float, tyre=(60, 60, 70), opacity=None, **kw):
    """A wheel along its local z (tyre, two spokes, a red mark on the rim) under ``path``
    (translucent with an ``opacity`` below 1: a ghost)."""
    frame = scene.add_frame(path, show_axes=False, **kw)
    scene.add_cylinder(f"{path}/tyre", radius=rho, height=width, color=tyre, opacity=opacity)
    spokes = (
        (2 * rho * 0.95, 0.12 * rho, width * 1.07),
        (0.12 * rho, 2 * rho * 0.95, width * 1.07),
    )
    for k, dims in enumerate(spokes):
        scene.add_box(
            f"{path}/spoke{k + 1}", dimensions=dims, color=(240, 240, 240), opacity=opacity
        )
    scene.add_icosphere(
        f"{path}/mark",
        radius=0.16 * rho,
        color=(250, 60, 40),
        position=(0.85 * rho, 0.0, 0.55 * width),
        opacity=opacity,
    )
    return frame


class DiskModel:
    """The rolling disk: a wheel whose heading is θ and whose roll is φ."""

    def __init__(self, scene, path: str, vehicle: RollingDisk, colour=None, opacity=None):
        self.path, self.vehicle = path, vehicle
        tyre = (60, 60, 70) if colour is None else colour
        self.frame = add_wheel(scene, path, vehicle.rho, 0.3 * vehicle.rho, tyre, opacity)
        self.wheels: dict = {}

    def update(self, q: NDArray, z: float) -> None:
        self.frame.position = (float(q[0]), float(q[1]), z + self.vehicle.rho)
        self.frame.wxyz = wheel_quaternion(float(q[2]), float(q[3]))

    def remove(self) -> None:
        self.frame.remove()


class RobotModel:
    """The two-wheeled robot: a body, a nose (its heading) and two wheels rolled by ψ_R, ψ_L."""

    def __init__(
        self, scene, path: str, vehicle: TwoWheeledRobot, colour=(90, 130, 200), opacity=None
    ):
        self.path, self.vehicle = path, vehicle
        v, rho = vehicle, vehicle.rho
        self.frame = scene.add_frame(path, show_axes=False)
        scene.add_box(
            f"{path}/body",
            dimensions=(0.9 * v.d, 0.7 * v.d, 0.6 * rho),
            color=colour or (90, 130, 200),
            position=(0.0, 0.0, 0.1 * rho),
            opacity=opacity,
        )
        scene.add_icosphere(
            f"{path}/nose",
            radius=0.12 * v.d,
            color=(250, 200, 40),
            position=(0.45 * v.d, 0.0, 0.45 * rho),
            opacity=opacity,
        )
        width = 0.18 * v.d
        self.wheels = {
            side: add_wheel(
                scene, f"{path}/wheel_{side}", rho, width, opacity=opacity, position=(0.0, y, 0.0)
            )
            for side, y in (("R", -0.5 * v.d), ("L", 0.5 * v.d))
        }

    def update(self, q: NDArray, z: float) -> None:
        self.frame.position = (float(q[0]), float(q[1]), z + self.vehicle.rho)
        self.frame.wxyz = yaw(float(q[2]))
        self.wheels["R"].wxyz = wheel_quaternion(0.0, float(q[3]))
        self.wheels["L"].wxyz = wheel_quaternion(0.0, float(q[4]))

    def remove(self) -> None:
        self.frame.remove()


MODELS: dict[type, type[DiskModel] | type[RobotModel]] = {
    RollingDisk: DiskModel,
    TwoWheeledRobot: RobotModel,
}
"""The drawing of each kind of vehicle."""


def vehicle_model(
    scene, path: str, vehicle, colour=None, opacity: float | None = None
) -> DiskModel | RobotModel:
    """The drawing of ``vehicle`` under ``path`` (grey or coloured by ``colour``; translucent
    with an ``opacity`` below 1)."""
    return MODELS[type(vehicle)](scene, path, vehicle, colour, opacity)


class Overlays:
    """Arrows at the vehicle: the virtual force −∇V*, the heading, X1 of D, and X2 as an arc."""

    def __init__(self, scene: viser.SceneApi):
        self.arrows = scene.add_arrows(
            "/overlays",
            np.zeros((4, 2, 3), np.float32),
            np.zeros((4, 3), np.uint8),
            shaft_radius=0.06,
            head_radius=0.16,
            head_length=0.35,
        )
        self.spin_arc = scene.add_spline_catmull_rom(
            "/spin_arc", np.zeros((12, 3)), color=(40, 160, 60), thickness=0.06
        )
        self.labels = {
            k: scene.add_label(f"/label_{k}", k, font_screen_scale=0.8) for k in ("X1", "X2")
        }

    def update(
        self,
        q: NDArray,
        zc: float,
        grad: tuple[float, float],
        rho: float,
        *,
        force: bool,
        heading: bool,
        fields: bool,
    ) -> None:
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        base = np.array([x, y, zc + 0.15])
        gx, gy = grad
        arrows, colors = [], []
        if force:
            f = np.array([-gx, -gy, 0.0])
            norm = np.linalg.norm(f)
            f = f / norm * min(3.0, 1.0 + norm) if norm > 1e-9 else f
            arrows.append((base, base + f))
            colors.append((200, 30, 200))
        if heading:
            h = np.array([math.cos(th), math.sin(th), 0.0]) * 2.0 * rho
            up = np.array([0.0, 0.0, 2.2 * rho])
            arrows.append((base + up, base + up + h))
            colors.append((30, 120, 250))
        if fields:
            X1 = np.array([rho * math.cos(th), rho * math.sin(th), 0.0]) * 1.5
            lift = np.array([0.0, 0.0, 0.1])
            arrows.append((base + lift, base + lift + X1))
            colors.append((250, 140, 0))
        while len(arrows) < 4:
            arrows.append((base, base))
            colors.append((0, 0, 0))
        self.arrows.points = np.array(arrows, dtype=np.float32)
        self.arrows.colors = np.array(colors, dtype=np.uint8)
        # X2 = ∂θ: an arc about the vertical axis over the vehicle
        self.spin_arc.visible = fields
        self.labels["X1"].visible = fields
        self.labels["X2"].visible = fields
        if fields:
            ang = th + np.linspace(0.3, 1.7 * math.pi, 12)
            c = np.array([x, y, zc + 2.6 * rho])
            self.spin_arc.points = np.column_stack(
                [c[0] + 1.3 * rho * np.cos(ang), c[1] + 1.3 * rho * np.sin(ang), np.full(12, c[2])]
            )
            tip = base + [0, 0, 0.1] + np.array([math.cos(th), math.sin(th), 0]) * 1.6 * rho
            self.labels["X1"].position = tuple(tip)
            self.labels["X2"].position = (c[0], c[1], c[2] + 0.3)
