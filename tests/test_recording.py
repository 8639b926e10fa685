"""A run as one HTML file: `record` writes viser's self-contained replay; it plays from file://."""

from __future__ import annotations

import io
import subprocess
import sys
import time

import numpy as np
import pytest

from app.recording import record
from app.scenario.builtins import BUILTINS


def test_record_simulates_in_simulated_time_and_says_how_it_ended():
    rec = record(BUILTINS["park"], 20.0, fps=10.0)
    assert rec.frames == 200 and rec.t_end == pytest.approx(20.0)
    assert rec.status.startswith("reached the goal") or "reached" in rec.status
    html = rec.data.decode()
    assert html.lstrip().lower().startswith("<!doctype html") and "__VISER_EMBED_DATA__" in html
    viser_file = record(BUILTINS["park"], 2.0, fps=10.0, fmt=".viser")
    assert viser_file.frames == 20 and not viser_file.data.startswith(b"<")
    with pytest.raises(ValueError, match="format"):
        record(BUILTINS["park"], 1.0, fmt=".mp4")


def test_the_cli_writes_a_recording_and_refuses_a_bad_name(tmp_path):
    out = tmp_path / "run.html"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "app",
            "record",
            "line",
            "--t-end",
            "3",
            "--fps",
            "10",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 100_000 and "30 frames" in p.stdout
    # no server banner: an off-screen recording has no URL to visit
    assert "Websocket" not in p.stdout + p.stderr and "Server stopped" not in p.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "app", "record", "line", "--out", str(tmp_path / "run.avi")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "--out" in bad.stderr
    assert "must end in .html, .viser, .mp4, .gif" in bad.stderr


def open_replay(chromium, path, rec):
    """Write the recording's HTML to ``path`` and open it from file:// (no server)."""
    path.write_bytes(rec.data)
    ctx = chromium.new_context(viewport={"width": 800, "height": 600})
    page = ctx.new_page()
    page.goto(path.as_uri())
    # the page decodes the recording and creates its canvases first (slow on a loaded machine)
    page.wait_for_function(
        "Array.from(document.querySelectorAll('canvas')).some(c => c.width > 100)",
        timeout=90_000,
    )
    return ctx, page


@pytest.mark.browser
def test_the_html_replays_from_file_with_no_server(chromium, tmp_path):
    from PIL import Image

    ctx, page = open_replay(
        chromium, tmp_path / "demo.html", record(BUILTINS["demo"], 20.0, fps=20.0)
    )

    def shot() -> np.ndarray:
        boxes = [c.bounding_box() for c in page.locator("canvas").all()]
        box = max((b for b in boxes if b), key=lambda b: b["width"] * b["height"])
        return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=box))).convert("RGB"))

    t0 = time.time()
    first = shot()
    while time.time() - t0 < 60 and len(np.unique(first.reshape(-1, 3) // 16, axis=0)) < 30:
        time.sleep(1.0)
        first = shot()
    assert len(np.unique(first.reshape(-1, 3) // 16, axis=0)) >= 30  # the 3D view is drawn
    changed, t1 = 0, time.time()  # (a loaded machine draws the replay's frames slowly)
    while changed <= 200 and time.time() - t1 < 20:
        time.sleep(3.0)
        second = shot()
        changed = (np.abs(first.astype(float) - second).max(axis=2) > 30).sum()
    assert changed > 200  # the replay moves: the disk, its trail
    ctx.close()


@pytest.mark.browser
def test_a_replay_that_loops_shows_the_surface_on_its_next_pass(chromium, tmp_path):
    """Found by looking: after the mesh changed (a phase switch: Park turns at 8.55 s), viser's
    player showed no mesh on its next pass (it loops) until the change came again."""
    from PIL import Image

    ctx, page = open_replay(
        chromium, tmp_path / "park.html", record(BUILTINS["park"], 10.0, fps=5.0)
    )
    # in the page: wait for the first pass to pass the switch, then for the player to loop
    page.evaluate(
        """() => new Promise(done => {
            const clock = document.querySelector('input'); let past = false;
            const poll = setInterval(() => {
                const t = parseFloat(clock.value);
                if (t > 9.0) past = true;
                if (past && t < 2.0) { clearInterval(poll); done(t); }
            }, 10);
        })""",
    )
    time.sleep(3.0)  # on the second pass, before the switch: the first surface, drawn
    assert float(page.locator("input").first.input_value()) < 8.0
    img = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)
    view = img[: int(0.85 * img.shape[0])]  # the 3D view, not the player's bar
    coloured = int((view.max(axis=2) - view.min(axis=2) > 60).sum())  # viridis, not grey
    assert coloured > 5000
    ctx.close()
