"""The Guide tab: what the loaded scenario is, V* written out, what to try and to notice, a
lesson path through the built-ins with "Previous" and "Next" for a lecture, and a teacher's own
lesson: bookmarks (a view and a time of the run each), saved with the scenario."""

from __future__ import annotations

from collections.abc import Callable

from app.live.state import EditError
from app.scenario import guide
from app.scenario.builtins import BUILTINS
from app.text import plain
from app.viewer.binding import Binding


class GuidePanel:
    def __init__(self, bind: Binding, tab, show_view: Callable[[tuple[float, ...]], None]):
        gui, st = bind.server.gui, bind.state
        self.bind = bind
        self.lesson: int | None = None
        with tab:
            self.steps = gui.add_button_group(
                "Lesson", ("◀ Previous", "Next ▶"), hint="a path through the built-ins"
            )
            self.lesson_text = gui.add_markdown("")
            with gui.add_folder("Your lesson: bookmarks", expand_by_default=True):
                self.marks = gui.add_markdown("")
                self.mark_steps = gui.add_button_group(
                    "Bookmark",
                    ("◀", "Go", "▶"),
                    hint="go to the previous, this or the next bookmark: the run from the start "
                    "to its time, paused, seen from its view",
                )
                self.mark_title = gui.add_text(
                    "Title", "", hint="the next bookmark's title (or this one's: Rename)"
                )
                self.mark_edit = gui.add_button_group(
                    "Edit",
                    ("Add", "Update", "Rename", "Remove"),
                    hint="Add: the view and the run's time now, after this bookmark; Update: "
                    "this bookmark to them; saved with the scenario (Files tab)",
                )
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

        @self.mark_steps.on_click
        def _(event) -> None:
            n, k = len(st.scenario.bookmarks), st.bookmark
            if event.target.value == "Go":
                k = 0 if k is None else k
            elif event.target.value == "▶":
                k = 0 if k is None else min(k + 1, n - 1)
            else:
                k = n - 1 if k is None else max(k - 1, 0)

            def go() -> None:
                show_view(st.go_to_bookmark(k).camera)

            bind.edit(event, go)
            self.sync()

        @self.mark_edit.on_click
        def _(event) -> None:
            what, client = event.target.value, event.client
            cam = client.camera
            view = (*map(float, cam.position), *map(float, cam.look_at))
            title = self.mark_title.value.strip() or None

            def edit() -> None:
                k = st.bookmark
                if what == "Add":
                    st.add_bookmark(view, title)
                    self.bind.set(self.mark_title, "")
                elif k is None:
                    raise EditError(
                        f"bookmark {what}: no bookmark chosen; press Go or ▶ to go to one first"
                        if st.scenario.bookmarks
                        else f"bookmark {what}: none yet; press Add first"
                    )
                elif what == "Update":
                    st.update_bookmark(k, camera=view, title=title)
                elif what == "Rename":
                    st.update_bookmark(k, title=title or st.scenario.bookmarks[k].title)
                else:
                    st.remove_bookmark(k)

            bind.edit(event, edit)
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
        self.marks.content = self.bookmark_list()
        shown = {id(t) for t in self.bind.state.display_surface().terms}
        hidden = any(t.kind == "curve_drive" and id(t) not in shown for t in s.terms)
        step = guide.LESSONS[self.lesson] if self.lesson is not None else None
        self.text.content = guide.guide_text(s, hidden_drive=hidden, lesson=step)

    def bookmark_list(self) -> str:
        """The scenario's bookmarks as a numbered list, the one gone to last in bold."""
        st = self.bind.state
        marks = st.scenario.bookmarks
        if not marks:
            return (
                "No bookmarks yet. Set up a view and a moment of the run (pause, or look back "
                "on the timeline), then press **Add**: a lesson of your own, step by step."
            )
        lines = []
        for i, b in enumerate(marks):
            line = (
                f"{i + 1}\\. {plain(b.title)} (t = {b.t:g} s{'' if b.camera else ', fitted view'})"
            )
            lines.append(f"**{line}**" if i == st.bookmark else line)
        return "  \n".join(lines)
