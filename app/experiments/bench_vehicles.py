"""Benchmarks of the live loop on the built-ins: the disk on paths, the robot, the fleet; each
beside the same work done the slower way (a global closest-point search; the generic engine)."""

from __future__ import annotations

import os

import numpy as np

from app.experiments.basins import basin_map
from app.experiments.bench_engine import live_cost
from app.experiments.measure import Figure, per_call
from app.scenario.build import run_for
from app.scenario.builtins import BUILTINS
from dynamics.simulate import LIVE_DT
from surfaces.curve import Curve

PATH_BUILTINS = ("demo", "figure-eight", "keep-out")


def live_paths(repeats: int, steps: int) -> list[Figure]:
    """The disk on the built-ins that follow paths: the one-point closest point warm-started
    (:meth:`surfaces.curve.Curve._start_u`), beside the global search at every call."""
    out = []
    for name in PATH_BUILTINS:
        s = BUILTINS[name]
        warm = live_cost(s, repeats, steps)
        Curve.warm_start = False
        try:
            cold = live_cost(s, repeats, steps)
        finally:
            Curve.warm_start = True
        rt = LIVE_DT / warm
        out.append(
            Figure(
                f"live, disk on {name} (path)",
                rt,
                "x real time",
                ">= 1000",
                rt >= 1000,
                LIVE_DT / cold,
                "global closest-point search at every call",
                f"{warm * 1e6:.1f} us/step",
            )
        )
    return out


ROBOT_BUILTINS = ("line", "demo", "figure-eight", "keep-out", "park", "bowl")


def _stepper_cost(scenario, repeats: int, steps: int, generic: bool = False) -> float:
    """Seconds per step of the scenario's live loop (every vehicle); ``generic``: the numpy RK4
    of the engine's rates with P_D after each step, for every vehicle (the baseline)."""
    stepper, fleet = run_for(scenario, scenario.strategy_object(), scenario.initial_state())
    members = fleet.steppers if fleet is not None else [stepper]
    if generic:
        for st in members:
            st.use_generic()
    advance = fleet.step if fleet is not None else stepper.step
    advance(10)
    return float(np.median(per_call(lambda: advance(steps), 1, repeats))) / steps


def live_robot(repeats: int, steps: int) -> list[Figure]:
    """The robot's plain-float closed loop (:class:`dynamics.fastloop.RobotLoop`) on built-ins,
    beside the generic engine's path (matching solved numerically, numpy RK4, P_D)."""
    out = []
    for name in ROBOT_BUILTINS:
        s = BUILTINS[name].with_vehicle_kind("robot")
        fast = _stepper_cost(s, repeats, steps)
        slow = _stepper_cost(s, repeats, max(20, steps // 20), generic=True)
        rt = LIVE_DT / fast
        target = 1000 if name == "line" else 500
        out.append(
            Figure(
                f"live, robot on {name}",
                rt,
                "x real time",
                f">= {target}",
                rt >= target,
                LIVE_DT / slow,
                "generic engine: matching solved, numpy RK4 + P_D",
                f"{fast * 1e6:.1f} us/step",
            )
        )
    return out


def live_fleet(repeats: int, steps: int) -> list[Figure]:
    """``crossing``: five vehicles and a mover, with disks and with robots."""
    out = []
    for kind, target in (("disk", 200), ("robot", 100)):
        s = BUILTINS["crossing"].with_vehicle_kind(kind)
        fast = _stepper_cost(s, repeats, steps)
        slow = _stepper_cost(s, repeats, max(10, steps // 20), generic=True)
        rt = LIVE_DT / fast
        out.append(
            Figure(
                f"live, crossing, five {kind}s and a mover",
                rt,
                "x real time",
                f">= {target}",
                rt >= target,
                LIVE_DT / slow,
                "generic engine for every vehicle",
                f"{fast * 1e6:.1f} us/step for all five",
            )
        )
    return out


def basin_paths(quick: bool) -> list[Figure]:
    """Basin maps of the built-ins that follow paths (n x n starts, 60 s, on every core; quick:
    the demo's alone, 20 x 20 for 20 s),
    beside the global closest-point search at every stage in one process (its rate measured
    on fewer starts over the same time, and scaled to the map's disk-steps)."""
    n, n_base, t_end = (20, 6, 20.0) if quick else (100, 20, 60.0)
    jobs = os.cpu_count() or 1
    out = []
    for name in PATH_BUILTINS[:1] if quick else PATH_BUILTINS:
        s = BUILTINS[name]
        m = basin_map(s, n, t_end=t_end, jobs=jobs)
        Curve.warm_start = False
        try:
            base = basin_map(s, n_base, t_end=t_end)
        finally:
            Curve.warm_start = True
        base_seconds = m.disk_steps / (base.disk_steps / base.seconds)
        out.append(
            Figure(
                f"basin map, {name}, {n} x {n} starts, {t_end:g} s, {jobs} processes",
                m.seconds,
                "s",
                "<= 30" if n == 100 else "reported",
                m.seconds <= 30 if n == 100 else None,
                base_seconds,
                f"global closest-point search at every stage, one process ({n_base}^2 starts)",
                f"{m.disk_steps / 1e6:.0f} M disk-steps ({m.disk_steps / m.seconds / 1e6:.2f} M/s);"
                f" reached {int(m.reached.sum())}/{m.distance.size}",
            )
        )
    return out
