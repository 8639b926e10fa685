"""``virtual-surfaces sweep random-obstacles``: navigate against plain descent on random fields
of keep-out disks that block the straight route: entries into any disk, and goals reached."""

from __future__ import annotations

import math

import numpy as np

from app.experiments.pool import run_pool
from app.scenario.model import DescentSpec, NavigateSpec, Scenario
from dynamics.control import Gains
from dynamics.integrate import BlowUpError
from dynamics.simulate import Stepper
from dynamics.vehicles import RollingDisk
from surfaces import BarrierObstacle, GoalBowl


def obstacle_field(rng) -> tuple[tuple, tuple, list]:
    """Start (−12, ·), goal (12, ·), 5 to 20 keep-out disks (radii 0.5 to 1.5), the first third of
    them on the straight route from start to goal (within half a radius of it), none overlapping."""
    ys, yg = rng.uniform(-2, 2, 2)
    s, g = np.array([-12.0, ys]), np.array([12.0, yg])
    u = (g - s) / np.linalg.norm(g - s)
    normal = np.array([-u[1], u[0]])
    n = int(rng.integers(5, 21))
    obs: list = []
    for _ in range(4000):
        if len(obs) == n:
            break
        R = rng.uniform(0.5, 1.5)
        if len(obs) < max(2, n // 3):  # in the way
            c = s + rng.uniform(0.15, 0.85) * (g - s) + rng.uniform(-0.5 * R, 0.5 * R) * normal
        else:
            c = s + rng.uniform(0.05, 0.95) * (g - s) + rng.uniform(-5, 5) * normal
        if np.linalg.norm(c - s) < R + 2 or np.linalg.norm(c - g) < R + 2:
            continue
        if any(np.hypot(c[0] - o.x_o, c[1] - o.y_o) < R + o.radius + 0.6 for o in obs):
            continue
        obs.append(BarrierObstacle(float(c[0]), float(c[1]), float(R)))
    return (float(s[0]), float(s[1])), (float(g[0]), float(g[1])), obs


OBSTACLE_VARIANTS = {"nominal": (1.0, 0.0), "drive x2": (2.0, 0.0), "start speed 3": (1.0, 3.0)}


def obstacle_run(args) -> dict:
    """One field: zero entries into any keep-out disk? reached the goal within 0.05 by 120 s?"""
    seed, strategy, variant = args
    rng = np.random.default_rng(seed)
    (sx, sy), (gx, gy), obs = obstacle_field(rng)
    theta = float(rng.uniform(-math.pi, math.pi))
    drive, speed = OBSTACLE_VARIANTS[variant]
    start = (
        ("x", sx),
        ("y", sy),
        ("theta", theta),
        ("phi", 0.0),
        ("thetadot", 0.0),
        ("phidot", 0.0),
    )
    if strategy == "navigate":
        s = Scenario("o", "", RollingDisk(), start, NavigateSpec(gx, gy, c=drive), tuple(obs))
    else:  # plain descent on a cone of slope `drive` toward the goal
        cone = GoalBowl(gx, gy, 1.0, max_slope=drive)
        s = Scenario("o", "", RollingDisk(), start, DescentSpec(Gains(6.0, 2.0)), (cone, *obs))
    y = s.initial_state()
    y[4], y[5], y[7] = speed * math.cos(theta), speed * math.sin(theta), speed
    st = Stepper(s.vehicle, s.strategy_object(), y, dt=0.005)
    clearance, reached = math.inf, None
    try:
        for _ in range(120 * 20):
            st.step(10)
            for o in obs:
                clearance = min(clearance, math.hypot(st.y[0] - o.x_o, st.y[1] - o.y_o) - o.radius)
            if (
                math.hypot(st.y[0] - gx, st.y[1] - gy) < 0.05
                and math.hypot(st.y[4], st.y[5]) < 0.01
            ):
                reached = st.t
                break
    except BlowUpError as exc:
        return {
            "seed": seed,
            "entered": False,
            "reached": False,
            "clearance": clearance,
            "error": str(exc),
            "obstacles": len(obs),
        }
    return {
        "seed": seed,
        "entered": clearance <= 0.0,
        "reached": reached is not None,
        "time": reached,
        "clearance": clearance,
        "obstacles": len(obs),
        "final": [float(st.y[0]), float(st.y[1])],
    }


def random_obstacles(fields: int, strategies, jobs: int = 2, progress=None) -> dict:
    tasks = [(seed, s, v) for s in strategies for v in OBSTACLE_VARIANTS for seed in range(fields)]
    results = run_pool(obstacle_run, tasks, max(1, jobs), progress, chunksize=4)
    out: dict = {"fields": fields, "results": {}}
    k = 0
    for s in strategies:
        out["results"][s] = {}
        for v in OBSTACLE_VARIANTS:
            rs = results[k : k + fields]
            k += fields
            out["results"][s][v] = {
                "entries": sum(r["entered"] for r in rs),
                "reached": sum(r["reached"] for r in rs),
                "rate": sum(r["reached"] for r in rs) / fields,
                "min_clearance": min(r["clearance"] for r in rs),
                "failures": [
                    {"seed": r["seed"], "final": r.get("final"), "obstacles": r["obstacles"]}
                    for r in rs
                    if not r["reached"]
                ][:20],
            }
    return out


def obstacles_table(out: dict) -> str:
    lines = [
        f"{out['fields']} random fields (5 to 20 keep-out disks, radii 0.5 to 1.5, the straight "
        "route crossing them); reach = within 0.05 of the goal and stopped by t = 120 s",
        f"{'strategy':<10} {'variant':<14} {'entries':>8} {'reached':>12} {'min clearance':>14}",
    ]
    for s, per in out["results"].items():
        for v, r in per.items():
            lines.append(
                f"{s:<10} {v:<14} {r['entries']:>8} {r['reached']:>5}/{out['fields']:<4}"
                f"{100 * r['rate']:5.1f}% {r['min_clearance']:>9.3f}"
            )
        for v, r in per.items():
            if r["failures"]:
                seeds = ", ".join(str(f["seed"]) for f in r["failures"][:10])
                lines.append(f"  {s} {v}: failed fields (seeds) {seeds}")
    return "\n".join(lines)
