"""End-to-end in a real headless Chromium (software WebGL): what a user sees and does."""

from __future__ import annotations

import io
import math
import time

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS, DEFAULT
from app.server import start
from tests.conftest import PRESS_MS, camera_settles
from tests.conftest import wait_for as _wait_for

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    app = start(BUILTINS[DEFAULT], port=0, resolution=64, save_dir=tmp_path_factory.mktemp("saved"))
    app.state.set_playing(False)  # software rendering is slow: keep the scene still
    yield app
    app.stop()


@pytest.fixture
def page(chromium, live):
    ctx = chromium.new_context(viewport={"width": 800, "height": 600})
    pg = ctx.new_page()
    pg.goto(f"http://127.0.0.1:{live.port}/")
    pg.get_by_text("Connected").first.wait_for(timeout=60_000)
    yield pg
    ctx.close()


def wait_for(cond, timeout=60.0):  # an upper bound: software WebGL on a slow day
    return _wait_for(cond, timeout)


def canvas_box(pg):
    boxes = [c.bounding_box() for c in pg.locator("canvas").all()]
    return max((b for b in boxes if b), key=lambda b: b["width"] * b["height"])


def canvas_pixels(pg) -> np.ndarray:
    from PIL import Image

    b = canvas_box(pg)
    png = pg.screenshot(clip=b)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)


def test_page_loads_and_the_canvas_shows_the_surface(page):
    def drawn():
        img = canvas_pixels(page)
        return (
            img.std(axis=(0, 1)).max() > 20
            and len(np.unique(img.reshape(-1, 3) // 16, axis=0)) > 30
        )

    assert wait_for(drawn, 40)


def quat_matrix(wxyz):
    w, x, y, z = wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def pixel_ray(camera, u, v):
    """World ray through canvas fraction (u, v), OpenCV convention (x right, y down, z ahead)."""
    t = math.tan(camera.fov / 2)
    d_cam = np.array([(2 * u - 1) * t * camera.aspect, (2 * v - 1) * t, 1.0])
    return np.asarray(camera.position, float), quat_matrix(camera.wxyz) @ d_cam


def test_a_click_on_a_known_surface_point_adds_one_obstacle_there(page, live):
    st, v = live.state, live.viewer
    v.run_panel.click_mode.value = "place obstacle"
    assert wait_for(lambda: len(live.server.get_clients()) > 0)
    clients = live.server.get_clients()
    client = clients[max(clients)]  # this page's (the newest) connection
    # wait until the browser has reported its camera, and the app's fitted view has arrived
    assert wait_for(lambda: client.camera.fov > 0 and client.camera.aspect > 0)
    assert camera_settles(client)  # the app's fitted view first (it moves the camera)
    # look closely at a point of the surface so that a pixel is a few hundredths of a unit
    x0, y0 = -4.0, -1.0
    z0 = float(st.display.on_mesh(x0, y0))
    # 5 above the point, and above the surface under the camera (the trough's wall rises south)
    zc = max(z0, float(st.display.on_mesh(x0, y0 - 5.0))) + 5.0
    eye = np.array([x0, y0 - 5.0, zc])

    def ours() -> bool:
        return bool(np.linalg.norm(client.camera.position - eye) < 1e-3)

    for _ in range(3):  # (a late refit of the load can overtake ours: then again)
        client.camera.position = tuple(eye)  # first: it carries the look-at along
        client.camera.look_at = (x0, y0, z0)
        if wait_for(ours, 20) and camera_settles(client) and ours():
            break
    assert ours()
    b = canvas_box(page)
    px, py = (
        round(b["x"] + 0.3 * b["width"]),
        round(b["y"] + 0.55 * b["height"]),
    )  # left of the panel
    u, w = (px - b["x"]) / b["width"], (py - b["y"]) / b["height"]
    origin, direction = pixel_ray(client.camera, u, w)
    expected = v.hit_point(origin, direction)
    assert expected is not None, "the chosen pixel must look at the surface"
    n0 = len(st.obstacles())
    glb0 = v.mesh.handle.glb_data
    page.mouse.click(px, py, delay=PRESS_MS)
    assert wait_for(lambda: len(st.obstacles()) == n0 + 1)
    time.sleep(0.5)
    assert len(st.obstacles()) == n0 + 1  # exactly one
    o = st.obstacles()[-1][1]
    assert math.hypot(o.x_o - expected[0], o.y_o - expected[1]) < 0.05
    assert wait_for(lambda: v.mesh.handle.glb_data != glb0)


def test_moving_a_gain_slider_changes_the_server_state(page, live):
    st = live.state
    page.get_by_role("tab", name="Vehicle").click()
    before = (st.scenario.strategy.gains.K_star, st.scenario.strategy.gains.a)
    slider = page.get_by_role("slider").first
    slider.wait_for(timeout=10_000)
    slider.focus()
    for _ in range(3):
        page.keyboard.press("ArrowRight")
        time.sleep(0.1)
    assert wait_for(
        lambda: (st.scenario.strategy.gains.K_star, st.scenario.strategy.gains.a) != before
    )
    after = (st.scenario.strategy.gains.K_star, st.scenario.strategy.gains.a)
    assert after[0] > before[0] or after[1] > before[1]
    assert st.stepper.controller.gains.K_star == after[0]


def test_pause_and_reset_work(page, live):
    st = live.state
    page.get_by_role("tab", name="Run").click()
    st.set_playing(True)
    assert wait_for(lambda: page.get_by_role("button", name="Pause").count() > 0)
    page.get_by_role("button", name="Pause").click()
    assert wait_for(lambda: not st.playing)
    t_paused = st.stepper.t
    time.sleep(0.5)
    assert st.stepper.t == t_paused
    assert t_paused > 0
    page.get_by_role("button", name="Reset").click()
    assert wait_for(lambda: st.stepper.t == 0.0)
