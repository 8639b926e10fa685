"""Reliability: numerical corners pause with a message, saves stay in their folder, many threads."""

from __future__ import annotations

import os
import random
import threading
import time
from collections import Counter

import numpy as np
import pytest
import viser

from app.live.state import AppState, EditError
from app.scenario.builtins import BUILTINS, DEFAULT
from app.scenario.toml import load
from app.server import start
from tests.conftest import gui_inputs, wait_for

CORNERS = [
    {"gain": ("K_star", 50.0), "vehicle": ("J_spin", 0.001)},
    {"gain": ("a", 0.0)},
    {"gain": ("a", 50.0), "vehicle": ("J_spin", 0.001)},
    {"vehicle": ("J_roll", 0.001)},
    {"obstacle": dict(alpha=100.0, beta=0.01)},  # a huge, narrow bump on the disk
    {"obstacle": dict(alpha=-100.0, beta=0.01)},  # a deep, narrow well on the disk
    {"obstacle": dict(alpha=100.0, beta=100.0)},
]


@pytest.mark.parametrize("corner", CORNERS)
def test_corners_of_the_ranges_run_or_pause_with_a_message(corner):
    st = AppState(BUILTINS["line"], resolution=32)
    if "gain" in corner:
        st.set_gain(*corner["gain"])
    if "vehicle" in corner:
        st.set_vehicle_param(*corner["vehicle"])
    if "obstacle" in corner:
        x, y = st.stepper.y[:2]
        st.add_obstacle(float(x), float(y), **corner["obstacle"])
    st.set_speed(10.0)
    for _ in range(200):
        st.advance(1 / 40)
        if not st.playing:
            break
    assert np.all(np.isfinite(st.stepper.y))
    if not st.playing and not st.ended:
        assert (
            st.status.startswith("paused: the simulation blew up") and "likely cause" in st.status
        )
    if st.ended:  # ran to its duration, and said how it ended
        assert st.status.startswith("ended at t = 40.0 s")
    st.reset()
    assert st.stepper.t == 0.0 and np.all(np.isfinite(st.stepper.y))


def press(button):
    """What a browser's click does: viser runs the button's callbacks with an event."""
    for cb in button._impl.update_cb:
        cb(viser.GuiEvent(client=None, client_id=None, target=button))


def test_gui_save_writes_only_inside_its_folder(tmp_path):
    folder = tmp_path / "saved"
    app = start(BUILTINS[DEFAULT], port=0, resolution=64, save_dir=folder, wait_for_browser=False)
    try:
        v = app.viewer
        for bad in ("../escape", "/etc/passwd", "a/b", "..", "", "x" * 200):
            v.files_panel.save_name.value = bad
            press(v.files_panel.save_button)
        assert not (tmp_path / "escape.toml").exists()
        assert not folder.exists() or list(folder.iterdir()) == []
        v.files_panel.save_name.value = "my-run_1"
        press(v.files_panel.save_button)
        assert [p.name for p in folder.iterdir()] == ["my-run_1.toml"]
        # saved as another name: the file and the scenario take it (one undoable edit)
        assert load(folder / "my-run_1.toml").name == "my-run_1"
        assert app.state.scenario.name == "my-run_1"
        app.state.undo()
        assert app.state.scenario.name == DEFAULT
        # a refused save (the name's file is a FIFO) changes nothing: not even the name
        os.mkfifo(folder / "pipe.toml")
        v.files_panel.save_name.value = "pipe"
        press(v.files_panel.save_button)
        assert (folder / "pipe.toml").is_fifo() and app.state.scenario.name == DEFAULT
    finally:
        app.stop()


def test_32_threads_editing_for_30_seconds():
    """Add, move, remove obstacles, change gains and switch scenarios while the loop runs."""
    st = AppState(BUILTINS["line"], resolution=32)
    stop = threading.Event()
    errors: list[str] = []
    counts = Counter()
    lock = threading.Lock()

    def loop():
        while not stop.is_set():
            st.advance(0.01)
            with st.lock:  # descent: the running surface is exactly the scenario's
                if st.stepper.strategy.phases[0].surface.terms != st.scenario.surface().terms:
                    errors.append("the simulation saw a surface the scenario does not have")

    def worker(k: int):
        rng = random.Random(k)
        while not stop.is_set():
            r = rng.random()
            try:
                if r < 0.4:
                    st.add_obstacle(rng.uniform(-5, 5), rng.uniform(-3, 3))
                    with lock:
                        counts["add"] += 1
                elif r < 0.7:
                    obs = st.obstacles()
                    if obs:
                        st.remove_obstacle(rng.choice(obs)[0])
                        with lock:
                            counts["remove"] += 1
                elif r < 0.85:
                    obs = st.obstacles()
                    if obs:
                        st.update_term(rng.choice(obs)[0], x_o=rng.uniform(-5, 5))
                elif r < 0.98:
                    st.set_gain("K_star", rng.uniform(0, 10))
                else:
                    with st.lock:  # a scenario switch keeps the obstacles it removes counted
                        n = len(st.obstacles())
                        st.load(BUILTINS[rng.choice(["line", "sine"])])  # no obstacles of their own
                        m = len(st.obstacles())
                        with lock:
                            counts["remove"] += n - m
            except EditError:
                pass  # another thread removed that obstacle first: refused, nothing changed
            except Exception as exc:
                errors.append(repr(exc))

    loop_thread = threading.Thread(target=loop)
    workers = [threading.Thread(target=worker, args=(k,)) for k in range(32)]
    loop_thread.start()
    for w in workers:
        w.start()
    time.sleep(30)
    stop.set()
    for w in workers:
        w.join()
    loop_thread.join()
    assert not errors, errors[:3]
    assert len(st.obstacles()) == counts["add"] - counts["remove"]
    assert Counter(st.display.heightfield.surface.obstacles) == Counter(
        st.scenario.surface().obstacles
    )
    assert counts["add"] > 100 and counts["remove"] > 50


