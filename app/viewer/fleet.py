"""The other vehicles of a fleet (each its own model, grey, with a flag at its goal) and the
movers' keep-out disks, drawn where they are now."""

from __future__ import annotations

from typing import Any

from app.live.snapshot import MeshSource, Snapshot
from app.scenario.model import Scenario
from app.viewer.vehicle_model import DiskModel, RobotModel, vehicle_model

OTHER_COLOUR = (110, 110, 120)


class FleetView:
    """Rebuilt when the scenario's set of other vehicles or movers changes; posed every frame."""

    def __init__(self, scene):
        self.scene = scene
        self.key: tuple | None = None
        self.others: list[tuple[DiskModel | RobotModel, Any, tuple[float, float]]] = []
        """(model, goal flag, goal) of each other vehicle."""
        self.movers: list[Any] = []

    def _rebuild(self, s: Scenario) -> None:
        for model, flag, _ in self.others:
            model.remove()
            flag.remove()
        for h in self.movers:
            h.remove()
        others, movers = [], []
        for k, o in enumerate(s.others):
            model = vehicle_model(self.scene, f"/others/{k}", s.vehicle, OTHER_COLOUR)
            flag = self.scene.add_icosphere(
                f"/others_goal/{k}", radius=0.25, color=(40, 160, 240), position=(*o.goal, 0.0)
            )
            others.append((model, flag, o.goal))
        for k, m in enumerate(s.movers):
            movers.append(
                self.scene.add_cylinder(
                    f"/movers/{k}", radius=m.radius, height=0.6, color=(220, 40, 40), opacity=0.55
                )
            )
        self.others, self.movers = others, movers  # published whole, once built

    def draw(self, s: Scenario, snap: Snapshot, src: MeshSource) -> None:
        key = (len(snap.others), s.movers, s.others, s.vehicle)
        if key != self.key:
            self._rebuild(s)
            self.key = key
        for (model, flag, (gx, gy)), y in zip(self.others, snap.others, strict=True):
            model.update(y, float(src.height(y[0], y[1])))
            flag.position = (gx, gy, float(src.height(gx, gy)) + 0.3)
        if snap.movers is not None:
            for h, (x, y) in zip(self.movers, snap.movers, strict=True):
                h.position = (float(x), float(y), float(src.height(x, y)) + 0.3)
