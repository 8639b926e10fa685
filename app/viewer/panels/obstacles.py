"""The Obstacles tab: α and β for the next click, the selected obstacle's inputs, a list with a
delete button each, clear all. Updated in place: a click adds one button, not a new list."""

from __future__ import annotations

import functools

import viser

from app.scenario.fields import field
from app.viewer.binding import Binding, remove

LISTED = 40
"""Obstacles listed with a delete button (the rest are counted)."""


class ObstaclesPanel:
    def __init__(self, bind: Binding, tab):
        st, gui = bind.state, bind.server.gui
        self.bind = bind
        self.selected: int | None = None
        with tab:
            self.header = gui.add_markdown("")
            self.default_alpha = bind.number(
                field("obstacle", "alpha"),
                st.default_alpha,
                lambda v: st.set_obstacle_defaults(alpha=v),
                label="new obstacle alpha",
            )
            self.default_beta = bind.number(
                field("obstacle", "beta"),
                st.default_beta,
                lambda v: st.set_obstacle_defaults(beta=v),
                label="new obstacle beta",
            )
            clear = gui.add_button("Clear all obstacles", icon=viser.Icon.TRASH, color="red")
            self.selected_slot = gui.add_folder("Selected obstacle")
            self.list = gui.add_folder("All obstacles (click to delete)")
            self.more = gui.add_markdown("")
        self.buttons: dict[int, tuple] = {}  # id -> (button, label)
        self._selected_key: tuple | None = None
        self._selected_widgets: list = []
        bind.on_click(clear, st.clear_obstacles)

    def select(self, oid: int) -> None:
        """Highlight obstacle ``oid`` and show its inputs (on the next frame)."""
        self.selected = oid
        self.bind.request_sync()

    def invalidate(self) -> None:
        """Rebuild the selected obstacle's inputs from the state (after a refused edit)."""
        self._selected_key = None

    def refresh(self) -> None:
        """Bring the tab up to date, touching only what changed (a click adds one button)."""
        bind, st, gui = self.bind, self.bind.state, self.bind.server.gui
        obstacles = st.obstacles()
        ids = [i for i, _ in obstacles]
        if self.selected not in ids:
            self.selected = None  # nothing highlighted until one is picked
        header = (
            f"**{len(obstacles)} obstacles.** Click the surface to place one "
            "(mode 'place obstacle' on the Run tab)."
        )
        if self.header.content != header:
            self.header.content = header
        bind.set(self.default_alpha, st.default_alpha)
        bind.set(self.default_beta, st.default_beta)
        # the selected obstacle's inputs: rebuilt when the selection or its values change
        sel = dict(obstacles).get(self.selected) if self.selected is not None else None
        key = (self.selected, sel)
        if key != self._selected_key:
            for h in self._selected_widgets:
                remove(h)
            self._selected_widgets = []
            self._selected_key = key
            if sel is not None and self.selected is not None:
                oid: int = self.selected
                with self.selected_slot:
                    f = gui.add_folder(f"obstacle #{oid}")
                with f:
                    for name in ("x_o", "y_o", "alpha", "beta"):
                        bind.number(
                            field("obstacle", name),
                            lambda n=name, i=oid: getattr(dict(st.terms())[i], n),
                            lambda v, n=name: st.update_term(oid, **{n: v}),
                        )
                self._selected_widgets = [f]  # listed once its inputs are all there
        # the list: buttons added and removed by id, relabelled when an obstacle changes
        want = {
            oid: f"✕ #{oid} at ({o.x_o:.2f}, {o.y_o:.2f}) a={o.alpha:g} b={o.beta:g}"
            for oid, o in obstacles[:LISTED]
        }
        for oid in [i for i in self.buttons if i not in want]:
            remove(self.buttons.pop(oid)[0])
        for oid, label in want.items():
            have = self.buttons.get(oid)
            if have is None:
                with self.list:
                    btn = gui.add_button(label)
                bind.on_click(btn, functools.partial(st.remove_obstacle, oid))
                self.buttons[oid] = (btn, label)
            elif have[1] != label:
                have[0].label = label
                self.buttons[oid] = (have[0], label)
        more = (
            f"... and {len(obstacles) - LISTED} more (remove by clicking them)"
            if len(obstacles) > LISTED
            else ""
        )
        if self.more.content != more:
            self.more.content = more
