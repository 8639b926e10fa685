"""Every GUI input driven over a raw websocket with wrong types and junk: no traceback, every
refusal told to the client that sent it, and another client still served at its rate."""

from __future__ import annotations

import math
import threading
import time

import msgspec.msgpack
import numpy as np
import pytest
import viser
import websockets.exceptions
import websockets.sync.client

from app.scenario.builtins import BUILTINS
from app.server import start
from tests.conftest import gui_inputs, wait_for

JUNK = ["abc", None, [1, 2, 3], {"a": 1}, True, 1e308 * 10, "x" * 200_000, -(2**63)]


CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [0.0, -30.0, 20.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 1000.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}
"""A browser's camera report of an 800 x 600 canvas."""


class Client:
    """A raw websocket client of the app that reads (and counts) everything it is sent."""

    def __init__(self, app):
        self.ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{app.port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            open_timeout=10,
        )
        self.received = 0
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        # viser counts a client as connected once its camera reports in, as a browser's does
        self.send(msgspec.msgpack.encode(CAMERA))

    def _read(self) -> None:
        try:
            for _ in self.ws:
                self.received += 1
        except websockets.exceptions.ConnectionClosed:
            pass

    def send(self, message) -> None:
        self.ws.send(message)

    def close(self) -> None:
        self.ws.close()
        self._reader.join(timeout=5)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def connect(app) -> Client:
    return Client(app)


def send_update(ws, uuid: str, value) -> None:
    ws.send(
        msgspec.msgpack.encode(
            {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}
        )
    )


@pytest.fixture
def app(tmp_path):
    app = start(BUILTINS["demo"], port=0, resolution=64, save_dir=tmp_path, wait_for_browser=False)
    yield app
    app.stop()


def test_junk_for_every_input_is_refused_told_and_harmless(app, capfd, monkeypatch):
    told: list[str] = []
    real = viser.ClientHandle.add_notification

    def spy(self, title, body, *args, **kwargs):  # calls through: the browser is told too
        told.append(f"{title}: {body}")
        return real(self, title, body, *args, **kwargs)

    monkeypatch.setattr(viser.ClientHandle, "add_notification", spy)
    st = app.state
    with connect(app) as ws:
        assert wait_for(lambda: len(app.server.get_clients()) == 1, timeout=20)
        labels = sorted({h.label for h in gui_inputs(app.server) if not h._impl.is_button})
        assert len(labels) > 30  # every tab's inputs
        before = (st.scenario, st.speed, st.display.exaggeration, st.default_alpha)
        sent = 0
        for label in labels:
            for value in JUNK:
                # a refusal rebuilds the panels: look the input up anew each time
                handle = next(
                    (h for h in gui_inputs(app.server) if h.label == label),
                    None,
                )
                if handle is None or (isinstance(handle.value, bool) and isinstance(value, bool)):
                    continue  # gone, or a checkbox's own type (not junk for it)
                if (
                    isinstance(handle.value, str)
                    and value == "abc"
                    and not hasattr(handle._impl.props, "options")
                ):
                    continue  # any short text is a text input's value (a name, say)
                send_update(ws, handle._impl.uuid, value)
                sent += 1
                time.sleep(0.05)  # under the rate limit: each one is judged on its own
        assert wait_for(lambda: len(told) >= sent, timeout=30), (len(told), sent)
        assert (st.scenario, st.speed, st.display.exaggeration, st.default_alpha) == before
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    assert app.thread.is_alive() and st.playing


def test_a_flood_from_one_client_leaves_another_served(app):
    speed = next(h for h in gui_inputs(app.server) if h.label.startswith("Speed"))
    with connect(app) as other:
        time.sleep(2.0)
        n0 = other.received
        time.sleep(2.0)
        quiet = (other.received - n0) / 2.0
        with connect(app) as flood:
            n0, t0 = other.received, time.time()
            for k in range(10_000):
                send_update(flood, speed._impl.uuid, 1.0 + (k % 50) / 10)
            while time.time() - t0 < 3.0:
                time.sleep(0.05)
            busy = (other.received - n0) / (time.time() - t0)
    assert quiet > 10 and busy >= 0.5 * quiet, (quiet, busy)
    assert app.thread.is_alive()


