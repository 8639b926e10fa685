"""Benchmarks of gain studies: end-to-end throughput on Dask and on the process pool, beside the
bare batch (the compiled engine stepping the same starts in this process, on every core)."""

from __future__ import annotations

import os
import time

import numpy as np

from app.bench.measure import Figure
from app.experiments.basins import check_mappable
from app.experiments.study import CHUNK, Study, parse_vary
from app.experiments.study_run import run_study
from app.scenario.builtins import BUILTINS
from dynamics.batch import batch_for

BARE = 10_000
"""Disks in the bare batch the study is measured against (the ``batch`` figure's)."""


def _bare(study: Study) -> float:
    """M disk-steps/s of the study's first combination as one bare batch of BARE disks."""
    scenario = study.scenario_of(0)
    vehicle = check_mappable(scenario)
    many = np.tile(study.start_states(), (-(-BARE // study.start_count), 1))[:BARE]
    batch = batch_for(vehicle, scenario.strategy_object(), many, study.dt, study.engine)
    steps = round(min(study.t_end, 10.0) / study.dt)
    t0 = time.perf_counter()
    batch.advance(steps, np.arange(BARE))
    return BARE * steps / (time.perf_counter() - t0) / 1e6


def study_throughput(quick: bool) -> list[Figure]:
    """A 2 x 2 study of the line (K*, a) on every core, disk-steps per second end to end, beside
    the bare compiled batch on every core in this process (the target)."""
    starts, t_end = (CHUNK, 5.0) if quick else (4 * CHUNK, 30.0)
    cores = os.cpu_count() or 1
    study = Study(
        BUILTINS["line"],
        (parse_vary("K_star=4,6"), parse_vary("a=x1,x2")),
        starts=starts,
        t_end=t_end,
        engine="compiled",
    )
    bare = _bare(study)
    bare_what = f"the bare compiled batch: {BARE} disks in this process on every core"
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
                f"study on Dask ({cores} workers), compiled, line, 4 x {starts} x {t_end:g} s",
                rate,
                "M disk-steps/s",
                ">= 0.8 x bare",
                rate >= 0.8 * bare,
                bare,
                bare_what,
                f"{dask.disk_steps / 1e6:.0f} M disk-steps in {dask.seconds:.1f} s from the "
                f"first chunk sent to the last row; with the cluster's start {whole:.1f} s",
            )
        )
    pool = run_study(study, None, jobs=cores, use_dask=False)
    rate = pool.disk_steps / pool.seconds / 1e6
    figures.append(
        Figure(
            f"study on the process pool ({cores}), compiled, the same study",
            rate,
            "M disk-steps/s",
            ">= 0.8 x bare",
            rate >= 0.8 * bare,
            bare,
            bare_what,
            f"{pool.seconds:.1f} s",
        )
    )
    return figures
