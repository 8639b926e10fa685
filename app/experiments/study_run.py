"""Running a study (:mod:`app.experiments.study`) on a process pool or a Dask cluster, with its
results on disk as they arrive.

The chunks (one combination × a block of starts) go to ``dask.distributed`` when a scheduler is
named or Dask is installed (by default a ``LocalCluster`` with a worker per core), else to a
local process pool. A combination's row is written to ``combinations.csv`` once all its chunks
are back (a chunk computed twice, after a worker was lost, counts once); ``--resume`` reads the
rows written and runs only the rest. At the end: heat maps of success and p95 settle time over
the first two varied fields, and the best combination as a ready scenario file.

The app itself is one process on one machine; only studies scale out.
"""

from __future__ import annotations

import csv
import logging
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.experiments.plotting import pyplot
from app.experiments.pool import ONE_THREAD, one_thread
from app.experiments.study import CHUNK, Study, StudyError, run_chunk, summary
from app.scenario.toml import dumps

FIGURES = (
    "runs",
    "success",
    "settle_p50",
    "settle_p95",
    "final_p50",
    "final_max",
    "peak_speed",
    "peak_torque",
    "keep_out_entries",
    "blow_ups",
)
"""The columns of ``combinations.csv`` after the varied fields."""


RUN_COLUMNS = (
    "combination",
    "start",
    "final_distance",
    "settle_time",
    "peak_speed",
    "peak_torque",
    "entered_keep_out",
    "blew_up",
)
"""The columns of ``runs.csv`` (``--runs``): one row per start of every combination."""


WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
"""Dask settings for the workers of a cluster the study starts. Measured on the line: Dask's
MALLOC_TRIM_THRESHOLD_ = 65536 for its workers (dropped too) makes glibc hand every batch's
megabyte temporaries back to the OS and fault them in again (3.4 M disk-steps/s against 5.8
without it), and its sampling profiler takes the GIL every 10 ms (about 10 %). Workers of an
existing cluster keep their own settings: see the README."""


ANSWER_SECONDS = 10
"""How long a study waits for a named scheduler to answer."""


class MissingCluster(StudyError):
    """``--scheduler`` named without the ``cluster`` extra installed."""


def dask_client(scheduler: str | None, workers: int | None):
    """A ``dask.distributed.Client``: on ``scheduler``, else on a new ``LocalCluster``; None
    when Dask is not installed and no scheduler was named."""
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError:
        if scheduler:
            raise MissingCluster(
                f"--scheduler {scheduler}: needs Dask: pip install 'virtual-surfaces[cluster]'"
            ) from None
        return None
    if scheduler:
        try:
            return Client(scheduler, timeout=f"{ANSWER_SECONDS}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(
                f"--scheduler {scheduler}: no scheduler answered there in {ANSWER_SECONDS} s "
                f"({type(exc).__name__})"
            ) from None
    n = workers or os.cpu_count() or 1
    logging.getLogger("distributed").setLevel(logging.WARNING)  # its start-up chatter
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    environ |= ONE_THREAD
    dask.config.set(WORKER_CONFIG | {"distributed.nanny.pre-spawn-environ": environ})
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.WARNING,
    )
    return Client(cluster)


@dataclass
class StudyResult:
    """Every combination's figures (by index), and where they were written."""

    study: Study
    rows: dict[int, dict] = field(default_factory=dict)
    out: Path | None = None
    disk_steps: int = 0
    seconds: float = 0.0
    engine: str = ""
    loops: set[str] = field(default_factory=set)
    """The closed loops that stepped the chunks: "compiled", "reference"."""

    def best(self) -> int:
        """The combination with the highest success, then the shortest p95 settle time."""

        def key(k: int):
            r = self.rows[k]
            p95 = r["settle_p95"] if math.isfinite(r["settle_p95"]) else math.inf
            return (-r["success"], p95, r["final_max"])

        return min(self.rows, key=key)


def _tasks(study: Study, skip: set[int]) -> list[tuple]:
    starts = study.start_states()
    texts: dict[int, str] = {}
    out = []
    for k, first in study.chunks():
        if k in skip:
            continue
        if k not in texts:
            texts[k] = dumps(study.scenario_of(k))
        block = starts[first : first + CHUNK]
        out.append((k, first, texts[k], block, study.t_end, study.tol, study.dt, study.engine))
    return out


def _pool_results(tasks: list[tuple], jobs: int) -> Iterator[dict]:
    if jobs <= 1:
        for t in tasks:
            yield run_chunk(t)
        return
    # spawned, not forked: a fork of a process whose numba kernel has started its threads
    # dies in the child (measured: BrokenProcessPool)
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=multiprocessing.get_context("spawn"), initializer=one_thread
    ) as pool:
        for fut in as_completed([pool.submit(run_chunk, t) for t in tasks]):
            yield fut.result()


def _dask_results(client, tasks: list[tuple]) -> Iterator[dict]:
    from dask.distributed import as_completed as dask_completed

    futures = [
        client.submit(run_chunk, t, key=f"vs-chunk-{t[0]}-{t[1]}-{time.time_ns()}", pure=False)
        for t in tasks
    ]
    for fut in dask_completed(futures):
        yield fut.result()


