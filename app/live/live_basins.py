"""The Basins tab's *Live* switch: the basin map recomputed after every edit.

While it is on, every edit of the scenario (a click's obstacle, a dragged term, a gain, a load)
asks the live worker (:class:`app.live.jobs.LiveBasinWorker`, one process that stays up) for a
map of the scenario as it is now: 50 starts a side over the scenario's duration, on the region
shown. A newer edit overtakes the map under way, which is dropped. A map is put on the surface
only if it is for the edit the scenario is at when it arrives; an older one is never shown.
"""

from __future__ import annotations

import time

from app.experiments.basins import BasinMap
from app.experiments.targets import BasinError
from app.live.jobs import LiveBasinWorker

LIVE_GRID = 50
"""Starts per side of a live map."""
QUIET = 0.1
"""Seconds without a new edit before a map is asked for (a drag is many edits, a frame or two
apart; a map under way is dropped at a newer edit anyway)."""


class LiveBasins:
    """The live map of an :class:`app.live.state.AppState` (its lock, scenario, edit version,
    region and basin map fields)."""

    def __init__(self, state):
        self.state = state
        self.on = False
        self._worker: LiveBasinWorker | None = None
        self._asked = -1
        """The edit a map was last asked for."""
        self._seen, self._seen_at = -1, 0.0
        """The edit version last seen, and when it was first seen."""
        self.asked_at: dict[int, float] = {}
        """When the map of each edit was asked for (monotonic seconds)."""
        self.latency: list[float] = []
        """Seconds from each edit to its map on the surface (measured, for the benchmark)."""

    def set(self, on: bool) -> None:
        """Switch it on (a map of the scenario now is asked for at once) or off."""
        on = bool(on)
        if on == self.on:
            return
        self.on = on
        if on:
            if self._worker is None:
                self._worker = LiveBasinWorker(self._progress, self._done)
            self._asked = -1
            self.state.basin_status = "live basin map: starting"
        else:
            self.stop()
            self.state.basin_status = "live basin map off"

    def tick(self) -> None:
        """Called every frame: ask for a map once the scenario has been still for QUIET s."""
        st = self.state
        if not self.on or self._worker is None:
            return
        now = time.monotonic()
        with st.lock:
            edit = st.edit_version
            if edit != self._seen:
                self._seen, self._seen_at = edit, now
            if edit == self._asked or now - self._seen_at < QUIET:
                return
            self._asked = edit
            g = st.display.grid
            t_end = min(max(st.scenario.duration, 1.0), 300.0)
            try:
                self._worker.request(
                    st.scenario, LIVE_GRID, t_end, (g.x_min, g.x_max, g.y_min, g.y_max), edit
                )
            except BasinError as exc:
                st.basin_status = f"live basin map: {exc}"
                return
            self.asked_at[edit] = self._seen_at
            st.basin_status = f"live basin map: {LIVE_GRID} x {LIVE_GRID} starts, {t_end:g} s"

    def _progress(self, edit: int, f: float) -> None:
        st = self.state
        with st.lock:
            if edit == st.edit_version and self.on:
                st.basin_status = f"live basin map: {100 * f:.0f} %"

    def _done(self, edit: int, result: BasinMap | None, error: str | None) -> None:
        st = self.state
        with st.lock:
            if not self.on or edit != st.edit_version:
                return  # for a scenario that has moved on: never shown
            if result is None:
                st.basin_status = f"live basin map failed: {error}"
                return
            st.surface_version += 1  # first: who sees the map sees it drawn
            st.basin_status = result.summary() + " · live"
            st.basin, st.basin_edit = result, edit
            if edit in self.asked_at:
                self.latency.append(time.monotonic() - self.asked_at.pop(edit))

    def stop(self) -> None:
        if self._worker is not None:
            self._worker.stop()
            self._worker = None
        self.on = False
