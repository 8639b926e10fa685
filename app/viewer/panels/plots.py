"""The Plots tab: the configuration, the torques and the energies over the whole run so far.

Series are named after the vehicle's own coordinates and torques (the robot's read ψ_R, τ_R,
τ_L), with units; the x axis is t in seconds (uPlot's default would read it as a date). The
whole run is kept (:class:`app.live.history.RunRecord`) and drawn decimated to about 1,500
points over t from 0 to the duration; drag on a plot to zoom, double-click to zoom out. Phase
switches are vertical grey lines on the configuration and torque plots, named above them (and
marked on the Run tab's timeline). Ghost runs are dashed. "Download CSV" sends the run so far
with the columns of ``simulate``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import viser
import viser.uplot

from app.live.ghosts import ghost_hex
from app.live.history import GOAL_TOLERANCE
from app.text import file_stem
from app.viewer.binding import Binding

SYMBOLS = {
    "theta": "θ",
    "phi": "φ",
    "psi_R": "ψ_R",
    "psi_L": "ψ_L",
    "tau_theta": "τ_θ",
    "tau_phi": "τ_φ",
    "tau_R": "τ_R",
    "tau_L": "τ_L",
}
UNITS = {"x": "m", "y": "m"}
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
POINTS = 1500
"""Points per series drawn (the whole run, decimated)."""
SWITCH = "phase switch"
SWITCH_SCALE = "switch"
PADDING = (14, 18, 0, 0)
"""Room (px; top, right, bottom, left) beyond the plotting area, so that a tick label at the
top of the y range or the end of t is drawn whole, not half under the title."""
AXES_EVERY = 2.0
"""Seconds between re-sends of each plot's axes: viser's client drew a plot that was out of
view (scrolled past, or on a hidden tab) while its data came without any tick or label, until
its axes were set again (measured: an energy plot scrolled to lost them all)."""
NO_VALUES = viser.uplot.Legend(live=False)
"""Legends name the series only (values under the cursor would read "--" everywhere else)."""


def symbol(name: str) -> str:
    return SYMBOLS.get(name, name)


def labelled(name: str) -> str:
    """'x [m]', 'θ [rad]', 'τ_R [N m]'."""
    unit = UNITS.get(name) or ("N m" if name.startswith("tau") else "rad")
    return f"{symbol(name)} [{unit}]"


def _series(labels, colours) -> tuple:
    return (
        viser.uplot.Series(label="t [s]"),
        *(
            viser.uplot.Series(label=lb, stroke=c, width=2)
            for lb, c in zip(labels, colours, strict=False)
        ),
    )


def _axes(y_label: str) -> tuple:
    return (
        viser.uplot.Axis(label="t [s]", size=36),
        viser.uplot.Axis(label=y_label, size=56),
    )


def _dashed(label: str, colour: str, dash=(6.0, 4.0)):
    return viser.uplot.Series(label=label, stroke=colour, width=2, dash=dash)


def with_switches(t, columns, switches):
    """``t`` and ``columns`` with three rows at each switch time inside the run (the columns
    interpolated there), and a marker column that is 1 on the middle one, 0 elsewhere: on a
    scale over [0.001, 1] it draws a vertical line at each switch and nothing else (uPlot has
    no vertical markers, and one NaN would empty a y range)."""
    ts = np.array([s for s in switches if t[0] <= s <= t[-1]], dtype=float)
    if len(ts) == 0:
        return t, list(columns), np.zeros_like(t)
    at = np.repeat(ts, 3)
    order = np.argsort(np.concatenate([t, at]), kind="stable")
    tt = np.concatenate([t, at])[order]
    out = [np.concatenate([c, np.interp(at, t, c)])[order] for c in columns]
    marker = np.concatenate([np.zeros_like(t), np.tile([0.0, 1.0, 0.0], len(ts))])[order]
    return tt, out, marker


def aligned(t, rows, column: int, before):
    """Column ``column`` of ``rows`` (t first) at the times ``t``, and ``before`` (the vehicle's
    own values) before its first row: a ghost that branched from the vehicle was the vehicle
    until then. Never NaN: one NaN empties a uPlot's y range."""
    out = np.array(before, dtype=float)
    if len(rows) >= 1:
        inside = (t >= rows[0, 0] - 1e-9) & (t <= rows[-1, 0] + 1e-9)
        out[inside] = np.interp(t[inside], rows[:, 0], rows[:, column])
        out[t > rows[-1, 0] + 1e-9] = rows[-1, column]
    return out


