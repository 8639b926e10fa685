"""What a teacher sees, in a real headless Chromium: the bump around a click, readable plots, the
colour bar and legend, the Guide, undo, the top view; and no warnings while loading built-ins."""

from __future__ import annotations

import math
import re
import time
import warnings

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS, DEFAULT
from app.server import start
from tests.conftest import PRESS_MS, camera_settles
from tests.conftest import wait_for as _wait_for
from tests.test_browser import canvas_box, canvas_pixels, pixel_ray, quat_matrix

pytestmark = pytest.mark.browser


def wait_for(cond, timeout=60.0):  # an upper bound: software WebGL on a slow day
    return _wait_for(cond, timeout)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    app = start(BUILTINS[DEFAULT], port=0, resolution=96, save_dir=tmp_path_factory.mktemp("s"))
    yield app
    app.stop()


@pytest.fixture
def page(chromium, live):
    ctx = chromium.new_context(viewport={"width": 1000, "height": 640})
    pg = ctx.new_page()
    pg.goto(f"http://127.0.0.1:{live.port}/")
    pg.get_by_text("Connected").first.wait_for(timeout=60_000)
    yield pg
    ctx.close()


def newest_client(live):
    assert wait_for(lambda: len(live.server.get_clients()) > 0)
    clients = live.server.get_clients()
    client = clients[max(clients)]
    assert wait_for(lambda: client.camera.fov > 0 and client.camera.aspect > 0)
    return client


def test_the_first_page_starts_the_run_at_t_0(page, live):
    st = live.state
    assert wait_for(lambda: not st.waiting and st.playing)
    assert st.stepper.t < 30.0  # started when this page connected, not when the server did
    text = page.locator("body").inner_text()
    assert "started at t = 0 when this page connected" in text or "t = " in text


def test_a_click_raises_a_bump_seen_around_it_beyond_the_marker(page, live):
    st, v = live.state, live.viewer
    st.set_playing(False)
    v.run_panel.click_mode.value = "place obstacle"
    client = newest_client(live)
    fitted = np.array(v.camera_pose(client)[0])
    assert wait_for(lambda: np.linalg.norm(client.camera.position - fitted) < 1e-3)
    x0, y0 = 5.0, 4.0  # on the slope between the path and the region's edge, away from the disk
    z0 = float(st.display.on_mesh(x0, y0))
    eye, target = np.array([x0, y0 - 6.0, z0 + 6.0]), np.array([x0, y0, z0])
    u, w = 0.5, 0.5

    def reported() -> bool:  # the browser's own report of the pose, looking at the surface
        cam = client.camera
        there = np.linalg.norm(cam.position - eye) < 1e-3
        return (
            there
            and np.linalg.norm(cam.look_at - target) < 1e-3
            and (v.hit_point(*pixel_ray(cam, u, w)) is not None)
        )

    for _ in range(3):  # the browser reports back on its own time (slow in software rendering),
        with client.atomic():  # and a report sent before our move can overtake it: once more
            client.camera.position = tuple(eye)
            client.camera.look_at = tuple(target)
        time.sleep(1.5)
        if wait_for(reported, 20):
            break
    assert reported()
    b = canvas_box(page)
    hit = v.hit_point(*pixel_ray(client.camera, u, w))
    assert hit is not None
    before = canvas_pixels(page)
    n0 = len(st.obstacles())
    page.mouse.click(b["x"] + u * b["width"], b["y"] + w * b["height"], delay=PRESS_MS)
    assert wait_for(lambda: len(st.obstacles()) == n0 + 1)
    time.sleep(3.0)  # the mesh, the contours and the marker arrive; software rendering is slow
    after = canvas_pixels(page)
    changed = np.abs(after - before).max(axis=2) > 30
    H, W = changed.shape
    yy, xx = np.mgrid[0:H, 0:W]
    r = np.hypot(xx - u * W, yy - w * H)
    # the marker is a 0.3 m point: its radius on screen, from the camera's distance
    dist = np.linalg.norm(np.asarray(client.camera.position) - hit)
    px_per_m = H / (2 * dist * math.tan(client.camera.fov / 2))
    marker = 0.3 * px_per_m
    ring = (r > 2.5 * marker) & (r < 1.6 * px_per_m)  # beyond the marker, within the bump
    # measured: ~1,500 changed pixels of ~15,000 in the ring for the default bump (alpha = 10),
    # ~300 for alpha = 0.2 (only the contours shift and the marker's edge)
    assert changed[ring].sum() > 800, (changed[ring].sum(), marker, px_per_m)
    st.remove_obstacle(st.obstacles()[-1][0])


