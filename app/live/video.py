"""A run as a video for slides (MP4 or GIF), rendered off-screen with matplotlib.

The run is simulated headless in the app's live loop, in simulated time, as
:mod:`app.recording` does. Each frame shows the surface as the app draws it (the same
heights and colours: :class:`~app.live.display.HeightShape`), from the app's default camera
(from the south, 55° down) or from the top with contours (``view="top"``), with the path's
centre line, the obstacles, the start and goal, and the vehicles with their trails.

The surface is drawn once (and again only when it changes: a phase switch, say); each frame
restores that picture and draws the moving parts over it (matplotlib's blitting), so a frame
costs milliseconds, not a re-render of the mesh.

MP4 is encoded by ``imageio-ffmpeg`` (its wheel carries ffmpeg; the optional ``video`` extra).
GIF needs nothing more (Pillow): at half size, at most 15 frames a second, for a slide. PNG
is one frame, the run's at its end (a still for a page or a slide).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.experiments.plotting import pyplot
from app.live.display import centre_lines
from app.live.ghosts import ghost_hex
from app.live.state import AppState
from app.scenario.model import Scenario

FORMATS = (".mp4", ".gif", ".png")
VIEWS = ("3d", "top")
SIZE = (1024, 576)
"""Pixels of an MP4 frame (16:9, multiples of 16 as H.264 likes); a GIF is half of it."""
GIF_MAX_FPS = 15.0
EXTRA = "pip install 'virtual-surfaces[video]'"
ELEVATION, AZIMUTH = 55.0, -90.0
"""The app's default view: from the south, 55° down."""
TRAIL, VEHICLE, OTHERS = "#e6501e", "#1a1a2a", "#1f77b4"


class MissingExtra(RuntimeError):
    """MP4 needs imageio-ffmpeg; the message says which extra installs it."""


@dataclass(frozen=True)
class Video:
    """What :func:`video` wrote: frames, the simulated time reached, the size in bytes."""

    frames: int
    t_end: float
    status: str
    size: tuple[int, int]
    nbytes: int


