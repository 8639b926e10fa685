"""Basins of attraction: a grid of starts for a scenario, simulated in one batch.

Each start (x, y, and optionally several headings) runs the scenario's strategy for ``t_end``
seconds with the live loop's RK4 step, on the compiled closed loop (:mod:`dynamics.compiled`,
either vehicle) where it writes the strategy, else on the reference
(:func:`dynamics.batch.batch_for`). The outcome of each:

* ``distance``: the final distance to the goal, or to the path when the scenario has no goal;
* ``time``: the time after which it stayed within ``tol`` of it (NaN if it does not end there);
* ``stuck``: stopped (speed and turn rate below ``still``) but not within ``tol``;
* ``inside``: it starts inside a keep-out disc (where no run can start): not simulated;
* ``blew_up``: its state stopped being finite: it leaves the batch.

Both have an infinite distance.

A start that has reached the goal and stopped there is taken out of the batch (it sits at the
bottom of the surface: nothing moves it again), and so is one trapped within ``tol`` of the goal
(its translational energy is below the least V* on that circle, which it can never climb
again: see
:func:`trap_level`), so finished starts cost nothing. For these the ``distance`` is the one when
they left (within ``tol``); the time they reached it is exact.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.experiments.plotting import pyplot
from app.experiments.pool import run_pool
from app.experiments.targets import lane_distance, target_distance
from app.scenario.model import Scenario
from app.scenario.region import fit_region
from dynamics import controller
from dynamics.batch import batch_for
from dynamics.loop_tables import pack, translational_mass, unpack, vehicle_row
from dynamics.simulate import LIVE_DT

CHECK_EVERY = 10
"""Steps between outcome checks (the reach time is known to CHECK_EVERY · dt)."""
TRAP_EVERY = 5
"""Outcome checks between two trap tests (:func:`trap_level`; V* in Python, ~15 % of a 50²
map at every check): a trapped start leaves at most that many checks later, within tol."""


CSV_COLUMNS = ("x", "y", "theta", "final_distance", "time_to_reach", "stuck", "inside", "blew_up")
"""A basin map's CSV: a row a start."""


@dataclass
class BasinMap:
    """Outcomes on a grid: arrays of shape (len(headings), ny, nx)."""

    scenario: str
    target: str
    xs: NDArray
    ys: NDArray
    headings: NDArray
    t_end: float
    tol: float
    distance: NDArray
    time: NDArray
    stuck: NDArray
    inside: NDArray
    blew_up: NDArray
    disk_steps: int
    seconds: float

    @property
    def reached(self) -> NDArray:
        return np.isfinite(self.time)

    def summary(self) -> str:
        n = self.distance.size
        r, s, b = int(self.reached.sum()), int(self.stuck.sum()), int(self.blew_up.sum())
        i = int(self.inside.sum())
        t = self.time[self.reached]
        tt = (
            f", time to reach median {np.median(t):.1f} s, p95 {np.percentile(t, 95):.1f} s"
            if t.size
            else ""
        )
        return (
            f"{self.scenario}: {n} starts, reached the {self.target} (within {self.tol:g}) "
            f"{r} ({100 * r / n:.1f} %), stuck {s}, still moving {n - r - s - b - i}"
            + (f", inside a keep-out disc {i} (not run)" if i else "")
            + (f", blew up {b}" if b else "")
            + f"{tt}; "
            f"{self.disk_steps / 1e6:.1f} M disk-steps in {self.seconds:.1f} s"
        )

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for (h, i, j), d in np.ndenumerate(self.distance):  # (in the order h, i, j)
                t = self.time[h, i, j]
                at = (f"{self.xs[j]:.6g}", f"{self.ys[i]:.6g}", f"{self.headings[h]:.6g}")
                flags = (self.stuck[h, i, j], self.inside[h, i, j], self.blew_up[h, i, j])
                w.writerow([*at, f"{d:.6g}", "" if math.isnan(t) else f"{t:.3f}", *map(int, flags)])

    def write_png(self, path: Path) -> None:
        plt = pyplot()

        k = len(self.headings)
        fig, axes = plt.subplots(k, 2, figsize=(10, 4.2 * k), squeeze=False)
        ext = (self.xs[0], self.xs[-1], self.ys[0], self.ys[-1])
        for h in range(k):
            ax = axes[h, 0]
            im = ax.imshow(
                np.log10(np.maximum(self.distance[h], 1e-6)),
                origin="lower",
                extent=ext,
                cmap="viridis",
                aspect="equal",
            )
            fig.colorbar(im, ax=ax, label="log10 final distance")
            sy, sx = np.nonzero(self.stuck[h])
            if sx.size:
                ax.scatter(self.xs[sx], self.ys[sy], s=4, c="red", label="stuck")
                ax.legend(loc="upper right", fontsize=8)
            ax.set_title(f"final distance to the {self.target}, θ0 = {self.headings[h]:.2f}")
            ax = axes[h, 1]
            t = np.where(self.reached[h], self.time[h], np.nan)
            im = ax.imshow(
                t,
                origin="lower",
                extent=ext,
                cmap="magma_r",
                aspect="equal",
                vmin=0,
                vmax=self.t_end,
            )
            fig.colorbar(im, ax=ax, label="time to reach (s); blank: not reached")
            ax.set_title(f"time to reach (within {self.tol:g})")
            for ax in axes[h]:
                ax.set_xlabel("x0")
                ax.set_ylabel("y0")
        fig.suptitle(f"basins of attraction: {self.scenario}, {self.t_end:g} s")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)


