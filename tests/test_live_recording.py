"""Record in the app: from "Record" until "Stop" (or for N seconds) the scene is recorded with
the edits made meanwhile, and the file goes to the browser that asked."""

from __future__ import annotations

import time

import msgspec
import numpy as np
import pytest
import zstandard

from app.scenario.builtins import BUILTINS
from app.server import start
from tests.conftest import wait_for
from tests.test_reliability import press


def viser_messages(data: bytes) -> tuple[float, list]:
    """(duration, [(t, message)]) of a ``.viser`` recording (zstd over msgpack, viser 1.1)."""
    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    doc = msgspec.msgpack.decode(inner[8 : 8 + n])
    return doc["durationSeconds"], doc["messages"]


@pytest.fixture
def app():
    app = start(BUILTINS["demo"], port=0, resolution=64, wait_for_browser=False)
    yield app
    app.stop()


def test_a_recording_holds_the_edits_made_while_it_ran(app):
    panel = app.viewer.run_panel.record
    panel.format.value = ".viser"
    press(panel.button)
    assert wait_for(lambda: panel.recorder.recording and panel.button.label == "Stop recording")
    position, look_at = app.viewer.camera_pose(panel=False)  # (before the bump changes it)
    time.sleep(1.0)
    app.state.add_obstacle(-4.0, 2.5)  # what a click does
    time.sleep(1.0)
    press(panel.button)
    assert wait_for(lambda: panel.recorder.last is not None)
    done = panel.recorder.last
    assert done.name == "demo.viser" and done.why == "stopped"
    duration, messages = viser_messages(done.data)
    assert 1.8 < duration < 6.0
    start_names = {m.get("name") for t, m in messages if t == 0.0}
    assert {"/surface", "/obstacles", "/vehicle"} <= start_names  # the scene as it was
    later = {
        m.get("name") for t, m in messages if t > 0.8 and m["type"] == "SceneNodeUpdateMessage"
    }
    assert {"/surface", "/obstacles"} <= later  # the new bump and its marker
    moved = [
        t for t, m in messages if m.get("name") == "/vehicle" and m["type"] == "SetPositionMessage"
    ]
    assert len(moved) > 20 and max(moved) > 1.5  # the vehicle's poses, frame by frame
    # the replay opens fitted to a page with no panel, not to the app's page beside its panel
    first = {m["type"]: m for t, m in messages if t == 0.0 and m["type"].startswith("SetCamera")}
    assert np.allclose(first["SetCameraPositionMessage"]["position"], position)
    assert np.allclose(first["SetCameraLookAtMessage"]["look_at"], look_at)
    assert not np.allclose(app.viewer.camera_pose()[1], app.viewer.camera_pose(panel=False)[1])
    assert wait_for(lambda: "browser that asked for it has gone" in panel.info.content)
    assert wait_for(lambda: panel.button.label == "Record")


def test_a_recording_for_n_seconds_stops_by_itself_as_html(app):
    panel = app.viewer.run_panel.record
    panel.seconds.value = 1.0
    press(panel.button)
    assert wait_for(lambda: panel.recorder.last is not None, timeout=15.0)
    done = panel.recorder.last
    assert done.why == "after 1 s" and 1.0 <= done.seconds < 3.0
    assert (
        done.name == "demo.html" and done.data.startswith(b"<!DOCTYPE html")
    ) or b"<html" in done.data[:500]


def test_a_bad_length_is_refused_and_the_input_shows_what_stands(app):
    panel = app.viewer.run_panel.record
    panel.seconds.value = 2.0
    assert panel.length == 2.0
    panel.seconds.value = -5.0  # what a browser could send
    assert panel.length == 2.0
    assert wait_for(lambda: panel.seconds.value == 2.0)
    assert not panel.recorder.recording
