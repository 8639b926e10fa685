"""The other vehicles of a fleet, each in its own colour with its trail, its goal flag and its
keep-out ring, and the movers' keep-out disks, drawn where they are now."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from app.live.snapshot import MeshSource, Snapshot
from app.scenario.model import Scenario
from app.viewer.markers import circle, on_mesh, segments
from app.viewer.vehicle_model import DiskModel, RobotModel, vehicle_model

PALETTE = (
    (230, 80, 30),
    (31, 119, 180),
    (44, 160, 44),
    (148, 103, 189),
    (23, 170, 190),
    (188, 160, 34),
    (227, 119, 194),
    (140, 86, 75),
)
"""Vehicle k's colour is PALETTE[k % 8] (the main vehicle's is the first, its trail's)."""
TRAIL_POINTS = 300


def colour_of(k: int) -> tuple[int, int, int]:
    return PALETTE[k % len(PALETTE)]


class FleetView:
    """Rebuilt when the scenario's set of other vehicles or movers changes; posed every frame."""

    def __init__(self, scene):
        self.scene = scene
        self.key: tuple | None = None
        self.others: list[tuple[DiskModel | RobotModel, Any, tuple[float, float]]] = []
        """(model, goal flag, goal) of each other vehicle."""
        self.trails: list[Any] = []
        self.points: list[deque] = []
        self.rings: Any = None
        self.movers: list[Any] = []
        self._t = -1.0
        self._frame = 0

    def _rebuild(self, s: Scenario) -> None:
        for model, flag, _ in self.others:
            model.remove()
            flag.remove()
        for h in (*self.movers, *self.trails, *([self.rings] if self.rings else [])):
            h.remove()
        others, movers, trails = [], [], []
        for k, o in enumerate(s.others):
            colour = colour_of(k + 1)
            model = vehicle_model(self.scene, f"/others/{k}", s.vehicle, colour)
            flag = self.scene.add_icosphere(
                f"/others_goal/{k}", radius=0.3, color=colour, position=(*o.goal, 0.0)
            )
            others.append((model, flag, o.goal))
            trails.append(segments(self.scene, f"/others_trail/{k}", colour, 2.0, visible=True))
        self.rings = None
        if s.others:
            self.rings = segments(
                self.scene, "/keep_out_rings", np.zeros((1, 2, 3), np.uint8), 2.0, visible=True
            )
        for k, m in enumerate(s.movers):
            movers.append(
                self.scene.add_cylinder(
                    f"/movers/{k}", radius=m.radius, height=0.6, color=(220, 40, 40), opacity=0.55
                )
            )
        self.points = [deque(maxlen=TRAIL_POINTS) for _ in s.others]
        self.others, self.movers, self.trails = others, movers, trails  # published whole

    def draw(self, s: Scenario, snap: Snapshot, src: MeshSource) -> None:
        """The other vehicles and movers of ``snap``; drawn only while ``s`` (the scenario now)
        has as many as the snapshot (a vehicle added since it was taken is drawn next frame)."""
        movers = 0 if snap.movers is None else len(snap.movers)
        if len(s.others) != len(snap.others) or (
            snap.movers is not None and movers != len(s.movers)
        ):
            return
        key = (len(snap.others), s.movers, s.others, s.vehicle)
        if key != self.key:
            self._rebuild(s)
            self.key = key
        if snap.other_trails is not None:  # looking back: the trails as they were then
            if snap.t != self._t:
                for p, trail in zip(self.points, snap.other_trails, strict=False):
                    p.clear()
                    p.extend(map(tuple, trail[-TRAIL_POINTS:]))
                self._frame = -1  # every trail redrawn below
        elif snap.t < self._t:  # a reset: the trails start again
            for p in self.points:
                p.clear()
        self._t = snap.t
        self._frame += 1
        at = np.array([(y[0], y[1]) for y in snap.others] + [g for _, _, g in self.others])
        z = src.height(*at.reshape(-1, 2).T)  # every vehicle's and goal's height in one call
        m = len(self.others)
        for k, ((model, flag, (gx, gy)), y) in enumerate(
            zip(self.others, snap.others, strict=True)
        ):
            model.update(y, float(z[k]))
            flag.position = (gx, gy, float(z[m + k]) + 0.3)
            pts = self.points[k]
            if not pts or np.hypot(*(np.asarray(pts[-1]) - y[:2])) > 0.05:
                pts.append((float(y[0]), float(y[1])))
            redraw = self._frame == 0 or self._frame % 4 == k % 4  # each at 1/4 of the frames
            if len(pts) >= 2 and redraw:
                self.trails[k].points = on_mesh([np.array(pts)], src.height, 0.05)
        if self.rings is not None:
            R = s.separation.radius / 2  # two rings touch when two vehicles are R apart
            circles = [circle(float(y[0]), float(y[1]), R, 40) for y in (snap.y, *snap.others)]
            self.rings.points = on_mesh(circles, src.height, 0.08)  # (one call for them all)
            colours = [
                np.tile(np.array(colour_of(k), np.uint8), (len(c) - 1, 2, 1))
                for k, c in enumerate(circles)
            ]
            self.rings.colors = np.concatenate(colours)
        if snap.movers is not None:
            for h, (x, y) in zip(self.movers, snap.movers, strict=True):
                h.position = (float(x), float(y), float(src.height(x, y)) + 0.3)
