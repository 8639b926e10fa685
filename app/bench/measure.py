"""What every benchmark shares: a measured :class:`Figure`, timing helpers, the machine, and the
scenes the figures run on (the report's line, fields of obstacles)."""

from __future__ import annotations

import gc
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version

import numpy as np
import scipy

from app.scenario.builtins import BUILTINS
from app.scenario.model import Scenario
from dynamics.strategies import Descent
from dynamics.vehicles import RollingDisk
from surfaces import GaussianObstacle, Surface

OBSTACLES = 1000


def line() -> tuple[Scenario, RollingDisk, Descent]:
    """The report's PT-1 line (the disk, plain descent): the figures' common case."""
    s = BUILTINS["line"]
    disk, strategy = s.vehicle, s.strategy_object()
    assert isinstance(disk, RollingDisk) and isinstance(strategy, Descent)
    return s, disk, strategy


@dataclass
class Figure:
    """One measured figure beside its naive baseline."""

    name: str
    value: float
    unit: str
    target: str = ""
    met: bool | None = None
    baseline: float | None = None
    baseline_what: str = ""
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.baseline is None or not self.value:
            return None
        higher_is_better = self.unit.startswith(("x", "M"))
        return self.value / self.baseline if higher_is_better else self.baseline / self.value


def machine() -> dict:
    info = {
        "cpus": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "viser": version("viser"),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "numba": None,
    }
    return info


def per_call(fn: Callable[[], object], number: int, repeats: int) -> list[float]:
    """Seconds per call of ``fn`` for each of ``repeats`` runs of ``number`` calls."""
    out = []
    for _ in range(repeats):
        gc.collect()
        t = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t) / number)
    return out


def seconds_each(fn: Callable[[], object], count: int) -> np.ndarray:
    """Seconds of each of ``count`` calls (for percentiles)."""
    out = np.empty(count)
    for k in range(count):
        t = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t
    return out


# -- scenes -----------------------------------------------------------------------------------
def obstacle_field(count: int, half: float, seed: int = 0) -> tuple[GaussianObstacle, ...]:
    """``count`` report bumps (α = β = 1) uniform over [−half, half]²."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-half, half, size=(count, 2))
    return tuple(GaussianObstacle(float(x), float(y), 1.0, 1.0) for x, y in xy)


def line_with(obstacles):
    s = BUILTINS["line"]
    return s.with_terms((*s.terms, *obstacles))


class NaiveBumps:
    """Every obstacle at every point (no index, no truncation): the baseline."""

    def __init__(self, surface: Surface):
        obs = surface.obstacles
        self.xo = np.array([o.x_o for o in obs])
        self.yo = np.array([o.y_o for o in obs])
        self.k = np.array([-o.weight * o.alpha / o.beta for o in obs])
        self.inv_beta = np.array([1.0 / o.beta for o in obs])
        self.base = surface.base_terms

    def gradient_at(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.xo, y - self.yo
        g = self.k * np.exp(-(dx * dx + dy * dy) * self.inv_beta)
        gx, gy = float(g @ dx), float(g @ dy)
        for t in self.base:
            tx, ty = t.gradient_at(x, y)
            gx += tx
            gy += ty
        return gx, gy
