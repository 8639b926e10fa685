"""The Run tab: play, step, reset, loop, speed, what a click does, the view (height, contours,
arrows, top view, colour bar), the legend of the markers, undo and redo, drawing a path."""

from __future__ import annotations

import math
from collections.abc import Callable

import viser

from app.live.snapshot import MeshSource, Snapshot
from app.scenario.fields import FIELDS
from app.viewer.binding import Binding
from app.viewer.clicks import CLICK_MODES
from app.viewer.colour_bar import Bar, colour_bar, linear_ticks
from app.viewer.markers import LEGEND
from app.viewer.panels.compare import ComparePanel
from app.viewer.panels.record import RecordPanel
from app.viewer.presenter import BUTTON
from app.viewer.recorder import Recorder
from app.viewer.surface_mesh import v_star_bar

KEYS = (
    # viser has no keyboard events for Python: this page script (run once, by an image's onerror
    # since HTML set as innerHTML runs no <script>) clicks the button a key names, as a media
    # player's keys do: Space Play / Pause, '.' Step, Ctrl-Z Undo, Ctrl-Y (or Ctrl-Shift-Z)
    # Redo, P presenter mode (Esc leaves it). Never while typing in an input; Space not on a
    # focused button, tab or slider (Space is theirs there).
    '<img alt="" style="display:none" src="data:image/gif;base64," onerror="'
    "if(!window.vsKeys){window.vsKeys=1;document.addEventListener('keydown',function(e){"
    "var t=e.target,on=function(s){return t.closest&&t.closest(s)};"
    "if(on('input,textarea,select,[contenteditable]'))return;var k=e.key.toLowerCase(),n=[];"
    "if(e.ctrlKey||e.metaKey){n=k==='z'&&!e.shiftKey?['Undo']:(k==='y'||k==='z')?['Redo']:[]}"
    "else if(!e.altKey&&k===' '&&!on('button,[role=tab],[role=slider]'))n=['Play','Pause'];"
    "else if(!e.altKey&&k==='.')n=['Step'];"
    "else if(!e.altKey&&(k==='p'||k==='escape'&&document.body.classList.contains('vs-present')))"
    f"n=['{BUTTON}'];"
    "if(!n.length)return;var b=Array.from(document.querySelectorAll('button')).find(function(x){"
    "return n.indexOf(x.textContent.trim())>=0});if(b){e.preventDefault();b.click();}});}"
    '">'
)
"""Keys, and the buttons they click (the buttons' hints name them)."""


def timeline_marks(marks: list[tuple[float, str, str]], end: float, most: int = 40) -> tuple:
    """The slider's marks for (t, what, kind) events: an edit is ✎, a phase switch its name;
    the last ``most`` of them, and a label only where it has room (a tenth of the run apart)."""
    from viser._messages import GuiSliderMark

    out, last = [], -math.inf
    for t, what, kind in marks[-most:]:
        label = None
        if t - last >= end / 10:
            label = what if kind == "switch" else "✎"
            last = t
        out.append(GuiSliderMark(value=float(t), label=label))
    return tuple(out)