POTENTIALS = {"goal", "line", "path", "drive", "obstacle", "barrier", "curve", "curve_drive"}
"""Term kinds that are the gradient of a single-valued V* (a closed path's drive is not: its
arc length jumps at the seam)."""
RIM = 4096
"""Points on the rim of the goal's disc at which the trapping level is sampled."""


def trap_level(scenario: Scenario, strategy, tol: float) -> float | None:
    """The energy below which a disk within ``tol`` of the goal, in the last phase, stays there.

    Along either vehicle's closed loop the translational energy W = V* + ½ m_v v² never
    increases (:func:`dynamics.loop_tables.translational_mass`: τ* cancels in v̇; for the disk
    ½ m_v v² = ½(mρ² + J_roll)φ̇²), and V*(p) ≤ W. If W is below the
    least V* on the circle of radius tol about the goal, the contact point can never cross that
    circle: the start has reached the goal for good. That least value is sampled at RIM points
    and lowered by the most V* can dip between two of them (|∇V*| · half their spacing, twice
    over) and by 1e-9 for rounding. None where the argument does not hold: no goal, a term that
    is not a single-valued potential, or a path whose closest point could jump inside the disc.
    """
    goal = scenario.goal()
    if goal is None:
        return None
    surface = strategy.phases[-1].surface
    gx, gy = goal
    for t in surface.terms:
        if t.kind not in POTENTIALS or (t.kind == "curve_drive" and t.closed):
            return None
        if t.kind in ("curve", "curve_drive") and t.curve.unique_radius(gx, gy) <= tol:
            return None
    a = np.linspace(0.0, 2 * np.pi, RIM, endpoint=False)
    x, y = gx + tol * np.cos(a), gy + tol * np.sin(a)
    V, Gx, Gy = surface.value_and_gradient(x, y)
    dip = 2.0 * float(np.max(np.hypot(Gx, Gy))) * (np.pi * tol / RIM)
    least = float(np.min(V))
    if not math.isfinite(least + dip):
        return None
    return least - dip - 1e-9 * (1.0 + abs(least))


def inside_keep_out(scenario: Scenario, x: NDArray, y: NDArray) -> NDArray:
    """Which of the points lie inside one of the scenario's keep-out discs."""
    out = np.zeros(np.shape(x), dtype=bool)
    for t in scenario.terms:
        if t.kind == "barrier":
            out |= np.hypot(x - t.x_o, y - t.y_o) < t.radius
    return out


def check_mappable(scenario: Scenario):
    """The vehicle to map, or :class:`BasinError` at once (no goal or path)."""
    target_distance(scenario)
    return scenario.vehicle


def grid_axes(scenario: Scenario, n: int, span: tuple[float, float, float, float] | None):
    """The x and y of the starts: ``span`` or the app's fitted region of the scenario."""
    if span is None:
        span = fit_region(scenario)
    x0, x1, y0, y1 = span
    return np.linspace(x0, x1, n), np.linspace(y0, y1, n)


