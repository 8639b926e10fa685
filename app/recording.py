"""A run recorded as one self-contained HTML file (or viser's ``.viser`` format), with no player
of ours: viser's scene serializer records the scene messages the viewer sends, with a sleep
between frames, and ``as_html()`` wraps them in viser's own client page, which replays them in
any browser without a server.

The run is simulated headless at the frame rate asked, in simulated time (not the wall clock),
so a recording is the same every time. Per frame only poses change (the vehicle, its arrows,
the other vehicles); the mesh, the contours and the markers are sent when they change, and the
trail five times a second: a 60 s recording of the demo is a few MB (README).
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Callable
from dataclasses import dataclass

from app.scenario.model import Scenario
from app.server import build

FORMATS = (".html", ".viser")
MAX_FPS = 60.0


@dataclass(frozen=True)
class Recording:
    """What :func:`record` made: the file's bytes, its frames and its simulated duration."""

    data: bytes
    frames: int
    t_end: float
    status: str
    """How the run ended (the app's status line at the last frame)."""


def record(
    scenario: Scenario,
    t_end: float,
    *,
    fps: float = 25.0,
    fmt: str = ".html",
    resolution: int = 128,
    progress: Callable[[int, int], None] | None = None,
    view: str = "3d",
) -> Recording:
    """Simulate ``scenario`` for ``t_end`` seconds and record what the app's scene shows (from
    the app's default camera, or from the top with ``view="top"``)."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
    serializer, frames, t, status = _recorded(scenario, t_end, fps, resolution, progress, view)
    data = serializer.as_html().encode() if fmt == ".html" else serializer.serialize()
    return Recording(data, frames, t, status)


def scene_recording(scenario: Scenario, t_end: float, *, fps: float = 25.0, resolution: int = 128):
    """The recording itself, viser's ``StateSerializer`` (``.show()``, ``.as_html()``)."""
    return _recorded(scenario, t_end, fps, resolution, None)[0]


def _recorded(
    scenario: Scenario, t_end: float, fps: float, resolution: int, progress, view: str = "3d"
):
    if not (0 < fps <= MAX_FPS and math.isfinite(fps)):
        raise ValueError(f"fps = {fps!r}: must be a number in (0, {MAX_FPS:g}]")
    server, state, viewer = build(
        scenario, port=0, resolution=resolution, wait_for_browser=False, quiet=True
    )
    try:
        viewer.trail_every = max(1, round(fps / 5))  # the trail at 5 Hz: it grows slowly
        viewer.panel_shown = False
        viewer.top_view = view == "top"
        viewer.refit_cameras()
        viewer.render()  # the scene as it starts, before the recording's first frame
        serializer = server.get_scene_serializer()
        dt = 1.0 / fps
        frames = max(1, round(t_end * fps))
        for k in range(frames):
            state.advance_exactly(dt)
            viewer.render()
            serializer.insert_sleep(dt)
            if progress is not None:
                progress(k + 1, frames)
        return serializer, frames, state.stepper.t, state.status
    finally:
        with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
            server.stop()
