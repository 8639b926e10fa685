"""The fitted view: every vertex of the mesh inside the part of the canvas left of the panel,
and the mesh as large there as the margin allows and centred across it (tall pillars fill
little of their box, so the fit is to the mesh's own vertices, not the box's corners)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from app.server import build
from app.viewer.camera import PANEL_PX, TOP, fit_view

FOV, W, H = math.radians(50.0), 1280.0, 800.0


def project(position, look_at, points, fov=FOV, aspect=W / H):
    """(x, y) of points in the canvas's normalized coordinates ([-1, 1] across each way) of a
    look-at camera with +z up (as viser's)."""
    p, t = np.asarray(position, float), np.asarray(look_at, float)
    f = (t - p) / np.linalg.norm(t - p)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    a = np.asarray(points, float) - p
    depth = a @ f
    assert np.all(depth > 0)
    tan_v = math.tan(fov / 2)
    return (a @ r) / depth / (tan_v * aspect), (a @ u) / depth / tan_v


def mesh_points(src):
    X, Y = np.meshgrid(src.grid.xs, src.grid.ys)
    return np.column_stack([X.ravel(), Y.ravel(), src.Z.ravel()])


@pytest.mark.parametrize("name", sorted(BUILTINS))
@pytest.mark.parametrize("top", [False, True])
def test_the_whole_mesh_fills_the_canvas_left_of_the_panel(name, top, tmp_path):
    server, _, viewer = build(BUILTINS[name], port=0, resolution=48, save_dir=tmp_path)
    try:
        viewer.render()
        viewer.top_view = top
        src = viewer._src
        g = src.grid
        box = (g.x_min, g.x_max, g.y_min, g.y_max, float(src.Z.min()), float(src.Z.max()))
        P = mesh_points(src)
        elevation = TOP if top else math.radians(55.0)
        view = fit_view(box, aspect=W / H, width_px=W, fov=FOV, points=P, elevation=elevation)
        x, y = project(view.position, view.look_at, P)
        visible = (W - PANEL_PX) / W
        # the visible part spans x in [-1, -1 + 2 visible]; the margin (1.2) leaves a border
        mid = -1.0 + visible
        across, up = np.abs(x - mid) / visible, np.abs(y)
        assert across.max() <= 1 / 1.2 + 1e-6 and up.max() <= 1 / 1.2 + 1e-6
        assert max(across.max(), up.max()) >= 1 / 1.2 - 1e-3  # and touches it: tight
        offset = (0.5 * (x.max() + x.min()) - mid) / visible
        assert abs(offset) < 0.01  # centred across (perspective widens the near edge)
        # the app's own pose (from every few vertices) keeps every vertex inside too
        pos, look = viewer.camera_pose()
        x, y = project(pos, look, P, aspect=1100 / 700)
        v_app = (1100 - PANEL_PX) / 1100
        assert np.all(np.abs(x - (-1 + v_app)) / v_app <= 1.0) and np.all(np.abs(y) <= 1.0)
    finally:
        server.stop()


def test_a_sloped_mesh_is_drawn_larger_than_its_box_allows():
    """The box of a tilted plane has corners the plane never reaches: fitted to the plane's
    own points the camera stands closer."""
    xs, ys = np.meshgrid(np.linspace(-15, 15, 31), np.linspace(-5, 5, 11))
    Z = 0.5 * (xs + 15)  # heights 0 .. 15, from west to east
    P = np.column_stack([xs.ravel(), ys.ravel(), Z.ravel()])
    box = (-15.0, 15.0, -5.0, 5.0, 0.0, 15.0)
    corners = fit_view(box)
    own = fit_view(box, points=P)
    d_corners = np.linalg.norm(np.subtract(corners.position, corners.look_at))
    d_own = np.linalg.norm(np.subtract(own.position, own.look_at))
    assert d_own < 0.9 * d_corners
