"""Presenter mode: the panel out of the way and what a lecture hall must read drawn over the 3D
view in large type (t, the phase and the outcome; the colour bar with its caption; the legend
of what is on screen).

viser has no overlay of its own, so three HTML elements of the panel carry it: hidden in the
panel, shown fixed over the canvas while the page's body has the class ``vs-present``. The
button *Presenter mode* (key ``P``, ``Esc`` to leave) toggles that class in the page that
pressed it (a page script, run once) and tells the server, which fits that browser's camera to
the whole canvas. Nothing a scenario carries reaches this HTML unescaped.
"""

from __future__ import annotations

import base64
import html
import io

import numpy as np

from app.live.snapshot import Marks, Snapshot
from app.viewer.colour_bar import Bar
from app.viewer.markers import LEGEND

BUTTON = "Presenter mode"

STYLE = (
    "<style>.vs-ov{display:none}"
    "body.vs-present .vs-ov{display:block;visibility:visible;position:fixed;z-index:150;"
    "background:rgba(255,255,255,.9);border-radius:10px;padding:10px 18px;color:#111;"
    "font-family:system-ui,sans-serif;pointer-events:none;box-shadow:0 2px 10px rgba(0,0,0,.2)}"
    # type scales with the window: a projector's 1920 px gets the largest, a laptop less
    "body.vs-present .vs-live{left:16px;top:16px;font-size:clamp(26px,2.6vw,30px);"
    "line-height:1.3;max-width:62vw}"
    "body.vs-present .vs-live small{font-size:clamp(15px,1.5vw,18px);color:#555}"
    "body.vs-present .vs-bar{left:16px;bottom:16px;font-size:clamp(12px,1.4vw,20px);"
    "max-width:min(800px,60vw)}"
    "body.vs-present .vs-bar img{display:block;width:min(760px,56vw);max-width:100%}"
    "body.vs-present .vs-legend{right:16px;top:16px;font-size:clamp(12px,1.3vw,21px);"
    "line-height:1.35;max-width:26vw}</style>"
)
SCRIPT = (
    # run once: a click on the button (or the key, which clicks it) toggles the body's class
    # and hides the panel (visibility: the overlays inside it stay visible)
    '<img alt="" style="display:none" src="data:image/gif;base64," onerror="'
    "if(!window.vsPresent){window.vsPresent=1;var panel=function(){"
    "var p=document.getElementById('vs-present-live');if(!p)return null;"
    "while(p.parentElement&&!p.parentElement.querySelector('canvas'))p=p.parentElement;return p};"
    "document.addEventListener('click',function(e){"
    "var b=e.target.closest&&e.target.closest('button');"
    f"if(!b||b.textContent.trim()!=='{BUTTON}')return;"
    "var on=document.body.classList.toggle('vs-present'),p=panel();"
    "if(p)p.style.visibility=on?'hidden':''},true);}"
    '">'
)


def png_data(image: np.ndarray) -> str:
    """An RGB image as a ``data:`` URL of its PNG."""
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(image).save(out, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(out.getvalue()).decode("ascii")


def legend_tags(marks: Marks, snap: Snapshot, shown: dict[str, bool]) -> list[str]:
    """The legend's rows for what the scene shows now (``shown``: the overlays switched on)."""
    present = {
        "start": True,
        "goal": marks.goal is not None,
        "obstacle": bool(marks.obstacles),
        "switch": bool(marks.switch_points),
        "path": bool(marks.paths),
        "keep_out": bool(marks.rings) or bool(snap.others),
        "stuck": marks.stuck_at is not None,
        "trail": True,
        "ghost": bool(snap.ghosts),
        **shown,
    }
    return [tag for tag in LEGEND if present.get(tag, False)]


def live_html(snap: Snapshot, duration: float) -> str:
    """t, the phase and the outcome (the status line), large."""
    status = html.escape(" ".join(str(snap.status).split()))
    return (
        f'<div id="vs-present-live" class="vs-ov vs-live"><b>t = {snap.t:.1f} s</b> of '
        f"{duration:g} · phase <i>{html.escape(snap.phase)}</i>"
        f"{'' if snap.playing else ' · paused'}<br>{status + '<br>' if status else ''}"
        f"<small>{BUTTON}: P or Esc to leave</small></div>"
    )


def bar_html(bar: Bar | None) -> str:
    """The colour bar twice the panel's size, and its caption (the same range, the same units)."""
    if bar is None:
        return '<div class="vs-ov vs-bar"></div>'
    return (
        f'<div class="vs-ov vs-bar"><img alt="{html.escape(bar.label)}" '
        f'src="{png_data(bar.image(scale=2))}">{html.escape(bar.caption)}</div>'
    )


def legend_html(tags: list[str]) -> str:
    """The legend's rows named short (without the panel's hints on how to edit them)."""
    rows = "".join(
        f'<span style="color:{c}">{sym}</span> {html.escape(short(what))}<br>'
        for sym, c, what in (LEGEND[t] for t in tags)
    )
    return f'<div class="vs-ov vs-legend">{rows}</div>'


def short(what: str) -> str:
    """A legend row's words before its hint: "start (click mode ...)" → "start"."""
    return what.split(" (")[0].split(";")[0]


class Presenter:
    """The overlays of presenter mode and who is presenting (by client id)."""

    EVERY = 10
    """Frames between updates of t and the outcome (5 a second at 50 frames a second)."""

    def __init__(self, gui):
        self.clients: set[int] = set()
        """The browsers in presenter mode."""
        gui.add_html(STYLE + SCRIPT)
        self.live = gui.add_html('<div id="vs-present-live" class="vs-ov vs-live"></div>')
        self.bar = gui.add_html(bar_html(None))
        self.legend = gui.add_html(legend_html([]))
        self._bar: Bar | None = None

    def toggle(self, client_id: int) -> bool:
        """Presenter mode on or off for one browser; True if now on."""
        if client_id in self.clients:
            self.clients.discard(client_id)
            return False
        self.clients.add(client_id)
        return True

    def draw(
        self, frame: int, snap: Snapshot, duration: float, bar: Bar | None, tags: list[str]
    ) -> None:
        """Bring the overlays up to date (only while someone presents: each update goes to
        every browser)."""
        if not self.clients:
            return
        if bar != self._bar:
            self._bar = bar
            self.bar.content = bar_html(bar)
        text = legend_html(tags)
        if self.legend.content != text:
            self.legend.content = text
        if frame % self.EVERY == 0:
            text = live_html(snap, duration)
            if self.live.content != text:
                self.live.content = text