AXIS_TEXT = (
    "() => Object.values((window.__viserTestpoints || {}).uplots || {})"
    ".map(u => u.chart.axes[0]._values)"
)


def test_the_plots_read_t_in_seconds_not_a_date(page, live):
    st = live.state
    st.set_playing(True)
    assert wait_for(lambda: st.stepper.t > 3.0)
    page.get_by_role("tab", name="Plots").click()
    plot = page.locator(".u-over").first
    plot.wait_for(timeout=20_000)
    legend = page.locator(".u-legend").first.inner_text()
    assert "x [m]" in legend and "θ [rad]" in legend and "--" not in legend  # names, no "--"
    # uPlot draws its axes on the canvas: the tick texts it drew, from viser's test hook
    ticks = page.evaluate(AXIS_TEXT)[0]
    assert ticks and not any(re.search(r"[/:]|am|pm", v) for v in ticks), ticks  # not 1/1/70
    values = [float(v.replace(",", "")) for v in ticks]
    assert values == sorted(values) and values[0] >= 0.0 and values[-1] <= st.scenario.duration
    titles = page.evaluate(AXIS_TEXT.replace("axes[0]._values", "axes.map(a => a.label)"))
    assert all(x == "t [s]" for x, _ in titles) and titles[0][1] == "x, y [m]; angles [rad]"


PLOT_SCALES = (
    "() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(u => ["
    "u.chart.scales.x.min, u.chart.scales.x.max, u.chart.scales.y.min, u.chart.scales.y.max, "
    "u.chart.data[0][u.chart.data[0].length - 1]])"
)


def test_plots_opened_late_show_the_whole_run_on_finite_scales(page, live):
    """Found by looking: a Plots tab opened after the run had gone on showed only its first
    second, and the torque plot was empty (one NaN empties a uPlot's y range)."""
    st = live.state
    st.set_playing(True)
    assert wait_for(lambda: st.stepper.t > 6.0)  # the tab hidden meanwhile
    page.get_by_role("tab", name="Plots").click()

    def scales():
        out = page.evaluate(PLOT_SCALES)
        # configuration, torques, energy, distance to the goal
        return out if len(out) == 4 and all(s[4] > 5.0 for s in out) else None

    assert wait_for(scales)
    for x_min, x_max, y_min, y_max, _ in scales():
        assert (x_min, x_max) == (0, st.scenario.duration)  # t over the whole duration
        assert y_min is not None and y_max is not None and y_min < y_max


def test_every_plot_keeps_its_ticks_after_it_was_out_of_view(page, live):
    """Found by looking: plots below the fold, fed data while out of view, were drawn without
    any tick or label once scrolled to (until an edit rebuilt them)."""
    st = live.state
    st.set_playing(True)
    page.get_by_role("tab", name="Plots").click()
    page.locator(".u-over").first.wait_for(timeout=20_000)
    assert wait_for(lambda: st.stepper.t > 4.0)
    tab = page.get_by_role("tab", name="Plots").bounding_box()
    assert tab is not None
    page.mouse.move(tab["x"] + 10, tab["y"] + 250)  # over the panel, below its tabs
    page.mouse.wheel(0, 4000)  # down to the last plot
    time.sleep(3.0)  # the data goes on coming; the axes are sent again every 2 s

    def ticked():
        axes = page.evaluate(ALL_TICKS)
        return len(axes) == 4 and all(x and y for x, y in axes)

    assert wait_for(ticked, 20), page.evaluate(ALL_TICKS)


ALL_TICKS = (
    "() => Object.values((window.__viserTestpoints || {}).uplots || {})"
    ".map(u => [(u.chart.axes[0]._values || []).length, (u.chart.axes[1]._values || []).length])"
)


