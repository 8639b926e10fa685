"""Markers on the surface: obstacles, the goal, the start, phase switches, drawn waypoints, and
the goal-pose gizmo (drag to move the goal, turn about z to set θ_f)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
from viser.transforms import SO3

from app.live.snapshot import Marks, MeshSource
from app.viewer.vehicle_model import yaw

OBSTACLE = (220, 30, 30)
SELECTED = (255, 160, 0)
GOAL = (250, 200, 20)
START = (40, 110, 220)
SWITCH = (255, 140, 0)
DRAWN = (20, 200, 255)
PATH = (20, 20, 20)
RING = (200, 40, 140)
STUCK = (255, 0, 200)
TRAIL = (230, 80, 30)
FORCE = (200, 30, 200)
HEADING = (30, 120, 250)


def _hex(c) -> str:
    return "#{:02x}{:02x}{:02x}".format(*c)


LEGEND = {
    "start": ("●", _hex(START), "start (click mode 'set start' moves it)"),
    "goal": ("●", _hex(GOAL), "goal (click mode 'set goal' moves it)"),
    "obstacle": ("●", _hex(OBSTACLE), "Gaussian obstacle; orange when selected"),
    "switch": ("◆", _hex(SWITCH), "where a phase switched (Orient-Settle, Park)"),
    "gizmo": ("✥", _hex(GOAL), "goal pose: drag the gizmo, turn its ring to set θ_f"),
    "path": ("━", _hex(PATH), "a path's centre line (the trough's minimum)"),
    "drawn": ("●", _hex(DRAWN), "points of a path being drawn, joined"),
    "keep_out": ("◯", _hex(RING), "keep-out disk: V* grows without bound at its radius"),
    "stuck": ("◎", _hex(STUCK), "a trap: where the vehicle is held (a minimum or saddle of V*)"),
    "trail": ("━", _hex(TRAIL), "trail of the vehicle"),
    "ghost": ("◌", "#696969", "a ghost run (Compare): translucent, with its own trail and name"),
    "force": ("➜", _hex(FORCE), "virtual force −∇V* at the vehicle"),
    "heading": ("➜", _hex(HEADING), "heading θ of the vehicle"),
    "contours": ("━", "#19192a", "contours of V* at round levels"),
}
"""Every marker the scene draws: its tag → (symbol, colour, what it is), for the Run tab's
legend and presenter mode's (which shows the rows of what is on screen)."""


def points(scene, name: str, colour, size: float, shape: str, visible: bool = True):
    """An (updatable) point cloud of markers, one colour, in float32."""
    return scene.add_point_cloud(
        name,
        np.zeros((1, 3), np.float32),
        precision="float32",
        colors=colour,
        point_size=size,
        point_shape=shape,
        visible=visible,
    )


def segments(scene, name: str, colour, thickness: float, visible: bool = False):
    """An updatable set of line segments in one colour (or one per segment's end, (N, 2, 3)),
    ``thickness`` px wide, first empty (and hidden unless ``visible``)."""
    return scene.add_line_segments(
        name,
        np.zeros((1, 2, 3), np.float32),
        colour,
        thickness=thickness,
        thickness_units="screen",
        visible=visible,
    )


def joined(polylines) -> np.ndarray:
    """Segments (N, 2, 3) joining the consecutive points of 3D polylines (K, 3)."""
    out = [np.stack([Q[:-1], Q[1:]], axis=1) for Q in polylines]
    return np.concatenate(out).astype(np.float32) if out else np.zeros((1, 2, 3), np.float32)


def on_mesh(polylines, heights, lift: float) -> np.ndarray:
    """Segments (N, 2, 3) of polylines (K, 2) laid on the mesh ``lift`` above it."""
    lines = [np.asarray(P, dtype=float).reshape(-1, 2) for P in polylines]
    if not lines:
        return joined([])
    P = np.concatenate(lines)  # the heights in one call (a fleet's rings: 50 at once)
    Z = heights(P[:, 0], P[:, 1]) + lift
    ends = np.cumsum([len(L) for L in lines])[:-1]
    return joined(np.split(np.column_stack([P, Z]), ends))


def level_rings(rings, heights, lift: float, n: int = 128) -> np.ndarray:
    """Segments (N, 2, 3) of circles (x, y, r) of ``n`` segments, each level at the highest
    the mesh reaches on it (sampled 8 times as densely), ``lift`` above: on a barrier's steep
    wall the mesh's height along the circle swings between its cells' corners (a zig-zag up
    and down the wall), and a level ring is never under the mesh."""
    lines = []
    for x, y, r in rings:
        top = float(np.max(heights(*circle(x, y, r, 8 * n).T)))
        P = circle(x, y, r, n)
        lines.append(np.column_stack([P, np.full(len(P), top + lift)]))
    return joined(lines)


def circle(x: float, y: float, r: float, n: int = 64) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n + 1)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


