"""The Surface tab: add a term of any kind, and edit or remove each term (obstacles have their
own tab). Each term's inputs come from the table of fields under the term's kind."""

from __future__ import annotations

from dataclasses import fields

import viser

from app.scenario.fields import TERM_LABELS, TERMS, field
from app.viewer.binding import Binding, remove


class SurfacePanel:
    """Rebuilt whenever the set of terms changes."""

    def __init__(self, bind: Binding, tab):
        self.bind = bind
        self.tab = tab
        self.handles: list = []

    def clear(self) -> None:
        for h in self.handles:
            remove(h)
        self.handles = []

    def build(self) -> None:
        bind, st, gui = self.bind, self.bind.state, self.bind.server.gui
        self.clear()
        labels = {TERM_LABELS[k]: k for k in TERMS if k != "obstacle"}
        with self.tab:
            add_kind = gui.add_dropdown(
                "New term", tuple(labels), hint="a term to add to V* (obstacles: click the surface)"
            )
            add = gui.add_button("Add term", icon=viser.Icon.PLUS)
        self.handles += [add_kind, add]

        @add.on_click
        def _(event) -> None:
            kind = labels.get(add_kind.value, str(add_kind.value))  # add_term refuses junk
            bind.edit(event, lambda: st.add_term(kind))

        for term_id, term in st.terms():
            if term.kind != "obstacle":
                self._term(term_id, term)

    def _term(self, term_id: int, term) -> None:
        bind, st = self.bind, self.bind.state
        with self.tab:
            folder = bind.server.gui.add_folder(f"#{term_id} {TERM_LABELS[term.kind]}")
        self.handles.append(folder)
        with folder:
            for f in fields(term):
                bind.field_input(
                    field(term.kind, f.name),
                    lambda n=f.name: getattr(dict(st.terms())[term_id], n),
                    lambda v, n=f.name: st.update_term(term_id, **{n: v}),
                )
            rm = bind.server.gui.add_button("Remove term", icon=viser.Icon.TRASH, color="red")
        bind.on_click(rm, lambda: st.remove_term(term_id))