def test_the_colour_bar_and_the_legend_are_there(page, live):
    page.get_by_role("tab", name="Run").click()
    assert page.get_by_text("colours of V*").first.is_visible()
    images = page.locator("img").evaluate_all(
        "els => els.filter(e => e.src.startsWith('data:image') || e.src.startsWith('blob:'))"
        ".map(e => [e.naturalWidth, e.naturalHeight])"
    )
    assert any(w >= 300 and h >= 40 for w, h in images), images  # the bar itself
    page.get_by_text("Legend").first.click()
    assert wait_for(lambda: "Gaussian obstacle" in page.locator("body").inner_text())  # opened
    legend = page.locator("body").inner_text()
    for what in ("start", "Gaussian obstacle", "keep-out disk", "contours of V*", "trail"):
        assert what in legend


def test_presenter_mode_draws_t_the_bar_and_the_legend_large_over_the_view(page, live):
    """Key P: the panel out of sight; t, the phase, the colour bar with the panel's own caption
    (the same range) and the legend of what is on screen drawn large over the canvas; the
    camera fitted to the whole canvas. Esc leaves it."""
    client = newest_client(live)
    presenting = live.viewer.presenter.clients
    page.get_by_role("tab", name="Run").click()
    reset = page.get_by_role("button", name="Reset")
    assert reset.is_visible()
    page.keyboard.press("p")
    assert wait_for(lambda: client.client_id in presenting)
    now = page.locator("#vs-present-live")
    assert wait_for(lambda: now.is_visible() and "t = " in now.inner_text())
    # (one evaluate: the element is replaced at each update of t)
    line = page.evaluate("document.querySelector('#vs-present-live b').offsetHeight")
    assert line >= 30  # type for a lecture hall (the panel's: 16 px lines)
    assert not reset.is_visible()  # the panel is out of sight
    bar = page.locator(".vs-bar")
    caption = live.viewer.run_panel.bar.caption
    assert caption.startswith("V* from ")
    assert wait_for(lambda: caption in bar.inner_text())
    assert page.locator(".vs-bar img").evaluate("e => e.naturalWidth") == 760  # twice the panel's
    legend = page.locator(".vs-legend").inner_text()
    assert "Gaussian obstacle" in legend and "centre line" in legend
    assert "keep-out" not in legend  # the demo has none: only what is on screen
    _, look_at = live.viewer.camera_pose(client, panel=False)
    assert wait_for(lambda: np.allclose(client.camera.look_at, look_at, atol=1e-3))
    page.keyboard.press("Escape")
    assert wait_for(lambda: client.client_id not in presenting)
    assert wait_for(reset.is_visible)
    assert not now.is_visible()


def test_the_guide_shows_the_loaded_scenarios_description(page, live):
    page.get_by_role("tab", name="Guide").click()
    text = page.locator("body").inner_text()
    assert "A path, obstacles in the way, and a goal" in text
    assert "Follow a curved path to the goal" in text and "V* = the sum of" in text
    page.get_by_role("button", name="Next ▶").click()
    assert wait_for(lambda: live.state.scenario.name == "bowl")  # lesson 1
    assert wait_for(lambda: "Fig 6.4" in page.locator("body").inner_text())
    page.get_by_role("button", name="◀ Previous").click()
    assert wait_for(lambda: live.state.scenario.name == "demo")


def test_undo_in_the_page_brings_back_a_removed_obstacle(page, live):
    st = live.state
    before = st.obstacles()
    st.remove_obstacle(before[0][0])
    assert len(st.obstacles()) == len(before) - 1
    page.get_by_role("tab", name="Run").click()
    page.get_by_role("button", name="Undo").click()
    assert wait_for(lambda: st.obstacles() == before)
    st.remove_obstacle(before[0][0])
    page.locator("canvas").last.click(position={"x": 5, "y": 5}, force=True)  # focus the page
    page.keyboard.press("Control+z")
    assert wait_for(lambda: st.obstacles() == before)


def test_space_plays_and_pauses_and_the_full_stop_steps(page, live):
    st = live.state
    page.locator("canvas").last.click(position={"x": 5, "y": 5}, force=True)  # focus the page
    playing = st.playing
    page.keyboard.press(" ")
    assert wait_for(lambda: st.playing != playing)
    if st.playing:  # it was paused (the run had ended): Space again pauses it
        page.keyboard.press(" ")
        assert wait_for(lambda: not st.playing)
    t0 = st.stepper.t
    page.keyboard.press(".")
    assert wait_for(lambda: st.stepper.t > t0)
    assert not st.playing  # a step, not play
    page.get_by_role("tab", name="Run").click()  # on a focused tab Space is the tab's own
    page.get_by_role("tab", name="Run").focus()
    page.keyboard.press(" ")
    time.sleep(1.0)
    assert not st.playing
    page.locator("canvas").last.click(position={"x": 5, "y": 5}, force=True)
    page.keyboard.press(" ")
    assert wait_for(lambda: st.playing)


