"""The Plots tab: the configuration, the torques and the energies over the recent run.

Series are named after the vehicle's own coordinates and torques (the robot's read ψ_R, τ_R,
τ_L), so the tab is rebuilt when the vehicle changes.
"""

from __future__ import annotations

import numpy as np
import viser.uplot

from app.viewer.binding import Binding
from dynamics.vehicles import Vehicle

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
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")


def _series(labels, colours) -> tuple:
    return (
        viser.uplot.Series(label="t"),
        *(
            viser.uplot.Series(label=lb, stroke=c, width=2)
            for lb, c in zip(labels, colours, strict=False)
        ),
    )


class PlotsPanel:
    def __init__(self, bind: Binding, tab):
        self.bind = bind
        self.tab = tab
        self.handles: list = []
        self.vehicle: Vehicle | None = None

    def build(self) -> None:
        """(Re)build the plots for the scenario's vehicle, if it changed."""
        v = self.bind.state.scenario.vehicle
        if type(v) is type(self.vehicle):
            return
        for h in self.handles:
            h.remove()
        gui = self.bind.server.gui
        q = [SYMBOLS.get(c, c) for c in v.coordinates[:4]]
        tau = [SYMBOLS.get(c, c) for c in v.torques]
        energies = ["V* + kinetic"]
        if hasattr(v, "J_spin"):  # the disk: its rolling energy W never increases
            energies.append("W = V* + (m rho^2 + J_roll) phidot^2 / 2")
        empty = np.zeros(2)
        with self.tab:
            self.state_plot = gui.add_uplot(
                data=(empty,) * 5,
                series=_series(q, COLOURS),
                title="configuration",
                aspect=1.6,
            )
            self.torque_plot = gui.add_uplot(
                data=(empty,) * 3,
                series=_series(tau, ("#9467bd", "#8c564b")),
                title="torques",
                aspect=1.6,
            )
            self.energy_plot = gui.add_uplot(
                data=(empty,) * (1 + len(energies)),
                series=_series(energies, ("#17becf", "#e377c2")),
                title="energy" + (" (W never increases)" if len(energies) > 1 else ""),
                aspect=1.6,
            )
        self.handles = [self.state_plot, self.torque_plot, self.energy_plot]
        self.vehicle = v

    def draw(self) -> None:
        rows = self.bind.state.history()
        if len(rows) < 2:
            return
        t = rows[:, 0]
        self.state_plot.data = (t, rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4])
        self.torque_plot.data = (t, rows[:, 5], rows[:, 6])
        n = len(self.energy_plot.data)
        self.energy_plot.data = (t, rows[:, 7], rows[:, 8])[:n]
