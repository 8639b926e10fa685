"""GUI inputs bound to state edits: make an input from the table of fields, run its edit,
tell the browser that made a refused edit why, and put the input back to the state's value.

Callbacks never change the state themselves: they call one :class:`~app.live.state.AppState`
method, which validates under its lock. Setting an input from the state (``set``) does not
re-enter its callback.

An input made with a *reader* (a function of no arguments that reads its value off the state)
is bound to it: :meth:`Binding.refresh` sets every bound input to what its reader says, so an
input follows the state whoever changed it (another browser, undo, a study's cell, a load).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from app.live.state import AppState, EditError
from app.scenario.fields import MAX_WAYPOINTS, Field, FieldError
from app.scenario.model import ScenarioError

log = logging.getLogger(__name__)


UNIT_IN_LABEL = ("kg", "kg m²")
"""Units a number input's label carries (the vehicle's masses and inertias, whose units are
not read off their names); every unit is in the input's hint."""


def shown_value(value: float, step: float) -> float:
    """``value`` as an input shows it: to two digits past its step, |x| < 1e-12 as 0 (a start
    of cos(π/2)·7 shows 0, not 0.0000000)."""
    if not math.isfinite(value) or abs(value) < 1e-12:
        return 0.0 if math.isfinite(value) else value
    digits = max(0, -math.floor(math.log10(step))) + 2 if step > 0 else 6
    return round(value, digits)


def step_for(lo: float, hi: float) -> float:
    """A number input's step: about a thousandth of its range, a power of ten."""
    span = hi - lo
    return 10 ** math.floor(math.log10(span / 1000)) if 0 < span < math.inf else 0.01


