"""``virtual-surfaces sweep random-parking``: how often a parking strategy stops at the goal pose.

From N random starts (x, y uniform in [−10, 10], θ uniform, at rest) to random goals (x_f, y_f
uniform in [−5, 5], θ_f uniform), each run with the accurate integrator to t_end: a run succeeds
when it ends within ``tol_pos`` of the goal position and ``tol_angle`` of θ_f (mod 2π). Its
settling time is the last time it was outside those bounds. The same draws are used for every
strategy and every variant (J_spin, m, J_roll each scaled by 0.5 and 2, the strategy not retuned),
so the rates sit side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from app.experiments.pool import run_pool
from app.scenario.model import OrientSettleSpec, ParkSpec, Scenario
from dynamics.control import Gains
from dynamics.integrate import BlowUpError
from dynamics.simulate import simulate
from dynamics.strategies import wrap_angle
from dynamics.vehicles import RollingDisk

STRATEGIES: dict[str, ParkSpec | OrientSettleSpec] = {
    "park": ParkSpec(),
    "park-speed-limited": ParkSpec(max_speed=1.5),
    "orient-settle": OrientSettleSpec(0.0, 0.0, 0.0, 0.05, Gains(6.0, 2.0), Gains(0.0, 2.0)),
}
"""Strategies the sweep can run (goal fields are replaced by each draw's goal)."""

VARIANTS = {
    "nominal": {},
    "J_spin x0.5": {"J_spin": 0.5},
    "J_spin x2": {"J_spin": 2.0},
    "m x0.5": {"m": 0.5},
    "m x2": {"m": 2.0},
    "J_roll x0.5": {"J_roll": 0.5},
    "J_roll x2": {"J_roll": 2.0},
}


@dataclass(frozen=True)
class Draw:
    start: tuple[float, float, float]
    goal: tuple[float, float, float]


def draws(n: int, seed: int = 0) -> list[Draw]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x, y = rng.uniform(-10, 10, 2)
        th = rng.uniform(-math.pi, math.pi)
        xf, yf = rng.uniform(-5, 5, 2)
        tf = rng.uniform(-math.pi, math.pi)
        out.append(Draw((float(x), float(y), float(th)), (float(xf), float(yf), float(tf))))
    return out


def _scenario(strategy: str, variant: str, d: Draw) -> Scenario:
    base = RollingDisk()
    scale = VARIANTS[variant]
    disk = replace(base, **{k: getattr(base, k) * v for k, v in scale.items()})
    xf, yf, tf = d.goal
    spec = replace(STRATEGIES[strategy], x_f=xf, y_f=yf, theta_f=tf)
    x, y, th = d.start
    start = (("x", x), ("y", y), ("theta", th), ("phi", 0.0), ("thetadot", 0.0), ("phidot", 0.0))
    return Scenario("sweep", "", disk, start, spec, ())


def run_one(args) -> dict:
    strategy, variant, d, t_end, tol_pos, tol_angle = args
    s = _scenario(strategy, variant, d)
    try:
        tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), t_end, 0.02)
    except BlowUpError as exc:
        return {
            "success": False,
            "settle": math.inf,
            "final_distance": math.inf,
            "final_angle": math.inf,
            "peak_speed": math.inf,
            "peak_torque": math.inf,
            "error": str(exc),
        }
    xf, yf, tf = d.goal
    dist = np.hypot(tr.q[:, 0] - xf, tr.q[:, 1] - yf)
    ang = np.abs(wrap_angle(tr.q[:, 2] - tf))
    inside = (dist < tol_pos) & (ang < tol_angle)
    outside = np.flatnonzero(~inside)
    success = bool(inside[-1])
    settle = (
        float(tr.t[outside[-1] + 1]) if success and len(outside) else (0.0 if success else math.inf)
    )
    return {
        "success": success,
        "settle": settle,
        "final_distance": float(dist[-1]),
        "final_angle": float(ang[-1]),
        "peak_speed": float(np.hypot(tr.qdot[:, 0], tr.qdot[:, 1]).max()),
        "peak_torque": float(np.abs(tr.tau).max()),
    }


def summarize(results: list[dict]) -> dict:
    ok = [r for r in results if r["success"]]
    settle = np.array([r["settle"] for r in results])
    return {
        "runs": len(results),
        "successes": len(ok),
        "rate": len(ok) / len(results) if results else 0.0,
        # nearest-rank percentiles: a failed run counts as an infinite settling time
        "settle_p50": float(np.percentile(settle, 50, method="higher"))
        if len(settle)
        else math.nan,
        "settle_p95": float(np.percentile(settle, 95, method="higher"))
        if len(settle)
        else math.nan,
        "peak_speed": max((r["peak_speed"] for r in results), default=math.nan),
        "peak_torque": max((r["peak_torque"] for r in results), default=math.nan),
        "median_final_distance": float(np.median([r["final_distance"] for r in results])),
        "failures": [i for i, r in enumerate(results) if not r["success"]][:20],
    }


def sweep(
    strategies,
    variants,
    n: int,
    seed: int,
    t_end: float,
    tol_pos: float,
    tol_angle: float,
    jobs: int = 2,
    progress=None,
) -> dict:
    """Run every (strategy, variant) on the same N draws; return nested summaries."""
    ds = draws(n, seed)
    tasks = [(s, v, d, t_end, tol_pos, tol_angle) for s in strategies for v in variants for d in ds]
    results = run_pool(run_one, tasks, jobs, progress, chunksize=8)
    out: dict = {
        "starts": n,
        "seed": seed,
        "t_end": t_end,
        "tol_pos": tol_pos,
        "tol_angle": tol_angle,
        "results": {},
    }
    k = 0
    for s in strategies:
        out["results"][s] = {}
        for v in variants:
            out["results"][s][v] = summarize(results[k : k + n])
            k += n
    return out


def table(out: dict) -> str:
    lines = [
        f"{out['starts']} random starts (x, y in [-10, 10], theta uniform, at rest) to random "
        f"goals (x_f, y_f in [-5, 5], theta_f uniform); success = within {out['tol_pos']:g} and "
        f"{out['tol_angle']:g} rad at t = {out['t_end']:g} s",
        f"{'strategy':<20} {'variant':<12} {'success':>14} {'settle p50':>11} {'p95':>7} "
        f"{'peak speed':>11} {'peak |tau|':>11}",
    ]
    for s, per in out["results"].items():
        for v, r in per.items():
            lines.append(
                f"{s:<20} {v:<12} {r['successes']:>5}/{r['runs']:<4} {100 * r['rate']:5.1f}% "
                f"{r['settle_p50']:>10.2f}s {r['settle_p95']:>6.2f}s {r['peak_speed']:>11.3g} "
                f"{r['peak_torque']:>11.3g}"
            )
    return "\n".join(lines)
