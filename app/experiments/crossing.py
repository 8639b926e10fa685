"""``virtual-surfaces sweep crossing``: several vehicles whose straight paths all cross, each
seeing the others as keep-out barriers: the closest approach between any two, over many
random versions."""

from __future__ import annotations

import math

import numpy as np

from app.experiments.pool import run_pool
from dynamics.control import Gains
from dynamics.fleet import Fleet, Separation
from dynamics.integrate import BlowUpError
from dynamics.strategies import Descent
from dynamics.vehicles import RollingDisk
from surfaces import GoalBowl, Surface
from surfaces.moving import MovingBarriers

CROSSING_GAINS = Gains(K_star=6.0, a=2.0, saturation="norm")
CROSSING_SEPARATION = (2.5, 3.0, 1.0)
"""(radius, width, strength) of the keep-out barrier around each vehicle (centre distance)."""


def crossing_members(rng, vehicles: int = 5, radius: float = 10.0):
    """Vehicles on a circle, each bound for the far side: every straight path crosses the rest.

    Start angles 2πk/n jittered by ±0.25 rad, radii 10 ± 1, goals opposite (jittered too),
    headings uniform. Each descends a bowl at its goal (slope at most 2) with τ* of (6.4.2),
    K* = 6, a = 2, norm saturation; the others' keep-out barriers are in its V*.
    """
    disk = RollingDisk()
    members = []
    base = rng.uniform(0, 2 * np.pi)
    for k in range(vehicles):
        a = base + 2 * np.pi * k / vehicles + rng.uniform(-0.25, 0.25)
        r0, r1 = radius + rng.uniform(-1, 1), radius + rng.uniform(-1, 1)
        b = a + np.pi + rng.uniform(-0.25, 0.25)
        x_f, y_f = r1 * math.cos(b), r1 * math.sin(b)
        surface = Surface((GoalBowl(x_f, y_f, 1.0, 2.0),))
        y0 = np.zeros(8)
        y0[0], y0[1], y0[2] = r0 * math.cos(a), r0 * math.sin(a), rng.uniform(-np.pi, np.pi)
        members.append((disk, Descent(surface, CROSSING_GAINS), y0, (x_f, y_f)))
    return members


def crossing_run(args) -> dict:
    seed, vehicles, t_end, tol = args
    rng = np.random.default_rng(seed)
    members = crossing_members(rng, vehicles)
    fleet = Fleet(
        [m[:3] for m in members], MovingBarriers, separation=Separation(*CROSSING_SEPARATION)
    )
    try:
        fleet.step(round(t_end / fleet.dt))
        error = None
    except BlowUpError as exc:
        error = str(exc)
    P = fleet.positions()
    dist = [math.hypot(P[i, 0] - m[3][0], P[i, 1] - m[3][1]) for i, m in enumerate(members)]
    return {
        "seed": seed,
        "closest": fleet.closest,
        "reached": sum(d <= tol for d in dist),
        "worst_final_distance": max(dist),
        "error": error,
    }


def crossing(
    versions: int = 100,
    vehicles: int = 5,
    t_end: float = 120.0,
    tol: float = 0.05,
    jobs: int = 2,
    progress=None,
) -> dict:
    """Closest approach between any two vehicles over ``versions`` random crossings."""
    tasks = [(seed, vehicles, t_end, tol) for seed in range(versions)]
    runs = run_pool(crossing_run, tasks, jobs, progress)
    closest = [r["closest"] for r in runs]
    return {
        "versions": versions,
        "vehicles": vehicles,
        "t_end": t_end,
        "separation_radius": CROSSING_SEPARATION[0],
        "closest_approach": min(closest),
        "closest_approach_median": float(np.median(closest)),
        "all_reached": sum(r["reached"] == vehicles for r in runs),
        "vehicles_reached": sum(r["reached"] for r in runs),
        "errors": [r for r in runs if r["error"]],
        "worst_seed": min(runs, key=lambda r: r["closest"])["seed"],
        "runs": runs,
    }


def crossing_table(out: dict) -> str:
    n, v = out["versions"], out["vehicles"]
    return "\n".join(
        [
            f"{n} random crossings of {v} vehicles, {out['t_end']:g} s each (keep-out radius "
            f"{out['separation_radius']:g} around every vehicle):",
            f"  closest approach between any two vehicles: {out['closest_approach']:.3f} "
            f"(median over versions {out['closest_approach_median']:.3f}; "
            f"seed {out['worst_seed']})",
            f"  versions where every vehicle reached its goal (within 0.05): "
            f"{out['all_reached']}/{n}; vehicles that did: {out['vehicles_reached']}/{n * v}",
            f"  runs that blew up: {len(out['errors'])}",
        ]
    )
