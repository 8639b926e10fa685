"""Record in the app: from "Record" until "Stop" (or for N seconds), the scene as every browser
sees it, edits included (a click's obstacle, the mesh changing), downloaded as one HTML file
that replays it in any browser with no server (or as viser's ``.viser`` file).

viser's scene serializer does the recording (GUI messages are left out): it starts with the
scene as it is, then keeps each message the viewer sends; the render loop inserts the wall time
between frames, so the replay runs at the pace the room saw.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from app.text import file_stem

MAX_SECONDS = 600.0
"""The longest recording (wall seconds): its messages are kept in memory until it is saved."""


@dataclass(frozen=True)
class Finished:
    """A recording that ended: its file name, bytes, length and who asked for it."""

    name: str
    data: bytes
    seconds: float
    client_id: int | None
    why: str


class Recorder:
    """One recording at a time; :meth:`frame` runs on the render thread after each frame."""

    def __init__(self, server):
        self.server = server
        self._lock = threading.Lock()
        self._serializer = None
        self._started = 0.0
        self._last = 0.0
        self._limit = MAX_SECONDS
        self._fmt = ".html"
        self._name = "run"
        self._client_id: int | None = None
        self._stop_asked = ""
        self._initial: tuple | None = None
        self.last: Finished | None = None
        """The last finished recording (also sent to the browser that asked)."""
        self.replay_view: Callable[[], tuple] | None = None
        """(position, look_at) of the replay's first camera: the view fitted to a page with
        no panel (a replay has none); set by the viewer."""

    @property
    def recording(self) -> bool:
        return self._serializer is not None

    def elapsed(self) -> float:
        return time.perf_counter() - self._started if self.recording else 0.0

    def start(self, name: str, seconds: float, fmt: str, client_id: int | None) -> None:
        """Record from now; for ``seconds`` (0: until :meth:`stop`, at most MAX_SECONDS)."""
        with self._lock:
            if self._serializer is not None:
                return
            self._fmt = fmt
            self._name = file_stem(name, "run")
            self._limit = min(seconds, MAX_SECONDS) if seconds > 0 else MAX_SECONDS
            self._client_id = client_id
            self._stop_asked = ""
            self._serializer = self.server.get_scene_serializer()  # the scene as it is now
            self._initial = None
            if self.replay_view is not None:  # the replay opens fitted to its whole page:
                cam = self.server.initial_camera  # (recorded; a page open keeps its view)
                self._initial = (tuple(cam.position), tuple(cam.look_at))
                position, look_at = self.replay_view()
                cam.position, cam.look_at = position, look_at
            self._started = self._last = time.perf_counter()

    def stop(self, why: str = "stopped") -> None:
        """Ask the render thread to finish the recording (on its next frame)."""
        with self._lock:
            if self._serializer is not None:
                self._stop_asked = why

    def frame(self) -> Finished | None:
        """After a frame: the wall time since the last one; the recording when it ends."""
        with self._lock:
            ser = self._serializer
            if ser is None:
                return None
            now = time.perf_counter()
            ser.insert_sleep(max(0.0, now - self._last))
            self._last = now
            seconds = now - self._started
            why = self._stop_asked
            if not why and seconds >= self._limit:
                why = f"after {self._limit:g} s"
            if not why:
                return None
            self._serializer = None
        data = ser.as_html().encode() if self._fmt == ".html" else ser.serialize()
        if self._initial is not None:  # pages that connect later: the view beside the panel
            cam = self.server.initial_camera
            cam.position, cam.look_at = self._initial
        self.last = Finished(f"{self._name}{self._fmt}", data, seconds, self._client_id, why)
        return self.last
