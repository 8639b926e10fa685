"""The Run tab: play, step, reset, speed, what a click does, overlays, the view, drawing a path."""

from __future__ import annotations

import viser

from app.live.snapshot import Snapshot
from app.scenario.fields import FIELDS
from app.viewer.binding import Binding
from app.viewer.clicks import CLICK_MODES


class RunPanel:
    def __init__(self, bind: Binding, tab, on_drawn):
        gui, st = bind.server.gui, bind.state
        self.bind = bind
        self.drawing: list[tuple[float, float]] = []
        """Waypoints clicked in mode 'draw path', not yet a path."""
        self._on_drawn = on_drawn
        with tab:
            self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.step_button = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.reset_button = gui.add_button("Reset", icon=viser.Icon.REFRESH)
            self.speed = bind.number(FIELDS["speed"], st.speed, st.set_speed)
            self.click_mode = gui.add_dropdown(
                "Click on surface", CLICK_MODES, initial_value=CLICK_MODES[0]
            )
            self.show_force = gui.add_checkbox("Show virtual force", True)
            self.show_heading = gui.add_checkbox("Show heading", True)
            self.show_fields = gui.add_checkbox("Show X1, X2 at the disk", False)
            self.exaggeration = bind.number(
                FIELDS["exaggeration"], st.display.exaggeration, st.set_exaggeration
            )
            res, offered = str(st.display.resolution), FIELDS["resolution"].choices
            self.resolution = bind.dropdown(  # the app's own resolution is always offered
                FIELDS["resolution"],
                res,
                st.set_resolution,
                options=offered if res in offered else (res, *offered),
            )
            self.fit_button = gui.add_button("Fit view to scenario")
            with gui.add_folder("Draw a path (click mode 'draw path')"):
                self.path_speed = bind.number(FIELDS["path_speed"], 1.0, lambda v: None)
                self.path_closed = gui.add_checkbox("closed loop", False)
                self.path_finish = gui.add_button("Finish path")
                self.path_cancel = gui.add_button("Clear drawn points")
                self.path_info = gui.add_markdown("0 points drawn")

        @self.path_finish.on_click
        def _(event) -> None:
            pts = list(self.drawing)
            closed, speed = self.path_closed.value, self.path_speed.value
            if bind.edit(event, lambda: st.set_path(pts, closed, speed)):
                self.clear_drawing()

        bind.on_click(self.path_cancel, self.clear_drawing)
        bind.on_click(self.play, lambda: st.set_playing(not st.playing))
        bind.on_click(self.step_button, st.step_once)
        bind.on_click(self.reset_button, st.reset)
        bind.on_click(self.fit_button, st.refit)

    def clear_drawing(self) -> None:
        self.drawing.clear()
        self.drawn()

    def drawn(self) -> None:
        """The waypoints changed: say how many, and show them."""
        n = len(self.drawing)
        self.path_info.content = f"{n} points drawn" + (
            "; finish to make them a smooth path" if n >= 2 else ""
        )
        self._on_drawn(self.drawing)

    def sync(self) -> None:
        """Inputs back to the state's values (after a load or a refused edit)."""
        st = self.bind.state
        self.bind.set(self.speed, st.speed)
        self.bind.set(self.exaggeration, st.display.exaggeration)
        self.bind.set(self.resolution, str(st.display.resolution))

    def draw(self, snap: Snapshot) -> None:
        self.play.label = "Pause" if snap.playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if snap.playing else viser.Icon.PLAYER_PLAY

    @property
    def overlays(self) -> dict[str, bool]:
        return {
            "force": self.show_force.value,
            "heading": self.show_heading.value,
            "fields": self.show_fields.value,
        }