def test_an_upload_larger_than_a_scenario_file_is_refused_before_it_arrives(app):
    upload = next(h for h in gui_inputs(app.server) if h.label.startswith("Load file"))
    with connect(app) as ws:
        assert wait_for(lambda: len(app.server.get_clients()) == 1, timeout=20)
        ws.send(
            msgspec.msgpack.encode(
                {
                    "type": "FileTransferStartUpload",
                    "source_component_uuid": upload._impl.uuid,
                    "transfer_uuid": "t-1",
                    "filename": "huge.toml",
                    "mime_type": "text/plain",
                    "part_count": 200,
                    "size_bytes": 200_000_000,
                }
            )
        )
        time.sleep(0.5)
        assert "t-1" not in app.server.gui._current_file_upload_states
        assert app.thread.is_alive()


def test_a_timeline_update_looks_at_the_time_sent_though_the_server_moved_the_slider_since(app):
    """viser runs an input's callbacks later, on a thread pool; meanwhile the render thread
    sets the timeline to the time now. The callback must look at the time the client sent:
    here that order is made to happen (sent 2 s, the server sets 9 s, then the callback)."""
    st = app.state
    assert wait_for(lambda: st.snapshot().t > 0.5)  # something recorded to look back at
    timeline = app.viewer.run_panel.timeline
    with connect(app) as c:
        assert wait_for(lambda: len(app.viewer.server.get_clients()) >= 1)
        client = next(iter(app.viewer.server.get_clients().values()))
        st.set_playing(False)
        app.viewer.bind.quietly(lambda: setattr(timeline, "value", 0.3))
        send_update(c, timeline._impl.uuid, 0.25)
        assert wait_for(lambda: st.scrubbed is not None and abs(st.scrubbed - 0.25) < 0.03)
        # as if a client sent 0.2, the render thread then set 0.45, and then viser's pool ran
        # the callback (the order seen once in CI: the pushed time won)
        guard = app.viewer.bind.sent.__self__  # the app's UpdateGuard, which records what came
        guard.sent[timeline._impl.uuid] = 0.2
        app.viewer.bind.quietly(lambda: setattr(timeline, "value", 0.45))
        for cb in list(timeline._impl.update_cb):
            cb(viser.GuiEvent(client=client, client_id=client.client_id, target=timeline))
        assert wait_for(lambda: abs(st.scrubbed - 0.2) < 0.03), st.scrubbed


