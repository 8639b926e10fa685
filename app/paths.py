"""Where the app keeps files, by the XDG base directory specification.

* saved scenarios: ``$XDG_DATA_HOME/virtual-surfaces/scenarios`` (default ``~/.local/share``);
* the autosave: ``$XDG_STATE_HOME/virtual-surfaces/autosave.toml`` (default ``~/.local/state``).
"""

from __future__ import annotations

import os
from pathlib import Path

APP = "virtual-surfaces"


def _base(variable: str, default: str) -> Path:
    return Path(os.environ.get(variable) or Path.home() / default)


def scenarios_folder() -> Path:
    """Where the GUI saves scenario files."""
    return _base("XDG_DATA_HOME", ".local/share") / APP / "scenarios"


def state_folder() -> Path:
    """Where the app keeps its state between sessions."""
    return _base("XDG_STATE_HOME", ".local/state") / APP


def autosave_path() -> Path:
    """The scenario saved after every change (``virtual-surfaces --resume`` starts from it)."""
    return state_folder() / "autosave.toml"
