"""Compare (in the Run tab): add a ghost run (another strategy, K* or vehicle, from the same
start), list the ghosts, remove one. The status line says which reached the goal first."""

from __future__ import annotations

import viser

from app.live.state import EditError
from app.scenario.fields import STRATEGIES, VEHICLE_KINDS, field
from app.text import plain
from app.viewer.binding import Binding

EXAMPLES = "compare-park, compare-keep-out, compare-gains"
"""The built-in comparisons for lectures (Scenario tab)."""


class ComparePanel:
    def __init__(self, bind: Binding):
        gui, st = bind.server.gui, bind.state
        self.bind = bind
        with gui.add_folder("Compare (ghost runs)", expand_by_default=False):
            gui.add_markdown(
                "A ghost is the vehicle from the same start, translucent, under another "
                "strategy, K* or vehicle, stepped with it. The mesh shows the vehicle's V*: a "
                "ghost under another strategy descends the surfaces that strategy lays. On the "
                f"Plots tab its lines are dashed. Built-in comparisons (Scenario tab): {EXAMPLES}."
            )
            self.strategy = gui.add_dropdown(
                "ghost strategy",
                ("same", *STRATEGIES),
                initial_value="same",
                hint="the ghost's strategy ('same': the vehicle's)",
            )
            spec = field("gains", "K_star")
            self.K_star = gui.add_number(
                "ghost K*",
                6.0,
                min=spec.low,
                max=spec.high,
                step=0.1,
                hint="τ*'s gain for the ghost (6.4.2); left as shown, the strategy's own",
            )
            self.vehicle = gui.add_dropdown(
                "ghost vehicle",
                ("same", *VEHICLE_KINDS),
                initial_value="same",
                hint="the ghost's vehicle ('same': the vehicle's)",
            )
            self.add = gui.add_button("Add ghost", icon=viser.Icon.COPY)
            self.listing = gui.add_markdown("no ghosts")
            self.pick = gui.add_dropdown("ghost to remove", ("-",), initial_value="-")
            self.remove = gui.add_button("Remove ghost", icon=viser.Icon.TRASH, color="red")
        self._K_shown = 6.0

        def add() -> None:
            K = self.K_star.value
            st.add_ghost(
                self.strategy.value,
                self.vehicle.value,
                None if abs(K - self._K_shown) < 1e-12 else K,
            )

        def remove() -> None:
            labels = [g.label for g in st.scenario.ghosts]
            if self.pick.value not in labels:
                raise EditError("remove ghost: pick one of the ghosts listed")
            st.remove_ghost(labels.index(self.pick.value))

        bind.on_click(self.add, add)
        bind.on_click(self.remove, remove)

    def sync(self) -> None:
        """The list of ghosts, and the K* shown as the vehicle's (after a load or an edit)."""
        s = self.bind.state.scenario
        gains = s.strategy.phase_gains()
        K = getattr(s.strategy, "K_star", None)
        if K is None:
            K = next((g.K_star for g in gains.values() if g.K_star != 0), 6.0)
        self._K_shown = float(K)
        self.bind.set(self.K_star, float(K))
        labels = tuple(g.label for g in s.ghosts)
        self.listing.content = (
            "\n".join(f"- ghost **{plain(label)}**" for label in labels) if labels else "no ghosts"
        )
        options = labels or ("-",)
        if tuple(self.pick.options) != options:
            self.pick.options = options
            self.bind.set(self.pick, options[0])
        self.remove.disabled = not labels
