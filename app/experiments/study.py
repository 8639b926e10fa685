"""Gain studies: which gains and surfaces work, over many starts and plants.

A study varies fields of the table of fields (a gain, a term's parameter, a plant parameter as a
factor) over the product of their values. Every combination runs the same seeded starts, in
chunks of one combination × a block of starts, each chunk one batch of the compiled loop
(:func:`dynamics.batch.batch_for`: either vehicle, the live loop's RK4 step).
:mod:`app.experiments.study_run` sends the chunks to a process pool or a Dask cluster and
writes the results.

``--vary`` names a field as ``K_star`` (the strategy's, else the vehicle's, else the one term
kind that has it), ``strategy.K_star``, ``vehicle.J_spin``, ``goal.weight`` (every term of that
kind) or ``surface[2].alpha`` (one term), and its values as ``1:20:10`` (10 from 1 to 20),
``0.5,1,2`` or ``x0.5,x1,x2`` (factors of the scenario's own value). Each combination's scenario
is loaded through the same checks as a file, so a value out of range is refused in one line that
names the field.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.experiments.basins import CHECK_EVERY, check_mappable, grid_axes
from app.experiments.targets import lane_distance
from app.scenario.model import Scenario
from app.scenario.toml import dumps, from_dict, loads, to_dict
from dynamics import compiled, controller
from dynamics.batch import batch_for
from dynamics.simulate import LIVE_DT

MAX_VALUES = 100
"""Values one varied field may take."""
MAX_COMBINATIONS = 10_000
MAX_STUDY_STARTS = 100_000
CHUNK = 5000
"""Starts in one chunk (one batch): big enough for numpy to pay, small enough to spread."""


class StudyError(ValueError):
    """A study that cannot run as asked (said in one line naming the field)."""


@dataclass(frozen=True)
class Vary:
    """One varied field: its name as given and its values (factors if ``factor``)."""

    name: str
    values: tuple[float, ...]
    factor: bool = False

    @property
    def labels(self) -> list[str]:
        return [f"x{v:g}" if self.factor else f"{v:g}" for v in self.values]


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_vary(text: str) -> Vary:
    """``NAME=SPEC`` (see the module docstring) as a :class:`Vary`, or a one-line error."""
    name, sep, spec = text.partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not re.fullmatch(r"[A-Za-z_][\w.]*(\[\d+\]\.\w+)?|surface\[\d+\]\.\w+", name):
        raise StudyError(
            f"--vary {text!r}: must be NAME=SPEC, e.g. K_star=1:20:10, a=0.5,1,2 or J_spin=x0.5,x1"
        )
    allowed = "lo:hi:count, a list v1,v2,... or factors x0.5,x1,..."
    m = re.fullmatch(rf"({_NUMBER}):({_NUMBER}):(\d+)", spec)
    if m:
        lo, hi, count = float(m[1]), float(m[2]), int(m[3])
        if not 1 <= count <= MAX_VALUES:
            raise StudyError(f"--vary {name}: {count} values; must be 1 to {MAX_VALUES}")
        return Vary(name, tuple(float(v) for v in np.linspace(lo, hi, count)))
    parts = [p.strip() for p in spec.split(",")]
    factor = all(p.startswith("x") for p in parts)
    numbers = [p[1:] if factor else p for p in parts]
    if not parts or not all(re.fullmatch(_NUMBER, p) for p in numbers):
        raise StudyError(f"--vary {name} = {spec!r}: must be {allowed}")
    if len(numbers) > MAX_VALUES:
        raise StudyError(f"--vary {name}: {len(numbers)} values; must be 1 to {MAX_VALUES}")
    return Vary(name, tuple(float(p) for p in numbers), factor)


def _places(doc: dict, name: str) -> list[tuple[dict, str]]:
    """Where ``name`` lives in a scenario's document: (table, key) pairs, or StudyError."""
    m = re.fullmatch(r"surface\[(\d+)\]\.(\w+)", name)
    if m:
        i, key = int(m[1]), m[2]
        terms = doc.get("surface", [])
        if i >= len(terms) or key not in terms[i]:
            raise StudyError(f"--vary {name}: no term {i} with a field {key!r}")
        return [(terms[i], key)]
    section, _, key = name.rpartition(".")
    if section in ("strategy", "vehicle"):
        if key not in doc[section]:
            have = ", ".join(k for k in doc[section] if k != "kind")
            raise StudyError(f"--vary {name}: the {section} has no {key!r} (it has {have})")
        return [(doc[section], key)]
    terms = doc.get("surface", [])
    if section:
        found = [(t, key) for t in terms if t.get("kind") == section and key in t]
        if not found:
            raise StudyError(f"--vary {name}: no {section!r} term with a field {key!r}")
        return found
    for table in (doc["strategy"], doc["vehicle"]):
        if key in table and key != "kind":
            return [(table, key)]
    kinds = sorted({t["kind"] for t in terms if key in t})
    if len(kinds) == 1:
        return [(t, key) for t in terms if t["kind"] == kinds[0]]
    if not kinds:
        raise StudyError(f"--vary {name}: not a field of the strategy, the vehicle or a term")
    raise StudyError(
        f"--vary {name}: a field of several term kinds ({', '.join(kinds)}): say which, "
        f"e.g. {kinds[0]}.{key}"
    )