def test_the_top_view_looks_straight_down(page, live):
    client = newest_client(live)
    page.get_by_role("tab", name="Run").click()
    page.get_by_role("button", name="Top view").click()

    def down() -> bool:
        d = np.asarray(client.camera.look_at) - np.asarray(client.camera.position)
        return d[2] / np.linalg.norm(d) < -0.99

    assert wait_for(down)
    R = quat_matrix(client.camera.wxyz)
    assert R[:, 1] @ [0, 1, 0] < -0.9  # the image's up (−y of the camera) is north
    page.get_by_role("button", name="Fit 3D view").click()
    assert wait_for(lambda: not down())


def settle(page) -> None:
    """0.6 s, then until the page has drawn twice: it has taken in what was sent (software
    WebGL can keep a page busy for seconds; a person loads the next built-in after seeing
    this one, not while the page is still behind)."""
    time.sleep(0.6)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def test_loading_every_builtin_with_a_page_open_warns_nothing(page, live):
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for name in BUILTINS:
            live.state.load(BUILTINS[name])
            settle(page)
        live.state.set_vehicle_kind("robot")
        settle(page)
        live.state.load(BUILTINS[DEFAULT])
        settle(page)
    messages = [str(w.message) for w in seen]
    assert not [m for m in messages if "already removed" in m or "overflow" in m], messages


def test_every_builtin_opens_with_its_vehicle_in_view_and_not_hidden(page, live):
    """Framing: for each built-in, the first view shows the vehicle (its colour is found in
    the canvas where the camera puts it), left of the panel, not behind a wall or a pillar."""
    from app.viewer.fleet import colour_of

    client = newest_client(live)
    st, v = live.state, live.viewer
    missing = []
    for name in BUILTINS:
        st.load(BUILTINS[name])
        st.set_playing(False)
        assert wait_for(lambda: v._src.version == st.surface_version)  # the viewer has it
        time.sleep(0.3)  # and has fitted the cameras to it

        def fitted() -> bool:  # (asked again: the region may grow to keep the vehicle in view)
            position, look_at = v.camera_pose(client)
            cam = client.camera  # both reported back: the look-at follows the position
            return np.allclose(cam.position, position, atol=1e-3) and np.allclose(
                cam.look_at, look_at, atol=1e-3
            )

        if not wait_for(fitted, 10):  # viser's copy of the camera can be left stale by a
            v.aim(client)  # report the browser sent before our move: aimed once more
            if not wait_for(fitted, 10):
                missing.append((name, "camera", tuple(client.camera.position)))
                continue
        settle(page)
        time.sleep(0.5)
        settle(page)
        img = canvas_pixels(page)
        H, W = img.shape[:2]
        q = st.stepper.y
        rho = st.scenario.vehicle.rho
        P = np.array([q[0], q[1], float(st.display.on_mesh(q[0], q[1])) + rho])
        cam = client.camera
        p = quat_matrix(cam.wxyz).T @ (P - np.asarray(cam.position))
        t = math.tan(cam.fov / 2)
        u, w = (p[0] / p[2] / (t * cam.aspect) + 1) / 2, (p[1] / p[2] / t + 1) / 2
        x, y = int(u * W), int(w * H)
        colour = colour_of(0) if st.scenario.others else (60, 60, 70)
        r = rho * H / (2 * t) / p[2]  # the wheel's radius on screen (px)
        k = int(max(6, 2.5 * r))
        window = img[max(0, y - k) : y + k, max(0, x - k) : x + k]
        found = int((np.linalg.norm(window - np.array(colour), axis=2) < 32).sum())
        enough = 3  # pixels of its own colour there (none of the wrong colour anywhere)
        if not (p[2] > 0 and 0 <= x < W - 400 and 0 <= y < H and found >= enough):
            missing.append((name, x, y, found))
    assert missing == []


