"""The process pool that every sweep runs its tasks on, with progress, and JSON-safe output."""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

T = TypeVar("T")


class WorkerLost(RuntimeError):
    """A worker process died under a sweep: the system killed it (most likely for memory)."""


def run_pool(
    fn: Callable[[Any], T],
    tasks: Iterable,
    jobs: int = 2,
    progress: Callable[[], None] | None = None,
    chunksize: int = 1,
) -> list[T]:
    """``fn`` of every task, in order, on ``jobs`` worker processes (in this one for 1 job);
    ``progress()`` after each result."""
    results: list[T] = []
    tasks = list(tasks)
    jobs = min(jobs, len(tasks), 2 * (os.cpu_count() or 1))  # more workers than work: no use
    if jobs <= 1:
        for t in tasks:
            results.append(fn(t))
            if progress:
                progress()
        return results
    # spawned, not forked: numba's threads do not survive a fork (GNU OpenMP aborts the child)
    # and each worker gets its share of the cores as one thread
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=multiprocessing.get_context("spawn"), initializer=one_thread
    ) as pool:
        try:
            for r in pool.map(fn, tasks, chunksize=chunksize):
                results.append(r)
                if progress:
                    progress()
        except BrokenProcessPool:
            raise WorkerLost(
                f"a worker process died after {len(results)} of {len(tasks)} tasks: the system "
                f"killed it, most likely for memory (each of the {jobs} workers holds its share "
                "of the work); run less at once (fewer starts or --jobs) or give it more memory"
            ) from None
    return results


ONE_THREAD = {"NUMBA_NUM_THREADS": "1"}
"""The environment of a worker: one worker a core, so the compiled loop runs on one thread in
each (two threads each on two cores: measured slower)."""


def one_thread() -> None:
    """A worker's initializer: :data:`ONE_THREAD`."""
    os.environ.update(ONE_THREAD)


def to_json(out: Any) -> Any:
    """The summary with infinities written as null (JSON has no infinity)."""
    if isinstance(out, dict):
        return {k: to_json(v) for k, v in out.items()}
    if isinstance(out, list):
        return [to_json(v) for v in out]
    if isinstance(out, float) and not math.isfinite(out):
        return None
    return out
