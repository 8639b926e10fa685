"""A run as a video for slides: MP4 (imageio-ffmpeg) or GIF (Pillow), rendered off-screen with
matplotlib from the app's camera or the top view; a missing extra is named in one line."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from app.live.ghosts import ghost_colour
from app.live.state import AppState
from app.live.video import GIF_MAX_FPS, SIZE, Frames, MissingExtra, encoder, video
from app.scenario.builtins import BUILTINS


def gif_frames(path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    return out


def test_a_gif_has_every_frame_and_they_change(tmp_path):
    out = tmp_path / "run.gif"
    v = video(BUILTINS["demo"], 2.0, out, fps=25.0, view="3d")
    frames = gif_frames(out)
    assert v.frames == round(2.0 * GIF_MAX_FPS) == len(frames)  # a GIF plays at most 15 fps
    assert v.size == (SIZE[0] // 2, SIZE[1] // 2) == frames[0].shape[1::-1]
    changed = np.abs(frames[-1] - frames[0]).sum(axis=2) > 30
    assert changed.sum() > 50  # the vehicle moved, its trail grew, the clock ticked
    assert changed.mean() < 0.2  # while the surface stayed as it was


def test_a_png_is_the_last_frame_of_the_gif(tmp_path):
    """A still (a page's picture): the frame the GIF ends on, at full size."""
    png, gif = tmp_path / "run.png", tmp_path / "run.gif"
    v = video(BUILTINS["demo"], 2.0, png, fps=GIF_MAX_FPS)
    video(BUILTINS["demo"], 2.0, gif, fps=GIF_MAX_FPS)
    still = np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)
    assert v.frames == 1 and abs(v.t_end - 2.0) <= 0.01 + 1e-9 and still.shape[1::-1] == SIZE
    last = gif_frames(gif)[-1]
    half = np.asarray(Image.open(png).convert("RGB").resize(last.shape[1::-1]), dtype=np.int16)
    assert np.abs(half - last).sum(axis=2).mean() < 20  # the same picture, rescaled


def test_an_mp4_has_every_frame_and_they_change(tmp_path):
    import imageio_ffmpeg

    out = tmp_path / "run.mp4"
    v = video(BUILTINS["park"], 3.0, out, fps=10.0, view="top")
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(SIZE[1], SIZE[0], 3) for f in reader]
    assert meta["size"] == SIZE and meta["fps"] == 10.0
    assert len(frames) == v.frames == 30
    diff = np.abs(frames[-1].astype(int) - frames[0].astype(int)).sum(axis=2) > 40
    assert diff.sum() > 200


def frame_after(s, seconds: float, view: str) -> np.ndarray:
    state = AppState(s, resolution=64)
    for _ in range(round(seconds / 0.02)):
        state.advance_exactly(0.02)
    frames = Frames(state, view, (512, 288))
    try:
        return frames.draw().astype(int)
    finally:
        frames.close()


def test_the_top_view_is_another_picture_and_ghosts_are_drawn():
    s = BUILTINS["compare-gains"]
    side, top = frame_after(s, 4.0, "3d"), frame_after(s, 4.0, "top")
    alone = frame_after(replace(s, ghosts=()), 4.0, "top")
    assert (np.abs(side - top).sum(axis=2) > 60).mean() > 0.2
    changed = np.abs(top - alone).sum(axis=2) > 60  # the ghost's dot and dashed trail only
    assert changed.sum() > 30
    ys, xs = np.nonzero(changed)
    assert xs.max() - xs.min() < 200 and ys.max() - ys.min() < 150  # where the ghost went
    ghost = np.array(ghost_colour(0))
    assert (np.abs(top - ghost).sum(axis=2) < 45).sum() > 10  # in its colour


def test_an_mp4_without_the_extra_says_which_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if it were not installed
    with pytest.raises(MissingExtra, match=r"pip install 'virtual-surfaces\[video\]'"):
        encoder(".mp4")
    assert encoder(".gif") is None  # a GIF needs nothing more
    with pytest.raises(MissingExtra):
        video(BUILTINS["line"], 1.0, tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_the_cli_writes_a_video_with_a_progress_bar(tmp_path):
    out = tmp_path / "run.gif"
    args = ["record", "demo", "--t-end", "1", "--view", "top", "--out", str(out)]
    p = subprocess.run(
        [sys.executable, "-m", "app", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert "wrote" in p.stdout and "15 frames" in p.stdout and "15 fps" in p.stdout
    assert "recording demo" in p.stderr and "15/15" in p.stderr  # tqdm's bar
    assert len(gif_frames(out)) == 15
