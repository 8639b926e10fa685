"""The Basins tab: compute the basin map of the scenario as it is (in a background process),
and colour the surface by each start's outcome."""

from __future__ import annotations

import viser

from app.live.state import EditError
from app.text import plain
from app.viewer.binding import Binding, show_running
from app.viewer.colour_bar import Bar, colour_bar, label, linear_ticks
from app.viewer.surface_mesh import COLOUR_MODES, basin_scale

STARTS_PER_SIDE = ("25", "50", "100")


class BasinsPanel:
    def __init__(self, bind: Binding, tab):
        st, gui = bind.state, bind.server.gui
        self.bind = bind
        with tab:
            gui.add_markdown(
                "Simulate a grid of starts over the region shown, in a background process, and "
                "colour the surface by where each start ends."
            )
            self.starts = gui.add_dropdown("starts per side", STARTS_PER_SIDE, initial_value="50")
            self.t_end = gui.add_slider("simulated time (s)", 5.0, 120.0, 5.0, 60.0)
            self.live = gui.add_checkbox(
                "Live: map every edit",
                False,
                hint="recompute the map after every edit (50 x 50 starts over the scenario's "
                "duration, in a background process; a new edit drops the map under way)",
            )
            self.go = gui.add_button("Compute basin map", icon=viser.Icon.MAP)
            self.cancel = gui.add_button("Cancel", disabled=True)
            self.colour_by = gui.add_dropdown(
                "Colour the surface by", COLOUR_MODES, initial_value=COLOUR_MODES[0]
            )
            self.info = gui.add_markdown(st.basin_status)
            self.bar = gui.add_image(
                colour_bar("basin", linear_ticks(0.0, 1.0)),
                label="colours of the basin map",
                visible=False,
            )
            self.bar_note = gui.add_markdown("")
        self._bar_key: tuple | None = None
        self.shown_bar: Bar | None = None
        """The basin map's colour bar shown, with its caption (presenter mode draws it larger)."""

        def start() -> None:
            starts = self.starts.value
            if starts not in STARTS_PER_SIDE:
                raise EditError(f"starts per side = {str(starts)[:40]!r}: one of 25, 50, 100")
            st.start_basins(int(starts), self.t_end.value)

        bind.on_click(self.go, start)

        bind.on_click(self.cancel, st.cancel_basins)

        @self.live.on_update
        def _(event) -> None:
            on = self.live.value
            bind.edit(event, lambda: st.live_basins.set(on is True))

    @property
    def mode(self) -> str:
        """The colour mode chosen (V* for anything that is not one)."""
        mode = self.colour_by.value
        return mode if mode in COLOUR_MODES else COLOUR_MODES[0]

    def shown_mode(self, src) -> str | None:
        """The basin colour mode the surface shows, or None: V*'s colours (the mode is V*, or
        no map current for the scenario is drawn, as ``src``, the mesh's source, says)."""
        return None if src.basin is None or self.mode == COLOUR_MODES[0] else self.mode

    def draw(self) -> None:
        st = self.bind.state
        st.live_basins.tick()
        if self.live.value != st.live_basins.on:  # whoever switched it
            self.bind.set(self.live, st.live_basins.on)
        show_running(self.go, self.cancel, st.basins_running or st.live_basins.on)
        stale = st.basin is not None and not st.basin_current
        text = plain(st.basin_status) + (
            "  \n*(the scenario changed since this map)*" if stale else ""
        )
        if self.info.content != text:
            self.info.content = text
        basin, mode = st.basin, self.mode
        key = (id(basin), mode)
        if key == self._bar_key:
            return
        self._bar_key = key
        self.bar.visible = basin is not None and mode != COLOUR_MODES[0]
        if basin is None or mode == COLOUR_MODES[0]:
            self.bar_note.content = ""
            self.shown_bar = None
            return
        lo, hi, cmap = basin_scale(basin, mode)
        if mode == COLOUR_MODES[1]:
            bar = Bar(
                "final distance [m] (log scale)",
                linear_ticks(lo, hi, log=True),
                cmap,
                marks=((0.0, f"tolerance {basin.tol:g}"),),
                caption=f"Final distance to the goal from {label(10**lo)} to {label(10**hi)} m "
                "(log scale). Green: "
                "ended within the tolerance. Red cells: stuck (stopped away from the goal).",
            )
        else:
            bar = Bar(
                "time to reach [s]",
                linear_ticks(lo, hi),
                cmap,
                caption=f"Time to reach the goal from {lo:.3g} to {hi:.3g} s (the 2nd to 98th "
                "percentile of the starts that reached it); grey: never reached; red: stuck.",
            )
        self.shown_bar = bar
        self.bar.image = bar.image()
        self.bar_note.content = bar.caption
