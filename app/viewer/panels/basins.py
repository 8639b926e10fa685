"""The Basins tab: compute the basin map of the scenario as it is (in a background process),
and colour the surface by each start's outcome."""

from __future__ import annotations

import viser

from app.live.state import EditError
from app.viewer.binding import Binding
from app.viewer.surface_mesh import COLOUR_MODES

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
            self.go = gui.add_button("Compute basin map", icon=viser.Icon.MAP)
            self.cancel = gui.add_button("Cancel")
            self.colour_by = gui.add_dropdown(
                "Colour the surface by", COLOUR_MODES, initial_value=COLOUR_MODES[0]
            )
            self.info = gui.add_markdown(st.basin_status)

        def start() -> None:
            starts = self.starts.value
            if starts not in STARTS_PER_SIDE:
                raise EditError(f"starts per side = {str(starts)[:40]!r}: one of 25, 50, 100")
            st.start_basins(int(starts), self.t_end.value)

        bind.on_click(self.go, start)

        bind.on_click(self.cancel, st.cancel_basins)

    @property
    def mode(self) -> str:
        """The colour mode chosen (V* for anything that is not one)."""
        mode = self.colour_by.value
        return mode if mode in COLOUR_MODES else COLOUR_MODES[0]

    def draw(self) -> None:
        st = self.bind.state
        stale = st.basin is not None and not st.basin_current
        text = st.basin_status + ("  \n*(the scenario changed since this map)*" if stale else "")
        if self.info.content != text:
            self.info.content = text
