"""``virtual-surfaces bench``: how fast it is, how its cost grows, beside naive baselines.

Every figure is the median (or the p95 where named) of several repeats, measured in this run
next to a naive way of doing the same work, and printed with its target. Nothing here is a test:
the machines are shared and noisy, so the figures are reported, never asserted.
"""

from __future__ import annotations

import gc
import io
import json
import math
import os
import platform
import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from importlib.metadata import version

import numpy as np
import scipy

from app.experiments.basins import basin_map
from app.live.server import build, start
from app.scenario.builtins import BUILTINS
from dynamics import engine
from dynamics.batch import DiskBatch
from dynamics.control import VirtualSurfaceController
from dynamics.fastloop import DiskLoop
from dynamics.integrate import rk4_step, vehicle_rhs
from dynamics.simulate import LIVE_DT, Stepper, simulate
from surfaces import GaussianObstacle, Surface
from surfaces.heightfield import Grid, HeightField
from surfaces.terms import TRUNCATION_TOL

OBSTACLES = 1000


@dataclass
class Figure:
    """One measured figure beside its naive baseline."""

    name: str
    value: float
    unit: str
    target: str = ""
    met: bool | None = None
    baseline: float | None = None
    baseline_what: str = ""
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.baseline is None or not self.value:
            return None
        higher_is_better = self.unit.startswith(("x", "M"))
        return self.value / self.baseline if higher_is_better else self.baseline / self.value


def machine() -> dict:
    info = {
        "cpus": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "viser": version("viser"),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "numba": None,
    }
    return info


def _per_call(fn: Callable[[], object], number: int, repeats: int) -> list[float]:
    """Seconds per call of ``fn`` for each of ``repeats`` runs of ``number`` calls."""
    out = []
    for _ in range(repeats):
        gc.collect()
        t = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t) / number)
    return out


def _each(fn: Callable[[], object], count: int) -> np.ndarray:
    """Seconds of each of ``count`` calls (for percentiles)."""
    out = np.empty(count)
    for k in range(count):
        t = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t
    return out