class Markers:
    """The marker nodes of the scene, drawn from :class:`Marks` on the mesh's heights.

    Point clouds are float32: viser's default float16 holds coordinates only to 0.25 at 500 and
    overflows past 65,504.
    """

    def __init__(self, scene, on_goal_drag: Callable):
        s = scene
        self.goal = s.add_icosphere("/goal", radius=0.35, color=GOAL)
        self.obstacles = points(s, "/obstacles", OBSTACLE, 0.3, "circle")
        self.start = s.add_icosphere("/start", radius=0.2, color=START)
        self.switches = points(s, "/switches", SWITCH, 0.45, "diamond", visible=False)
        self.drawn = points(s, "/drawn", DRAWN, 0.35, "circle", visible=False)
        self.drawn_line = segments(s, "/drawn_line", DRAWN, 3.0)
        self.paths = segments(s, "/paths", PATH, 2.5)
        self.rings = segments(s, "/rings", RING, 3.0)
        self.stuck = segments(s, "/stuck", STUCK, 4.0)  # a ring where the vehicle is held
        self.goal_pose = s.add_transform_controls(
            "/goal_pose", scale=2.5, disable_sliders=True, visible=False
        )
        s.add_arrows(
            "/goal_pose/heading",
            np.array([[[0, 0, 0.1], [2.0, 0, 0.1]]], np.float32),
            (250, 200, 20),
            shaft_radius=0.07,
            head_radius=0.2,
            head_length=0.4,
        )
        self.goal_pose.on_update(on_goal_drag)

    def draw(self, m: Marks, src: MeshSource, selected: int | None, quietly: Callable) -> None:
        """Place every marker on the mesh ``src`` (the gizmo without firing its callback)."""
        if m.obstacles:
            xy = np.array([(x, y) for _, x, y in m.obstacles])
            z = src.height(xy[:, 0], xy[:, 1]) + 0.3
            colors = np.tile(np.array([OBSTACLE], np.uint8), (len(m.obstacles), 1))
            colors[[k for k, (i, _, _) in enumerate(m.obstacles) if i == selected]] = SELECTED
            self.obstacles.points = np.column_stack([xy, z]).astype(np.float32)
            self.obstacles.colors = colors
        self.obstacles.visible = bool(m.obstacles)
        if m.goal is not None:
            self.goal.position = (m.goal[0], m.goal[1], float(src.height(*m.goal)) + 0.35)
        self.goal.visible = m.goal is not None
        sx, sy = m.start
        self.start.position = (sx, sy, float(src.height(sx, sy)) + 0.2)
        self.goal_pose.visible = m.pose is not None
        if m.pose is not None:
            x_f, y_f, theta_f = m.pose
            z_f = float(src.height(x_f, y_f)) + 0.05

            def place() -> None:
                self.goal_pose.position = (x_f, y_f, z_f)
                self.goal_pose.wxyz = yaw(theta_f)

            quietly(place)
        if m.switch_points:
            P = np.array(m.switch_points, dtype=float)
            z = src.height(P[:, 0], P[:, 1]) + 0.4
            self.switches.points = np.column_stack([P, z]).astype(np.float32)
        self.switches.visible = bool(m.switch_points)
        g = src.grid
        lift = 0.006 * max(g.x_max - g.x_min, g.y_max - g.y_min)
        if m.stuck_at is not None:
            self.stuck.points = level_rings([(*m.stuck_at, 1.2)], src.height, 2 * lift)
        self.stuck.visible = m.stuck_at is not None
        if m.paths:
            self.paths.points = on_mesh(m.paths, src.height, lift)
        self.paths.visible = bool(m.paths)
        if m.rings:
            # just outside the rim (inside, V* is unbounded), level around the barrier's wall
            rims = [(x, y, r * 1.02) for x, y, r in m.rings]
            self.rings.points = level_rings(rims, src.height, lift)
        self.rings.visible = bool(m.rings)

    def draw_waypoints(self, points: list[tuple[float, float]], heights) -> None:
        """The waypoints of a path being drawn (click mode 'draw path')."""
        if points:
            P = np.array(points)
            z = heights(P[:, 0], P[:, 1]) + 0.3
            self.drawn.points = np.column_stack([P, z]).astype(np.float32)
        if len(points) >= 2:  # the polyline as drawn so far (finishing makes it smooth)
            dense = np.concatenate(
                [np.linspace(a, b, 12, endpoint=False) for a, b in itertools.pairwise(P)] + [P[-1:]]
            )
            self.drawn_line.points = on_mesh([dense], heights, 0.25)
        self.drawn.visible = bool(points)
        self.drawn_line.visible = len(points) >= 2

    def pose(self) -> tuple[float, float, float]:
        """(x, y, θ) of the gizmo: its position and where its x axis points on the plane."""
        R = SO3(np.asarray(self.goal_pose.wxyz, dtype=float)).as_matrix()
        x, y = float(self.goal_pose.position[0]), float(self.goal_pose.position[1])
        return x, y, math.atan2(R[1, 0], R[0, 0])
