"""The app's background jobs: a basin map or a gain study computed in a process of its own,
and the worker that keeps the live basin map up to date.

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


class _Tagged:
    """A queue's ``put`` that tags each message's payload with an edit number."""

    def __init__(self, out, edit: int):
        self.out, self.edit = out, edit

    def put(self, message: tuple) -> None:
        kind, payload = message
        self.out.put((kind, (self.edit, payload)))


def _live_basin_child(inbox, out) -> None:
    """The live basin maps' worker: maps the newest request, drops one that a newer request
    overtakes (the map's ``cancel`` looks at the inbox between checks), and waits for the next.
    Every outcome is a message (edit, payload) on ``out``; ``None`` in the inbox ends it."""
    while True:
        request = inbox.get()
        while not inbox.empty():  # only the newest matters
            request = inbox.get()
        if request is None:
            return
        text, n, t_end, span, edit = request
        progress = _reporter(_Tagged(out, edit))
        try:
            overtaken = lambda: not inbox.empty()  # noqa: E731
            result = basin_map(
                loads(text), n, 1, t_end, span=span, progress=progress, cancel=overtaken
            )
            out.put(("done", (edit, result)))
        except InterruptedError:
            continue  # overtaken by a newer edit
        except Exception as exc:  # reported to the app as a message, never raised there
            out.put(("error", (edit, f"{type(exc).__name__}: {exc}")))


class LiveBasinWorker:
    """One process that keeps mapping basins, the newest request first (the Basins tab's
    *Live* switch): started once, so a request costs no process start (numpy, the compiled
    loop) but only the map. Callbacks ``on_progress(edit, f)``, ``on_done(edit, map, error)``
    run on a watcher thread."""

    def __init__(
        self,
        on_progress: Callable[[int, float], None],
        on_done: Callable[[int, BasinMap | None, str | None], None],
    ):
        ctx = multiprocessing.get_context("spawn")
        self._inbox, self._out = ctx.Queue(), ctx.Queue()
        self._proc = ctx.Process(target=_live_basin_child, args=(self._inbox, self._out))
        self._proc.daemon = True
        self._on_progress, self._on_done = on_progress, on_done
        self._stopped = False
        self._proc.start()
        self._watcher = threading.Thread(target=self._watch, name="live-basins", daemon=True)
        self._watcher.start()

    def request(self, scenario: Scenario, n: int, t_end: float, span, edit: int) -> None:
        """Map ``scenario`` (refused at once if it cannot be); a map under way is dropped."""
        check_mappable(scenario)
        self._inbox.put((dumps(scenario), n, t_end, span, edit))

    def _watch(self) -> None:
        while not self._stopped:
            try:
                kind, (edit, payload) = self._out.get(timeout=0.5)
            except queue.Empty:
                if not self._proc.is_alive():
                    if not self._stopped:
                        self._on_done(-1, None, f"the worker stopped ({self._proc.exitcode})")
                    return
                continue
            if kind == "progress":
                self._on_progress(edit, payload)
            elif kind == "done":
                self._on_done(edit, payload, None)
            else:
                self._on_done(edit, None, payload)

    def stop(self) -> None:
        self._stopped = True
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join(timeout=5)