# -- scenes -----------------------------------------------------------------------------------
def obstacle_field(count: int, half: float, seed: int = 0) -> tuple[GaussianObstacle, ...]:
    """``count`` report bumps (α = β = 1) uniform over [−half, half]²."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-half, half, size=(count, 2))
    return tuple(GaussianObstacle(float(x), float(y), 1.0, 1.0) for x, y in xy)


def _line_with(obstacles):
    s = BUILTINS["line"]
    return s.with_terms((*s.terms, *obstacles))


class NaiveBumps:
    """Every obstacle at every point (no index, no truncation): the baseline."""

    def __init__(self, surface: Surface):
        obs = surface.obstacles
        self.xo = np.array([o.x_o for o in obs])
        self.yo = np.array([o.y_o for o in obs])
        self.k = np.array([-o.weight * o.alpha / o.beta for o in obs])
        self.inv_beta = np.array([1.0 / o.beta for o in obs])
        self.base = surface.base_terms

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.xo, y - self.yo
        g = self.k * np.exp(-(dx * dx + dy * dy) * self.inv_beta)
        gx, gy = float(g @ dx), float(g @ dy)
        for t in self.base:
            tx, ty = t.gradient_at(x, y)
            gx += tx
            gy += ty
        return gx, gy


# -- figures ----------------------------------------------------------------------------------
def live_integrator(repeats: int, steps: int) -> list[Figure]:
    """One disk at the live step: real-time factor (dt / cost of a step)."""
    s = BUILTINS["line"]
    strategy = s.strategy_object()
    y0 = s.initial_state()
    st = Stepper(s.vehicle, strategy, y0, dt=LIVE_DT)
    fast = [c / steps for c in _per_call(lambda: st.step(steps), 1, repeats)]
    # the naive path: numpy RK4 of the 8-state, projection onto D, at the report's 5 ms
    ctrl = VirtualSurfaceController(s.vehicle, strategy.surface, strategy.gains)
    f = vehicle_rhs(s.vehicle, ctrl)
    y = [y0.copy()]

    def naive():
        out = rk4_step(f, 0.0, y[0], 0.005)
        out[4:] = engine.project_velocity(s.vehicle, out[:4], out[4:])
        y[0] = out

    slow = _per_call(naive, max(50, steps // 20), repeats)
    # accuracy of the live step against a tight adaptive solve over 20 s
    ref = simulate(s.vehicle, strategy, y0, 20.0, sample_dt=0.1, rtol=1e-12, atol=1e-13)
    chk = Stepper(s.vehicle, strategy, y0, dt=LIVE_DT)
    worst = 0.0
    for k in range(1, len(ref.t)):
        chk.step(round(0.1 / LIVE_DT))
        worst = max(worst, float(np.max(np.abs(chk.y - ref.y[k]))))
    rt = LIVE_DT / float(np.median(fast))
    return [
        Figure(
            "live integrator, line, one disk",
            rt,
            "x real time",
            ">= 1000",
            rt >= 1000,
            0.005 / float(np.median(slow)),
            "numpy RK4 + P_D, 5 ms step",
            f"step {LIVE_DT * 1e3:g} ms, {np.median(fast) * 1e6:.2f} us/step; max abs(state − "
            f"tight solve) over 20 s = {worst:.1e} (limit 1e-6)",
        )
    ]


def _live_cost(scenario, repeats: int, steps: int) -> float:
    st = Stepper(scenario.vehicle, scenario.strategy_object(), scenario.initial_state(), dt=LIVE_DT)
    st.step(10)  # builds the obstacle index
    return float(np.median(_per_call(lambda: st.step(steps), 1, repeats))) / steps


def live_obstacles(repeats: int, steps: int) -> list[Figure]:
    spread = _line_with(obstacle_field(OBSTACLES, 100.0))
    few = _line_with(obstacle_field(10, 100.0))
    packed = _line_with(obstacle_field(OBSTACLES, 20.0))
    c_spread = _live_cost(spread, repeats, steps)
    c_few = _live_cost(few, repeats, steps)
    c_packed = _live_cost(packed, repeats, steps)
    # baseline: every obstacle at every evaluation
    strategy = spread.strategy_object()
    naive = DiskLoop(spread.vehicle, NaiveBumps(strategy.surface).gradient_at, strategy.gains)
    y = [spread.initial_state().tolist()]

    def step():
        y[0] = naive.step(y[0], LIVE_DT)

    c_naive = float(np.median(_per_call(step, max(20, steps // 50), repeats)))
    bound = OBSTACLES * TRUNCATION_TOL
    rt = LIVE_DT / c_spread
    ratio = c_spread / c_few
    return [
        Figure(
            f"live, {OBSTACLES} obstacles over 200 x 200",
            rt,
            "x real time",
            ">= 250",
            rt >= 250,
            LIVE_DT / c_naive,
            "every obstacle at every evaluation",
            f"{c_spread * 1e6:.2f} us/step; truncation error <= {bound:.0e} per gradient component",
        ),
        Figure(
            f"cost ratio {OBSTACLES} / 10 obstacles (200 x 200)",
            ratio,
            "ratio",
            "<= 2",
            ratio <= 2,
            None,
            "",
            f"10 obstacles: {c_few * 1e6:.2f} us/step",
        ),
        Figure(
            f"live, {OBSTACLES} obstacles packed in 40 x 40",
            LIVE_DT / c_packed,
            "x real time",
            "reported",
            None,
            None,
            "",
            f"{c_packed * 1e6:.2f} us/step",
        ),
    ]


def _naive_grid(surface: Surface, grid: Grid, chunk: int = 50) -> np.ndarray:
    """Every obstacle at every grid point, no truncation (value, V_x, V_y)."""
    X, Y = np.meshgrid(grid.xs, grid.ys)
    out = np.zeros((3, *X.shape))
    obs = surface.obstacles
    for k in range(0, len(obs), chunk):
        part = obs[k : k + chunk]
        xo = np.array([o.x_o for o in part])[:, None, None]
        yo = np.array([o.y_o for o in part])[:, None, None]
        amp = np.array([0.5 * o.weight * o.alpha for o in part])[:, None, None]
        beta = np.array([o.beta for o in part])[:, None, None]
        dx, dy = X - xo, Y - yo
        e = amp * np.exp(-(dx * dx + dy * dy) / beta)
        g = (-2.0 / beta) * e
        out[0] += e.sum(0)
        out[1] += (g * dx).sum(0)
        out[2] += (g * dy).sum(0)
    return out


def heightfield_edits(repeats: int, n: int = 256) -> list[Figure]:
    figures = []
    for label, half in (("200 x 200", 100.0), ("40 x 40", 20.0)):
        surface = _line_with(obstacle_field(OBSTACLES, half)).surface()
        grid = Grid(-half, half, -half, half, n, n)
        hf = HeightField(surface, grid)

        def rebuild(hf=hf, surface=surface):
            hf.set_base(surface.base_terms)
            hf.rebuild_obstacles()

        t_rebuild = float(np.median(_per_call(rebuild, 1, repeats)))
        t0 = time.perf_counter()
        naive = _naive_grid(surface, grid)
        t_naive = time.perf_counter() - t0
        err = float(np.max(np.abs(naive[0] - hf.obstacles_V)))
        figures.append(
            Figure(
                f"{n}^2 full rebuild, {OBSTACLES} obstacles, {label} (V* and gradient)",
                t_rebuild * 1e3,
                "ms",
                "<= 40",
                t_rebuild * 1e3 <= 40,
                t_naive * 1e3,
                "every obstacle at every grid point",
                f"max abs(rebuilt − untruncated) = {err:.1e}",
            )
        )
        rng = np.random.default_rng(1)
        obstacles = list(surface.obstacles)
        times = {"add": [], "move": [], "remove": []}
        for _ in range(200):
            new = GaussianObstacle(*rng.uniform(-half, half, 2), 1.0, 1.0)
            t = time.perf_counter()
            hf.add_obstacle(new)
            times["add"].append(time.perf_counter() - t)
            moved = replace(new, x_o=new.x_o + 0.5)
            t = time.perf_counter()
            hf.move_obstacle(new, moved)
            times["move"].append(time.perf_counter() - t)
            t = time.perf_counter()
            hf.remove_obstacle(moved)
            times["remove"].append(time.perf_counter() - t)
        p95 = {k: float(np.percentile(v, 95)) * 1e3 for k, v in times.items()}
        worst = max(p95.values())
        figures.append(
            Figure(
                f"edit one obstacle on {n}^2, {OBSTACLES} obstacles, {label} (p95)",
                worst,
                "ms",
                "<= 0.5",
                worst <= 0.5,
                t_rebuild * 1e3,
                "full rebuild",
                ", ".join(f"{k} {v:.3f} ms" for k, v in p95.items()),
            )
        )
        del obstacles
    return figures


def _viewer(scenario, resolution: int):
    """The app's server, state and viewer as ``virtual-surfaces`` builds them, on a free port."""
    server, state, viewer = build(scenario, port=0, resolution=resolution)
    viewer.render()
    return server, state, viewer