class PlotsPanel:
    def __init__(self, bind: Binding, tab):
        self.bind = bind
        self.tab = tab
        self.handles: list = []
        self._axes_sent = 0.0
        self.key: tuple | None = None
        """(the vehicle's kind, each ghost's label and vehicle kind, the duration) the plots are
        built for."""
        self.vehicle_shown = 0
        with tab:
            self.info = bind.server.gui.add_markdown("")
            self.download = bind.server.gui.add_button(
                "Download CSV",
                icon=viser.Icon.DOWNLOAD,
                hint="the run so far, as `simulate` writes it",
            )

        @self.download.on_click
        def _(event) -> None:
            if event.client is None:
                return
            st = bind.state
            name = file_stem(st.scenario.name)
            k = self.vehicle_shown
            suffix = f"-vehicle{k + 1}" if k else ""
            event.client.send_file_download(
                f"{name}{suffix}-run.csv", st.csv(k).encode(), save_immediately=True
            )

    def build(self) -> None:
        """(Re)build the plots for the scenario's vehicle, if it changed."""
        s = self.bind.state.scenario
        v = s.vehicle
        ghosts = tuple((g.label, type(s.ghost(k).vehicle)) for k, g in enumerate(s.ghosts))
        switching = len(self.bind.state.phase_names()) > 1
        key = (type(v), ghosts, s.duration, switching)
        if key == self.key:
            return
        gui = self.bind.server.gui
        self.q_names = list(v.coordinates[:4])
        self.tau_names = list(v.torques)
        energies = ["V* + kinetic [J]"]
        if hasattr(v, "J_spin"):  # the disk: its rolling energy W never increases
            energies.append("W = V* + ½(mρ² + J_roll)φ̇² [J]")
        empty = np.zeros(2)
        # t from 0 to the duration, like the timeline: the data fills it in as the run goes.
        # (An auto-ranged x lost its range in a tab that was hidden while data came: viser's
        # client kept the first range it saw. A fixed range also keeps the user's zoom.)
        no_time = {
            "x": viser.uplot.Scale(time=False, range=(0.0, float(s.duration))),
            SWITCH_SCALE: viser.uplot.Scale(auto=False, range=(0.001, 1.0)),
        }
        marker = (
            (viser.uplot.Series(label=SWITCH, stroke="#888888", width=1, scale=SWITCH_SCALE),)
            if switching
            else ()
        )
        self.switching = switching
        ghost_q, ghost_tau = [], []  # each ghost's x, y and torques, dashed in its colour
        for k, (label, kind) in enumerate(ghosts):
            colour = ghost_hex(k)
            ghost_q += [  # x dashed, y dotted
                _dashed(f"{label}: {labelled(c)}", colour, dash)
                for c, dash in (("x", (6.0, 4.0)), ("y", (2.0, 3.0)))
            ]
            ghost_tau += [_dashed(f"{label}: {labelled(c)}", colour) for c in kind.torques]
        self.ghost_columns = [("x", "y", *kind.torques) for _, kind in ghosts]

        # the three plots are made once and then changed in place: a plot removed and made
        # again while data flows to it had the page log "Tried to update non-existent
        # component" for the old one (viser's client applies its queued data late)
        old = dict(
            zip(("configuration", "torques", "energy", "distance"), self.handles, strict=False)
        )

        def plot(series: tuple, y_label: str, title: str):
            props: dict[str, Any] = {
                "series": series,
                "scales": no_time,
                "legend": NO_VALUES,
                "axes": _axes(y_label),
                "title": title,
                "aspect": 1.5,
                "padding": PADDING,
            }
            h = old.get(title.split(" (")[0])
            if h is None:
                return gui.add_uplot(data=(empty,) * len(series), **props)  # draw() fills it
            with self.bind.server.atomic():
                for name, value in props.items():
                    setattr(h, name, value)
                h.data = (empty,) * len(series)
            return h

        with self.tab:
            self.state_plot = plot(
                (*_series([labelled(c) for c in self.q_names], COLOURS), *ghost_q, *marker),
                "x, y [m]; angles [rad]",
                "configuration",
            )
            self.torque_plot = plot(
                (
                    *_series([labelled(c) for c in self.tau_names], ("#9467bd", "#8c564b")),
                    *ghost_tau,
                    *marker,
                ),
                "torque [N m]",
                "torques",
            )
            self.energy_plot = plot(
                _series(energies, ("#17becf", "#e377c2")),
                "energy [J]",
                "energy" + (" (W never increases)" if len(energies) > 1 else ""),
            )
            self.distance_plot = plot(
                (
                    *_series(["distance d to the goal"], ("#1f77b4",)),
                    _dashed(f"tolerance {GOAL_TOLERANCE:g} m", "#2ca02c"),
                ),
                "d [m] (log scale)",
                "distance to the goal",
            )
        self.distance_plot.scales = {**no_time, "y": viser.uplot.Scale(distr=3, log=10)}
        self.distance_plot.visible = s.goal() is not None
        self.handles = [self.state_plot, self.torque_plot, self.energy_plot, self.distance_plot]
        self.key = key

    def draw(self, vehicle: int = 0) -> None:
        """The plots of ``vehicle`` (0: the main one)."""
        st = self.bind.state
        self.vehicle_shown = vehicle
        reached = st.sim.reached if vehicle == 0 else None  # (before the rows: they hold it)
        rows, marks = st.history(POINTS, vehicle)
        if len(rows) < 2:
            return
        cols = {c: i for i, c in enumerate(st.columns())}
        t = rows[:, 0]
        ghost_q, ghost_tau = [], []
        ghosts = st.ghost_history(POINTS) if vehicle == 0 else []
        for (_, _, g_rows, g_cols), names in zip(ghosts, self.ghost_columns, strict=False):
            at = {c: i for i, c in enumerate(g_cols)}
            mine = [
                rows[:, cols[c]] if c in cols else rows[:, cols[self.tau_names[0]]] for c in names
            ]
            on_t = [aligned(t, g_rows, at[c], m) for c, m in zip(names, mine, strict=True)]
            ghost_q += on_t[:2]
            ghost_tau += on_t[2:]
        n = len(self.energy_plot.data)
        self.energy_plot.data = (t, rows[:, cols["E"]], rows[:, cols["W"]])[:n]
        q = [rows[:, cols[c]] for c in self.q_names]
        taus = [rows[:, cols[c]] for c in self.tau_names]
        switch_at = [ts for ts, _, kind in marks if kind == "switch"]
        if self.switching:
            tq, q_cols, mark = with_switches(t, [*q, *ghost_q], switch_at)
            self.state_plot.data = (tq, *q_cols, mark)
            tq, tau_cols, mark = with_switches(t, [*taus, *ghost_tau], switch_at)
            self.torque_plot.data = (tq, *tau_cols, mark)
        else:
            self.state_plot.data = (t, *q, *ghost_q)
            self.torque_plot.data = (t, *taus, *ghost_tau)
        goal = st.scenario.goal() if vehicle == 0 else st.scenario.others[vehicle - 1].goal
        if goal is not None:
            d = np.hypot(rows[:, cols["x"]] - goal[0], rows[:, cols["y"]] - goal[1])
            d = np.maximum(d, 1e-6)  # (a log scale)
            self.distance_plot.data = (t, d, np.full_like(t, GOAL_TOLERANCE))
            title = "distance to the goal" + (
                f" (reached at t = {reached[0]:.1f} s)" if reached is not None else ""
            )
            if self.distance_plot.title != title:
                self.distance_plot.title = title
        now = time.monotonic()
        if now - self._axes_sent > AXES_EVERY:  # see AXES_EVERY
            self._axes_sent = now
            for h in self.handles:
                h.axes = tuple(h.axes)
        who = f"Vehicle {vehicle + 1}: the" if len(st.scenario.others) else "The"
        switches = [f"{what} at {ts:.2f} s" for ts, what, kind in marks if kind == "switch"]
        said = f" Phase switches (grey lines): {', '.join(switches[-6:])}." if switches else ""
        self.info.content = (
            f"{who} whole run, {t[-1]:.1f} s ({len(t)} points shown).{said} Drag to zoom, "
            "double-click to zoom out."
        )
