"""Ghost runs drawn translucent, each in its colour with its trail and its name above it."""

from __future__ import annotations

from typing import Any

from app.live.ghosts import ghost_colour
from app.live.snapshot import MeshSource, Snapshot
from app.scenario.model import Scenario
from app.viewer.markers import on_mesh, segments
from app.viewer.vehicle_model import DiskModel, RobotModel, vehicle_model

GHOST_OPACITY = 0.45
LABEL_STEP = 0.045
"""Height between stacked labels, as a share of the region's size (about a line of the
label's type at the fitted view)."""


def label_levels(points: list[tuple[float, float]], near: float) -> list[int]:
    """A level for each label at ``points``: the lowest not taken by an earlier label within
    ``near`` of it, so that labels of vehicles side by side (ghosts start together) stack
    instead of overlapping."""
    levels: list[int] = []
    for k, (x, y) in enumerate(points):
        taken = {
            levels[j]
            for j in range(k)
            if abs(points[j][0] - x) < near and abs(points[j][1] - y) < near
        }
        levels.append(next(level for level in range(len(points) + 1) if level not in taken))
    return levels


class GhostView:
    """Rebuilt when the scenario's ghosts change; posed every frame, trails every 4th."""

    def __init__(self, scene):
        self.scene = scene
        self.key: tuple | None = None
        self.models: list[DiskModel | RobotModel] = []
        self.trails: list[Any] = []
        self.labels: list[Any] = []
        self._frame = 0

    def _rebuild(self, s: Scenario) -> None:
        for h in (*self.models, *self.trails, *self.labels):
            h.remove()
        models, trails, labels = [], [], []
        for k, g in enumerate(s.ghosts):
            colour = ghost_colour(k)
            vehicle = s.ghost(k).vehicle
            models.append(vehicle_model(self.scene, f"/ghosts/{k}", vehicle, colour, GHOST_OPACITY))
            trails.append(segments(self.scene, f"/ghost_trails/{k}", colour, 3.0, visible=True))
            labels.append(self.scene.add_label(f"/ghost_labels/{k}", f"ghost: {g.label}"))
        self.models, self.trails, self.labels = models, trails, labels

    def draw(self, s: Scenario, snap: Snapshot, src: MeshSource) -> None:
        key = (s.ghosts, s.vehicle)
        if key != self.key:
            self._rebuild(s)
            self.key = key
        self._frame += 1
        g = src.grid
        size = max(g.x_max - g.x_min, g.y_max - g.y_min)
        levels = label_levels([(float(q[0]), float(q[1])) for q in snap.ghosts], 0.08 * size)
        for k, (model, q) in enumerate(zip(self.models, snap.ghosts, strict=False)):
            z = float(src.height(q[0], q[1]))
            model.update(q, z)
            lift = 2.5 * model.vehicle.rho + levels[k] * LABEL_STEP * size
            self.labels[k].position = (float(q[0]), float(q[1]), z + lift)
            trail = snap.ghost_trails[k]
            if len(trail) >= 2 and self._frame % 4 == k % 4:
                self.trails[k].points = on_mesh([trail], src.height, 0.05)
