"""Benchmarks of the app: click to mesh, frame time, basin maps beside the animation, memory
over an hour, and click to changed pixels in headless Chromium."""

from __future__ import annotations

import gc
import io
import math
import shutil
import threading
import time
from collections import Counter

import numpy as np

from app.bench.measure import (
    OBSTACLES,
    Figure,
    line_with,
    obstacle_field,
    per_call,
    seconds_each,
)
from app.experiments.basins import basin_map
from app.scenario.builtins import BUILTINS
from app.server import baseline_page, build, scene_tap, start
from surfaces.heightfield import HeightField


def _viewer(scenario, resolution: int):
    """The app's server, state and viewer as ``virtual-surfaces`` builds them, on a free port."""
    server, state, viewer = build(scenario, port=0, resolution=resolution)
    viewer.render()
    return server, state, viewer


def click_to_mesh(clicks: int = 100, n: int = 256) -> list[Figure]:
    scenario = line_with(obstacle_field(OBSTACLES, 20.0))
    server, state, viewer = _viewer(scenario, n)
    try:
        g = state.display.grid
        rng = np.random.default_rng(2)
        times = np.empty(clicks)
        frames = np.empty(clicks)
        for k in range(clicks):
            x, y = rng.uniform(g.x_min + 2, g.x_max - 2), rng.uniform(g.y_min + 2, g.y_max - 2)
            z = float(state.display.on_mesh(x, y))
            origin = np.array([x, y - 15.0, z + 20.0])
            direction = np.array([x, y, z]) - origin
            t = time.perf_counter()
            hit = viewer.hit_point(origin, direction)
            state.add_obstacle(float(hit[0]), float(hit[1]))
            viewer.render()  # hands the mesh to viser first, then markers and lists
            times[k] = viewer.mesh_handed - t
            frames[k] = time.perf_counter() - t
        # baseline: the whole grid re-evaluated and exported by trimesh
        hf = state.display.heightfield
        surface = hf.surface

        def naive():
            HeightField(surface, state.display.grid).mesh().export(file_type="glb")

        t_naive = float(np.median(per_call(naive, 1, 3)))
        p95 = float(np.percentile(times, 95)) * 1e3
        return [
            Figure(
                f"click to mesh handed to viser, {n}^2, {OBSTACLES}+ obstacles (p95 of {clicks})",
                p95,
                "ms",
                "<= 10",
                p95 <= 10,
                t_naive * 1e3,
                "full re-evaluation + trimesh GLB export",
                f"median {np.median(times) * 1e3:.2f} ms; the whole frame after a click (markers, "
                f"obstacle list too) median {np.median(frames) * 1e3:.2f} ms, p95 "
                f"{np.percentile(frames, 95) * 1e3:.2f} ms",
            )
        ]
    finally:
        server.stop()


def frame_time(frames: int = 600) -> list[Figure]:
    server, state, viewer = _viewer(BUILTINS["demo"], 128)
    try:
        state.speed = 1.0
        for _ in range(60):
            state.advance(1 / 30)
            viewer.render()
        each = np.empty(frames)
        for k in range(frames):
            state.advance(1 / 30)
            t = time.perf_counter()
            viewer.render()
            each[k] = time.perf_counter() - t

        def resend():
            state.advance(1 / 30)
            viewer.invalidate()  # as if everything changed every frame
            viewer.render()

        naive = float(np.median(seconds_each(resend, 60)))
        p95 = float(np.percentile(each, 95)) * 1e3
        return [
            Figure(
                "Python time per animation frame, demo (p95)",
                p95,
                "ms",
                "<= 2",
                p95 <= 2,
                naive * 1e3,
                "redraw everything (mesh, panels, markers) every frame",
                f"median {np.median(each) * 1e3:.2f} ms; disk pose, overlays, status every frame, "
                "the trail every 2nd, plots every 4th",
            )
        ]
    finally:
        server.stop()


def basins(quick: bool) -> list[Figure]:
    """100 x 100 starts over 60 s in one batch; and the app's frames while one is computed."""
    n = 50 if quick else 100
    figures = []
    for name in ("line", "park"):
        m = basin_map(BUILTINS[name], n, t_end=60.0)
        figures.append(
            Figure(
                f"basin map, {name}, {n} x {n} starts, 60 s",
                m.seconds,
                "s",
                "<= 30",
                m.seconds <= 30,
                None,
                "",
                f"{m.disk_steps / 1e6:.0f} M disk-steps ({m.disk_steps / m.seconds / 1e6:.1f} M/s);"
                + f" reached {int(m.reached.sum())}/{m.distance.size}",
            )
        )
    # the app's animation while the app computes one in its background process
    app = start(BUILTINS["line"], port=0, resolution=128)
    try:
        time.sleep(2.0)
        app.viewer.frame_intervals.clear()
        time.sleep(5.0)
        quiet = app.viewer.frame_intervals.rows()[:, 0] * 1e3
        app.viewer.frame_intervals.clear()
        app.state.start_basins(n, 60.0)
        t0 = time.perf_counter()
        while app.state.basin is None and time.perf_counter() - t0 < 300:
            time.sleep(0.2)
        busy = app.viewer.frame_intervals.rows()[:, 0] * 1e3
        took = time.perf_counter() - t0
    finally:
        app.stop()
    p95, p95_quiet = float(np.percentile(busy, 95)), float(np.percentile(quiet, 95))
    figures.append(
        Figure(
            "frame interval while the app computes a basin map (p95)",
            p95,
            "ms",
            "<= 33.3",
            p95 <= 1000 / 30,
            p95_quiet,
            "the same app idle",
            f"{n} x {n} line map took {took:.1f} s in the background process",
        )
    )
    return figures


