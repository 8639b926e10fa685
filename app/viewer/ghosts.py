"""Ghost runs drawn translucent, each in its colour with its trail and its name above it."""

from __future__ import annotations

from typing import Any

from app.live.ghosts import ghost_colour
from app.live.snapshot import MeshSource, Snapshot
from app.scenario.model import Scenario
from app.viewer.markers import on_mesh, segments
from app.viewer.vehicle_model import DiskModel, RobotModel, vehicle_model

GHOST_OPACITY = 0.45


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
        for k, (model, q) in enumerate(zip(self.models, snap.ghosts, strict=False)):
            z = float(src.height(q[0], q[1]))
            model.update(q, z)
            self.labels[k].position = (float(q[0]), float(q[1]), z + 2.5 * model.vehicle.rho)
            trail = snap.ghost_trails[k]
            if len(trail) >= 2 and self._frame % 4 == k % 4:
                self.trails[k].points = on_mesh([trail], src.height, 0.05)
