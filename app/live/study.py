"""The app's gain study: K* and a of the scenario as it is, over a grid of values, computed in a
background process on this machine; a heat map of the success rate with the current gains
marked, and any cell's gains adopted as one edit."""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import NDArray

from app.experiments.study import Study, StudyError, Vary
from app.experiments.study_run import StudyResult, grids
from app.live.jobs import StudyJob
from app.scenario.fields import field
from surfaces.colormap import colormap

GAINS = ("K_star", "a")
"""The two gains the app's study varies (any field: ``virtual-surfaces study``)."""
CELL = 36
"""Pixels a side of a heat map cell."""


class GainStudy:
    """One study at a time for the app: its job, status and result."""

    def __init__(self, state, error: type[ValueError]):
        self.state = state
        self.error = error
        """What a refused request raises (the state's EditError)."""
        self.job: StudyJob | None = None
        self.result: StudyResult | None = None
        self.made_at = -1
        self.status = "no study yet"
        self.version = 0
        """Increases when a result arrives (the panel redraws)."""
        self._lock = threading.Lock()

    def start(self, k_range: tuple[float, float], a_range: tuple[float, float], count: int,
              starts: int, t_end: float) -> None:  # fmt: skip
        """Run the study of the scenario as it is now (refused in one line if it cannot)."""
        EditError = self.error
        for name, (lo, hi) in zip(GAINS, (k_range, a_range), strict=True):
            for v in (lo, hi):
                field("descent", name).parse(v, f"study {name}", EditError)
            if not lo < hi:
                raise EditError(f"study {name}: from {lo:g} to {hi:g}: the first must be smaller")
        count = int(field("run", "study_values").parse(count, "values per gain", EditError))
        starts = int(field("run", "study_starts").parse(starts, "study starts", EditError))
        t_end = field("run", "basin_t_end").parse(t_end, "study duration", EditError)
        with self._lock:
            if self.job is not None and self.job.running:
                raise EditError("a study is already running: wait or cancel it")
            scenario, made_at = self.state.scenario, self.state.edit_version
            varies = tuple(
                Vary(name, tuple(float(v) for v in np.linspace(lo, hi, count)))
                for name, (lo, hi) in zip(GAINS, (k_range, a_range), strict=True)
            )
            try:
                study = Study(scenario, varies, starts=starts, t_end=t_end)
            except (StudyError, ValueError) as exc:
                raise EditError(f"study: {exc}") from None

            def progress(f: float) -> None:
                self.status = f"study: {100 * f:.0f} % of {count * count} combinations"

            def done(result: StudyResult | None, error: str | None) -> None:
                with self._lock:
                    if result is None:
                        self.status = f"study failed: {error}"
                    else:
                        self.result, self.made_at = result, made_at
                        best = result.best()
                        row = result.rows[best]
                        self.status = (
                            f"{count} x {count} gains x {starts} starts x {t_end:g} s in "
                            f"{result.seconds:.1f} s; best {study.describe(best)}: success "
                            f"{100 * row['success']:.0f} %, settle p95 {row['settle_p95']:.1f} s"
                        )
                    self.version += 1

            self.job = StudyJob(study, progress, done)
            self.status = f"study: {count} x {count} gains x {starts} starts, starting"

    def cancel(self) -> None:
        job = self.job
        if job is not None and job.running:
            job.cancel()
            self.status = "study cancelled"
            self.version += 1

    @property
    def current(self) -> bool:
        return self.result is not None and self.made_at == self.state.edit_version

    def adopt(self, i: int, j: int) -> None:
        """The gains of cell (K* number i, a number j) as one edit."""
        EditError = self.error
        result = self.result
        if result is None:
            raise EditError("no study yet: run one first")
        n1 = len(result.study.varies[1].values)
        k = i * n1 + j
        if k not in result.rows:
            raise EditError(f"study cell {i}, {j}: no such cell")
        self.state.adopt_strategy(result.study.scenario_of(k).strategy, self.made_at)
        with self._lock:
            self.made_at = self.state.edit_version  # only its gains changed: still current
            self.version += 1

    def heat_map(self) -> NDArray:
        """The success rate as an image (rows: a, bottom to top; columns: K*), the cell of the
        current gains outlined in white, the best one in red."""
        result = self.result
        assert result is not None
        success = np.nan_to_num(grids(result, "success"), nan=0.0)  # (n_a, n_K)
        rows, cols = success.shape
        img = colormap(success.ravel()).reshape(rows, cols, 3)[::-1]  # a grows upward
        img = np.repeat(np.repeat(img, CELL, axis=0), CELL, axis=1).copy()
        study = result.study
        best = study.combination(result.best())
        kv, av = study.varies[0].values, study.varies[1].values
        self._outline(img, kv.index(best[0]), rows - 1 - av.index(best[1]), (220, 40, 40))
        gains = self.state.scenario.strategy
        k_now, a_now = getattr(gains, "K_star", None), getattr(gains, "a", None)
        if hasattr(gains, "gains"):
            k_now, a_now = gains.gains.K_star, gains.gains.a
        if k_now is not None and a_now is not None:
            i = int(np.argmin(np.abs(np.array(kv) - k_now)))
            j = int(np.argmin(np.abs(np.array(av) - a_now)))
            if abs(kv[i] - k_now) < 1e-9 and abs(av[j] - a_now) < 1e-9:
                self._outline(img, i, rows - 1 - j, (255, 255, 255))
        return img

    @staticmethod
    def _outline(img: NDArray, col: int, row: int, colour: tuple[int, int, int]) -> None:
        y0, x0, w = row * CELL, col * CELL, 3
        img[y0 : y0 + CELL, x0 : x0 + w] = colour
        img[y0 : y0 + CELL, x0 + CELL - w : x0 + CELL] = colour
        img[y0 : y0 + w, x0 : x0 + CELL] = colour
        img[y0 + CELL - w : y0 + CELL, x0 : x0 + CELL] = colour
