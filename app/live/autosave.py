"""Nothing the user made is lost: the current scenario is saved automatically.

After every change the scenario is written, at most 0.5 s later and never more often than every
0.5 s (so within 1 s of any edit), by an atomic write (temporary file, flush, fsync, rename) to
``$XDG_STATE_HOME/virtual-surfaces/autosave.toml`` (default ``~/.local/state/...``).
``virtual-surfaces --resume`` starts from it.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from app.live.state import AppState
from app.paths import autosave_path
from app.scenario.toml import save

INTERVAL = 0.5


class Autosaver:
    """Writes the state's scenario when it has changed, debounced to ``INTERVAL``."""

    def __init__(self, state: AppState, path: Path | None = None, interval: float = INTERVAL):
        self.state = state
        self.path = path or autosave_path()
        self.interval = interval
        self.saved_version = -1
        self.last_save = 0.0
        self.error: str | None = None

    def poll(self) -> bool:
        """Save now if there is something new and the last save is old enough; True if saved."""
        with self.state.lock:
            version = self.state.edit_version
            scenario = self.state.scenario
        now = time.monotonic()
        if version == self.saved_version or now - self.last_save < self.interval:
            return False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            save(scenario, self.path)
        except OSError as exc:  # a full disk must not stop the app; say so once
            if self.error is None:
                self.state.status = f"autosave failed: {exc.strerror} ({self.path})"
            self.error = str(exc)
            return False
        self.error = None
        self.saved_version = version
        self.last_save = now
        return True

    def run(self, stop: threading.Event, period: float = 0.05) -> None:
        while not stop.is_set():
            self.poll()
            stop.wait(period)
        self.poll()
