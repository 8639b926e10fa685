"""Benchmarks of the engine: the live integrator, obstacles, the height field.

Each figure is the median (or p95) of repeats beside a slower way of doing the same work."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from app.bench.measure import (
    OBSTACLES,
    Figure,
    line,
    line_with,
    obstacle_field,
    per_call,
)
from dynamics.simulate import LIVE_DT, Stepper, simulate
from surfaces import BarrierObstacle, GaussianObstacle, GoalBowl, Surface
from surfaces.heightfield import Grid, HeightField
from surfaces.surface import add_barriers
from surfaces.terms import TRUNCATION_TOL


def live_integrator(repeats: int, steps: int) -> list[Figure]:
    """One disk at the live step: real-time factor (dt / cost of a step)."""
    s, disk, strategy = line()
    y0 = s.initial_state()
    st = Stepper(disk, strategy, y0, dt=LIVE_DT)
    fast = [c / steps for c in per_call(lambda: st.step(steps), 1, repeats)]
    reference = Stepper(disk, strategy, y0, dt=LIVE_DT, engine="reference")
    slow = [c / 50 for c in per_call(lambda: reference.step(50), 1, repeats)]
    # accuracy of the live step against a tight adaptive solve over 20 s
    ref = simulate(disk, strategy, y0, 20.0, sample_dt=0.1, rtol=1e-12, atol=1e-13)
    chk = Stepper(disk, strategy, y0, dt=LIVE_DT)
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
            LIVE_DT / float(np.median(slow)),
            "the reference (--engine reference)",
            f"step {LIVE_DT * 1e3:g} ms, {np.median(fast) * 1e6:.2f} us/step; max abs(state − "
            f"tight solve) over 20 s = {worst:.1e} (limit 1e-6)",
        )
    ]


def live_cost(scenario, repeats: int, steps: int) -> float:
    st = Stepper(scenario.vehicle, scenario.strategy_object(), scenario.initial_state(), dt=LIVE_DT)
    st.step(10)  # builds the obstacle index
    return float(np.median(per_call(lambda: st.step(steps), 1, repeats))) / steps


def barrier_edits(repeats: int, n: int = 256, count: int = 1000) -> list[Figure]:
    """Keep-out barriers on the height field: each costs its square of half-side R + width."""
    rng = np.random.default_rng(3)
    barriers = tuple(
        BarrierObstacle(float(x), float(y), radius=0.8, width=1.2)
        for x, y in rng.uniform(-95, 95, (count, 2))
    )
    grid = Grid(-100, 100, -100, 100, n, n)
    base = (GoalBowl(0.0, 0.0),)
    hf = HeightField(Surface(base), grid)

    def rebuild():
        hf.sync(Surface(base))
        hf.sync(Surface((*base, *barriers)))

    full = per_call(rebuild, 1, repeats)
    edits = []
    moved = list(barriers)
    for k in range(max(200, 40 * repeats)):
        moved[k] = replace(moved[k], x_o=moved[k].x_o + 0.5)
        t0 = time.perf_counter()
        hf.sync(Surface((*base, *moved)))
        edits.append(time.perf_counter() - t0)
    X, Y = np.meshgrid(grid.xs, grid.ys)
    t0 = time.perf_counter()
    terms: list = [*base, *moved]
    V = sum(t.value(X, Y) for t in terms)  # every barrier over the whole grid
    naive = time.perf_counter() - t0
    err = float(np.max(np.abs(hf.V - V) / np.maximum(1.0, np.abs(V))))
    # V* and its gradient of 40 barriers at arbitrary points: a 360^2 grid, as Surface sees it
    forty = Surface((*base, *barriers[:40]))
    gx, gy = np.meshgrid(np.linspace(-100, 100, 360), np.linspace(-100, 100, 360))
    sums = [np.zeros_like(gx) for _ in range(3)]
    on_grid = per_call(lambda: add_barriers(forty.barriers, gx, gy, *sums), 1, max(3, repeats))
    scattered = (gx.ravel()[::-1].copy(), gy.ravel()[::-1].copy())  # not a meshgrid
    flat = [np.zeros(gx.size) for _ in range(3)]
    off_grid = per_call(lambda: add_barriers(forty.barriers, *scattered, *flat), 1, max(3, repeats))
    with_bowl = per_call(lambda: forty.value_and_gradient(gx, gy), 1, max(3, repeats))

    def every_barrier():
        for t in forty.barriers:
            t.value(gx, gy), t.gradient(gx, gy)

    whole = per_call(every_barrier, 1, max(3, repeats))
    grid_ms, off_ms = float(np.median(on_grid)) * 1e3, float(np.median(off_grid)) * 1e3
    full_ms, edit_ms = float(np.median(full)) * 1e3, float(np.percentile(edits, 95)) * 1e3
    return [
        Figure(
            f"{n}^2 full rebuild, {count} barriers, 200 x 200 (V* and gradient)",
            full_ms,
            "ms",
            "<= 40",
            full_ms <= 40,
            naive * 1e3,
            "every barrier over the whole grid (V* only)",
            f"max relative abs(grid − whole-grid evaluation) after the edits = {err:.1e}",
        ),
        Figure(
            f"move one barrier on {n}^2, {count} barriers (p95)",
            edit_ms,
            "ms",
            "<= 0.5",
            edit_ms <= 0.5,
            full_ms,
            "full rebuild",
            f"median {float(np.median(edits)) * 1e3:.3f} ms",
        ),
        Figure(
            "V* and gradient of 40 barriers on a 360^2 grid",
            grid_ms,
            "ms",
            "a few",
            None,
            float(np.median(whole)) * 1e3,
            "every barrier over the whole grid",
            f"each on its block of rows and columns; the same points unordered (each on its "
            f"bounding box) {off_ms:.1f} ms; Surface.value_and_gradient with a bowl "
            f"{float(np.median(with_bowl)) * 1e3:.1f} ms",
        ),
    ]


def live_obstacles(repeats: int, steps: int) -> list[Figure]:
    spread = line_with(obstacle_field(OBSTACLES, 100.0))
    few = line_with(obstacle_field(10, 100.0))
    packed = line_with(obstacle_field(OBSTACLES, 20.0))
    c_spread = live_cost(spread, repeats, steps)
    c_few = live_cost(few, repeats, steps)
    c_packed = live_cost(packed, repeats, steps)
    # baseline: the reference, its bumps through the obstacle index
    ref = Stepper(
        spread.vehicle,
        spread.strategy_object(),
        spread.initial_state(),
        dt=LIVE_DT,
        engine="reference",
    )
    c_naive = float(np.median(per_call(lambda: ref.step(1), 20, repeats)))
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
            "the reference (its bumps through the obstacle index)",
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
        surface = line_with(obstacle_field(OBSTACLES, half)).surface()
        grid = Grid(-half, half, -half, half, n, n)
        hf = HeightField(surface, grid)

        def rebuild(hf=hf, surface=surface):
            hf.set_base(surface.base_terms)
            hf.rebuild_obstacles()

        t_rebuild = float(np.median(per_call(rebuild, 1, repeats)))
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
        times: dict[str, list[float]] = {"add": [], "move": [], "remove": []}
        for _ in range(200):
            x_o, y_o = rng.uniform(-half, half, 2)
            new = GaussianObstacle(float(x_o), float(y_o), 1.0, 1.0)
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
