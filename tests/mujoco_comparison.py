"""Our equations against MuJoCo, both vehicles: the README's comparison table (run it yourself).

    python tests/mujoco_comparison.py [--draws 20]

Prints a Markdown table: the mass matrix on our coordinates against our metric; open-loop
errors against our accurate solve as MuJoCo's step halves (and their extrapolation to a step
of 0); the park scenario's switch times and end on MuJoCo against ours; random parking draws
(the parking sweep's) on MuJoCo; and the controller's cost a call.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.experiments.parking import _scenario, draws
from app.scenario.builtins import BUILTINS
from dynamics import compiled
from dynamics.controller import Controller
from dynamics.mujoco_plant import MujocoPlant, run
from dynamics.simulate import simulate
from dynamics.strategies import wrap_angle
from dynamics.vehicles import RollingDisk, TwoWheeledRobot

STEPS = (0.002, 0.001, 0.0005, 0.00025)
T_OPEN = 5.0


def open_loop_torques(t, q, qdot):
    return np.array([0.3 * np.sin(t), 0.5 * np.cos(0.7 * t)])


def mass_matrix_error(vehicle) -> float:
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(10):
        y0 = np.zeros(2 * vehicle.n)
        y0[:3] = rng.normal(0, 2, 3)
        y0[3 : vehicle.n] = rng.normal(0, 2, vehicle.n - 3)
        p = MujocoPlant(vehicle, y0)
        q, _ = p.state()
        worst = max(worst, float(np.max(np.abs(p.mass_matrix() - vehicle.metric(q)))))
    return worst


def open_loop(vehicle) -> tuple[list[float], float]:
    """Max |q − ours| at t = 1..5 s for each step, and that of the Richardson extrapolation
    2 q(h/2) − q(h) of the two finest steps."""
    y0 = np.zeros(2 * vehicle.n)
    y0[2] = 0.4
    ref = simulate(
        vehicle,
        torques=open_loop_torques,
        y0=y0,
        t_end=T_OPEN,
        sample_dt=1.0,
        rtol=1e-12,
        atol=1e-13,
    )
    qs = []
    for dt in STEPS:
        r = run(MujocoPlant(vehicle, y0, timestep=dt), open_loop_torques, T_OPEN, sample_dt=1.0)
        qs.append(r.y[:, : vehicle.n])
    errs = [float(np.max(np.abs(q - ref.q))) for q in qs]
    extrapolated = 2 * qs[-1] - qs[-2]
    return errs, float(np.max(np.abs(extrapolated - ref.q)))


def park(kind: str) -> dict:
    s = BUILTINS["park"].with_vehicle_kind(kind)
    ours = simulate(s.vehicle, s.strategy_object(), s.initial_state(), s.duration, 0.05)
    r = run(MujocoPlant(s.vehicle, s.initial_state()), Controller(s), s.duration, sample_dt=0.05)
    spec = s.strategy
    q = r.y[-1]
    return {
        "switch": max(abs(a[0] - b[0]) for a, b in zip(r.switches, ours.switches, strict=True)),
        "end": math.hypot(q[0] - spec.x_f, q[1] - spec.y_f),
        "ours_end": math.hypot(ours.q[-1, 0] - spec.x_f, ours.q[-1, 1] - spec.y_f),
        "path": float(np.max(np.abs(r.y[:, :2] - ours.y[: len(r.y), :2]))),
    }


def random_parking(kind: str, n: int) -> tuple[int, int, float]:
    """Parked (within 0.05 m and 0.05 rad at 40 s) on MuJoCo, on ours, and the largest
    difference of the switch times."""
    mj = ours = 0
    worst = 0.0
    for d in draws(n, seed=0):
        s = _scenario("park", "nominal", d).with_vehicle_kind(kind)
        xf, yf, tf = d.goal
        a = run(MujocoPlant(s.vehicle, s.initial_state()), Controller(s), 40.0, sample_dt=0.1)
        b = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 40.0, 0.1)
        for tr, which in ((a.y[-1], "mj"), (b.y[-1], "ours")):
            ok = math.hypot(tr[0] - xf, tr[1] - yf) < 0.05 and abs(wrap_angle(tr[2] - tf)) < 0.05
            if ok and which == "mj":
                mj += 1
            elif ok:
                ours += 1
        if len(a.switches) == len(b.switches):
            for x, y in zip(a.switches, b.switches, strict=True):
                worst = max(worst, abs(x[0] - y[0]))
        else:
            worst = math.inf
    return mj, ours, worst


def controller_cost(kind: str) -> tuple[float, float]:
    """µs a call: the Controller (compiled torques) and the reference VirtualSurfaceController."""
    s = BUILTINS["park"].with_vehicle_kind(kind)
    fast, ref = Controller(s), Controller(s, engine="reference")
    y, n = s.initial_state(), s.vehicle.n
    states = [(y[:n] + 1e-3 * k, y[n:] + 1e-3 * k) for k in range(100)]  # a new state each call
    out = []
    for ctl, calls in ((fast, 20000), (ref, 1000)):
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for k in range(calls):
                q, qdot = states[k % 100]
                ctl(0.0, q, qdot)
            best = min(best, (time.perf_counter() - t0) / calls * 1e6)
        out.append(best)
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--draws", type=int, default=20)
    a = ap.parse_args()
    compiled.prepare()
    print("| | disk | robot |\n|---|---|---|")
    vehicles = {"disk": RollingDisk(), "robot": TwoWheeledRobot()}
    row = [f"{mass_matrix_error(v):.1e}" for v in vehicles.values()]
    print(
        f"| mass matrix on our coordinates − our metric G (max abs, 10 states) | {' | '.join(row)} |"
    )
    loops = {k: open_loop(v) for k, v in vehicles.items()}
    steps = ", ".join(f"{dt * 1e3:g}" for dt in STEPS)
    cells = []
    for errs, extra in loops.values():
        ratios = "/".join(f"{errs[i] / errs[i + 1]:.3f}" for i in range(len(errs) - 1))
        cells.append(
            f"{', '.join(f'{e:.2e}' for e in errs)} (ratios {ratios}); extrapolated {extra:.1e}"
        )
    print(
        f"| open loop, max abs(q − ours) to {T_OPEN:g} s at steps {steps} ms | {' | '.join(cells)} |"
    )
    parks = {k: park(k) for k in vehicles}
    cells = [
        f"switches within {p['switch'] * 1e3:.1f} ms; ends {p['end'] * 1e3:.1f} mm from the goal "
        f"(ours {p['ours_end'] * 1e3:.1f}); path within {p['path'] * 1e3:.1f} mm"
        for p in parks.values()
    ]
    print(f"| `park` on MuJoCo, the Controller shown the state every 1 ms | {' | '.join(cells)} |")
    cells = []
    for k in vehicles:
        mj, ours, worst = random_parking(k, a.draws)
        cells.append(f"{mj} of {a.draws} parked (ours {ours}); switches within {worst:.3f} s")
    print(f"| random parking, the sweep's draws (seed 0) | {' | '.join(cells)} |")
    cells = [f"{f:.1f} µs (the reference {r:.0f} µs)" for f, r in map(controller_cost, vehicles)]
    print(f"| `Controller(park)(t, q, qdot)`, one call | {' | '.join(cells)} |")


if __name__ == "__main__":
    main()
