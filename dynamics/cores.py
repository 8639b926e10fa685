"""The threads the compiled kernels run in (they hold no GIL): how many, and a job shared out
over them."""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor


def count() -> int:
    """The cores to spread over: numba's setting (``NUMBA_NUM_THREADS``, one in a pool's
    worker), read without starting numba's own threads."""
    import numba

    return max(1, int(numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def each_next(job: Callable, items: list, cores: int) -> None:
    """``job(item)`` for each item, on ``cores`` threads (this one and the pool's), each of
    which takes the next item left: none waits while items are left, and a call costs one
    hand-over per thread, not one per item."""
    if cores == 1 or len(items) == 1:
        for item in items:
            job(item)
        return
    order = itertools.count()

    def take() -> None:
        while (k := next(order)) < len(items):  # (next() of a count is atomic)
            job(items[k])

    helpers = [_pool().submit(take) for _ in range(min(cores, len(items)) - 1)]
    try:
        take()
    finally:
        for helper in helpers:
            helper.result()


_executor: list[ThreadPoolExecutor] = []
os.register_at_fork(after_in_child=_executor.clear)  # a forked child makes its own threads


def _pool() -> ThreadPoolExecutor:
    """The threads besides the caller's, one per numba thread."""
    if not _executor:
        _executor.append(ThreadPoolExecutor(max_workers=count(), thread_name_prefix="blocks"))
    return _executor[0]
