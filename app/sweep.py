"""`virtual-surfaces sweep random-parking`: how often a parking strategy stops at the goal pose.

From N random starts (x, y uniform in [−10, 10], θ uniform, at rest) to random goals (x_f, y_f
uniform in [−5, 5], θ_f uniform), each run with the accurate integrator to t_end: a run succeeds
when it ends within ``tol_pos`` of the goal position and ``tol_angle`` of θ_f (mod 2π). Its
settling time is the last time it was outside those bounds. The same draws are used for every
strategy and every variant (J_spin, m, J_roll each scaled by 0.5 and 2, the strategy not retuned),
so the rates sit side by side.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from app.scenario import OrientSettleSpec, ParkSpec, Scenario
from dynamics.control import Gains
from dynamics.integrate import BlowUpError
from dynamics.simulate import simulate
from dynamics.strategies import wrap_angle
from dynamics.vehicles import RollingDisk

STRATEGIES = {
    "park": ParkSpec(),
    "park-speed-limited": ParkSpec(max_speed=1.5),
    "orient-settle": OrientSettleSpec(0.0, 0.0, 0.0, 0.05, Gains(6.0, 2.0), Gains(0.0, 2.0)),
}
"""Strategies the sweep can run (goal fields are replaced by each draw's goal)."""

VARIANTS = {
    "nominal": {},
    "J_spin x0.5": {"J_spin": 0.5}, "J_spin x2": {"J_spin": 2.0},
    "m x0.5": {"m": 0.5}, "m x2": {"m": 2.0},
    "J_roll x0.5": {"J_roll": 0.5}, "J_roll x2": {"J_roll": 2.0},
}  # fmt: skip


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
        return {"success": False, "settle": math.inf, "final_distance": math.inf,
                "final_angle": math.inf, "peak_speed": math.inf, "peak_torque": math.inf,
                "error": str(exc)}  # fmt: skip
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


def sweep(strategies, variants, n: int, seed: int, t_end: float, tol_pos: float,
          tol_angle: float, jobs: int = 2, progress=None) -> dict:  # fmt: skip
    """Run every (strategy, variant) on the same N draws; return nested summaries."""
    ds = draws(n, seed)
    tasks = [(s, v, d, t_end, tol_pos, tol_angle) for s in strategies for v in variants for d in ds]
    results: list[dict] = []
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for r in pool.map(run_one, tasks, chunksize=8):
                results.append(r)
                if progress:
                    progress()
    else:
        for t in tasks:
            results.append(run_one(t))
            if progress:
                progress()
    out: dict = {"starts": n, "seed": seed, "t_end": t_end, "tol_pos": tol_pos,
                 "tol_angle": tol_angle, "results": {}}  # fmt: skip
    k = 0
    for s in strategies:
        out["results"][s] = {}
        for v in variants:
            out["results"][s][v] = summarize(results[k : k + n])
            k += n
    return out


def to_json(out: dict):
    """The summary with infinities written as null (JSON has no infinity)."""
    if isinstance(out, dict):
        return {k: to_json(v) for k, v in out.items()}
    if isinstance(out, list):
        return [to_json(v) for v in out]
    if isinstance(out, float) and not math.isfinite(out):
        return None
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


# -- path tracking ---------------------------------------------------------------------------------


def _paths():
    from app.builtins import lemniscate

    circle = tuple((5.0 * math.cos(2 * math.pi * k / 16), 5.0 * math.sin(2 * math.pi * k / 16))
                   for k in range(16))  # fmt: skip
    sine = tuple((float(x), math.sin(x)) for x in np.linspace(0.0, 8 * math.pi, 65))
    return {"sine (PT-2)": (sine, False), "circle r=5": (circle, True),
            "figure eight (half-width 6)": (lemniscate(6.0), True)}  # fmt: skip


def track_one(args) -> dict:
    """Steady maximum distance from the path over the last full lap (sine: last period)."""
    from app.scenario import FollowSpec
    from dynamics.simulate import Stepper
    from surfaces import CurveDrive, CurveTrough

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
    from dynamics.strategies import Descent
    from surfaces import Drive, LineTrough, Surface

    b = math.radians(angle_deg)
    line = LineTrough(0.0, 0.0, b)
    surface = Surface((line, Drive(2.0 * speed, b)))
    y0 = np.array([0, 0, b, 0, 0, 0, 0, 0.0])
    tr = simulate(RollingDisk(), Descent(surface, Gains(6.0, 2.0, saturation)), y0, 60.0, 0.05)
    n = line.signed_distance(tr.q[:, 0], tr.q[:, 1])
    return {"steady_offset": float(np.abs(n[tr.t > 40]).max()),
            "speed": float(np.hypot(*tr.qdot[-1, :2]))}  # fmt: skip


def path_tracking(jobs: int = 2, progress=None) -> dict:
    paths = _paths()
    tasks, keys = [], []
    for name, path in paths.items():
        for speed in (0.3, 1.0):
            for J_spin in (1.0, 0.5, 2.0):
                tasks.append((path, speed, J_spin))
                keys.append((name, speed, J_spin))
    results = []
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for r in pool.map(track_one, tasks):
            results.append(r)
            if progress:
                progress()
    out = {"paths": [], "slanted_line": {}}
    for (name, speed, J_spin), r in zip(keys, results, strict=True):
        target = 0.01 if speed == 0.3 else 0.03
        out["paths"].append({"path": name, "speed": speed, "J_spin": J_spin, "target": target,
                             **r, "met": r["max_distance"] <= target})  # fmt: skip
    for sat in ("componentwise", "norm"):
        out["slanted_line"][sat] = slanted_line(sat)
    return out


def tracking_table(out: dict) -> str:
    lines = ["follow strategy: steady maximum distance from the path over the last full lap",
             f"{'path':<28} {'speed':>5} {'J_spin':>6} {'max dist':>9} {'target':>7} "
             f"{'mean speed':>10}  met"]  # fmt: skip
    for r in out["paths"]:
        lines.append(f"{r['path']:<28} {r['speed']:>5.1f} {r['J_spin']:>6.1f} "
                     f"{r['max_distance']:>9.4f} {r['target']:>7.2f} {r['mean_speed']:>10.3f}  "
                     f"{'yes' if r['met'] else 'NO'}")  # fmt: skip
    lines.append("report's law on a straight line at 22.5 degrees, speed 1 (steady offset):")
    for sat, r in out["slanted_line"].items():
        lines.append(
            f"  saturation {sat:<14} offset {r['steady_offset']:.4f}  speed {r['speed']:.3f}"
        )
    return "\n".join(lines)


# -- random obstacle fields ------------------------------------------------------------------------


def obstacle_field(rng) -> tuple[tuple, tuple, list]:
    """Start (−12, ·), goal (12, ·), 5 to 20 keep-out disks (radii 0.5 to 1.5), the first third of
    them on the straight route from start to goal (within half a radius of it), none overlapping."""
    from surfaces import BarrierObstacle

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
    from app.scenario import DescentSpec, NavigateSpec
    from dynamics.simulate import Stepper
    from surfaces import GoalBowl

    seed, strategy, variant = args
    rng = np.random.default_rng(seed)
    (sx, sy), (gx, gy), obs = obstacle_field(rng)
    theta = float(rng.uniform(-math.pi, math.pi))
    drive, speed = OBSTACLE_VARIANTS[variant]
    start = (("x", sx), ("y", sy), ("theta", theta), ("phi", 0.0), ("thetadot", 0.0),
             ("phidot", 0.0))  # fmt: skip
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
        return {"seed": seed, "entered": False, "reached": False, "clearance": clearance,
                "error": str(exc), "obstacles": len(obs)}  # fmt: skip
    return {"seed": seed, "entered": clearance <= 0.0, "reached": reached is not None,
            "time": reached, "clearance": clearance, "obstacles": len(obs),
            "final": [float(st.y[0]), float(st.y[1])]}  # fmt: skip


def random_obstacles(fields: int, strategies, jobs: int = 2, progress=None) -> dict:
    tasks = [(seed, s, v) for s in strategies for v in OBSTACLE_VARIANTS for seed in range(fields)]
    results = []
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for r in pool.map(obstacle_run, tasks, chunksize=4):
            results.append(r)
            if progress:
                progress()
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
                    for r in rs if not r["reached"]
                ][:20],
            }  # fmt: skip
    return out


