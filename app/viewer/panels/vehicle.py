"""The Vehicle tab: the vehicle and what the rank check finds, its parameters, the strategy with
its gains, and the start pose. Every row is built from the table of fields, so its range, label
and hint are the ones a file is checked against."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from app.scenario.fields import FIELDS, STRATEGIES, VEHICLE_KINDS, field, start_field
from app.scenario.guide import controllability_text
from app.viewer.binding import Binding, remove


def gains_of(st, phase: str):
    """The gains of ``phase`` of the strategy in force ("" for a one-phase strategy)."""
    return st.scenario.strategy.phase_gains()[phase]


class VehiclePanel:
    """Rebuilt whenever the scenario's structure changes (vehicle or strategy replaced)."""

    def __init__(self, bind: Binding, tab):
        self.bind = bind
        self.tab = tab
        self.handles: list = []
        self.gain_sliders: dict = {}
        self.controllability: Any = None

    def _folder(self, label: str):
        with self.tab:
            f = self.bind.server.gui.add_folder(label)
        self.handles.append(f)
        return f

    def clear(self) -> None:
        for h in self.handles:
            remove(h)
        self.handles = []
        self.gain_sliders = {}

    def build(self) -> None:
        bind, st, gui = self.bind, self.bind.state, self.bind.server.gui
        self.clear()
        s = st.scenario
        v, kind = s.vehicle, s.vehicle_kind
        with self._folder(f"Vehicle: {v.name}"):
            bind.dropdown(
                FIELDS["vehicle"],
                lambda: st.scenario.vehicle_kind,
                st.set_vehicle_kind,
                options=tuple(VEHICLE_KINDS),
            )
            self.controllability = gui.add_markdown(controllability_text(v))
            for f in fields(v):
                bind.number(
                    field(kind, f.name),
                    lambda n=f.name: getattr(st.scenario.vehicle, n),
                    lambda x, n=f.name: st.set_vehicle_param(n, x),
                )
        spec = s.strategy
        with self._folder("Strategy and gains"):
            bind.dropdown(
                FIELDS["strategy"],
                lambda: st.scenario.strategy.kind,
                st.set_strategy_kind,
                options=tuple(STRATEGIES),
            )
            if spec.DESCRIPTION:
                gui.add_markdown(spec.DESCRIPTION)
            for name in spec.numbers():
                bind.number(
                    field(spec.kind, name),
                    lambda n=name: getattr(st.scenario.strategy, n),
                    lambda x, n=name: st.set_strategy_param(n, x),
                )
            for phase in spec.phase_gains():
                tag = f" ({phase})" if phase else ""
                for name in ("K_star", "a"):
                    gain = field(spec.kind, name)
                    self.gain_sliders[(phase, name)] = bind.number(
                        gain,
                        lambda p=phase, n=name: getattr(gains_of(st, p), n),
                        lambda x, p=phase, n=name: st.set_gain(n, x, p),
                        label=f"{gain.label}{tag}",
                    )
                bind.dropdown(
                    FIELDS["saturation"],
                    lambda p=phase: gains_of(st, p).saturation,
                    lambda x, p=phase: st.set_gain("saturation", x, p),
                    label=f"saturation{tag}",
                )
                bind.number(
                    FIELDS["fade"],
                    lambda p=phase: gains_of(st, p).fade,
                    lambda x, p=phase: st.set_gain("fade", x, p),
                    label=f"fade{tag}",
                )
        with self._folder("Start pose (also: click mode 'set start')"):
            for c in v.coordinates:
                bind.number(
                    start_field(c),
                    lambda c=c: dict(st.scenario.start).get(c, 0.0),
                    lambda x, c=c: st.set_start(**{c: x}),
                )
        self._fleet(s)

    def _fleet(self, s) -> None:
        """More vehicles (each bound for its goal, seeing the others as keep-out barriers) and
        movers: add, remove, and their starts and goals."""
        bind, st, gui = self.bind, self.bind.state, self.bind.server.gui
        with self._folder(f"More vehicles ({len(s.others)}) and movers ({len(s.movers)})"):
            gui.add_markdown(
                "Each vehicle sees the others and the movers as keep-out barriers (radius "
                f"{s.separation.radius:g}). Click mode 'place another vehicle' adds one where you "
                "click; 'set goal' moves the goal of the vehicle picked on the Run tab."
            )
            buttons = gui.add_button_group("Vehicles", ("Add", "Remove last"))
            movers = gui.add_button_group("Movers", ("Add", "Remove last"))
            for k in range(len(s.others)):
                with gui.add_folder(f"vehicle {k + 2}", expand_by_default=False):
                    for name in ("x", "y", "theta", "x_f", "y_f"):
                        bind.number(
                            field("others", name),
                            lambda k=k, n=name: getattr(st.scenario.others[k], n),
                            lambda x, k=k, n=name: st.update_other(k, **{n: x}),
                        )

        @buttons.on_click
        def _(event) -> None:
            if event.target.value == "Add":
                bind.edit(event, st.add_other)
            else:
                bind.edit(event, lambda: st.remove_other(len(st.scenario.others) - 1))

        @movers.on_click
        def _(event) -> None:
            if event.target.value == "Add":
                g = st.display.grid
                y = g.y_min + 0.3 * (g.y_max - g.y_min)
                pts = [
                    (g.x_min + 0.25 * (g.x_max - g.x_min), y),
                    (g.x_max - 0.25 * (g.x_max - g.x_min), y),
                ]
                bind.edit(event, lambda: st.add_mover(pts))
            else:
                bind.edit(event, lambda: st.remove_mover(len(st.scenario.movers) - 1))
