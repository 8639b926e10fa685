"""Benchmarks of gain studies: end-to-end throughput on Dask and on the process pool, beside the
bare batch (:class:`dynamics.batch.DiskBatch` stepping the same starts in this process)."""

from __future__ import annotations

import math
import os
import time

import numpy as np

from app.experiments.basins import check_mappable
from app.experiments.measure import Figure
from app.experiments.study import CHUNK, Study, parse_vary
from app.experiments.study_run import run_study
from app.scenario.builtins import BUILTINS
from dynamics import numba_batch as nb
from dynamics.batch import DiskBatch

BARE = 10_000
"""Disks in the bare batch the study is measured against (the ``batch`` figure's)."""


def _bare(study: Study, compiled: bool) -> float:
    """M disk-steps/s of the study's first combination as one bare batch of BARE disks."""
    scenario = study.scenario_of(0)
    disk = check_mappable(scenario)
    many = np.tile(study.start_states(), (-(-BARE // study.start_count), 1))[:BARE]
    batch = DiskBatch(disk, scenario.strategy_object(), many, dt=study.dt, compiled=compiled)
    steps = round(min(study.t_end, 10.0) / study.dt)
    t0 = time.perf_counter()
    batch.step(steps)
    return BARE * steps / (time.perf_counter() - t0) / 1e6


def study_throughput(quick: bool) -> list[Figure]:
    """A 2 x 2 study of the line (K*, a) on every core, disk-steps per second end to end: with
    numpy beside the bare numpy batch on one core (the target), and with the numba kernel
    (where installed) beside the bare kernel on as many threads as the study has workers."""
    starts, t_end = (CHUNK, 5.0) if quick else (4 * CHUNK, 30.0)
    cores = os.cpu_count() or 1
    engines = [(False, "numpy")] + ([(True, "numba")] if nb.available() else [])
    figures = []
    for compiled, engine in engines:
        study = Study(
            BUILTINS["line"],
            (parse_vary("K_star=4,6"), parse_vary("a=x1,x2")),
            starts=starts,
            t_end=t_end,
            compiled=compiled,
        )
        if compiled:
            bare = _bare(study, True)  # on every thread, as the study's workers together
            bare_what = (
                f"the bare numba batch: {BARE} disks in this process on {nb.threads()} threads"
            )
        else:
            bare = _bare(study, False)
            bare_what = (
                f"the bare numpy batch: {BARE} disks stepped in this process (one core), as `batch`"
            )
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
                    f"study on Dask ({cores} workers), {engine}, line, 4 x {starts} x {t_end:g} s",
                    rate,
                    "M disk-steps/s",
                    ">= 0.8 x bare" if not compiled else "reported",
                    rate >= 0.8 * bare if not compiled else None,
                    bare,
                    bare_what,
                    f"{dask.disk_steps / 1e6:.0f} M disk-steps in {dask.seconds:.1f} s from the "
                    f"first chunk sent to the last row; with the cluster's start {whole:.1f} s",
                )
            )
        pool = run_study(study, None, jobs=cores, use_dask=False)
        figures.append(
            Figure(
                f"study on the process pool ({cores}), {engine}, the same study",
                pool.disk_steps / pool.seconds / 1e6,
                "M disk-steps/s",
                "reported",
                None,
                bare,
                bare_what,
                f"{pool.seconds:.1f} s",
            )
        )
    return figures


def numba_batch(quick: bool) -> list[Figure]:
    """The optional compiled batch beside the numpy batch, 10000 disks on the line."""
    if not nb.available():
        return [
            Figure(
                "numba batch, line",
                math.nan,
                "M disk-steps/s",
                ">= 20",
                None,
                note="not measured: numba is not installed (the numba extra)",
            )
        ]
    s = BUILTINS["line"]
    disk = check_mappable(s)
    rng = np.random.default_rng(3)
    y0 = np.tile(s.initial_state(), (BARE, 1))
    y0[:, 0] += rng.uniform(-5, 5, BARE)
    y0[:, 1] += rng.uniform(-5, 5, BARE)
    y0[:, 2] += rng.uniform(-np.pi, np.pi, BARE)
    steps = 300 if quick else 1000
    plain = DiskBatch(disk, s.strategy_object(), y0, dt=0.01)
    compiled = DiskBatch(disk, s.strategy_object(), y0, dt=0.01, compiled=True)
    t0 = time.perf_counter()
    plain.step(steps)
    numpy_rate = BARE * steps / (time.perf_counter() - t0) / 1e6
    t0 = time.perf_counter()
    compiled.step(steps)
    rate = BARE * steps / (time.perf_counter() - t0) / 1e6
    diff = float(np.max(np.abs(compiled.b - plain.b)))
    cores = nb.threads()
    nb.threads(1)
    try:
        t0 = time.perf_counter()
        compiled.step(steps)
        one = BARE * steps / (time.perf_counter() - t0) / 1e6
    finally:
        nb.threads(cores)
    return [
        Figure(
            f"numba batch, {BARE} disks, line, RK4 at 10 ms, {cores} threads",
            rate,
            "M disk-steps/s",
            ">= 20",
            rate >= 20,
            numpy_rate,
            "the numpy batch, the same disks (one core)",
            f"compiled in {nb.compile_seconds:.1f} s (about 0.3 s once numba's disk cache holds "
            f"it); max abs(numba − numpy) after {steps} steps = {diff:.1e}; on one thread "
            f"{one:.1f} M disk-steps/s",
        )
    ]