def click_to_mesh(clicks: int = 100, n: int = 256) -> list[Figure]:
    scenario = _line_with(obstacle_field(OBSTACLES, 20.0))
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

        t_naive = float(np.median(_per_call(naive, 1, 3)))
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

        naive = float(np.median(_each(resend, 60)))
        p95 = float(np.percentile(each, 95)) * 1e3
        return [
            Figure(
                "Python time per animation frame, demo (p95)",
                p95,
                "ms",
                "<= 2",
                p95 <= 2,
                naive * 1e3,
                "redraw the surface and markers every frame",
                f"median {np.median(each) * 1e3:.2f} ms; disk pose, overlays, status every frame, "
                "the trail every 2nd, plots every 4th",
            )
        ]
    finally:
        server.stop()


def batch(repeats: int, count: int = 10_000, steps: int = 50) -> list[Figure]:
    s = BUILTINS["line"]
    strategy = s.strategy_object()
    rng = np.random.default_rng(3)
    y0 = np.tile(s.initial_state(), (count, 1))
    y0[:, 0] += rng.uniform(-5, 5, count)
    y0[:, 1] += rng.uniform(-5, 5, count)
    y0[:, 2] += rng.uniform(-np.pi, np.pi, count)
    b = DiskBatch(s.vehicle, strategy, y0, dt=LIVE_DT)
    fast = float(np.median(_per_call(lambda: b.step(steps), 1, repeats))) / steps
    # baseline: a plain numpy loop, RK4 of the 8-state of every disk, projected onto D
    f = vehicle_rhs(
        s.vehicle, VirtualSurfaceController(s.vehicle, strategy.surface, strategy.gains)
    )
    rho, M = s.vehicle.rho, s.vehicle.rolling_inertia()
    mr, Jr = s.vehicle.m * rho, s.vehicle.J_roll
    Y = [y0.copy()]

    def naive():
        out = rk4_step(f, 0.0, Y[0], LIVE_DT)
        c, sn = np.cos(out[:, 2]), np.sin(out[:, 2])
        phd = (mr * (c * out[:, 4] + sn * out[:, 5]) + Jr * out[:, 7]) / M
        out[:, 4], out[:, 5], out[:, 7] = rho * c * phd, rho * sn * phd, phd
        Y[0] = out

    slow = float(np.median(_per_call(naive, 10, repeats)))
    # and one disk at a time: the live loop's plain-float step, disk after disk
    loop = DiskLoop(s.vehicle, strategy.surface.gradient_at, strategy.gains)
    ys = [y.tolist() for y in y0[:200]]

    def one_at_a_time():
        for k, y in enumerate(ys):
            ys[k] = loop.step(y, LIVE_DT)

    single = float(np.median(_per_call(one_at_a_time, 5, repeats))) / len(ys)
    rate, rate0, rate1 = count / fast / 1e6, count / slow / 1e6, 1 / single / 1e6
    return [
        Figure(
            f"batch, {count} disks, line, RK4 at {LIVE_DT * 1e3:g} ms",
            rate,
            "M disk-steps/s",
            ">= 6.5",
            rate >= 6.5,
            rate1,
            "one disk at a time (the live loop's step)",
            f"a plain numpy loop (RK4 of the 8-state of all disks + projection) {rate0:.2f} M/s; "
            "cos, sin carried as states: no trig per stage",
        )
    ]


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
    """Click to changed pixels in headless Chromium (software rendering here)."""
    from PIL import Image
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
    app = start(BUILTINS["line"], port=0, resolution=128)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium,
                headless=True,
                args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
            )
            pg = browser.new_page(viewport={"width": 800, "height": 600})
            pg.goto(f"http://127.0.0.1:{app.port}/")
            pg.get_by_text("Connected").first.wait_for(timeout=120_000)
            time.sleep(3.0)
            boxes = [c.bounding_box() for c in pg.locator("canvas").all()]
            box = max((b for b in boxes if b), key=lambda b: b["width"] * b["height"])

            def pixels():
                png = pg.screenshot(clip=box)
                return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

            times = []
            for k in range(clicks):
                before = pixels()
                count = len(app.state.obstacles())
                t = time.perf_counter()
                pg.mouse.click(
                    box["x"] + box["width"] * (0.25 + 0.04 * k), box["y"] + box["height"] * 0.55
                )
                while time.perf_counter() - t < 20:
                    if np.any(np.abs(pixels() - before) > 8):
                        break
                times.append(time.perf_counter() - t)
                placed = len(app.state.obstacles()) - count
                time.sleep(1.0)
            browser.close()
        med = float(np.median(times)) * 1e3
        return [
            Figure(
                "click to changed pixels, headless Chromium (median)",
                med,
                "ms",
                "reported",
                None,
                note=f"{clicks} clicks, software rendering; last click placed {placed} "
                "obstacle; includes one screenshot (~the resolution)",
            )
        ]
    finally:
        app.stop()


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