def basin_map(
    scenario: Scenario,
    n: int = 100,
    headings: int = 1,
    t_end: float = 60.0,
    *,
    tol: float = 0.05,
    still: float = 1e-3,
    span: tuple[float, float, float, float] | None = None,
    dt: float = LIVE_DT,
    jobs: int = 1,
    progress: Callable[[float], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    trap: bool = True,
) -> BasinMap:
    """Simulate an n x n grid of starts (times ``headings`` start headings) in one batch, or
    in ``jobs`` batches on as many worker processes (every ``jobs``-th start each, so that
    each gets its share of the quick and the slow regions). ``trap=False``: starts leave the
    batch only when they have stopped within ``tol`` (for tests of the trapping)."""
    check_mappable(scenario)
    target, _ = target_distance(scenario)
    xs, ys = grid_axes(scenario, n, span)
    y0 = scenario.initial_state()
    ths = (
        np.array([y0[2]])
        if headings == 1
        else y0[2] + np.linspace(0, 2 * np.pi, headings, endpoint=False)
    )
    H, Yg, Xg = np.meshgrid(ths, ys, xs, indexing="ij")
    starts = np.tile(y0, (H.size, 1))
    starts[:, 0], starts[:, 1], starts[:, 2] = Xg.ravel(), Yg.ravel(), H.ravel()
    vehicle = scenario.vehicle  # the start's wheel rates, with ẋ, ẏ, θ̇ from them (on D)
    row = vehicle_row(vehicle)
    assert row is not None  # both vehicles have one
    starts = unpack(vehicle, pack(vehicle, starts), row)
    steps = round(t_end / dt)
    t0 = time.perf_counter()
    jobs = max(1, min(jobs, starts.shape[0]))
    if jobs == 1:
        dist, last_out, still_now, blown, disk_steps = _outcomes(
            (scenario, starts, steps, dt, tol, still, trap, controller.ENGINE), progress, cancel
        )
    else:
        tasks = [
            (scenario, starts[k::jobs], steps, dt, tol, still, trap, controller.ENGINE)
            for k in range(jobs)
        ]
        done = [0]

        def chunk_done() -> None:
            done[0] += 1
            if progress is not None:
                progress(done[0] / jobs)

        parts = run_pool(_outcomes, tasks, jobs=jobs, progress=chunk_done)
        dist, last_out = np.empty(starts.shape[0]), np.empty(starts.shape[0])
        still_now, blown = np.empty(starts.shape[0], bool), np.empty(starts.shape[0], bool)
        for k, part in enumerate(parts):
            dist[k::jobs], last_out[k::jobs], still_now[k::jobs], blown[k::jobs] = part[:4]
        disk_steps = sum(part[4] for part in parts)
    inside = inside_keep_out(scenario, starts[:, 0], starts[:, 1])
    reached = dist <= tol
    time_to = np.where(reached, last_out + (CHECK_EVERY * dt) * (last_out > 0), np.nan)
    shape = H.shape
    return BasinMap(
        scenario=scenario.name,
        target=target,
        xs=xs,
        ys=ys,
        headings=ths,
        t_end=t_end,
        tol=tol,
        distance=dist.reshape(shape),
        time=time_to.reshape(shape),
        stuck=(~reached & still_now & ~blown).reshape(shape),
        inside=inside.reshape(shape),
        blew_up=(blown & ~inside).reshape(shape),
        disk_steps=disk_steps,
        seconds=time.perf_counter() - t0,
    )


def _outcomes(
    task: tuple,
    progress: Callable[[float], None] | None = None,
    cancel: Callable[[], bool] | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, int]:
    """One batch of starts: (final distance, the last checked time each was farther than
    tol, stopped at the end, blew up, vehicle-steps). A start that has reached the goal and
    stopped there, or is trapped there (:func:`trap_level`), leaves the batch, and so does one
    that blew up."""
    scenario, starts, steps, dt, tol, still, trap, engine = task
    strategy = scenario.strategy_object()
    batch = batch_for(scenario.vehicle, strategy, starts, dt, engine)
    distance_to = lane_distance(scenario, starts.shape[0], batch)
    last_phase = len(strategy.phases) - 1
    level = trap_level(scenario, strategy, tol) if trap else None
    last_surface = strategy.phases[-1].surface
    half_m = 0.5 * translational_mass(scenario.vehicle)
    count = starts.shape[0]
    last_out = np.zeros(count)
    blown = inside_keep_out(scenario, starts[:, 0], starts[:, 1])  # not run: infinite
    active = np.flatnonzero(~blown)
    disk_steps = 0
    done = 0
    while done < steps:
        k = min(CHECK_EVERY, steps - done)
        batch.advance(k, active)
        disk_steps += k * active.size
        done += k
        x, y = batch.b[0, active], batch.b[1, active]
        bad = batch.status[active] != 0
        blown[active[bad]] = True
        with np.errstate(invalid="ignore"):
            d = distance_to(x, y, active, tol)
        far = d > tol
        last_out[active[far]] = batch.t
        v, w = batch.speed(active), batch.turn_rate(active)
        finished = (~far) & (np.abs(v) < still) & (np.abs(w) < still)
        finished &= batch.phase[active] == last_phase
        if level is not None and (done // CHECK_EVERY) % TRAP_EVERY == 0:  # trapped there?
            near = np.flatnonzero((~far) & (batch.phase[active] == last_phase) & ~finished)
            if near.size:
                W = last_surface.value(x[near], y[near]) + half_m * v[near] ** 2
                finished[near[W < level]] = True
        finished |= bad
        active = active[~finished]
        if progress is not None:
            progress(done / steps)
        if cancel is not None and cancel():
            raise InterruptedError("basin map cancelled")
        if active.size == 0:
            break
    every = np.arange(count)
    b = batch.b
    with np.errstate(invalid="ignore"):
        v, w = batch.speed(every), batch.turn_rate(every)
        still_now = (np.abs(v) < still) & (np.abs(w) < still)
        dist = np.where(blown, np.inf, distance_to(b[0], b[1], every))
    return dist, last_out, still_now, blown, disk_steps
