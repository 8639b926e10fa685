"""Benchmarks of gain studies: end-to-end throughput on Dask and on the process pool, beside the
bare batch (:class:`dynamics.batch.DiskBatch` stepping the same starts in this process)."""

from __future__ import annotations

import os
import time

import numpy as np

from app.experiments.basins import check_mappable
from app.experiments.measure import Figure
from app.experiments.study import CHUNK, Study, parse_vary
from app.experiments.study_run import run_study
from app.scenario.builtins import BUILTINS
from dynamics.batch import DiskBatch

BARE = 10_000
"""Disks in the bare batch the study is measured against (the ``batch`` figure's)."""


def study_throughput(quick: bool) -> list[Figure]:
    """A 2 x 2 study of the line (K*, a) on every core, disk-steps per second end to end."""
    starts, t_end = (2 * CHUNK, 10.0) if quick else (4 * CHUNK, 30.0)
    study = Study(
        BUILTINS["line"],
        (parse_vary("K_star=4,6"), parse_vary("a=x1,x2")),
        starts=starts,
        t_end=t_end,
    )
    scenario = study.scenario_of(0)
    disk = check_mappable(scenario)
    many = np.tile(study.start_states(), (-(-BARE // study.start_count), 1))[:BARE]
    batch = DiskBatch(disk, scenario.strategy_object(), many, dt=study.dt)
    steps = round(min(t_end, 10.0) / study.dt)
    t0 = time.perf_counter()
    batch.step(steps)
    bare = BARE * steps / (time.perf_counter() - t0) / 1e6
    cores = os.cpu_count() or 1
    pool = run_study(study, None, jobs=cores, use_dask=False)
    pool_rate = pool.disk_steps / pool.seconds / 1e6
    figures = []
    try:
        t0 = time.perf_counter()
        dask = run_study(study, None, jobs=cores, use_dask=True)
        whole = time.perf_counter() - t0
    except ImportError:
        dask = None
    if dask is not None:
        rate = dask.disk_steps / dask.seconds / 1e6
        figures.append(
            Figure(
                f"study on Dask (LocalCluster, {cores} workers), line, 4 x {starts} x {t_end:g} s",
                rate,
                "M disk-steps/s",
                ">= 0.8 x bare",
                rate >= 0.8 * bare,
                bare,
                f"the bare batch: {BARE} disks stepped in this process (one core), as `batch`",
                f"{dask.disk_steps / 1e6:.0f} M disk-steps in {dask.seconds:.1f} s from the "
                f"first chunk sent to the last row; with the cluster's start {whole:.1f} s; "
                f"per core {rate / cores / bare:.0%} of the bare batch",
            )
        )
    figures.append(
        Figure(
            f"study on the process pool ({cores}), the same study",
            pool_rate,
            "M disk-steps/s",
            "reported",
            None,
            bare,
            "the bare batch (one core)",
            f"{pool.seconds:.1f} s",
        )
    )
    return figures