SECTIONS = {
    "live": lambda q: live_integrator(5, 1000 if q else 5000),
    "obstacles": lambda q: live_obstacles(5, 500 if q else 2000),
    "heightfield": lambda q: heightfield_edits(3 if q else 5),
    "click": lambda q: click_to_mesh(30 if q else 100),
    "frame": lambda q: frame_time(200 if q else 600),
    "batch": lambda q: batch(3 if q else 5),
    "memory": lambda q: memory_hour(300.0 if q else 3600.0),
    "basins": basins,
    "browser": lambda q: browser_click(3 if q else 5),
}


def run(sections=None, quick: bool = False, echo=print) -> dict:
    info = machine()
    echo("machine: " + ", ".join(f"{k} {v}" for k, v in info.items() if v is not None))
    echo("numba: not used (pure numpy / Python path)")
    figures: list[Figure] = []
    head = f"{'figure':<66} {'value':>10} {'unit':<15} {'target':<9} {'baseline':>10} {'ratio':>7}"
    echo(head)
    for name in sections or SECTIONS:
        for fig in SECTIONS[name](quick):
            figures.append(fig)
            ok = "" if fig.met is None else ("  ok" if fig.met else "  MISSED")
            base = "" if fig.baseline is None else f"{fig.baseline:10.3g}"
            ratio = "" if fig.ratio is None else f"{fig.ratio:6.1f}x"
            echo(
                f"{fig.name:<66} {fig.value:10.3g} {fig.unit:<15} {fig.target:<9} {base:>10} "
                f"{ratio:>7}{ok}"
            )
            detail = "; ".join(
                x for x in (fig.baseline_what and f"baseline: {fig.baseline_what}", fig.note) if x
            )
            if detail:
                echo(f"    {detail}")

    def clean(d):  # JSON has no NaN: an unmeasured figure is null
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }

    return {"machine": info, "figures": [clean(asdict(f) | {"ratio": f.ratio}) for f in figures]}


def write_json(result: dict, path) -> None:
    with open(path, "w") as fh:
        json.dump(result, fh, indent=2)
        fh.write("\n")