def run_study(
    study: Study,
    out: Path | None = None,
    *,
    jobs: int = 2,
    scheduler: str | None = None,
    use_dask: bool | None = None,
    resume: bool = False,
    runs: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> StudyResult:
    """Run every combination (or, with ``resume``, those ``out`` has no row for).

    ``use_dask``: True needs Dask, False never uses it, None uses it when installed.
    ``progress(done, total)`` after each chunk.
    """
    result = StudyResult(study, out=out)
    done_rows: dict[int, dict] = {}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        done_rows = _prepare(study, out, resume)
    result.rows.update(done_rows)
    tasks = _tasks(study, set(done_rows))
    per_combination: dict[int, int] = {}
    for t in tasks:
        per_combination[t[0]] = per_combination.get(t[0], 0) + 1
    client = None
    if use_dask is not False:
        client = dask_client(scheduler, jobs if scheduler is None else None)
        if client is None and use_dask:
            raise MissingCluster("Dask is not installed: pip install 'virtual-surfaces[cluster]'")
    result.engine = "dask" if client is not None else f"process pool ({jobs})"
    t0 = time.perf_counter()
    got: dict[int, dict[int, dict]] = {}
    try:
        stream = _dask_results(client, tasks) if client is not None else _pool_results(tasks, jobs)
        for n, part in enumerate(stream, 1):
            k = part["combination"]
            result.loops.add(part["loop"])
            got.setdefault(k, {})[part["first"]] = part  # a chunk computed twice counts once
            if len(got[k]) == per_combination[k]:
                parts = [got[k][f] for f in sorted(got[k])]
                row = summary(parts)
                result.rows[k] = row
                result.disk_steps += sum(p["disk_steps"] for p in parts)
                if out is not None:
                    _append_row(out, study, k, row)
                    if runs:
                        _append_runs(out, study, k, parts)
                del got[k]
            if progress is not None:
                progress(n, len(tasks))
    finally:
        if client is not None:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
    result.seconds = time.perf_counter() - t0
    if out is not None and result.rows:
        write_heat_maps(result, out)
        best = result.best()
        (out / "best.toml").write_text(dumps(study.scenario_of(best)), encoding="utf-8")
    return result


def _prepare(study: Study, out: Path, resume: bool) -> dict[int, dict]:
    """The study's files in ``out``: checked against this study when resuming (and the rows
    already written returned), else started afresh."""
    spec, table = out / "study.txt", out / "combinations.csv"
    if resume and spec.exists():
        if spec.read_text(encoding="utf-8") != study.text():
            raise StudyError(f"--resume: {out} holds another study (see {spec})")
        rows = {}
        if table.exists():
            with open(table, newline="", encoding="utf-8") as fh:
                for r in csv.DictReader(fh):
                    rows[int(r["combination"])] = {f: float(r[f]) for f in FIGURES}
        return rows
    spec.write_text(study.text(), encoding="utf-8")
    with open(table, "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow(["combination", *(_column(v) for v in study.varies), *FIGURES])
    (out / "runs.csv").unlink(missing_ok=True)
    return {}


def _column(v) -> str:
    return f"{v.name} (factor)" if v.factor else v.name


def _append_row(out: Path, study: Study, k: int, row: dict) -> None:
    with open(out / "combinations.csv", "a", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow(
            [k, *(f"{x:.12g}" for x in study.combination(k)), *(f"{row[f]:.12g}" for f in FIGURES)]
        )
        fh.flush()
        os.fsync(fh.fileno())


def _append_runs(out: Path, study: Study, k: int, parts: list[dict]) -> None:
    path = out / "runs.csv"
    new = not path.exists()
    with open(path, "a", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(RUN_COLUMNS)
        for p in parts:
            for i in range(len(p["final"])):
                w.writerow(
                    [
                        k,
                        p["first"] + i,
                        f"{p['final'][i]:.9g}",
                        f"{p['settle'][i]:.6g}",
                        f"{p['peak_speed'][i]:.6g}",
                        f"{p['peak_torque'][i]:.6g}",
                        int(p["entered"][i]),
                        int(p["blown"][i]),
                    ]
                )


def grids(result: StudyResult, figure: str) -> np.ndarray:
    """A figure over the first two varied fields (the rest at their first values), (n1, n0)."""
    s = result.study
    sizes = [len(v.values) for v in s.varies]
    n0 = sizes[0]
    n1 = sizes[1] if len(sizes) > 1 else 1
    rest = math.prod(sizes[2:])
    out = np.full((n1, n0), np.nan)
    for i in range(n0):
        for j in range(n1):
            k = (i * n1 + j) * rest
            if k in result.rows:
                out[j, i] = result.rows[k][figure]
    return out


def write_heat_maps(result: StudyResult, out: Path) -> None:
    """success.png and settle_p95.png over the first two varied fields, the best marked."""
    plt = pyplot()
    s = result.study
    v0 = s.varies[0]
    v1 = s.varies[1] if len(s.varies) > 1 else None
    best = s.combination(result.best())
    for figure, title, cmap in (
        ("success", "success rate", "viridis"),
        ("settle_p95", "p95 settle time (s)", "magma_r"),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        im = ax.imshow(grids(result, figure), origin="lower", cmap=cmap, aspect="auto")
        fig.colorbar(im, ax=ax, label=title)
        ax.set_xticks(range(len(v0.values)), v0.labels, rotation=45)
        ax.set_xlabel(_column(v0))
        if v1 is not None:
            ax.set_yticks(range(len(v1.values)), v1.labels)
            ax.set_ylabel(_column(v1))
            ax.plot(v0.values.index(best[0]), v1.values.index(best[1]), "r*", ms=14)
        else:
            ax.set_yticks([])
            ax.plot(v0.values.index(best[0]), 0, "r*", ms=14)
        ax.set_title(f"{s.scenario.name}: {title}, {s.start_count} starts each")
        fig.tight_layout()
        fig.savefig(out / f"{figure}.png", dpi=100)
        plt.close(fig)
