"""The app against a real viser server (port 0, stopped in teardown), and the CLI that starts it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
import viser

from app.scenario.builtins import BUILTINS, DEFAULT
from app.server import start
from tests.conftest import ctrl_c_as_at_a_terminal, gui_inputs
from tests.conftest import wait_for as _wait_for


@pytest.fixture
def app(tmp_path):
    a = start(BUILTINS[DEFAULT], port=0, resolution=64, save_dir=tmp_path)
    yield a
    a.stop()


def wait_for(cond, timeout=5.0):
    return _wait_for(cond, timeout)


def test_server_binds_loopback_on_a_real_port(app):
    assert app.port > 0
    with urllib.request.urlopen(f"http://127.0.0.1:{app.port}/", timeout=5) as r:
        assert r.status == 200


def test_the_loop_runs_the_simulation_and_renders(app):
    # it waits at t = 0 for the first browser (test_browser holds that a page starts it)
    time.sleep(0.3)
    assert app.state.stepper.t == 0.0 and app.state.waiting
    app.state.viewer_connected()  # what the viewer's connect hook does
    assert wait_for(lambda: app.state.stepper.t > 0.3)
    assert wait_for(lambda: len(app.viewer.frame_intervals.rows()) > 10)
    assert "t = " in app.viewer.status.content


def test_paused_holds_at_zero_through_a_browser_connecting_until_play(tmp_path):
    from app.cli import build_parser

    assert build_parser().parse_args(["--paused"]).paused
    assert not build_parser().parse_args([]).paused
    a = start(BUILTINS[DEFAULT], port=0, resolution=64, save_dir=tmp_path, paused=True)
    try:
        a.state.viewer_connected()  # a page connecting does not start it
        time.sleep(0.5)
        assert a.state.stepper.t == 0.0 and not a.state.playing
        assert wait_for(lambda: "press Play" in a.viewer.status.content)
        a.state.set_playing(True)
        assert wait_for(lambda: a.state.stepper.t > 0.2)
    finally:
        a.stop()


def test_gui_inputs_drive_the_state(app):
    v = app.viewer
    v.run_panel.speed.value = 3.0  # what a browser's slider change does, through viser's own handle
    assert app.state.speed == 3.0
    v.vehicle_panel.gain_sliders[(None, "K_star")].value = 2.5
    assert app.state.scenario.strategy.gains.K_star == 2.5
    assert app.state.stepper.controller.gains.K_star == 2.5


def test_every_input_follows_the_state_whoever_changed_it(app):
    """Edits made beside the inputs (another browser, undo, a study's cell, the command line's
    API) show in the inputs on the next frames, without re-entering their callbacks."""
    st, v = app.state, app.viewer

    def shows(label, value) -> bool:
        return wait_for(lambda: [h.value for h in inputs_labelled(app, label)] == [value])

    st.set_gain("K_star", 8.33)  # as a heat-map cell's adoption sets it
    assert shows("K*", 8.33)
    st.set_vehicle_param("rho", 0.75)
    assert shows("rho", 0.75)
    st.undo()
    assert shows("rho", st.scenario.vehicle.rho) and st.scenario.vehicle.rho != 0.75
    st.undo()
    assert shows("K*", st.scenario.strategy.gains.K_star)
    assert st.scenario.strategy.gains.K_star != 8.33
    st.set_speed(4.0)
    assert wait_for(lambda: v.run_panel.speed.value == 4.0)
    st.set_start(x=1.25)
    assert shows("start x", 1.25)
    term_id, trough = next((i, t) for i, t in st.terms() if t.kind != "obstacle")
    st.update_term(term_id, weight=1.5 * trough.weight)
    wanted = dict(st.terms())[term_id].weight
    assert wait_for(lambda: wanted in [h.value for h in inputs_labelled(app, "weight")])
    assert st.scenario.strategy.gains.K_star != 8.33  # no callback ran back into the state


def inputs_labelled(app, label: str) -> list:
    """The app's GUI inputs with ``label``, as viser holds them."""
    return [h for h in gui_inputs(app.server) if h.label == label and not h._impl.removed]


def test_out_of_range_gui_value_is_refused_and_reverted(app):
    v = app.viewer
    v.run_panel.speed.value = 55.0
    assert app.state.speed == 1.0
    assert wait_for(lambda: v.run_panel.speed.value == 1.0)


def click_event(app, origin, direction):
    return viser.SceneClickEvent(
        client=None,
        client_id=None,
        ray_origin=tuple(origin),
        ray_direction=tuple(direction),
        screen_pos=(0.5, 0.5),
        modifier=None,
    )