class RunPanel:
    def __init__(self, bind: Binding, tab, on_drawn, view: dict[str, Callable]):
        gui, st = bind.server.gui, bind.state
        self.bind = bind
        self.drawing: list[tuple[float, float]] = []
        """Waypoints clicked in mode 'draw path', not yet a path."""
        self._on_drawn = on_drawn
        self._bar_key: tuple | None = None
        self.bar: Bar | None = None
        """The V* colour bar shown, with its caption (presenter mode draws it larger)."""
        with tab:
            self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="key: Space")
            self.step_button = gui.add_button(
                "Step", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="one step of the run (key: .)"
            )
            self.reset_button = gui.add_button("Reset", icon=viser.Icon.REFRESH)
            spec = FIELDS["timeline"]
            self.timeline = gui.add_slider(
                spec.label,
                0.0,
                float(st.scenario.duration),
                spec.step or 0.02,
                0.0,
                hint=f"{spec.hint} [{spec.unit}]; marks: edits and phase switches",
            )
            self.resume = gui.add_button(
                "Resume from here",
                icon=viser.Icon.PLAYER_SKIP_FORWARD,
                disabled=True,
                hint="continue the run from the time the timeline shows (what came after it is "
                "dropped; the surface is as it is now)",
            )
            self.undo_buttons = gui.add_button_group(
                "Edits", ("Undo", "Redo"), hint="the last 50 edits (Ctrl-Z, Ctrl-Y)"
            )
            self.present = gui.add_button(
                BUTTON,
                icon=viser.Icon.PRESENTATION,
                hint="the panel out of the way; t, the phase, the outcome, the colour bar and "
                "the legend drawn large over the view, for a projector (key: P; Esc leaves)",
            )
            gui.add_html(KEYS)
            self.loop = bind.checkbox(FIELDS["loop"], lambda: st.loop, st.set_loop)
            self.restart = bind.checkbox(
                FIELDS["restart_on_edit"], lambda: st.restart_on_edit, st.set_restart_on_edit
            )
            self.speed = bind.number(FIELDS["speed"], lambda: st.speed, st.set_speed)
            self.picked = gui.add_dropdown(
                "Vehicle shown",
                ("1",),
                initial_value="1",
                hint="whose state the status line and the plots show (vehicle 1 is the main one)",
                visible=False,
            )
            self.click_mode = gui.add_dropdown(
                "Click on surface",
                CLICK_MODES,
                initial_value=CLICK_MODES[0],
                hint="what a click on the surface does (obstacles: click one to select it)",
            )
            with gui.add_folder("View"):
                self.views = gui.add_button_group("Camera", ("Fit 3D view", "Top view"))
                self.height_mode = bind.dropdown(
                    FIELDS["height_mode"], lambda: st.display.mode, st.set_height_mode
                )
                self.exaggeration = bind.number(
                    FIELDS["exaggeration"], lambda: st.display.exaggeration, st.set_exaggeration
                )
                res, offered = str(st.display.resolution), FIELDS["resolution"].choices
                self.resolution = bind.dropdown(  # the app's own resolution is always offered
                    FIELDS["resolution"],
                    lambda: str(st.display.resolution),
                    st.set_resolution,
                    options=offered if res in offered else (res, *offered),
                )
                self.show_contours = gui.add_checkbox(
                    "Contours of V*", True, hint="lines of equal V* at round levels"
                )
                self.show_arrows = gui.add_checkbox(
                    "−∇V* arrows", False, hint="the slope's downhill direction on a coarse grid"
                )
                self.show_force = gui.add_checkbox(
                    "Show virtual force", True, hint="−∇V* at the vehicle (magenta arrow)"
                )
                self.show_heading = gui.add_checkbox(
                    "Show heading", True, hint="the heading θ (blue arrow)"
                )
                self.show_fields = gui.add_checkbox(
                    "Show X1, X2 at the disk",
                    False,
                    hint="the constraint distribution D's frame: X1 rolls, X2 = ∂θ turns",
                )
                self.colour_bar = gui.add_image(
                    colour_bar("V*", linear_ticks(0.0, 1.0)), label="colours of V*", format="png"
                )
                self.colour_note = gui.add_markdown("")
            self.compare = ComparePanel(bind)
            self.record = RecordPanel(bind, Recorder(bind.server))
            with gui.add_folder("Legend", expand_by_default=False):
                gui.add_markdown(
                    "\n".join(
                        f'- <span style="color:{c}">{sym}</span> {what}'
                        for sym, c, what in LEGEND.values()
                    )
                )
            with gui.add_folder("Draw a path (click mode 'draw path')", expand_by_default=False):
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

        @self.views.on_click
        def _(event) -> None:
            top = event.target.value == "Top view"
            if not top:  # refit the region to the scenario as it is now
                bind.edit(event, st.refit)
            view["top"](top)

        @self.undo_buttons.on_click
        def _(event) -> None:
            undo = event.target.value == "Undo"
            bind.edit(event, st.undo if undo else st.redo)

        for box in (self.show_contours, self.show_arrows):
            box.on_update(lambda _: view["overlays"]())
        bind.on_click(self.path_cancel, self.clear_drawing)
        bind.on_click(self.play, lambda: st.set_playing(not st.playing))
        bind.on_click(self.step_button, st.step_once)
        bind.on_click(self.reset_button, st.reset)
        bind.on_click(self.resume, st.resume_from_here)
        bind.on_update(self.timeline, st.scrub)
        self._marks_key: tuple | None = None
        self._scrub_sent: float | None = None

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

    @property
    def vehicle(self) -> int:
        """The vehicle picked (0: the main one)."""
        try:
            return max(0, int(self.picked.value) - 1)
        except ValueError:
            return 0

    def sync(self) -> None:
        """What the bound inputs do not say (:meth:`Binding.refresh` sets those): which
        vehicles may be picked, and the comparison's inputs."""
        st = self.bind.state
        count = 1 + len(st.scenario.others)
        options = tuple(str(k + 1) for k in range(count))
        if tuple(self.picked.options) != options:
            self.picked.options = options
            if self.picked.value not in options:
                self.bind.set(self.picked, "1")
        self.picked.visible = count > 1
        self.compare.sync()

    def draw(self, snap: Snapshot, marks: list[tuple[float, str, str]]) -> None:
        self.play.label = "Pause" if snap.playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if snap.playing else viser.Icon.PLAYER_PLAY
        st = self.bind.state
        self.resume.disabled = st.scrubbed is None
        end = max(float(st.scenario.duration), snap.t)
        if self.timeline.max != end:
            self.timeline.max = end
        scrubbed = st.scrubbed
        if scrubbed is not None and scrubbed != self._scrub_sent:
            # the browser may have shown a later time sent while its user dragged: send the
            # time looked at even where the server's copy already has it (the last one wins)
            self.bind.quietly(lambda: setattr(self.timeline, "value", scrubbed + 1e-6))
        self._scrub_sent = scrubbed
        self.bind.set(self.timeline, min(snap.t if scrubbed is not None else round(snap.t, 1), end))
        key = (end, tuple(marks))
        if key != self._marks_key:  # edits and switches, where they happened on the timeline
            self._marks_key = key
            self.timeline._marks = timeline_marks(marks, end)

    def draw_colour_bar(self, src: MeshSource, basin_mode: str | None) -> None:
        """The colour bar of what the surface's colours show (V*, or a basin map's)."""
        sh = src.shape
        key = (src.version, sh.mode, basin_mode)
        if key == self._bar_key:
            return
        self._bar_key = key
        if basin_mode is None:
            self.bar = v_star_bar(src)
            self.colour_bar.image = self.bar.image()
            self.colour_note.content = self.bar.caption
        self.colour_bar.visible = basin_mode is None
        if basin_mode is not None:
            self.colour_note.content = (
                f"The surface's colours show the basin map ({basin_mode}): its colour bar is on "
                "the Basins tab."
            )

    @property
    def overlays(self) -> dict[str, bool]:
        return {
            "force": self.show_force.value,
            "heading": self.show_heading.value,
            "fields": self.show_fields.value,
        }
