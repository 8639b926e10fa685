"""The Basins tab's gain study: K* and a over a grid, the success rate as a heat map with the
current gains outlined; a click on a cell of the heat map adopts its gains, and so does the
grid of buttons below it (one row per a)."""

from __future__ import annotations

import numpy as np
import viser

from app.live.study import GAINS, HEAT_AREA, HEAT_SIZE
from app.scenario.fields import field
from app.text import plain
from app.viewer.binding import Binding, remove, show_running

LABEL = "success rate (white: the gains now; red: the best; click a cell to use it)"

_L, _T, _R, _B = (
    HEAT_AREA[0] / HEAT_SIZE[0],
    HEAT_AREA[1] / HEAT_SIZE[1],
    HEAT_AREA[2] / HEAT_SIZE[0],
    HEAT_AREA[3] / HEAT_SIZE[1],
)
CLICKS = (
    # viser's GUI images take no clicks: this page script (run once, by an image's onerror, as
    # the Run tab's keys) turns a click on a cell of the heat map (its cells span HEAT_AREA of
    # the image) into a click on that cell's button: the buttons are in the heat map's order
    # (top row: the largest a), a group of buttons per row
    '<img alt="" style="display:none" src="data:image/gif;base64," onerror="'
    "if(!window.vsStudy){window.vsStudy=1;"
    "var map=function(t){"
    "var g=t&&t.tagName==='IMG'&&t.parentElement&&t.parentElement.parentElement;"
    f"return g&&g.innerText.indexOf('{LABEL[:12]}')===0;}};"
    "document.addEventListener('mouseover',function(e){"
    "if(map(e.target))e.target.style.cursor='pointer';});"
    "document.addEventListener('click',function(e){if(!map(e.target))return;"
    "var re=/^\\S+: \\d+%$/;"  # a cell's button reads "6: 80%"
    "var cells=Array.from(document.querySelectorAll('button')).filter(function(b){"
    "return re.test(b.textContent.trim())});if(!cells.length)return;"
    "var cols=cells.filter(function(b){return b.parentElement===cells[0].parentElement}).length;"
    "var rows=Math.round(cells.length/cols),r=e.target.getBoundingClientRect();"
    "var fx=(e.clientX-r.left)/r.width,fy=(e.clientY-r.top)/r.height;"
    f"var u=(fx-{_L:.6f})/{_R - _L:.6f},v=(fy-{_T:.6f})/{_B - _T:.6f};"
    "if(u<0||u>=1||v<0||v>=1)return;"
    "cells[Math.floor(v*rows)*cols+Math.floor(u*cols)].click();});}"
    '">'
)


class StudyPanel:
    def __init__(self, bind: Binding, tab):
        st, gui = bind.state, bind.server.gui
        self.bind = bind
        with tab, gui.add_folder("Gain study (K*, a)", expand_by_default=False) as folder:
            self.folder = folder
            gui.add_markdown(
                "Which gains work from many starts? Runs every pair of K* and a below on the "
                "same seeded random starts, in a background process. More: `virtual-surfaces "
                "study` (any field, a Dask cluster)."
            )
            k, a = field("descent", "K_star"), field("descent", "a")  # the ranges a file allows
            self.k_lo = gui.add_number(
                "K* from", 1.0, min=k.low, max=k.high, step=0.5, hint="the smallest K* (6.4.2)"
            )
            self.k_hi = gui.add_number(
                "K* to", 12.0, min=k.low, max=k.high, step=0.5, hint="the largest K*"
            )
            self.a_lo = gui.add_number(
                "a from", 0.5, min=a.low, max=a.high, step=0.1, hint="the least damping (6.3.2)"
            )
            self.a_hi = gui.add_number(
                "a to", 4.0, min=a.low, max=a.high, step=0.1, hint="the most damping"
            )
            self.count = gui.add_slider("values per gain", 2, 8, 1, 5)
            self.starts = gui.add_slider("starts", 10, 500, 10, 50)
            self.t_end = gui.add_slider("simulated time (s)", 5.0, 120.0, 5.0, 40.0)
            self.go = gui.add_button("Run study", icon=viser.Icon.GRID_DOTS)
            self.cancel = gui.add_button("Cancel study", disabled=True)
            self.info = gui.add_markdown(st.study.status)
            self.image = gui.add_image(
                st.study.heat_map() if st.study.result is not None else _blank(),
                label=LABEL,
                visible=False,
            )
            gui.add_html(CLICKS)
            self.axes = gui.add_markdown("")
        self._cells: list = []
        self._key: tuple | None = None
        self._cells_for = -1

        def start() -> None:
            st.study.start(
                (float(self.k_lo.value), float(self.k_hi.value)),
                (float(self.a_lo.value), float(self.a_hi.value)),
                int(self.count.value),
                int(self.starts.value),
                float(self.t_end.value),
            )

        bind.on_click(self.go, start)
        bind.on_click(self.cancel, st.study.cancel)

    def draw(self) -> None:
        study = self.bind.state.study
        show_running(self.go, self.cancel, study.running)
        stale = study.result is not None and not study.current
        text = plain(study.status) + (
            "  \n*(the scenario changed since this study: its map is off; run it again)*"
            if stale
            else ""
        )
        if self.info.content != text:
            self.info.content = text
        key = (study.version, self.bind.state.edit_version)
        if key == self._key or study.result is None:
            return
        self._key = key
        self.image.visible = self.axes.visible = not stale  # shown only while it holds
        for group in self._cells:
            group.visible = not stale
        if stale:
            return
        self.image.image = study.heat_map()
        if study.version != self._cells_for:
            self._cells_for = study.version
            self._rebuild_cells()

    def _rebuild_cells(self) -> None:
        """One button group per value of a (the largest on top), a button per K*."""
        for handle in self._cells:
            remove(handle)
        study = self.bind.state.study
        result = study.result
        assert result is not None
        kv, av = (v.values for v in result.study.varies)
        self.axes.content = (
            f"Columns: {GAINS[0].replace('_star', '*')} = "
            + ", ".join(f"{k:g}" for k in kv)
            + f" (left to right); rows: a = {av[-1]:g} (top) to {av[0]:g}. Click a cell of the "
            "heat map, or its button below, to use its gains (undoable)."
        )
        gui = self.bind.server.gui
        self._cells = []
        with self.folder:
            for j in reversed(range(len(av))):
                labels = [
                    f"{kv[i]:g}: {100 * result.rows[i * len(av) + j]['success']:.0f}%"
                    for i in range(len(kv))
                ]
                group = gui.add_button_group(f"a = {av[j]:g}", labels)
                group.on_click(self._clicked(j, labels))
                self._cells.append(group)

    def _clicked(self, j: int, labels: list[str]):
        def clicked(event) -> None:
            label = event.target.value
            if label in labels:
                i = labels.index(label)
                self.bind.edit(event, lambda: self.bind.state.study.adopt(i, j))

        return clicked


def _blank() -> np.ndarray:
    return np.zeros((8, 8, 3), np.uint8)