def test_a_click_places_an_obstacle_under_the_cursor_on_the_surface(app):
    st = app.state
    x, y = 3.0, 1.0
    z = float(st.display.on_mesh(x, y))
    target = np.array([x, y, z])
    origin = target + np.array([-10.0, -25.0, 30.0])  # oblique: a flat-plane hit would miss by far
    n0 = len(st.obstacles())
    glb0 = app.viewer.mesh.handle.glb_data
    app.viewer.clicks.on_click(click_event(app, origin, target - origin))
    obs = st.obstacles()
    assert len(obs) == n0 + 1
    o = obs[-1][1]
    assert np.hypot(o.x_o - x, o.y_o - y) < 0.05
    assert wait_for(lambda: app.viewer.mesh.handle.glb_data != glb0)


def test_click_modes_remove_and_set_start(app):
    st = app.state
    v = app.viewer
    oid, o = st.obstacles()[0]
    z = float(st.display.on_mesh(o.x_o, o.y_o))
    down = (0.0, 0.0, -1.0)
    v.run_panel.click_mode.value = "remove obstacle"
    v.clicks.on_click(click_event(app, (o.x_o + 0.1, o.y_o, z + 50), down))
    assert oid not in dict(st.obstacles())
    v.run_panel.click_mode.value = "set start"
    v.clicks.on_click(click_event(app, (2.0, 1.0, 80.0), down))
    assert dict(st.scenario.start)["x"] == pytest.approx(2.0, abs=1e-6)
    assert st.stepper.t == 0.0
    n = len(st.obstacles())
    v.run_panel.click_mode.value = "place obstacle"
    v.clicks.on_click(click_event(app, (0.0, 0.0, 80.0), (0.0, 0.0, 1.0)))  # at the sky: a miss
    assert len(st.obstacles()) == n


def test_scenario_switch_rebuilds_the_controls(app):
    v = app.viewer
    v.files_panel.builtin.value = "orient-settle"
    v.files_panel.load_builtin._impl.value = True
    for cb in v.files_panel.load_builtin._impl.update_cb:
        cb(viser.GuiEvent(client=None, client_id=None, target=v.files_panel.load_builtin))
    assert app.state.scenario.name == "orient-settle"
    assert wait_for(
        lambda: (
            (None, "K_star") not in v.vehicle_panel.gain_sliders
            and ("orient", "K_star") in v.vehicle_panel.gain_sliders
        )
    )


def run_cli(*args, timeout=20):
    import tempfile

    exe = [sys.executable, "-m", "app", *args]
    tmp = tempfile.mkdtemp(prefix="vs-test-")
    return subprocess.Popen(
        exe,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "XDG_STATE_HOME": tmp, "XDG_DATA_HOME": tmp},
        preexec_fn=ctrl_c_as_at_a_terminal,
    )


def test_cli_starts_prints_the_url_and_stops_cleanly_on_ctrl_c():
    p = run_cli("--port", "0")
    line = ""
    t0 = time.time()
    while "serving" not in line and time.time() - t0 < 90:  # a cold start compiles
        line = p.stdout.readline()
    assert "serving 'demo' at http://127.0.0.1:" in line
    port = int(line.split("127.0.0.1:")[1].split()[0])
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
        assert r.status == 200
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0
    assert "stopping" in out
    assert "Traceback" not in err


def test_cli_refuses_a_taken_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        p = run_cli("--port", str(port))
        _out, err = p.communicate(timeout=30)
    assert p.returncode == 1
    assert f"port {port} on 127.0.0.1 is in use" in err


def test_cli_warns_when_binding_beyond_loopback():
    p = run_cli("--host", "0.0.0.0", "--port", "0")
    t0 = time.time()
    line = ""
    while "serving" not in line and time.time() - t0 < 90:  # a cold start compiles
        line = p.stdout.readline()
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=60)
    assert "anyone who can reach this port controls the app" in err
    assert "ssh -L" in err


@pytest.mark.parametrize(
    "args, message",
    [(["--port", "70000"], "must be in 0..65535"), (["--scenario", "nowhere"], "not a built-in")],
)
def test_cli_bad_app_arguments(args, message):
    p = run_cli(*args)
    _out, err = p.communicate(timeout=30)
    assert p.returncode == 2
    assert message in err


def test_drawing_a_path_by_clicks(app):
    v, st = app.viewer, app.state
    v.run_panel.click_mode.value = "draw path"
    for x, y in ((-10.0, -2.0), (-3.0, 2.0), (4.0, -2.0), (11.0, 1.0)):
        z = float(st.display.on_mesh(x, y))
        v.clicks.on_click(click_event(app, (x, y, z + 40.0), (0.0, 0.0, -1.0)))
    assert len(v.run_panel.drawing) == 4
    from tests.test_reliability import press

    press(v.run_panel.path_finish)
    curve = next(t for t in st.scenario.terms if t.kind == "curve")
    assert len(curve.waypoints) == 4 and abs(curve.waypoints[0][0] + 10.0) < 1e-6
    assert v.run_panel.drawing == []