def test_the_timeline_looks_back_and_resumes_from_there(page, live):
    st = live.state
    st.set_playing(True)
    assert wait_for(lambda: st.stepper.t > 4.0)
    page.get_by_role("tab", name="Run").click()  # clicked while the run plays
    time.sleep(0.5)
    track = page.locator(".mantine-Slider-root").first.bounding_box()
    end = st.scenario.duration
    target = st.stepper.t / 2
    page.mouse.click(track["x"] + track["width"] * target / end, track["y"] + track["height"] / 2)
    assert wait_for(lambda: st.scrubbed is not None)
    assert abs(st.scrubbed - target) < 0.03 * end and not st.playing
    shown = page.get_by_role("textbox").first  # the slider's number box shows the time looked at
    assert wait_for(lambda: abs(float(shown.input_value()) - st.scrubbed) < 0.05)
    assert "looking back at" in page.locator("body").inner_text()
    back = st.scrubbed
    page.get_by_role("button", name="Resume from here").click()
    assert wait_for(lambda: st.playing and st.scrubbed is None)
    assert st.sim.run_record.marks[-1][1] == "resumed"
    assert abs(st.sim.run_record.marks[-1][0] - back) < 1e-9


def test_record_in_the_page_downloads_one_html_file(page, live):
    page.get_by_role("tab", name="Run").click()
    page.get_by_text("Record", exact=True).first.click()  # open the folder
    page.get_by_role("button", name="Record").click()
    recorder = live.viewer.run_panel.record.recorder
    assert wait_for(lambda: recorder.recording)
    time.sleep(1.5)
    with page.expect_download(timeout=30_000) as info:
        page.get_by_role("button", name="Stop recording").click()
    download = info.value
    assert download.suggested_filename == f"{live.state.scenario.name}.html"
    data = open(download.path(), "rb").read()
    assert len(data) > 100_000 and b"<html" in data[:2000].lower()


def test_a_bookmark_keeps_a_view_and_a_moment_and_goes_back_to_both(page, live):
    """Guide tab, Add: the browser's view and the run's time now; later, Go: the run from the
    start to that time (the same state), paused, and every browser's camera back there."""
    st = live.state
    st.load(BUILTINS[DEFAULT])
    client = newest_client(live)
    assert wait_for(lambda: not st.waiting)
    assert camera_settles(client)  # the load's refit first: it moves the camera
    st.set_playing(True)
    assert wait_for(lambda: st.stepper.t > 1.5)
    st.set_playing(False)
    t_mark, y_mark = st.stepper.t, st.stepper.y.copy()
    eye, target = np.array([3.0, -14.0, 10.0]), np.array([1.0, 0.5, 0.0])

    def looks(at_eye, at_target) -> bool:
        cam = client.camera
        return bool(
            np.linalg.norm(cam.position - at_eye) < 1e-3
            and np.linalg.norm(cam.look_at - at_target) < 1e-3
        )

    for _ in range(3):  # (the browser's report of an earlier pose can overtake ours: again)
        with client.atomic():
            client.camera.position = tuple(eye)
            client.camera.look_at = tuple(target)
        time.sleep(1.5)
        if (
            wait_for(lambda: looks(eye, target), 20)
            and camera_settles(client)
            and looks(eye, target)
        ):
            break
    assert looks(eye, target)
    page.get_by_role("tab", name="Guide").click()
    page.get_by_role("button", name="Add", exact=True).click(delay=PRESS_MS)
    assert wait_for(lambda: len(st.scenario.bookmarks) == 1)
    b = st.scenario.bookmarks[0]
    assert b.t == round(t_mark, 6) and b.title == "step 1"
    assert np.allclose(b.camera, [*eye, *target], atol=1e-3)
    assert wait_for(lambda: "1. step 1 (t = " in page.locator("body").inner_text())

    st.set_playing(True)  # the run goes on; the view moves away
    assert wait_for(lambda: st.stepper.t > t_mark + 1.0)
    st.set_playing(False)
    away = np.array([-10.0, -10.0, 25.0])
    with client.atomic():
        client.camera.position = tuple(away)
        client.camera.look_at = (0.0, 0.0, 0.0)
    assert wait_for(lambda: looks(away, np.zeros(3)), 20)
    page.get_by_role("button", name="Go", exact=True).click(delay=PRESS_MS)
    assert wait_for(lambda: looks(eye, target), 30)
    assert abs(st.stepper.t - t_mark) < 1e-6 and not st.playing
    assert np.allclose(st.stepper.y, y_mark, rtol=0, atol=1e-9)
    assert "bookmark 1 of 1" in st.status
    st.load(BUILTINS[DEFAULT])