class Binding:
    """What every panel shares: the server, the state, notifications and guarded edits."""

    def __init__(
        self,
        server: viser.ViserServer,
        state: AppState,
        request_sync: Callable,
        sent: Callable[[Any], object | None] | None = None,
    ):
        self.server = server
        self.state = state
        self.request_sync = request_sync
        """Ask the viewer to rebuild the inputs from the state on its next frame."""
        self.sent = sent
        """What a client last sent for an input (:meth:`app.server.UpdateGuard.client_value`),
        or None: an update's callback runs on viser's thread pool, and meanwhile the render
        thread may have set the input again (the timeline follows t)."""
        self._local = threading.local()
        self._bound: list[tuple[Any, Callable[[], Any]]] = []

    # -- state to GUI --------------------------------------------------------------------------
    def syncing(self) -> bool:
        return getattr(self._local, "syncing", False)

    def set(self, handle, value) -> None:
        """Set a GUI value from the state without re-entering its callback."""
        self._local.syncing = True
        try:
            step = getattr(handle, "step", None)
            if isinstance(value, float) and isinstance(step, int | float):
                value = shown_value(value, float(step))
            if handle.value != value:
                handle.value = value
        finally:
            self._local.syncing = False

    @staticmethod
    def now(value: Any) -> Any:
        """``value``, or what it reads now if it is a reader."""
        return value() if callable(value) else value

    def follow(self, handle, value: Any) -> Any:
        """Bind ``handle`` to ``value`` if it is a reader; returns ``handle``."""
        if callable(value):
            self._bound.append((handle, value))
        return handle

    def refresh(self) -> None:
        """Set every bound input that is still on screen to its reader's value (a reader that
        no longer reads, say of a term just removed, is skipped: its panel is being rebuilt)."""
        self._bound = [(h, read) for h, read in self._bound if not h._impl.removed]
        for h, read in self._bound:
            try:
                value = read()
            except (KeyError, IndexError, AttributeError):
                continue
            options = getattr(h, "options", None)
            if options is not None and value not in options:
                continue  # a dropdown offers what it was built with: its panel is rebuilt
            if isinstance(value, int | float) and not isinstance(value, bool):
                lo, hi = getattr(h, "min", None), getattr(h, "max", None)
                if lo is not None and hi is not None:
                    value = float(np.clip(value, lo, hi))
            self.set(h, value)

    def quietly(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` (which sets GUI or scene values) without re-entering their callbacks."""
        self._local.syncing = True
        try:
            fn()
        finally:
            self._local.syncing = False

    # -- GUI to state --------------------------------------------------------------------------
    def notify(self, client, title: str, body: str, error: bool = True) -> None:
        if client is not None:
            client.add_notification(
                title, body, auto_close_seconds=6.0, color="red" if error else "blue"
            )

    def edit(self, event, fn: Callable[[], Any], revert: Callable | None = None) -> bool:
        """Run one state edit for a GUI event; on refusal tell that browser and revert the input."""
        if self.syncing():
            return False
        client = getattr(event, "client", None)
        try:
            fn()
            return True
        except (EditError, ScenarioError, FieldError) as exc:
            self.notify(client, "Not applied", str(exc))
        except Exception as exc:  # a fault of ours: logged, told, and the app goes on
            log.exception("an edit failed")
            self.notify(
                client,
                "Not applied",
                f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}",
            )
        if revert is not None:
            revert()
        return False

    def number(
        self,
        spec: Field,
        value: Any,
        on_change: Callable[..., Any],
        *,
        label: str | None = None,
    ):
        """A number input (or a slider) for ``spec``: its range, step, label and hint.

        ``value`` is the value, or a reader of it (the input then follows the state). A refused
        value is reverted from the state (the viewer rebuilds the inputs).
        """
        lo, hi = spec.low, spec.high
        gui = self.server.gui
        text = label or spec.label
        if spec.unit in UNIT_IN_LABEL and label is None:
            text = f"{text} [{spec.unit}]"
        hint = f"{spec.hint} [{spec.unit}]" if spec.unit else spec.hint
        h: Any
        step = spec.step or (0.1 if spec.widget == "slider" else step_for(lo, hi))
        shown = shown_value(float(np.clip(self.now(value), lo, hi)), step)
        if spec.widget == "slider":
            h = gui.add_slider(text, lo, hi, step, shown, hint=hint or None)
        else:
            h = gui.add_number(text, shown, min=lo, max=hi, step=step, hint=hint or None)

        self.on_update(h, on_change)
        return self.follow(h, value)

    def dropdown(
        self,
        spec: Field,
        value: Any,
        on_change: Callable[..., Any],
        *,
        label: str | None = None,
        options: tuple[str, ...] | None = None,
    ):
        """A dropdown for a choice field (``value`` or its reader); a refused choice is
        reverted from the state."""
        h = self.server.gui.add_dropdown(
            label or spec.label,
            options or spec.choices,
            initial_value=self.now(value),
            hint=spec.hint or None,
        )
        self.on_update(h, on_change)
        return self.follow(h, value)

    def on_update(self, handle, on_change: Callable[..., Any]) -> None:
        """Run ``on_change(handle.value)`` as a guarded edit on every update of ``handle``."""

        def changed(event) -> None:
            value = handle.value
            if event.client is not None and self.sent is not None:
                sent = self.sent(handle)  # what the user set, not what the server set since
                value = value if sent is None else sent
            self.edit(event, lambda: on_change(value), self.request_sync)

        handle.on_update(changed)

    def on_click(self, button, fn: Callable[[], Any]) -> None:
        """Run ``fn()`` as a guarded edit on every click of ``button``."""

        def clicked(event) -> None:
            self.edit(event, fn)

        button.on_click(clicked)

    def checkbox(
        self,
        spec: Field,
        value: Any,
        on_change: Callable[..., Any],
        *,
        label: str | None = None,
    ):
        h = self.server.gui.add_checkbox(
            label or spec.label, self.now(value), hint=spec.hint or None
        )
        self.on_update(h, on_change)
        return self.follow(h, value)

    def field_input(
        self, spec: Field, value: Any, on_change: Callable[..., Any], *, label: str | None = None
    ):
        """The input the table of fields names for ``spec`` (number, slider, dropdown, box)."""
        if spec.widget == "checkbox":
            return self.checkbox(spec, value, on_change, label=label)
        if spec.choices:
            return self.dropdown(spec, value, on_change, label=label)
        if spec.widget == "points":
            return self.points(spec, value, on_change, label=label)
        return self.number(spec, value, on_change, label=label)

    def points(
        self, spec: Field, value, on_change: Callable[..., Any], *, label: str | None = None
    ):
        """A text input of ``x,y; x,y; ...`` points (``value`` or its reader)."""
        h = self.server.gui.add_text(
            label or "waypoints x,y; x,y; ...",
            points_text(self.now(value)),
            hint=spec.hint or None,
        )
        self.on_update(h, lambda text: on_change(parse_points(text)))
        return self.follow(h, (lambda: points_text(value())) if callable(value) else value)


def remove(handle) -> None:
    """Remove a GUI element, a folder's contents first (leaves before their folder).

    viser's own ``remove`` of a folder sends the folder's removal before its children's: a page
    then logged "Tried to update non-existent component" for elements made in it just before
    (about 160 in 20 quick loads). Removed leaves first, it logs none.
    """
    for child in tuple(getattr(handle, "_children", {}).values()):
        if not child._impl.removed:
            remove(child)
    if not handle._impl.removed:
        handle.remove()


def show_running(go, cancel, running: bool) -> None:
    """A background job's buttons: ``go`` waits while it runs, ``cancel`` acts only then (set
    only when they change: each frame asks)."""
    if go.disabled != running:
        go.disabled = running
    if cancel.disabled == running:
        cancel.disabled = not running


def points_text(points) -> str:
    """Points as a points input shows them: ``x,y; x,y``."""
    return "; ".join(f"{a:g},{b:g}" for a, b in points)


def parse_points(text: str) -> list[tuple[float, ...]]:
    """``"x,y; x,y"`` as a list of pairs, else :class:`EditError` naming the text.

    Text longer than :data:`MAX_WAYPOINTS` points could be is refused before it is parsed.
    """
    if len(text) > 64 * MAX_WAYPOINTS:
        raise EditError(f"waypoints: {len(text)} characters; at most {MAX_WAYPOINTS} points")
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in text.split(";") if p.strip()]
    except ValueError:
        raise EditError(f"waypoints {text[:80]!r}: write x,y pairs separated by ';'") from None
    if any(len(p) != 2 for p in pts):
        raise EditError(f"waypoints {text[:80]!r}: each point needs exactly x,y")
    return pts
