"""Nothing the user made is lost: the current scenario is saved automatically.

After every change the scenario is written, at most 0.5 s later and never more often than every
0.5 s (so within 1 s of any edit), by an atomic write (temporary file, flush, fsync, rename) to
``$XDG_STATE_HOME/virtual-surfaces/autosave.toml`` (default ``~/.local/state/...``).
``virtual-surfaces --resume`` starts from it: if it no longer loads or runs (a file from a
newer version, or one that an older version accepted), the default scenario starts instead and
the file is kept aside, renamed, never overwritten.

A failed save (a full disk, a read-only folder) never stops the app: the status line shows a
warning that stays until a save works again.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from app.live.state import AppState
from app.paths import autosave_path
from app.scenario.model import Scenario
from app.scenario.toml import load, save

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
        except OSError as exc:  # a full disk must not stop the app; say so, until it works
            problem = f"autosave failed: {exc.strerror} ({self.path}); edits are not being saved"
            if self.error is None:
                self.state.status = problem
            self.state.warn("autosave", problem)
            self.error = str(exc)
            return False
        if self.error is not None:
            self.state.warn("autosave", None)
        self.error = None
        self.saved_version = version
        self.last_save = now
        return True

    def run(self, stop: threading.Event, period: float = 0.05) -> None:
        while not stop.is_set():
            self.poll()
            stop.wait(period)
        self.poll()


def resume(path: Path, fallback: Scenario, trial_seconds: float = 0.25) -> tuple[Scenario, str]:
    """The scenario saved at ``path`` if it loads and runs; else ``fallback``, and the file is
    renamed aside (``autosave.bad-YYYYmmdd-HHMMSS.toml``). Returns (scenario, what happened)."""
    try:
        scenario = load(path)
        trial = AppState(scenario, resolution=32)
        trial.advance(trial_seconds, budget=2.0)  # a blow-up pauses; anything else is raised
        return scenario, f"resuming from {path}"
    except Exception as exc:  # whatever the cause, the app starts, and the file is kept
        aside = path.with_name(f"{path.stem}.bad-{time.strftime('%Y%m%d-%H%M%S')}{path.suffix}")
        cause = " ".join(str(exc).split())[:200] or type(exc).__name__
        try:
            path.replace(aside)
        except OSError as moved:  # a read-only folder: nothing can overwrite it there either
            kept = f"the file is left as it is (not moved aside: {moved.strerror})"
        else:
            kept = f"the file is kept as {aside}"
        return fallback, f"could not resume ({cause}); {kept}; starting {fallback.name}"
