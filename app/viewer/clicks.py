"""A click on the surface: intersect its ray with the displayed V*, then do what the click mode
says (place, remove or select an obstacle, add a waypoint, set the start or the goal, place
another vehicle; 'set goal' moves the goal of the vehicle picked on the Run tab)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.viewer.binding import Binding

CLICK_MODES = (
    "place obstacle",
    "draw path",
    "remove obstacle",
    "select obstacle",
    "set start",
    "set goal",
    "place another vehicle",
    "nothing",
)
MAX_DRAWN = 500
"""Waypoints a drawn path may have (the table of fields' limit)."""


class Clicks:
    """Handles ``scene.on_click`` events for the mode chosen on the Run tab."""

    def __init__(
        self,
        bind: Binding,
        mode: Callable[[], str],
        *,
        drawing: list,
        on_drawn: Callable[[], None],
        on_select: Callable[[int], None],
        picked: Callable[[], int] = lambda: 0,
    ):
        self.bind = bind
        self.mode = mode
        self.drawing = drawing
        """The waypoints of the path being drawn (the Run tab's, shared)."""
        self.on_drawn = on_drawn
        self.on_select = on_select
        self.picked = picked
        """The vehicle picked on the Run tab (0: the main one): 'set goal' moves its goal."""

    def hit_point(self, origin, direction):
        """Where the ray meets the displayed surface, or None (also for a ray that is no ray:
        not finite, or of length zero)."""
        o = np.asarray(origin, dtype=float).reshape(-1)
        d = np.asarray(direction, dtype=float).reshape(-1)
        if o.size != 3 or d.size != 3 or not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            return None
        if not np.linalg.norm(d) > 1e-12:
            return None
        return self.bind.state.hit_point(o, d)

    def on_click(self, event) -> None:
        mode = self.mode()
        if mode == "nothing":
            return
        bind, st = self.bind, self.bind.state
        hit = self.hit_point(event.ray_origin, event.ray_direction)
        if hit is None:
            bind.notify(
                event.client,
                "Missed the surface",
                "That click did not hit the surface (sky or beyond its edge); nothing changed.",
            )
            return
        x, y = float(hit[0]), float(hit[1])
        if mode == "place obstacle":
            bind.edit(event, lambda: st.add_obstacle(x, y))
        elif mode == "draw path":
            if len(self.drawing) >= MAX_DRAWN:
                bind.notify(event.client, "Path too long", f"at most {MAX_DRAWN} waypoints")
                return
            self.drawing.append((x, y))
            self.on_drawn()
        elif mode in ("remove obstacle", "select obstacle"):
            oid = st.nearest_obstacle(x, y)
            if oid is None:
                bind.notify(
                    event.client,
                    "No obstacle there",
                    f"No obstacle near ({x:.2f}, {y:.2f}).",
                    error=False,
                )
            elif mode == "remove obstacle":
                bind.edit(event, lambda: st.remove_obstacle(oid))
            else:
                self.on_select(oid)
        elif mode == "set start":
            bind.edit(event, lambda: st.set_start(x=x, y=y))
        elif mode == "set goal":
            k = self.picked()
            if k == 0:
                bind.edit(event, lambda: st.set_goal(x, y))
            else:
                bind.edit(event, lambda: st.update_other(k - 1, x_f=x, y_f=y))
        elif mode == "place another vehicle":
            bind.edit(event, lambda: st.add_other(x, y))
