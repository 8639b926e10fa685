"""``virtual-surfaces bench``: how fast it is, how its cost grows, beside naive baselines.

Every figure is the median (or the p95 where named) of several repeats, measured in this run
next to a naive way of doing the same work, and printed with its target. Nothing here is a test:
the machines are shared and noisy, so the figures are reported, never asserted.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict

from app.bench import bench_compiled
from app.bench.bench_app import basins, browser_click, click_to_mesh, frame_time, memory_hour
from app.bench.bench_engine import (
    barrier_edits,
    heightfield_edits,
    live_integrator,
    live_obstacles,
)
from app.bench.bench_study import study_throughput
from app.bench.measure import Figure, machine

SECTIONS = {
    "live": lambda q: live_integrator(5, 1000 if q else 5000),
    "obstacles": lambda q: live_obstacles(5, 500 if q else 2000),
    "heightfield": lambda q: heightfield_edits(3 if q else 5),
    "barriers": lambda q: barrier_edits(3 if q else 5),
    "click": lambda q: click_to_mesh(30 if q else 100),
    "frame": lambda q: frame_time(200 if q else 600),
    "memory": lambda q: memory_hour(300.0 if q else 3600.0),
    "basins": basins,
    "study": study_throughput,
    "browser": lambda q: browser_click(3 if q else 5),
    "compiled-live": bench_compiled.live,
    "compiled-batch": bench_compiled.batch,
    "compiled-basins": bench_compiled.basins,
    "compiled-start": bench_compiled.compile_times,
    "compiled-fleet": bench_compiled.fleets,
    "compiled-live-basins": bench_compiled.live_basins,
}


def run(sections=None, quick: bool = False, echo=print) -> dict:
    info = machine()
    echo("machine: " + ", ".join(f"{k} {v}" for k, v in info.items() if v is not None))
    echo(
        "compiled loop (dynamics.compiled): the `compiled-*` sections, and every live run, basin "
        "map, study and Stepper; baselines: the reference (`--engine reference`) in the same run"
    )
    figures: list[Figure] = []
    head = f"{'figure':<66} {'value':>10} {'unit':<15} {'target':<9} {'baseline':>10} {'ratio':>7}"
    echo(head)
    for name in sections or SECTIONS:
        for fig in SECTIONS[name](quick):
            figures.append(fig)
            ok = "" if fig.met is None else ("  ok" if fig.met else "  MISSED")
            base = "" if fig.baseline is None else f"{fig.baseline:10.3g}"
            ratio = "" if fig.ratio is None else f"{fig.ratio:6.1f}x"
            echo(
                f"{fig.name:<66} {fig.value:10.3g} {fig.unit:<15} {fig.target:<9} {base:>10} "
                f"{ratio:>7}{ok}"
            )
            detail = "; ".join(
                x for x in (fig.baseline_what and f"baseline: {fig.baseline_what}", fig.note) if x
            )
            if detail:
                echo(f"    {detail}")

    def clean(d):  # JSON has no NaN: an unmeasured figure is null
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }

    return {"machine": info, "figures": [clean(asdict(f) | {"ratio": f.ratio}) for f in figures]}


def write_json(result: dict, path) -> None:
    with open(path, "w") as fh:
        json.dump(result, fh, indent=2)
        fh.write("\n")
