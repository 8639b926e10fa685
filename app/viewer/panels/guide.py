"""The Guide tab: what the loaded scenario is, V* written out, what to try and to notice, and a
lesson path through the built-ins with "Previous" and "Next" for a lecture."""

from __future__ import annotations

from app.scenario import guide
from app.scenario.builtins import BUILTINS
from app.text import plain
from app.viewer.binding import Binding


class GuidePanel:
    def __init__(self, bind: Binding, tab):
        gui, st = bind.server.gui, bind.state
        self.bind = bind
        self.lesson: int | None = None
        with tab:
            self.steps = gui.add_button_group(
                "Lesson", ("◀ Previous", "Next ▶"), hint="a path through the built-ins"
            )
            self.lesson_text = gui.add_markdown("")
            self.text = gui.add_markdown("")
            with gui.add_folder(
                "The report's equations (what '(6.4.2)' refers to)", expand_by_default=False
            ):
                self.equations = gui.add_markdown(guide.equations())
            with gui.add_folder(
                "The report's errata (what '(ERRATA)' refers to)", expand_by_default=False
            ):
                self.errata = gui.add_markdown(guide.errata())

        @self.steps.on_click
        def _(event) -> None:
            step = 1 if event.target.value.startswith("Next") else -1
            current = self.lesson
            if current is None:
                current = -1 if step > 0 else len(guide.LESSONS)
            k = (current + step) % len(guide.LESSONS)
            lesson = guide.LESSONS[k]
            scenario = BUILTINS[lesson.scenario].with_vehicle_kind(lesson.vehicle)

            def go() -> None:
                st.load(scenario)
                self.lesson = k

            bind.edit(event, go)
            self.sync()

        self.sync()

    def sync(self) -> None:
        """The text for the scenario loaded now (after a load, or an edit of its terms)."""
        s = self.bind.state.scenario
        here = guide.lesson_index(s.name, s.vehicle_kind)
        current = None if self.lesson is None else guide.LESSONS[self.lesson]
        if current is None or (current.scenario, current.vehicle) != (s.name, s.vehicle_kind):
            self.lesson = here
        if self.lesson is not None:
            lesson = guide.LESSONS[self.lesson]
            self.lesson_text.content = (
                f"**Step {self.lesson + 1} of {len(guide.LESSONS)}: {lesson.title}**  \n"
                f"{lesson.say}"
            )
        else:
            self.lesson_text.content = (
                f"*{plain(s.name)}* is not on the lesson path: press Next to start it."
            )
        shown = {id(t) for t in self.bind.state.display_surface().terms}
        hidden = any(t.kind == "curve_drive" and id(t) not in shown for t in s.terms)
        step = guide.LESSONS[self.lesson] if self.lesson is not None else None
        self.text.content = guide.guide_text(s, hidden_drive=hidden, lesson=step)