def obstacles_table(out: dict) -> str:
    lines = [
        f"{out['fields']} random fields (5 to 20 keep-out disks, radii 0.5 to 1.5, the straight "
        "route crossing them); reach = within 0.05 of the goal and stopped by t = 120 s",
        f"{'strategy':<10} {'variant':<14} {'entries':>8} {'reached':>12} {'min clearance':>14}",
    ]
    for s, per in out["results"].items():
        for v, r in per.items():
            lines.append(f"{s:<10} {v:<14} {r['entries']:>8} {r['reached']:>5}/{out['fields']:<4}"
                         f"{100 * r['rate']:5.1f}% {r['min_clearance']:>9.3f}")  # fmt: skip
        for v, r in per.items():
            if r["failures"]:
                seeds = ", ".join(str(f["seed"]) for f in r["failures"][:10])
                lines.append(f"  {s} {v}: failed fields (seeds) {seeds}")
    return "\n".join(lines)


# -- several vehicles whose paths cross ---------------------------------------------------------
CROSSING_GAINS = Gains(K_star=6.0, a=2.0, saturation="norm")
CROSSING_SEPARATION = (2.5, 3.0, 1.0)
"""(radius, width, strength) of the keep-out barrier around each vehicle (centre distance)."""


def crossing_members(rng, vehicles: int = 5, radius: float = 10.0):
    """Vehicles on a circle, each bound for the far side: every straight path crosses the rest.

    Start angles 2πk/n jittered by ±0.25 rad, radii 10 ± 1, goals opposite (jittered too),
    headings uniform. Each descends a bowl at its goal (slope at most 2) with τ* of (6.4.2),
    K* = 6, a = 2, norm saturation; the others' keep-out barriers are in its V*.
    """
    from dynamics.strategies import Descent
    from surfaces import GoalBowl, Surface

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
    from dynamics.fleet import Fleet, Separation
    from surfaces.moving import MovingBarriers

    seed, vehicles, t_end, tol = args
    rng = np.random.default_rng(seed)
    members = crossing_members(rng, vehicles)
    fleet = Fleet([m[:3] for m in members], MovingBarriers,
                  separation=Separation(*CROSSING_SEPARATION))  # fmt: skip
    try:
        fleet.step(round(t_end / fleet.dt))
        error = None
    except BlowUpError as exc:
        error = str(exc)
    P = fleet.positions()
    dist = [math.hypot(P[i, 0] - m[3][0], P[i, 1] - m[3][1]) for i, m in enumerate(members)]
    return {"seed": seed, "closest": fleet.closest, "reached": sum(d <= tol for d in dist),
            "worst_final_distance": max(dist), "error": error}  # fmt: skip


def crossing(versions: int = 100, vehicles: int = 5, t_end: float = 120.0, tol: float = 0.05,
             jobs: int = 2, progress=None) -> dict:  # fmt: skip
    """Closest approach between any two vehicles over ``versions`` random crossings."""
    tasks = [(seed, vehicles, t_end, tol) for seed in range(versions)]
    runs = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for r in pool.map(crossing_run, tasks):
            runs.append(r)
            if progress:
                progress()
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
    return "\n".join([
        f"{n} random crossings of {v} vehicles, {out['t_end']:g} s each (keep-out radius "
        f"{out['separation_radius']:g} around every vehicle):",
        f"  closest approach between any two vehicles: {out['closest_approach']:.3f} "
        f"(median over versions {out['closest_approach_median']:.3f}; seed {out['worst_seed']})",
        f"  versions where every vehicle reached its goal (within 0.05): {out['all_reached']}/{n}; "
        f"vehicles that did: {out['vehicles_reached']}/{n * v}",
        f"  runs that blew up: {len(out['errors'])}",
    ])  # fmt: skip