def test_a_fault_in_a_step_pauses_the_run_and_the_server_keeps_serving(tmp_path, caplog):
    """The edit that stopped the server (issue 13): a closed curve through collinear points."""
    import urllib.request

    app = start(BUILTINS["demo"], port=0, resolution=64, save_dir=tmp_path, wait_for_browser=False)
    try:
        st = app.state
        curve = next(i for i, t in st.terms() if t.kind == "curve")
        try:
            st.update_term(curve, closed=True, waypoints=[(0, 0), (1, 0), (2, 0)])
        except EditError:
            pass  # refused at once is as good: nothing broke
        t0 = time.time()
        while time.time() - t0 < 10 and st.playing:
            time.sleep(0.05)
        if not st.playing:
            assert st.status.startswith("paused: ") and "\n" not in st.status
        assert app.thread.is_alive()
        page = urllib.request.urlopen(f"http://127.0.0.1:{app.port}/", timeout=10).read()
        assert b"<html" in page.lower()
        st.load(BUILTINS["line"])  # and the app goes on: another scenario runs
        st.set_playing(True)
        t1 = st.stepper.t
        time.sleep(0.5)
        assert st.stepper.t > t1 and app.thread.is_alive()
    finally:
        app.stop()


def test_a_save_that_fails_is_told_not_raised(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    told: list[str] = []
    app = start(
        BUILTINS["line"], port=0, resolution=64, save_dir=blocker / "saved", wait_for_browser=False
    )
    try:
        app.viewer.bind.notify = lambda client, title, body, error=True: told.append(body)
        app.viewer.files_panel.save_name.value = "run"
        press(app.viewer.files_panel.save_button)
        assert told and told[-1].startswith("cannot save") and "\n" not in told[-1]
        assert app.thread.is_alive()
    finally:
        app.stop()


def test_a_refused_obstacle_edit_is_undone_in_the_inputs():
    app = start(BUILTINS["demo"], port=0, resolution=64, wait_for_browser=False)
    try:
        v, st = app.viewer, app.state
        panel = v.obstacles_panel
        assert panel.selected is None  # nothing highlighted until one is picked
        panel.select(st.obstacles()[0][0])
        oid = panel.selected

        def selected_alpha():  # the render thread builds the selected obstacle's inputs
            return next(
                (
                    h
                    for h in gui_inputs(app.server)
                    if h.label == "alpha" and h.value == dict(st.obstacles())[oid].alpha
                ),
                None,
            )

        assert wait_for(lambda: selected_alpha() is not None)
        alpha = selected_alpha()
        alpha.value = 555.0  # what a browser sends: refused, and the input must show 8 again
        assert dict(st.obstacles())[oid].alpha == 8.0
        assert wait_for(
            lambda: any(
                h.label == "alpha" and h.value == 8.0 and not h._impl.removed
                for h in gui_inputs(app.server)
            )
        )
        assert not any(
            h.value == 555.0
            for h in gui_inputs(app.server)
            if h.label == "alpha" and not h._impl.removed
        )
    finally:
        app.stop()


def test_markers_far_out_and_high_up_are_drawn_in_float32(tmp_path):
    """Found by the fuzz: a start at y = 233 put obstacle markers past float16 (viser's default
    for point clouds), which overflowed; at 500 float16 would also misplace them by 0.25."""
    import warnings
    from dataclasses import replace

    import numpy as np

    from app.server import build

    s = BUILTINS["obstacles"]
    s = replace(s, start=tuple((k, 232.84 if k == "y" else v) for k, v in s.start))
    server, state, viewer = build(s, port=0, resolution=64, save_dir=tmp_path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            viewer.render()
        points = np.asarray(viewer.markers.obstacles.points)
        assert points.dtype == np.float32
        assert np.allclose(points[:, :2], [(o.x_o, o.y_o) for _, o in state.obstacles()])
    finally:
        server.stop()