def encoder(fmt: str):
    """The frame sink for ``fmt``: MP4 via imageio-ffmpeg (or :class:`MissingExtra`), GIF via
    Pillow."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
    if fmt == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError:
            raise MissingExtra(
                f"an .mp4 needs imageio-ffmpeg (it carries ffmpeg): {EXTRA}; or write a .gif"
            ) from None
        return imageio_ffmpeg
    return None


def video(
    scenario: Scenario,
    t_end: float,
    out: Path,
    *,
    fps: float = 25.0,
    view: str = "3d",
    resolution: int = 96,
    progress: Callable[[int, int], None] | None = None,
) -> Video:
    """Simulate ``scenario`` for ``t_end`` s and write its video to ``out`` (.mp4 or .gif), or
    its last frame (.png)."""
    fmt = out.suffix
    ffmpeg = encoder(fmt)
    if view not in VIEWS:
        raise ValueError(f"view {view!r}: one of {', '.join(VIEWS)}")
    if not (0 < fps <= 60 and math.isfinite(fps)):
        raise ValueError(f"fps = {fps!r}: must be a number in (0, 60]")
    if fmt == ".gif":
        fps = min(fps, GIF_MAX_FPS)
    scale = 0.5 if fmt == ".gif" else 1.0
    size = (round(SIZE[0] * scale), round(SIZE[1] * scale))
    state = AppState(scenario, resolution=resolution)
    frames = max(1, round(t_end * fps))
    canvas = Frames(state, view, size)
    if ffmpeg is not None:
        writer = ffmpeg.write_frames(
            str(out), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=7,
            macro_block_size=16,
        )  # fmt: skip
        writer.send(None)
    images = []
    if fmt == ".png":  # one frame: the run's at t_end (stepped by frames: its trail too)
        try:
            for _ in range(frames):
                state.advance_exactly(1.0 / fps)
            pil_image(canvas.draw()).save(out, optimize=True)
        finally:
            canvas.close()
        return Video(1, state.stepper.t, state.status, size, out.stat().st_size)
    try:
        for k in range(frames):
            state.advance_exactly(1.0 / fps)
            rgb = canvas.draw()
            if ffmpeg is not None:
                writer.send(np.ascontiguousarray(rgb).tobytes())
            else:
                images.append(gif_frame(rgb))
            if progress is not None:
                progress(k + 1, frames)
    finally:
        if ffmpeg is not None:
            writer.close()
        canvas.close()
    if ffmpeg is None:
        images[0].save(
            out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
        )
    return Video(frames, state.stepper.t, state.status, size, out.stat().st_size)


def pil_image(rgb: NDArray):
    """The RGB image as a Pillow image."""
    from PIL import Image

    return Image.fromarray(rgb)


def gif_frame(rgb: NDArray):
    """One GIF frame: the RGB image on an adaptive 128-colour palette."""
    from PIL import Image

    return pil_image(rgb).quantize(colors=128, method=Image.Quantize.MEDIANCUT)


class Frames:
    """A figure of the run: the surface drawn once (again when it changes), the moving parts
    drawn over it each frame; :meth:`draw` returns the frame as RGB (H, W, 3)."""

    def __init__(self, state: AppState, view: str, size: tuple[int, int]):
        self.plt = pyplot()
        self.state, self.view = state, view
        dpi = 100
        self.fig = self.plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.size = size
        self._surface_version = -1
        self._background = None

    def close(self) -> None:
        self.plt.close(self.fig)

    # -- the still part ----------------------------------------------------------------------
    def _lay_out(self) -> None:
        """The surface, the paths, obstacles, start and goal; then the moving parts' artists."""
        from matplotlib import colormaps

        fig, st = self.fig, self.state
        fig.clear()
        src, marks = st.mesh_source(), st.marks()
        g = src.grid
        X, Y = np.meshgrid(np.linspace(g.x_min, g.x_max, g.nx), np.linspace(g.y_min, g.y_max, g.ny))
        Z = src.Z
        lo, hi = float(Z.min()), float(Z.max())
        colours = colormaps["viridis"]((Z - lo) / (hi - lo) if hi > lo else np.zeros_like(Z))
        self.height = src.height
        paths = centre_lines(st.display_surface().terms, g)
        if self.view == "top":
            ax = fig.add_axes((0.02, 0.02, 0.96, 0.9))
            ax.imshow(colours, origin="lower", extent=(g.x_min, g.x_max, g.y_min, g.y_max))
            levels = np.linspace(lo, hi, 18)[1:-1]
            ax.contour(X, Y, Z, levels=levels, colors="#19192a", linewidths=0.6)
            ax.set_aspect("equal")
            ax.set_xlim(g.x_min, g.x_max)
            ax.set_ylim(g.y_min, g.y_max)
            ax.set_xticks([])
            ax.set_yticks([])

            def put(xy, z_lift=0.0):
                xy = np.asarray(xy, dtype=float).reshape(-1, 2)
                return (xy[:, 0], xy[:, 1])
        else:
            ax = fig.add_axes((-0.1, -0.12, 1.2, 1.16), projection="3d")
            ax.computed_zorder = False  # lines on the surface are drawn over it, in call order
            ax.plot_surface(
                X, Y, Z, facecolors=colours, rstride=1, cstride=1, linewidth=0,
                antialiased=False, shade=False,
            )  # fmt: skip
            ax.view_init(elev=ELEVATION, azim=AZIMUTH)
            span = max(g.x_max - g.x_min, g.y_max - g.y_min)
            ax.set_box_aspect(
                (g.x_max - g.x_min, g.y_max - g.y_min, max(hi - lo, 0.05 * span)), zoom=1.25
            )
            ax.set_xlim(g.x_min, g.x_max)
            ax.set_ylim(g.y_min, g.y_max)
            ax.set_zlim(lo, hi if hi > lo else lo + 1.0)
            ax.set_axis_off()
            lift = 0.01 * max(hi - lo, 1e-9)
            levels = np.linspace(lo, hi, 18)[1:-1]
            ax.contour(X, Y, Z, levels=levels, colors="#19192a", linewidths=0.5)

            def put(xy, z_lift=lift):
                xy = np.asarray(xy, dtype=float).reshape(-1, 2)
                return (xy[:, 0], xy[:, 1], self.height(xy[:, 0], xy[:, 1]) + z_lift)

        self.put = put
        for line in paths:
            ax.plot(*put(line), color="black", linewidth=1.5)
        if marks.obstacles:
            ax.plot(*put([(x, y) for _, x, y in marks.obstacles]), "o", color="#d62728", ms=5)
        ax.plot(*put(marks.start), "o", color="#1f6fd0", ms=6)
        if marks.goal is not None:
            ax.plot(*put(marks.goal), "o", color="#f2c500", ms=8, mec="black", mew=0.5)
        self.ax = ax
        s = st.scenario
        fig.text(0.02, 0.96, s.name, fontsize=11, weight="bold", va="center")
        self.canvas = fig.canvas
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)
        anim = {"animated": True}
        self.trail = ax.plot(*put(np.zeros((1, 2))), color=TRAIL, linewidth=2, **anim)[0]
        self.vehicle = ax.plot(*put(np.zeros((1, 2))), "o", color=VEHICLE, ms=8, **anim)[0]
        self.heading = ax.plot(*put(np.zeros((2, 2))), color="#1e78fa", linewidth=2, **anim)[0]
        self.others = ax.plot(*put(np.zeros((1, 2))), "o", color=OTHERS, ms=6, **anim)[0]
        self.ghosts = [
            ax.plot(*put(np.zeros((1, 2))), "o", color=ghost_hex(k), ms=8, alpha=0.7, **anim)[0]
            for k in range(len(s.ghosts))
        ]
        self.ghost_trails = [
            ax.plot(*put(np.zeros((1, 2))), color=ghost_hex(k), linewidth=2, ls="--", **anim)[0]
            for k in range(len(s.ghosts))
        ]
        self.clock = fig.text(0.98, 0.96, "", fontsize=11, ha="right", va="center", **anim)

    # -- each frame --------------------------------------------------------------------------
    def draw(self) -> NDArray:
        st = self.state
        if st.surface_version != self._surface_version:
            self._surface_version = st.surface_version
            self._lay_out()
        snap = st.snapshot()
        self.canvas.restore_region(self._background)
        put = self.put
        x, y, th = (float(v) for v in snap.y[:3])
        rho = st.scenario.vehicle.rho
        others = np.array([q[:2] for q in snap.others]).reshape(-1, 2)
        moving: list[tuple[Any, Any]] = [
            (self.trail, snap.trail if len(snap.trail) else np.array([[x, y]])),
            (self.vehicle, [(x, y)]),
            (self.heading, [(x, y), (x + 2 * rho * math.cos(th), y + 2 * rho * math.sin(th))]),
            (self.others, others),
        ]
        for k, q in enumerate(snap.ghosts):
            moving.append((self.ghosts[k], [q[:2]]))
            trail = snap.ghost_trails[k]
            moving.append((self.ghost_trails[k], trail if len(trail) else [q[:2]]))
        for artist, xy in moving:
            data = put(xy)
            if self.view == "top":
                artist.set_data(*data)
            else:
                artist.set_data_3d(*data)
            self.ax.draw_artist(artist)
        self.clock.set_text(f"t = {snap.t:.1f} s")
        self.fig.draw_artist(self.clock)
        rgba = np.asarray(self.canvas.buffer_rgba())
        return rgba[: self.size[1], : self.size[0], :3].copy()