@dataclass(frozen=True)
class Study:
    """The scenario, the varied fields and the starts every combination runs."""

    scenario: Scenario
    varies: tuple[Vary, ...]
    starts: int = 200
    grid: int = 0
    """Starts on a grid × grid over the scenario's region instead of ``starts`` random ones."""
    seed: int = 0
    t_end: float = 60.0
    tol: float = 0.05
    dt: float = LIVE_DT
    engine: str = field(default_factory=lambda: controller.ENGINE)
    """The closed loop that steps it: "compiled" (where it writes the strategy) or
    "reference" (:func:`dynamics.batch.batch_for`; the same numbers, to rounding)."""

    def __post_init__(self) -> None:
        check_mappable(self.scenario)
        if not self.varies:
            raise StudyError("a study needs at least one --vary")
        names = [v.name for v in self.varies]
        if len(set(names)) != len(names):
            raise StudyError(f"--vary: a field is varied twice ({', '.join(names)})")
        doc = to_dict(self.scenario)
        for v in self.varies:
            _places(doc, v.name)
        if self.count > MAX_COMBINATIONS:
            raise StudyError(f"{self.count:,} combinations; at most {MAX_COMBINATIONS:,}")
        if not 1 <= self.start_count <= MAX_STUDY_STARTS:
            raise StudyError(f"{self.start_count:,} starts; must be 1 to {MAX_STUDY_STARTS:,}")
        for k in range(self.count):  # every combination loads (a bad value is said now)
            self.scenario_of(k)

    @property
    def count(self) -> int:
        return math.prod(len(v.values) for v in self.varies)

    @property
    def start_count(self) -> int:
        return self.grid * self.grid if self.grid else self.starts

    def combination(self, k: int) -> tuple[float, ...]:
        """The k-th combination's values (the first field varies slowest)."""
        return next(itertools.islice(itertools.product(*(v.values for v in self.varies)), k, None))

    def scenario_of(self, k: int) -> Scenario:
        """The scenario with combination k's values set (factors times the scenario's own)."""
        try:
            return from_dict(self._with(self.scenario, self.combination(k)))
        except ValueError as exc:
            raise StudyError(f"combination {self.describe(k)}: {exc}") from None

    def matches(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` is this study's but for the values of the fields it varies: a
        cell adopted, undone or redone leaves the study current; any other edit does not."""
        first = self.combination(0)
        try:
            return self._with(scenario, first) == self._with(self.scenario, first)
        except StudyError:  # it has no such field any more
            return False

    def _with(self, scenario: Scenario, values: tuple[float, ...]) -> dict:
        """The scenario's document with the varied fields set to ``values``."""
        doc = copy.deepcopy(to_dict(scenario))
        for v, value in zip(self.varies, values, strict=True):
            for table, key in _places(doc, v.name):
                table[key] = table[key] * value if v.factor else value
        return doc

    def describe(self, k: int) -> str:
        return ", ".join(
            f"{v.name} = {label}" for v, label in zip(self.varies, self.labels_of(k), strict=True)
        )

    def labels_of(self, k: int) -> list[str]:
        return [
            f"x{value:g}" if v.factor else f"{value:g}"
            for v, value in zip(self.varies, self.combination(k), strict=True)
        ]

    def start_states(self) -> NDArray:
        """The starts (N, 8), the same for every combination: a grid, or seeded random
        positions over the scenario's region with random headings; at rest."""
        xs, ys = grid_axes(self.scenario, max(self.grid, 2), None)
        y_start = self.scenario.initial_state()
        if self.grid:
            X, Y = np.meshgrid(xs, ys)
            px, py = X.ravel(), Y.ravel()
            th = np.full(px.size, y_start[2])
        else:
            rng = np.random.default_rng(self.seed)
            px = rng.uniform(xs[0], xs[-1], self.starts)
            py = rng.uniform(ys[0], ys[-1], self.starts)
            th = rng.uniform(-math.pi, math.pi, self.starts)
        out = np.zeros((px.size, 8))
        out[:, 0], out[:, 1], out[:, 2], out[:, 3] = px, py, th, y_start[3]
        return out

    def chunks(self) -> list[tuple[int, int]]:
        """(combination, first start) of every chunk."""
        return [(k, s) for k in range(self.count) for s in range(0, self.start_count, CHUNK)]

    def text(self) -> str:
        """The study as text (its scenario's file and its settings): what ``--resume`` checks."""
        lines = [f"# vary {v.name} = {', '.join(v.labels)}" for v in self.varies]
        lines.append(
            f"# starts {self.start_count} ({'grid' if self.grid else f'seed {self.seed}'}), "
            f"t_end {self.t_end:g}, tol {self.tol:g}, dt {self.dt:g}"
        )
        return "\n".join(lines) + "\n" + dumps(self.scenario)


def run_chunk(task: tuple) -> dict:
    """One chunk: (combination k, first start, scenario text, starts, t_end, tol, dt,
    engine) → the per-start outcomes (arrays). Runs anywhere: a pool process or a Dask
    worker."""
    k, first, text, starts, t_end, tol, dt, engine = task
    scenario = loads(text)
    vehicle = check_mappable(scenario)
    discs = [(t.x_o, t.y_o, t.radius) for t in scenario.terms if t.kind == "barrier"]
    strategy = scenario.strategy_object()
    batch = batch_for(vehicle, strategy, starts, dt, engine)
    distance_to = lane_distance(scenario, starts.shape[0], batch)
    last_phase = len(strategy.phases) - 1
    n = starts.shape[0]
    last_out = np.zeros(n)
    peak_speed, peak_torque = np.zeros(n), np.zeros(n)
    entered, blown = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    active = np.arange(n)
    steps, done = round(t_end / dt), 0
    with np.errstate(all="ignore"):  # blow-ups are found below and reported
        while done < steps and active.size:
            k_steps = min(CHECK_EVERY, steps - done)
            batch.advance(k_steps, active)
            done += k_steps
            b = np.take(batch.b, active, axis=1)  # (a fancy index on axis 1 costs more)
            bad = batch.status[active] != 0
            blown[active[bad]] = True
            speed = np.abs(batch.speed(active))
            peak_speed[active] = np.maximum(peak_speed[active], np.where(bad, 0, speed))
            torque = np.max(np.abs(batch.torques(active)), axis=1)
            peak_torque[active] = np.maximum(peak_torque[active], np.where(bad, 0, torque))
            for cx, cy, R in discs:
                entered[active] |= np.hypot(b[0] - cx, b[1] - cy) < R
            d = distance_to(b[0], b[1], active, tol)
            far = d > tol
            last_out[active[far]] = batch.t
            still = np.abs(batch.turn_rate(active)) < 1e-3
            finished = (~far) & (speed < 1e-3) & still & (batch.phase[active] == last_phase)
            active = active[~(finished | bad)]
        final = np.where(blown, np.inf, distance_to(batch.b[0], batch.b[1], np.arange(n)))
    reached = final <= tol
    settle = np.where(reached, last_out + CHECK_EVERY * dt * (last_out > 0), np.nan)
    return {
        "combination": k,
        "first": first,
        "final": final,
        "settle": settle,
        "peak_speed": peak_speed,
        "peak_torque": peak_torque,
        "entered": entered,
        "blown": blown,
        "disk_steps": int(n * steps),
        "loop": "compiled" if isinstance(batch, compiled.Engine) else "reference",
    }


def summary(parts: list[dict]) -> dict:
    """One combination's figures from its chunks' outcomes."""
    arrays = ("final", "settle", "peak_speed", "peak_torque", "entered", "blown")
    cat = {key: np.concatenate([p[key] for p in parts]) for key in arrays}
    final, settle = cat["final"], cat["settle"]
    ok = np.isfinite(settle)  # reached the target and within tol at the end

    def pct(a: NDArray, q: float) -> float:
        return float(np.percentile(a, q)) if a.size else math.nan

    finite = final[np.isfinite(final)]
    return {
        "runs": int(final.size),
        "success": float(ok.mean()),
        "settle_p50": pct(settle[ok], 50),
        "settle_p95": pct(settle[ok], 95),
        "final_p50": pct(finite, 50),
        "final_max": float(final.max()),
        "peak_speed": float(cat["peak_speed"].max()),
        "peak_torque": float(cat["peak_torque"].max()),
        "keep_out_entries": int(cat["entered"].sum()),
        "blow_ups": int(cat["blown"].sum()),
    }
