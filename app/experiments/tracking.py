"""``virtual-surfaces sweep path-tracking``: how closely the follow strategy tracks paths.

A sine (PT-2), a circle and a figure eight, each at speeds 0.3 and 1 and with J_spin scaled by
0.5 and 2: the steady maximum distance from the path over the last full lap, against a target;
and the report's own law on a straight line at 22.5 degrees under both saturations.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.experiments.pool import run_pool
from app.scenario.builtins import lemniscate
from app.scenario.model import FollowSpec, Scenario
from dynamics.control import Gains
from dynamics.simulate import Stepper, simulate
from dynamics.strategies import Descent
from dynamics.vehicles import RollingDisk
from surfaces import CurveDrive, CurveTrough, Drive, LineTrough, Surface


def paths() -> dict:
    """The paths tracked: name -> (waypoints, closed)."""
    circle = tuple(
        (5.0 * math.cos(2 * math.pi * k / 16), 5.0 * math.sin(2 * math.pi * k / 16))
        for k in range(16)
    )
    sine = tuple((float(x), math.sin(x)) for x in np.linspace(0.0, 8 * math.pi, 65))
    return {
        "sine (PT-2)": (sine, False),
        "circle r=5": (circle, True),
        "figure eight (half-width 6)": (lemniscate(6.0), True),
    }


def track_one(args) -> dict:
    """Steady maximum distance from the path over the last full lap (sine: last period)."""
    (waypoints, closed), speed, J_spin = args
    disk = RollingDisk(J_spin=J_spin)
    spec = FollowSpec()
    c = spec.a * speed / disk.rho**2  # terminal speed on the drive's slope c is ρ²c/a
    trough = CurveTrough(waypoints, closed=closed)
    s = Scenario("track", "", disk, (), spec, (trough, CurveDrive(waypoints, closed=closed, c=c)))
    curve = trough.curve
    x0, y0 = waypoints[1]
    tx, ty, _, _, _ = curve.frame_at(x0, y0)
    y = np.array([x0, y0, math.atan2(ty, tx), 0, 0, 0, 0, 0.0])
    st = Stepper(disk, s.strategy_object(), y, dt=0.005)
    lap = curve.length / speed if closed else 2 * math.pi * math.hypot(1, 1) / speed
    t_end = 3 * lap if closed else 0.75 * curve.length / speed
    dist, pos = [], []
    for _ in range(int(t_end / 0.02)):
        st.step(4)
        cx, cy, _, _, _ = curve.closest_at(st.y[0], st.y[1])
        dist.append(math.hypot(st.y[0] - cx, st.y[1] - cy))
        pos.append(st.y[:2].copy())
    k = int(lap / 0.02)
    last = np.array(pos[-k:])
    travelled = float(np.linalg.norm(np.diff(last, axis=0), axis=1).sum())
    return {"max_distance": float(max(dist[-k:])), "mean_speed": travelled / (0.02 * (k - 1))}


def slanted_line(saturation: str, speed: float = 1.0, angle_deg: float = 22.5) -> dict:
    """The report's law on a line at 22.5°: the steady offset from the line, per saturation."""
    b = math.radians(angle_deg)
    line = LineTrough(0.0, 0.0, b)
    surface = Surface((line, Drive(2.0 * speed, b)))
    y0 = np.array([0, 0, b, 0, 0, 0, 0, 0.0])
    tr = simulate(RollingDisk(), Descent(surface, Gains(6.0, 2.0, saturation)), y0, 60.0, 0.05)
    n = line.signed_distance(tr.q[:, 0], tr.q[:, 1])
    return {
        "steady_offset": float(np.abs(n[tr.t > 40]).max()),
        "speed": float(np.hypot(*tr.qdot[-1, :2])),
    }


def path_tracking(jobs: int = 2, progress=None) -> dict:
    tasks, keys = [], []
    for name, path in paths().items():
        for speed in (0.3, 1.0):
            for J_spin in (1.0, 0.5, 2.0):
                tasks.append((path, speed, J_spin))
                keys.append((name, speed, J_spin))
    results = run_pool(track_one, tasks, max(1, jobs), progress)
    out: dict[str, Any] = {"paths": [], "slanted_line": {}}
    for (name, speed, J_spin), r in zip(keys, results, strict=True):
        target = 0.01 if speed == 0.3 else 0.03
        out["paths"].append(
            {
                "path": name,
                "speed": speed,
                "J_spin": J_spin,
                "target": target,
                **r,
                "met": r["max_distance"] <= target,
            }
        )
    for sat in ("componentwise", "norm"):
        out["slanted_line"][sat] = slanted_line(sat)
    return out


def tracking_table(out: dict) -> str:
    lines = [
        "follow strategy: steady maximum distance from the path over the last full lap",
        f"{'path':<28} {'speed':>5} {'J_spin':>6} {'max dist':>9} {'target':>7} "
        f"{'mean speed':>10}  met",
    ]
    for r in out["paths"]:
        lines.append(
            f"{r['path']:<28} {r['speed']:>5.1f} {r['J_spin']:>6.1f} "
            f"{r['max_distance']:>9.4f} {r['target']:>7.2f} {r['mean_speed']:>10.3f}  "
            f"{'yes' if r['met'] else 'NO'}"
        )
    lines.append("report's law on a straight line at 22.5 degrees, speed 1 (steady offset):")
    for sat, r in out["slanted_line"].items():
        lines.append(
            f"  saturation {sat:<14} offset {r['steady_offset']:.4f}  speed {r['speed']:.3f}"
        )
    return "\n".join(lines)
