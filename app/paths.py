"""Where the app keeps files, by the XDG base directory specification.

* saved scenarios: ``$XDG_DATA_HOME/virtual-surfaces/scenarios`` (default ``~/.local/share``);
* the autosave: ``$XDG_STATE_HOME/virtual-surfaces/autosave.toml`` (default ``~/.local/state``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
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


def check_target(path: Path) -> None:
    """Raise an :class:`OSError` that says why, unless ``path`` is a regular file or none yet: a
    rename over a FIFO, a device or a symbolic link would put a new file in its place (as root,
    ``/dev/full`` itself)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if stat.S_ISLNK(st.st_mode):
        raise OSError(
            errno.ELOOP, "a symbolic link (saving would replace the link): give the file itself"
        )
    if not stat.S_ISREG(st.st_mode):
        raise OSError(errno.EEXIST, "not a regular file (a FIFO, a device or a folder)")


@contextlib.contextmanager
def whole(path: str | Path) -> Iterator[Path]:
    """A name beside ``path`` to write to (its suffix kept, for writers that read it); renamed
    to ``path`` when the block ends, removed when it fails: a full disk leaves no part of a
    file behind, and an old file stays whole until the new one is."""
    p = Path(path)
    check_target(p)
    tmp = p.with_name(f".{p.stem}.partial{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
