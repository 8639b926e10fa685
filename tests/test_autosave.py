"""Nothing the user made is lost: debounced atomic autosave, and --resume after a SIGKILL."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from app.live.autosave import Autosaver
from app.live.state import AppState
from app.scenario import ScenarioError, dumps, load
from app.scenario.builtins import BUILTINS, DEFAULT
from app.scenario.toml import as_saved
from tests.conftest import ctrl_c_as_at_a_terminal


def test_autosave_writes_each_change_within_a_second(tmp_path):
    path = tmp_path / "auto.toml"
    st = AppState(BUILTINS["line"], resolution=32)
    saver = Autosaver(st, path, interval=0.5)
    assert saver.poll() and load(path) == as_saved(st.scenario)
    st.add_obstacle(1.0, 2.0)
    t0 = time.monotonic()
    while not saver.poll():
        time.sleep(0.01)
    assert time.monotonic() - t0 <= 1.0
    assert load(path) == as_saved(st.scenario)
    assert not saver.poll()  # nothing new: no write
    assert [p.name for p in tmp_path.iterdir()] == ["auto.toml"]  # no temporary files left


def test_autosave_failure_is_reported_not_fatal(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    st = AppState(BUILTINS["line"], resolution=32)
    saver = Autosaver(st, blocker / "auto.toml")  # a folder that cannot exist
    assert not saver.poll()
    assert st.status.startswith("autosave failed")


def test_an_autosave_warning_stays_until_saving_works_again(tmp_path):
    blocker = tmp_path / "state"
    blocker.write_text("x")  # the folder cannot be made while this file is there
    st = AppState(BUILTINS["line"], resolution=32)
    saver = Autosaver(st, blocker / "auto.toml", interval=0.0)
    assert not saver.poll()
    st.add_obstacle(1.0, 1.0)  # a later message takes the status line ...
    st.add_obstacle(2.0, 1.0)
    assert not saver.poll()
    assert "autosave failed" in st.snapshot().status  # ... but the warning stays
    blocker.unlink()
    assert saver.poll()
    assert "autosave failed" not in st.snapshot().status and not st.warnings


def test_resume_of_a_file_that_cannot_run_starts_the_default_and_keeps_it(tmp_path):
    from app.live.autosave import resume

    path = tmp_path / "autosave.toml"
    path.write_text("[vehicle]\nkind = 'disk'\nm = 'heavy'\n")
    scenario, said = resume(path, BUILTINS[DEFAULT])
    assert scenario == BUILTINS[DEFAULT] and "could not resume" in said and "\n" not in said
    kept = list(tmp_path.glob("autosave.bad-*.toml"))
    assert len(kept) == 1 and "heavy" in kept[0].read_text() and not path.exists()
    path.write_text(dumps(BUILTINS["park"]))
    assert resume(path, BUILTINS[DEFAULT]) == (as_saved(BUILTINS["park"]), f"resuming from {path}")


def test_resume_of_a_corrupt_file_in_a_read_only_folder_says_so_and_starts(tmp_path, monkeypatch):
    """Round 3, item 12: moving a corrupt autosave aside failed in a read-only folder, with a
    traceback. The rename is made to fail as a read-only folder fails it (the tests run as
    root, whom no folder's mode stops); the app starts, and the file is left as it was."""
    import errno
    from pathlib import Path

    from app.live.autosave import resume

    path = tmp_path / "autosave.toml"
    path.write_text("[vehicle]\nkind = 'disk'\nm = 'heavy'\n")

    def refused(self, target):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "replace", refused)
    scenario, said = resume(path, BUILTINS[DEFAULT])
    assert scenario == BUILTINS[DEFAULT] and "\n" not in said
    assert "could not resume" in said and "not moved aside: Permission denied" in said
    assert "heavy" in path.read_text() and not list(tmp_path.glob("autosave.bad-*"))


def start_app(tmp_path, *args):
    env = {
        **os.environ,
        "XDG_STATE_HOME": str(tmp_path / "state"),
        "XDG_DATA_HOME": str(tmp_path / "data"),
        "PYTHONUNBUFFERED": "1",
    }
    p = subprocess.Popen(
        [sys.executable, "-m", "app", "--port", "0", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_as_at_a_terminal,
    )
    t0 = time.time()
    line, resumed = "", None
    while "serving" not in line and time.time() - t0 < 90:
        line = p.stdout.readline()
        if "resuming" in line:
            resumed = line
    assert "serving" in line, p.stderr.read() if p.poll() is not None else "no URL printed"
    port = int(line.split("127.0.0.1:")[1].split()[0])
    return p, port, resumed


@pytest.mark.browser
def test_sigkill_during_a_burst_of_edits_loses_nothing_older_than_a_second(chromium, tmp_path):
    p, port, _ = start_app(tmp_path)
    auto = tmp_path / "state" / "virtual-surfaces" / "autosave.toml"
    parse_errors, stop = [], threading.Event()

    def keep_parsing():  # the file must parse whenever it exists
        while not stop.is_set():
            if auto.exists():
                try:
                    load(auto)
                except ScenarioError as exc:
                    parse_errors.append(str(exc))
            time.sleep(0.01)

    reader = threading.Thread(target=keep_parsing)
    reader.start()
    ctx = chromium.new_context(viewport={"width": 800, "height": 600})
    page = ctx.new_page()
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.get_by_text("Connected").first.wait_for(timeout=60_000)
        # software WebGL drawing the first frames can hold the click for tens of seconds
        page.get_by_role("button", name="Pause").click(timeout=90_000)
        page.get_by_role("tab", name="Obstacles").click()
        counter = page.get_by_text(re.compile(r"\d+ obstacles\."))
        seen = []  # (time, obstacle count the server reports)
        box = max(
            (c.bounding_box() for c in page.locator("canvas").all() if c.bounding_box()),
            key=lambda b: b["width"] * b["height"],
        )
        t0 = time.time()
        k = 0
        while time.time() - t0 < 5.0:
            page.mouse.click(
                box["x"] + (0.34 + 0.02 * (k % 5)) * box["width"],
                box["y"] + (0.45 + 0.03 * (k % 4)) * box["height"],
            )
            k += 1
            page.wait_for_timeout(150)
            seen.append((time.time(), int(counter.inner_text().split()[0].strip("*"))))
        t_kill = time.time()
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
    finally:
        ctx.close()
        stop.set()
        reader.join()
    required = max((n for t, n in seen if t <= t_kill - 1.0), default=0)
    assert required > 3  # clicks did add obstacles (the demo starts with 3)
    assert not parse_errors
    q, _, resumed = start_app(tmp_path, "--resume")
    try:
        assert resumed and "resuming from" in resumed
        restored = load(auto)
        assert sum(t.kind == "obstacle" for t in restored.terms) >= required
    finally:
        q.send_signal(signal.SIGINT)
        q.communicate(timeout=20)


def test_resume_without_an_autosave_is_a_clear_error(tmp_path):
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-m", "app", "--resume"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "--resume: nothing to resume" in out.stderr
