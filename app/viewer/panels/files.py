"""The Scenario tab: what the scenario is, load a built-in, a saved scenario or a file, save
(download it, and keep a copy in the folder of saved scenarios)."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

from app.scenario.builtins import BUILTINS
from app.scenario.model import ScenarioError
from app.scenario.toml import decode, dumps, load, save
from app.text import plain
from app.viewer.binding import Binding

SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
"""A file name to save as: no folders, nothing hidden."""


class FilesPanel:
    def __init__(self, bind: Binding, tab, save_dir: Path):
        st, gui = bind.state, bind.server.gui
        self.bind = bind
        self.save_dir = save_dir
        with tab:
            name = st.scenario.name
            self.about = gui.add_markdown("")
            self.builtin = gui.add_dropdown(
                "Built-in",
                tuple(BUILTINS),
                initial_value=name if name in BUILTINS else None,
                hint="the report's figures as stated, and the app's own scenarios",
            )
            self.load_builtin = gui.add_button("Load built-in")
            self.saved = gui.add_dropdown(
                "Saved", ("(none yet)",), hint=f"scenarios saved in {save_dir}"
            )
            self.load_saved = gui.add_button("Open saved")
            self.upload = gui.add_upload_button("Load file (.toml)", mime_type=".toml")
            self.save_name = gui.add_text(
                "Save as", name or "scenario", hint="a file name: letters, digits, _ - ."
            )
            self.save_button = gui.add_button("Save (download and keep)")
            gui.add_markdown(f"Saved files go to `{save_dir}`.")
        self.refresh_saved()

        @self.load_saved.on_click
        def _(event) -> None:
            choice = self.saved.value
            path = self.save_dir / f"{choice}.toml"

            def open_saved() -> None:
                if choice not in self.saved_names():
                    raise ScenarioError(f"saved scenario {str(choice)[:80]!r}: none by that name")
                st.load(load(path))

            bind.edit(event, open_saved)

        @self.load_builtin.on_click
        def _(event) -> None:
            choice = self.builtin.value

            def load() -> None:
                if choice not in BUILTINS:
                    raise ScenarioError(
                        f"built-in {str(choice)[:80]!r}: one of {', '.join(BUILTINS)}"
                    )
                st.load(BUILTINS[choice])

            bind.edit(event, load)

        @self.upload.on_upload
        def _(event) -> None:
            f = self.upload.value
            if bind.edit(event, lambda: st.load(decode(f.content, f.name))):
                bind.notify(event.client, "Loaded", f.name, error=False)

        self.save_button.on_click(self._save)

    def _save(self, event) -> None:
        bind, st = self.bind, self.bind.state
        name = self.save_name.value.strip()
        if name.endswith(".toml"):
            name = name[:-5]

        def do() -> None:
            if not SAFE_NAME.match(name) or ".." in name:
                raise ScenarioError(
                    f"file name {name[:80]!r}: use letters, digits, '_', '-', '.' only (no folders)"
                )
            # the file and the screen say the name it is saved under; the rename is applied
            # once the file holds it (a refused save changes nothing)
            scenario = replace(st.scenario, name=name)
            path = self.save_dir / f"{name}.toml"
            try:
                self.save_dir.mkdir(parents=True, exist_ok=True)
                save(scenario, path)
            except OSError as exc:
                raise ScenarioError(f"cannot save {path}: {exc.strerror}") from None
            st.rename(name)
            if event.client is not None:
                event.client.send_file_download(
                    f"{name}.toml", dumps(scenario).encode(), save_immediately=True
                )
            bind.notify(event.client, "Saved", str(path), error=False)
            self.refresh_saved()

        bind.edit(event, do)

    def saved_names(self) -> list[str]:
        """The scenarios in the folder of saved scenarios, newest first (at most 200)."""
        try:
            files = [p for p in self.save_dir.glob("*.toml") if p.is_file()]
        except OSError:
            return []
        files.sort(key=lambda p: p.stat().st_mtime, reverse=True)
        return [p.stem for p in files[:200] if SAFE_NAME.match(p.stem)]

    def refresh_saved(self) -> None:
        names = self.saved_names()
        self.saved.options = tuple(names) or ("(none yet)",)
        self.load_saved.disabled = not names

    def sync(self) -> None:
        s = self.bind.state.scenario
        if s.name in BUILTINS:
            self.bind.set(self.builtin, s.name)
        if SAFE_NAME.match(s.name):  # "Save as" follows the scenario loaded
            self.bind.set(self.save_name, s.name)
        self.about.content = f"**{plain(s.name)}**: {plain(s.description or '(no description)')}"
