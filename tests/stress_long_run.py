"""One hour of simulated time at maximum speed, trail and plots on: memory and threads stay flat.

    python tests/stress_long_run.py [--sim-seconds 3600] [--scenario demo]

Runs the real app (viser server, render loop) at 10x until the simulated time is reached and
samples resident memory and the thread count along the way. Prints them; exits 1 if memory grows
by more than 20 MB after the first simulated minute, or the thread count grows.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.scenario.builtins import BUILTINS
from app.server import start
from tests.stress_browsers import rss_mb


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim-seconds", type=float, default=3600.0)
    ap.add_argument("--scenario", default="line")
    args = ap.parse_args()
    app = start(BUILTINS[args.scenario], port=0, resolution=128, wait_for_browser=False)
    app.state.set_speed(10.0)
    samples = []
    try:
        t_wall = time.time()
        while app.state.stepper.t < args.sim_seconds:
            time.sleep(5.0)
            samples.append((app.state.stepper.t, rss_mb(), threading.active_count()))
            t, m, n = samples[-1]
            print(f"t_sim = {t:7.0f} s  rss = {m:7.1f} MB  threads = {n}", flush=True)
            if not app.state.playing:
                print(f"paused: {app.state.status}")
                return 1
        wall = time.time() - t_wall
    finally:
        app.stop()
    base = next((s for s in samples if s[0] >= 60.0), samples[0])
    growth = samples[-1][1] - base[1]
    threads = samples[-1][2] - base[2]
    print(
        f"{args.sim_seconds:g} s simulated in {wall:.0f} s of wall time; memory growth after the "
        f"first minute {growth:+.1f} MB, threads {threads:+d}"
    )
    ok = growth <= 20 and threads <= 0
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
