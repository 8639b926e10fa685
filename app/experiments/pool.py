"""The process pool that every sweep runs its tasks on, with progress, and JSON-safe output."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

T = TypeVar("T")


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
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for r in pool.map(fn, tasks, chunksize=chunksize):
            results.append(r)
            if progress:
                progress()
    return results


def to_json(out: Any) -> Any:
    """The summary with infinities written as null (JSON has no infinity)."""
    if isinstance(out, dict):
        return {k: to_json(v) for k, v in out.items()}
    if isinstance(out, list):
        return [to_json(v) for v in out]
    if isinstance(out, float) and not math.isfinite(out):
        return None
    return out
