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
HEAT_SIZE = (340, 250)
"""Width and height of the heat map image in pixels."""
HEAT_AREA = (46, 8, 334, 214)
"""Left, top, right, bottom of its cells in the image (K* values and title under them, a's to
their left): the page script maps a click to a cell by these."""


class GainStudy:
    """One study at a time for the app: its job, status and result."""

    def __init__(self, state, error: type[ValueError]):
        self.state = state
        self.error = error
        """What a refused request raises (the state's EditError)."""
        self.job: StudyJob | None = None
        self.result: StudyResult | None = None
        self.status = "no study yet"
        self.version = 0
        """Increases when a result arrives (the panel redraws)."""
        self._lock = threading.Lock()
        self._current: tuple[tuple[int, int], bool] = ((-1, -1), False)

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
            if self.running:
                raise EditError("a study is already running: wait or cancel it")
            scenario = self.state.scenario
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
                        self.result = result
                        best = result.best()
                        row = result.rows[best]
                        named = study.describe(best).replace("K_star", "K*")
                        self.status = (
                            f"{count} x {count} gains x {starts} starts x {t_end:g} s in "
                            f"{result.seconds:.1f} s; best {named}: success "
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
    def running(self) -> bool:
        """The study is being computed (its Run button waits, its Cancel can act)."""
        job = self.job
        return job is not None and job.running

    @property
    def current(self) -> bool:
        """The result is of the scenario as it is, but for its gains (:meth:`Study.matches`)."""
        result, version = self.result, self.state.edit_version
        if result is None:
            return False
        if self._current[0] != (self.version, version):
            self._current = ((self.version, version), result.study.matches(self.state.scenario))
        return self._current[1]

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
        self.state.adopt_strategy(result.study.scenario_of(k).strategy, result.study.matches)
        with self._lock:
            self.version += 1

    def heat_map(self) -> NDArray:
        """The success rate as an image: a cell per (K*, a) with its percentage, K* along the
        bottom, a up the left; the cell of the current gains outlined in white, the best in red."""
        result = self.result
        assert result is not None
        success = np.nan_to_num(grids(result, "success"), nan=0.0)  # (n_a, n_K)
        study = result.study
        best = study.combination(result.best())
        kv, av = study.varies[0].values, study.varies[1].values
        gains = self.state.scenario.strategy
        k_now, a_now = getattr(gains, "K_star", None), getattr(gains, "a", None)
        if hasattr(gains, "gains"):
            k_now, a_now = gains.gains.K_star, gains.gains.a
        now = None
        if k_now is not None and a_now is not None:
            i = int(np.argmin(np.abs(np.array(kv) - k_now)))
            j = int(np.argmin(np.abs(np.array(av) - a_now)))
            if abs(kv[i] - k_now) < 1e-9 and abs(av[j] - a_now) < 1e-9:
                now = (i, j)
        return heat_map_image(success, kv, av, (kv.index(best[0]), av.index(best[1])), now)


def cell_box(i: int, j: int, cols: int, rows: int) -> tuple[int, int, int, int]:
    """Left, top, right, bottom (pixels) of cell (column i, row j; row 0 at the bottom)."""
    left, top, right, bottom = HEAT_AREA
    w, h = (right - left) / cols, (bottom - top) / rows
    r = rows - 1 - j  # a grows upward
    return (
        round(left + i * w),
        round(top + r * h),
        round(left + (i + 1) * w),
        round(top + (r + 1) * h),
    )


def heat_map_image(success: NDArray, kv, av, best: tuple[int, int], now) -> NDArray:
    """The image of :meth:`GainStudy.heat_map`: ``success`` (n_a, n_K) in [0, 1]."""
    from PIL import Image, ImageDraw, ImageFont

    rows, cols = success.shape
    img = Image.new("RGB", HEAT_SIZE, (255, 255, 255))
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=11)
    ink = (30, 30, 30)
    colours = colormap(success.ravel()).reshape(rows, cols, 3)
    for j in range(rows):
        for i in range(cols):
            x0, y0, x1, y1 = cell_box(i, j, cols, rows)
            c = tuple(int(v) for v in colours[j, i])
            draw.rectangle((x0, y0, x1 - 1, y1 - 1), fill=c)
            light = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2] > 140
            text = f"{100 * success[j, i]:.0f}%"
            if x1 - x0 >= 26:
                draw.text(((x0 + x1) / 2, (y0 + y1) / 2), text, fill=ink if light else (255,) * 3,
                          font=font, anchor="mm")  # fmt: skip
    for (i, j), colour in ((best, (220, 40, 40)), *(((now, (255, 255, 255)),) if now else ())):
        x0, y0, x1, y1 = cell_box(i, j, cols, rows)
        draw.rectangle((x0, y0, x1 - 1, y1 - 1), outline=colour, width=3)
    left, top, right, bottom = HEAT_AREA
    every = max(1, cols // 6)  # K* labels that fit
    for i in range(0, cols, every):
        x0, _, x1, _ = cell_box(i, 0, cols, rows)
        draw.text(((x0 + x1) / 2, bottom + 3), f"{kv[i]:g}", fill=ink, font=font, anchor="ma")
    draw.text(((left + right) / 2, HEAT_SIZE[1] - 3), "K*", fill=ink, font=font, anchor="md")
    for j in range(rows):
        _, y0, _, y1 = cell_box(0, j, cols, rows)
        draw.text((left - 4, (y0 + y1) / 2), f"{av[j]:g}", fill=ink, font=font, anchor="rm")
    draw.text((3, (top + bottom) / 2), "a", fill=ink, font=font, anchor="lm")
    return np.asarray(img).copy()
