"""``bench --only compiled-*``: the compiled closed loop (:mod:`dynamics.compiled`) beside the
reference (``--engine reference``: the vehicle's accelerations under the reference controller,
RK4 on D, in Python) in the same run.

* live: one vehicle, every built-in the engine writes, disk and robot, in × real time (a
  Stepper stepping 60 s of simulated time in calls of 100 steps, as the app's frames do);
* batch: vehicle-steps a second, 10,000 vehicles, both cores;
* basin maps 100² × 60 s of the built-ins with a goal or a path that it writes;
* the compile: cold (numba's cache emptied, a fresh process) and warm (a fresh process);
* the fleets (crossing, swarm): every vehicle in one call, beside a reference Stepper each.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import time

import numpy as np

from app.bench.measure import Figure
from app.experiments.basins import basin_map, check_mappable
from app.experiments.targets import BasinError
from app.scenario.build import run_for
from app.scenario.builtins import BUILTINS
from app.server import start
from dynamics import compiled, controller
from dynamics.batch import ReferenceBatch
from dynamics.simulate import LIVE_DT, Stepper

LIVE_TARGET = 10_000.0
BATCH_TARGET = 40e6
"""Vehicle-steps a second the issue asks on the built-ins without curves (20 M with them)."""
CURVE_BATCH_TARGET = 20e6
FLEET_TARGETS = {"crossing": 2_000.0, "swarm": 100.0}
"""× real time the issue asks of the fleets (five vehicles; twenty)."""


def _written() -> list[str]:
    return [
        n
        for n, s in BUILTINS.items()
        if not s.others and compiled.law_for(s.vehicle, s.strategy_object()) is not None
    ]


def _live_rate(name: str, kind: str, engine: str, seconds: float, repeats: int) -> float:
    """× real time of one Stepper over ``seconds`` of simulated time (median of repeats)."""
    s = BUILTINS[name].with_vehicle_kind(kind)
    rates = []
    for _ in range(repeats):
        st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), LIVE_DT, engine=engine)
        steps = round(seconds / LIVE_DT)
        t0 = time.perf_counter()
        for _ in range(steps // 100):
            st.step(100)
        rates.append(seconds / (time.perf_counter() - t0))
    return statistics.median(rates)


def live(quick: bool) -> list[Figure]:
    compiled.prepare()
    seconds, repeats = (20.0, 3) if quick else (60.0, 5)
    out = []
    for name in _written():
        for kind in ("disk", "robot"):
            fast = _live_rate(name, kind, "compiled", seconds, repeats)
            base = _live_rate(name, kind, "reference", min(seconds, 10.0), 3)
            out.append(
                Figure(
                    f"live {name}, {kind}, compiled loop",
                    fast,
                    "x real time",
                    f">= {LIVE_TARGET:,.0f}",
                    fast >= LIVE_TARGET,
                    base,
                    "the reference (its controller's accelerations, RK4 on D in Python), same run",
                )
            )
    return out


def _starts(name: str, kind: str, n: int) -> tuple:
    s = BUILTINS[name].with_vehicle_kind(kind)
    rng = np.random.default_rng(0)
    y0 = np.tile(s.initial_state(), (n, 1))
    y0[:, 0] += rng.uniform(-4, 4, n)
    y0[:, 1] += rng.uniform(-4, 4, n)
    return s, y0


def batch(quick: bool) -> list[Figure]:
    compiled.prepare()
    n, steps = 10_000, (200 if quick else 1000)
    out = []
    for name in _written():
        rates = {}
        for kind in ("disk", "robot"):
            s, y0 = _starts(name, kind, n)
            law = compiled.law_for(s.vehicle, s.strategy_object())
            assert law is not None  # _written() holds only these
            eng = compiled.Engine(s.vehicle, law, y0, LIVE_DT)
            eng.advance(10)  # the threads up
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                eng.advance(steps)
                times.append(time.perf_counter() - t0)
            rates[kind] = n * steps / statistics.median(times)
        s, y0 = _starts(name, "disk", 10)
        reference = ReferenceBatch(s.vehicle, s.strategy_object(), y0, LIVE_DT)
        t0 = time.perf_counter()
        reference.advance(20, np.arange(10))
        base = 10 * 20 / (time.perf_counter() - t0)
        disk = rates["disk"]
        curves = any(t.kind.startswith("curve") for t in s.terms) or s.strategy.kind in (
            "follow",
            "navigate",
        )
        target = CURVE_BATCH_TARGET if curves else BATCH_TARGET
        out.append(
            Figure(
                f"batch {name}, disk, 10,000, compiled",
                disk / 1e6,
                "M steps/s",
                f">= {target / 1e6:.0f}",
                disk >= target,
                base / 1e6,
                "the reference, 10 of the same starts, same run",
            )
        )
        out.append(
            Figure(
                f"batch {name}, robot, 10,000, compiled",
                rates["robot"] / 1e6,
                "M steps/s",
                ">= disk/2",
                rates["robot"] >= 0.5 * disk,
                disk / 1e6,
                "the disk's compiled figure beside it",
            )
        )
    return out


def basins(quick: bool) -> list[Figure]:
    compiled.prepare()
    n = 50 if quick else 100
    out = []
    for name in _written():
        s = BUILTINS[name]
        try:  # the map's own test of what it can measure against (a goal, a line, any path)
            check_mappable(s)
        except BasinError:
            continue
        for kind in ("disk", "robot"):
            sk = s.with_vehicle_kind(kind)
            t0 = time.perf_counter()
            m = basin_map(sk, n=n, t_end=60.0)
            seconds = time.perf_counter() - t0
            y0 = np.tile(sk.initial_state(), (5, 1))
            reference = ReferenceBatch(sk.vehicle, sk.strategy_object(), y0, LIVE_DT)
            t1 = time.perf_counter()
            reference.advance(20, np.arange(5))
            ref_rate = 5 * 20 / (time.perf_counter() - t1)
            out.append(
                Figure(
                    f"basin map {name}, {kind}, {n}² x 60 s, compiled",
                    seconds,
                    "s",
                    "<= 3",
                    seconds <= 3.0,
                    m.disk_steps / ref_rate,
                    "the reference, its rate on 5 starts times the map's vehicle-steps",
                    f"{m.disk_steps / 1e6:.0f} M vehicle-steps ({m.disk_steps / seconds / 1e6:.1f}"
                    " M/s)",
                )
            )
    return out


def compile_times(quick: bool) -> list[Figure]:
    """A fresh process that makes the kernels ready: with their cache emptied (the two halves
    compiled at once in child processes; beside it, the same kernels all in one process, one
    after the other, as a first start compiled them before session 18), and again with the
    cache."""
    here = compiled.cache_dir()
    aside = here.parent / f"aside-{here.name}"  # (not loop-*: a build removes other loop-*)
    timed = "import time; t = time.perf_counter(); {}; print(time.perf_counter() - t)"
    code = timed.format("from dynamics import compiled; compiled.prepare()")
    serial = timed.format("from dynamics import compiled; compiled.build_part('all')")
    base = timed.format("import dynamics.simulate")

    def fresh(src: str) -> float:
        done = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True)
        return float(done.stdout.strip().splitlines()[-1])

    def cold(src: str) -> float:
        shutil.rmtree(here, ignore_errors=True)
        return fresh(src)

    try:
        if here.exists():
            here.rename(aside)
        one_process = cold(serial)
        apart = cold(code)
        warm = statistics.median(fresh(code) for _ in range(3))
        plain = statistics.median(fresh(base) for _ in range(3))
    finally:
        if aside.exists():
            shutil.rmtree(here, ignore_errors=True)
            aside.rename(here)
    return [
        Figure(
            "compile the loop, cold (no cache)",
            apart,
            "s",
            "<= 20",
            apart <= 20.0,
            one_process,
            "the same kernels all in one process, one after the other, same run",
        ),
        Figure(
            "load the loop, warm (numba's cache)",
            warm,
            "s",
            "<= 1 extra",
            warm - plain <= 1.0,
            plain,
            "importing the simulation alone, a fresh process",
        ),
    ]


def _fleet_rate(name: str, kind: str, engine: str, seconds: float) -> float:
    """× real time of a fleet stepped in calls of 100 steps (as the app's frames do)."""
    s = BUILTINS[name].with_vehicle_kind(kind)
    was, controller.ENGINE = controller.ENGINE, engine
    try:
        _, fleet = run_for(s, s.strategy_object(), s.initial_state())
    finally:
        controller.ENGINE = was
    assert fleet is not None
    t0 = time.perf_counter()
    for _ in range(round(seconds / LIVE_DT) // 100):
        fleet.step(100)
    return seconds / (time.perf_counter() - t0)


def fleets(quick: bool) -> list[Figure]:
    """The fleets: every vehicle in one call of the compiled loop, beside a Stepper each."""
    compiled.prepare()
    out = []
    for name, target in FLEET_TARGETS.items():
        for kind in ("disk", "robot"):
            fast = statistics.median(
                _fleet_rate(name, kind, "compiled", 20.0 if quick else 60.0) for _ in range(3)
            )
            base = _fleet_rate(name, kind, "reference", 2.0 if quick else 5.0)
            out.append(
                Figure(
                    f"fleet {name} ({len(BUILTINS[name].others) + 1} {kind}s), compiled loop",
                    fast,
                    "x real time",
                    f">= {target:,.0f}",
                    fast >= target,
                    base,
                    "a reference Stepper each, barriers moved between steps, same run",
                )
            )
    return out


def live_basins(quick: bool) -> list[Figure]:
    """The Basins tab's Live switch on a real app: seconds from an edit (a click's bump) to
    the map of the scenario as edited on the surface, 50² starts over the scenario's duration."""
    out = []
    for name in ("park", "demo", "keep-out"):
        app = start(BUILTINS[name], port=0, resolution=64, wait_for_browser=False)
        st = app.state
        try:
            st.live_basins.set(True)
            _wait(lambda st=st: st.basin is not None and st.basin_current)
            st.live_basins.latency.clear()
            rng = np.random.default_rng(0)
            g = st.display.grid
            for _ in range(2 if quick else 5):
                st.add_obstacle(
                    float(rng.uniform(g.x_min, g.x_max)), float(rng.uniform(g.y_min, g.y_max))
                )
                _wait(lambda st=st: st.basin_current)
            lat = sorted(st.live_basins.latency)
        finally:
            app.stop()
        p95 = lat[min(len(lat) - 1, round(0.95 * (len(lat) - 1)))]
        out.append(
            Figure(
                f"live basin map {name}, 50² x {BUILTINS[name].duration:g} s, edit -> map p95",
                p95,
                "s",
                "<= 2",
                p95 <= 2.0,
                note=f"median {statistics.median(lat):.2f} s over {len(lat)} edits (a bump each)",
            )
        )
    return out


def _wait(cond, timeout: float = 600.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise TimeoutError("the live basin map did not arrive")
        time.sleep(0.05)