def test_an_update_of_anything_but_the_value_is_refused_and_the_app_serves_on(app):
    """Round 3, item 2: ``{"props": 0}`` on the basin map's button paused the run for every
    browser (every later frame failed), and ``{"update_cb": []}`` on the Speed slider silently
    disabled it for everyone. Only ``{"value": v}`` passes now."""
    st = app.state
    compute = next(h for h in gui_inputs(app.server) if h.label == "Compute basin map")
    speed = next(h for h in gui_inputs(app.server) if h.label.startswith("Speed"))
    with connect(app) as other, connect(app) as hostile:
        assert wait_for(lambda: len(app.server.get_clients()) == 2, timeout=20)
        time.sleep(1.0)
        n0, t0 = other.received, time.time()
        time.sleep(2.0)
        quiet = (other.received - n0) / (time.time() - t0)
        for uuid, updates in (
            (compute._impl.uuid, {"props": 0}),
            (speed._impl.uuid, {"update_cb": []}),
            (speed._impl.uuid, {"value": 2.0, "props": None}),
            (speed._impl.uuid, {"label": "pwned"}),
            (speed._impl.uuid, {}),
        ):
            hostile.send(
                msgspec.msgpack.encode(
                    {"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}
                )
            )
            time.sleep(0.1)
        n0, t0 = other.received, time.time()
        time.sleep(2.0)
        busy = (other.received - n0) / (time.time() - t0)
        assert quiet > 10 and busy >= 0.5 * quiet, (quiet, busy)  # still served, no pause
        assert st.playing and app.viewer._last_fault == "", app.viewer._last_fault
        assert speed.label.startswith("Speed") and len(speed._impl.update_cb) > 0
        # and the slider still works, for the other client too
        send_update(other, speed._impl.uuid, 2.0)
        assert wait_for(lambda: abs(st.speed - 2.0) < 1e-9, timeout=10), st.speed
    assert app.thread.is_alive()


@pytest.mark.parametrize(
    ("report", "refused"),
    [
        ({"image_height": 0}, False),
        ({"image_width": 0}, False),
        ({"image_height": -5, "image_width": 1e308}, True),
        ({"fov": 0.0}, True),
        ({"fov": 7.0}, True),
        ({"position": [math.nan, 0.0, 1.0]}, True),
    ],
)
def test_a_camera_report_of_no_canvas_fits_that_browser_as_a_default_one(app, report, refused):
    """Round 3, item 3: a camera report with ``image_height = 0`` made the next change of
    region pause the run for everyone (``display error: ZeroDivisionError``). A canvas of 0
    pixels is fitted as a default page; a report no browser sends (a number not finite, no
    angle for a field of view, a negative canvas) does not reach viser at all."""
    st, v = app.state, app.viewer
    with connect(app) as hostile:
        assert wait_for(lambda: len(app.server.get_clients()) == 1, timeout=20)
        hostile.send(msgspec.msgpack.encode({**CAMERA, **report}))
        time.sleep(0.5)
        st.load(BUILTINS["keep-out"])  # another browser loads a built-in: every camera refits
        assert wait_for(lambda: v._src.version == st.surface_version, timeout=10)
        time.sleep(0.5)
        assert st.playing and v._last_fault == "", v._last_fault
        client = next(iter(app.server.get_clients().values()))
        position, look_at = v.camera_pose(client)
        assert all(map(math.isfinite, (*position, *look_at)))
        if refused:  # the last report that came through is the 800 x 600 one
            assert client.camera.image_width == 800 and client.camera.fov == 1.0
            assert app.viewer.bind.sent.__self__.refused.get("camera", 0) >= 1
        else:
            assert np.allclose(position, v.camera_pose()[0])  # as a default page's


def _upload_start(upload, transfer: str, size: int, parts: int) -> bytes:
    return msgspec.msgpack.encode(
        {
            "type": "FileTransferStartUpload",
            "source_component_uuid": upload._impl.uuid,
            "transfer_uuid": transfer,
            "filename": "lies.toml",
            "mime_type": "text/plain",
            "part_count": parts,
            "size_bytes": size,
        }
    )


def _upload_part(upload, transfer: str, index: int, content: bytes) -> bytes:
    return msgspec.msgpack.encode(
        {
            "type": "FileTransferPart",
            "source_component_uuid": upload._impl.uuid,
            "transfer_uuid": transfer,
            "part_index": index,
            "content": content,
        }
    )


def test_an_upload_is_counted_by_the_bytes_that_arrive_not_by_what_it_declares(app):
    """Round 3, item 4: an upload that declared 1,000 bytes and 1,000,000 parts, then sent 60
    parts of 4 MiB, was buffered whole (240 MiB held). It is dropped at its first part now; a
    client has at most two uploads under way; nobody adds parts to another client's."""
    from app.viewer.guard import UPLOADS_AT_ONCE

    upload = next(h for h in gui_inputs(app.server) if h.label.startswith("Load file"))
    states = app.server.gui._current_file_upload_states
    guard = app.viewer.bind.sent.__self__
    with connect(app) as ws, connect(app) as other:
        assert wait_for(lambda: len(app.server.get_clients()) == 2, timeout=20)
        ws.send(_upload_start(upload, "lie", 1_000, 1_000_000))
        assert wait_for(lambda: "lie" in states)
        part = b"x" * (4 << 20)
        for k in range(8):
            ws.send(_upload_part(upload, "lie", k, part))
        assert wait_for(lambda: "lie" not in states)
        time.sleep(0.5)
        assert "lie" not in states and guard.refused.get("upload", 0) >= 1
        for k in range(UPLOADS_AT_ONCE + 1):  # honest sizes, never finished
            ws.send(_upload_start(upload, f"slow-{k}", 100, 2))
        time.sleep(0.5)
        assert sum(f"slow-{k}" in states for k in range(UPLOADS_AT_ONCE + 1)) == UPLOADS_AT_ONCE
        other.send(_upload_part(upload, "slow-0", 0, b"y" * 50))  # not its upload
        time.sleep(0.3)
        assert states["slow-0"]["transferred_bytes"] == 0
    assert app.thread.is_alive() and app.state.playing


def _flood_leaves_another_served(app, message: bytes, kind: str) -> None:
    with connect(app) as other:
        time.sleep(2.0)
        n0, t0 = other.received, time.time()
        time.sleep(2.0)
        quiet = (other.received - n0) / (time.time() - t0)
        with connect(app) as flood:
            n0, t0 = other.received, time.time()
            for _ in range(10_000):
                flood.send(message)
            while time.time() - t0 < 3.0:
                time.sleep(0.05)
            busy = (other.received - n0) / (time.time() - t0)
    assert quiet > 10 and busy >= 0.5 * quiet, (quiet, busy)
    assert app.viewer.bind.sent.__self__.refused.get(kind, 0) > 1_000
    assert app.thread.is_alive() and app.viewer._last_fault == ""


def test_a_flood_of_camera_reports_leaves_another_client_served(app):
    """Round 3, item 5: camera reports were not rate-limited (GUI updates were)."""
    _flood_leaves_another_served(app, msgspec.msgpack.encode(CAMERA), "camera")


def test_a_flood_of_clicks_leaves_another_client_served(app):
    """Round 3, item 5: clicks were not rate-limited; each one placed a bump."""
    click = {
        "type": "ScenePointerMessage",
        "event_type": "click",
        "ray_origin": [0.0, -30.0, 20.0],
        "ray_direction": [0.0, 0.83, -0.55],
        "screen_pos": [[0.5, 0.5]],
        "modifier": None,
    }
    _flood_leaves_another_served(app, msgspec.msgpack.encode(click), "click")


def test_a_frame_viser_cannot_read_ends_that_connection_in_one_line(app, capfd, caplog):
    """Round 3, item 12: each kind of malformed frame logged a full traceback. The connection
    that sent it ends (viser cannot go on reading it), in one line; the others are served."""
    frames = [
        b"\x00\x01junk",
        msgspec.msgpack.encode({"type": "NoSuchMessage"}),
        msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": 5}),
        msgspec.msgpack.encode([1, 2, 3]),
        "a text frame",
    ]
    with connect(app) as other:
        assert wait_for(lambda: len(app.server.get_clients()) >= 1, timeout=20)
        for frame in frames:
            with connect(app) as hostile:
                hostile.send(frame)
                time.sleep(0.3)
        n0 = other.received
        time.sleep(1.0)
        assert other.received > n0  # still served
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    said = [r for r in caplog.records if r.name == "websockets.server"]
    assert [r.getMessage().startswith("a client's connection ended on a frame") for r in said] == [
        True
    ] * len(frames)
    assert not any(r.exc_info or r.exc_text for r in said)  # one line each, no traceback
    assert app.thread.is_alive() and app.viewer._last_fault == ""


def test_a_message_viser_reads_but_cannot_handle_is_dropped_in_one_line(app, capfd, caplog):
    """Found by tests/fuzz_websocket.py: a CommandTriggerMessage whose uuid is a list raised
    in viser's handler ('unhashable type'), logged as an asyncio task's traceback; an update to
    the upload button with a dict for its value raised in viser's UploadedFile. Each is one line
    now, and the other client is served."""
    upload = next(h for h in gui_inputs(app.server) if type(h).__name__ == "GuiUploadButtonHandle")
    with connect(app) as other, connect(app) as hostile:
        assert wait_for(lambda: len(app.server.get_clients()) >= 2, timeout=20)
        hostile.send(msgspec.msgpack.encode({"type": "CommandTriggerMessage", "uuid": [1.5, 2.5]}))
        send_update(hostile, upload._impl.uuid, {"name": "x"})
        time.sleep(1.0)
        n0 = other.received
        time.sleep(1.0)
        assert other.received > n0
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    assert not any(r.exc_info or r.exc_text for r in caplog.records)
    dropped = [r.getMessage() for r in caplog.records if "dropped a" in r.getMessage()]
    assert dropped and dropped[0].startswith("dropped a CommandTriggerMessage from client")
    assert app.thread.is_alive() and app.viewer._last_fault == ""