def _rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def memory_hour(sim_seconds: float = 3600.0, speed: float = 10.0) -> list[Figure]:
    server, state, viewer = _viewer(BUILTINS["demo"], 128)
    try:
        state.speed = speed
        frame = 1 / 30
        for _ in range(int(120 / (speed * frame))):  # fill the trail and plot buffers first
            state.advance(frame)
            viewer.render()
        gc.collect()
        rss0, threads0, t0 = _rss_mb(), threading.active_count(), state.stepper.t
        while state.stepper.t - t0 < sim_seconds:
            state.advance(frame)
            viewer.render()
            if state.stepper.t - t0 < 1e-9 and not state.playing:
                break
        gc.collect()
        growth = _rss_mb() - rss0
        simulated = state.stepper.t - t0
        return [
            Figure(
                f"memory growth over {simulated / 3600:.2f} h simulated at {speed:g}x",
                growth,
                "MB",
                "<= 20",
                growth <= 20,
                None,
                "",
                f"resident {rss0:.0f} MB at start; threads {threads0} -> "
                + f"{threading.active_count()}; trail and plots on (frames driven as fast as they "
                + "render)",
            )
        ]
    finally:
        server.stop()


def browser_click(clicks: int = 5) -> list[Figure]:
    """Click to changed pixels in headless Chromium (software rendering here): the app, and
    beside it a minimal viser page that replaces a mesh of the same vertex count on a click
    (:class:`app.viewer.baseline.BaselinePage`), in the same browser, clicks alternating; with
    what each click sends (scene messages, bytes)."""
    from playwright.sync_api import sync_playwright

    chromium = _chromium()
    if chromium is None:
        return [
            Figure(
                "click to changed pixels (Chromium)",
                math.nan,
                "ms",
                "reported",
                None,
                note="not measured: no chromium on PATH",
            )
        ]
    resolution = 128
    app = start(BUILTINS["line"], port=0, resolution=resolution)
    base = baseline_page(resolution)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium,
                headless=True,
                args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
            )
            pages = {
                "app": _open_canvas(browser, app.port),
                "baseline": _open_canvas(browser, base.port),
            }
            app.state.set_playing(False)  # paused: the pixels that change are the click's
            time.sleep(1.0)
            taps = {"app": scene_tap(app.server), "baseline": scene_tap(base.server)}
            times: dict[str, list[float]] = {"app": [], "baseline": []}
            sent: dict[str, list[tuple]] = {"app": [], "baseline": []}
            for k in range(clicks):
                for name, (pg, box) in pages.items():
                    taps[name].mark()
                    times[name].append(_click_to_pixels(pg, box, k))
                    time.sleep(1.0)  # what the click set off has been sent
                    sent[name].append(taps[name].since_mark())
            browser.close()
        placed = len(app.state.obstacles())
        med = {n: float(np.median(t)) * 1e3 for n, t in times.items()}
        ratio = med["app"] / med["baseline"]
        return [
            Figure(
                "click to changed pixels, headless Chromium (median)",
                med["app"],
                "ms",
                "<= 1.5x base",
                ratio <= 1.5,
                med["baseline"],
                f"a viser page replacing a {resolution}^2-vertex mesh (GLB, vertex colours)",
                f"{clicks} clicks each, software rendering, {placed} obstacles placed; per "
                f"click {_what_was_sent(sent['app'])} (the baseline "
                f"{_what_was_sent(sent['baseline'])}); includes one screenshot a poll",
            )
        ]
    finally:
        app.stop()
        base.stop()


def _open_canvas(browser, port: int):
    """A page on the server at ``port``, connected, with its largest canvas's box."""
    pg = browser.new_page(viewport={"width": 800, "height": 600})
    pg.goto(f"http://127.0.0.1:{port}/")
    pg.get_by_text("Connected").first.wait_for(timeout=120_000)
    time.sleep(3.0)
    boxes = [c.bounding_box() for c in pg.locator("canvas").all()]
    return pg, max((b for b in boxes if b), key=lambda b: b["width"] * b["height"])


def _click_to_pixels(pg, box, k: int) -> float:
    """Seconds from a click on the canvas to the first screenshot that differs from before."""
    from PIL import Image

    def pixels():
        png = pg.screenshot(clip=box)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    before = pixels()
    t = time.perf_counter()
    pg.mouse.click(box["x"] + box["width"] * (0.25 + 0.04 * k), box["y"] + box["height"] * 0.55)
    while time.perf_counter() - t < 20:
        if np.any(np.abs(pixels() - before) > 8):
            break
    return time.perf_counter() - t


def _what_was_sent(per_click: list[tuple]) -> str:
    """The median click's scene messages (the three commonest types) and bytes."""
    counts = [sum(kinds.values()) for kinds, _ in per_click]
    nbytes = [b for _, b in per_click]
    kinds: Counter = sum((k for k, _ in per_click), Counter())
    top = ", ".join(f"{n} x{c / len(per_click):.0f}" for n, c in kinds.most_common(3))
    return (
        f"{np.median(counts):.0f} scene messages ({top}), "
        f"{np.median(nbytes) / 1e3:.0f} kB of binary data"
    )


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None
