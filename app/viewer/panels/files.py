"""The Scenario tab: load a built-in or a file, save (download it, and keep a copy)."""

from __future__ import annotations

import re
from pathlib import Path

from app.scenario.builtins import BUILTINS
from app.scenario.model import ScenarioError
from app.scenario.toml import decode, dumps, save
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
            self.builtin = gui.add_dropdown(
                "Built-in", tuple(BUILTINS), initial_value=name if name in BUILTINS else None
            )
            self.load_builtin = gui.add_button("Load built-in")
            self.upload = gui.add_upload_button("Load file (.toml)", mime_type=".toml")
            self.save_name = gui.add_text("Save as", name or "scenario")
            self.save_button = gui.add_button("Save (download and keep)")
            gui.add_markdown(f"Saved files go to `{save_dir}`.")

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
            scenario = st.scenario
            path = self.save_dir / f"{name}.toml"
            try:
                self.save_dir.mkdir(parents=True, exist_ok=True)
                save(scenario, path)
            except OSError as exc:
                raise ScenarioError(f"cannot save {path}: {exc.strerror}") from None
            if event.client is not None:
                event.client.send_file_download(f"{name}.toml", dumps(scenario).encode())
            bind.notify(event.client, "Saved", str(path), error=False)

        bind.edit(event, do)

    def sync(self) -> None:
        name = self.bind.state.scenario.name
        if name in BUILTINS:
            self.bind.set(self.builtin, name)
