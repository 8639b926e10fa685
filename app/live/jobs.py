"""The app's background jobs: a basin map or a gain study computed in a process of its own.

The animation thread keeps its core and the GIL; progress and the result come back over a
queue, and the callbacks run on a watcher thread.
"""

from __future__ import annotations

import logging
import multiprocessing
import queue
import threading
from collections.abc import Callable
from typing import Any

from app.experiments.basins import BasinMap, basin_map, check_mappable
from app.experiments.study import Study
from app.experiments.study_run import StudyResult, run_study
from app.scenario.model import Scenario
from app.scenario.toml import dumps, loads

log = logging.getLogger(__name__)


def _reporter(out) -> Callable[[float], None]:
    sent = [0.0]

    def progress(f: float) -> None:
        if f - sent[0] >= 0.01 or f >= 1.0:
            sent[0] = f
            out.put(("progress", f))

    return progress


def _basin_child(text: str, n: int, t_end: float, span, out) -> None:
    """The basin map in its own process; every outcome is a message on ``out``, never a raise."""
    try:
        progress = _reporter(out)
        out.put(("done", basin_map(loads(text), n, 1, t_end, span=span, progress=progress)))
    except Exception as exc:  # reported to the app as a message, never raised there
        out.put(("error", f"{type(exc).__name__}: {exc}"))


def _study_child(study: Study, out) -> None:
    """A gain study in its own process, in this process alone (no pool: the app keeps a core)."""
    try:
        progress = _reporter(out)
        result = run_study(
            study, None, jobs=1, use_dask=False, progress=lambda d, t: progress(d / t)
        )
        out.put(("done", result))
    except Exception as exc:  # reported to the app as a message, never raised there
        out.put(("error", f"{type(exc).__name__}: {exc}"))


class Job:
    """``child(*args, queue)`` run in a spawned process; callbacks run on a watcher thread."""

    def __init__(
        self,
        child: Callable,
        args: tuple,
        on_progress: Callable[[float], None],
        on_done: Callable[[Any, str | None], None],
    ):
        ctx = multiprocessing.get_context("spawn")
        self._queue = ctx.Queue()
        self._proc = ctx.Process(target=child, args=(*args, self._queue), daemon=True)
        self._on_progress, self._on_done = on_progress, on_done
        self._cancelled = False
        self._proc.start()
        self._watcher = threading.Thread(target=self._watch, name="job", daemon=True)
        self._watcher.start()

    def _watch(self) -> None:
        while True:
            try:
                kind, payload = self._queue.get(timeout=0.5)
            except queue.Empty:
                if not self._proc.is_alive():
                    if not self._cancelled:
                        self._on_done(None, f"the worker stopped (exit code {self._proc.exitcode})")
                    return
                continue
            if kind == "progress":
                self._on_progress(payload)
                continue
            self._proc.join(timeout=5)
            if not self._cancelled:
                self._on_done(
                    payload if kind == "done" else None, payload if kind == "error" else None
                )
            return

    @property
    def running(self) -> bool:
        return self._watcher.is_alive()

    def cancel(self) -> None:
        self._cancelled = True
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join(timeout=5)

    def join(self, timeout: float | None = None) -> None:
        self._watcher.join(timeout)


class BasinJob(Job):
    """A basin map of ``scenario`` (refused at once when it cannot be mapped)."""

    def __init__(
        self,
        scenario: Scenario,
        n: int,
        t_end: float,
        span,
        on_progress: Callable[[float], None],
        on_done: Callable[[BasinMap | None, str | None], None],
    ):
        check_mappable(scenario)
        super().__init__(_basin_child, (dumps(scenario), n, t_end, span), on_progress, on_done)


class StudyJob(Job):
    """A gain study (checked when it was made: a :class:`Study` is valid by construction)."""

    def __init__(
        self,
        study: Study,
        on_progress: Callable[[float], None],
        on_done: Callable[[StudyResult | None, str | None], None],
    ):
        super().__init__(_study_child, (study,), on_progress, on_done)
