"""Shared fixtures: a headless Chromium for the browser tests (Debian's chromium package)."""

from __future__ import annotations

import os
import shutil
import signal
import time

import numpy as np
import pytest
from hypothesis import settings

# Property tests are derandomized in CI: the same examples every run, so CI fails only for a
# reason (a long randomized fuzz is tests/fuzz_scenarios.py, run by hand).
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") == "true" else "dev")

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None
)
BROWSER_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]

PRESS_MS = 60.0
"""How long a click on the 3D view holds the button, as a person's does. Measured on software
WebGL: viser's client lost 1-3 in 12 of Playwright's zero-length clicks on the canvas with one
page (15 of 20 in tests/stress_browsers.py), and none of 24 held 5 or 20 ms."""


@pytest.fixture(scope="session", autouse=True)
def compiled_loop():
    """The compiled closed loop made ready once, before any test: on a fresh clone the first
    app would otherwise compile it in the background (~20 s of a core) while browser tests
    wait on a page; with it ready every later process loads it from numba's cache."""
    from dynamics import compiled

    compiled.prepare(say=print)


def ctrl_c_as_at_a_terminal() -> None:
    """In a CLI test's child before exec: SIGINT as a terminal gives it (a shell's background
    job starts with SIGINT ignored, and then Ctrl-C, which the tests send, would do nothing)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_for(cond, timeout: float = 10.0, poll: float = 0.02) -> bool:
    """Poll ``cond`` until it holds (True) or ``timeout`` seconds pass (False)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return True
        time.sleep(poll)
    return False


class WatchedBrowser:
    """A Playwright browser whose pages' console errors and uncaught exceptions are collected:
    a browser test fails on any (:func:`no_console_errors`)."""

    def __init__(self, browser):
        self.browser = browser
        self.errors: list[str] = []

    def new_context(self, **kwargs):
        ctx = self.browser.new_context(**kwargs)
        ctx.on("page", self._watch)
        return ctx

    def new_page(self, **kwargs):
        page = self.browser.new_page(**kwargs)
        self._watch(page)
        return page

    def _watch(self, page) -> None:
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda exc: self.errors.append(f"uncaught: {exc}"))


@pytest.fixture(scope="session")
def chromium():
    """A Playwright Chromium browser; skipped locally without chromium, never under CI=true."""
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but chromium is not installed (apt-get install -y chromium)")
        pytest.skip("needs Debian's chromium (apt-get install -y chromium); not installed")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=BROWSER_ARGS)
        yield WatchedBrowser(browser)
        browser.close()


@pytest.fixture(autouse=True)
def no_console_errors(request):
    """Every test that opens a page fails if the page logged an error to its console."""
    if "chromium" not in request.fixturenames:
        yield
        return
    watched = request.getfixturevalue("chromium")
    watched.errors.clear()
    yield
    errors, watched.errors[:] = list(watched.errors), []
    assert errors == [], f"{len(errors)} console errors, the first: {errors[:3]}"


def gui_inputs(server) -> list:
    """A snapshot of the server's GUI input handles (the app's threads add and remove them meanwhile)."""
    return list(server.gui._gui_input_handle_from_uuid.values())


def close_values(a, b, rel: float = 1e-11) -> bool:
    """Nested tuples, dicts and dataclasses equal but for floats within ``rel`` (12 digits)."""
    import dataclasses
    import math

    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and all(
            close_values(getattr(a, f.name), getattr(b, f.name), rel) for f in dataclasses.fields(a)
        )
    if isinstance(a, float | int) and isinstance(b, float | int) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=rel, abs_tol=1e-12)
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return len(a) == len(b) and all(close_values(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(close_values(a[k], b[k], rel) for k in a)
    return a == b


def assert_round_trips(s) -> None:
    """A scenario saved and loaded is the same to 12 digits, and saving it again changes no byte."""
    from app.scenario.toml import dumps, loads

    text = dumps(s)
    back = loads(text)
    assert close_values(back, s), (back, s)
    assert dumps(back) == text


def camera_settles(client, quiet: float = 2.0, timeout: float = 30.0) -> bool:
    """True once ``client``'s camera has not moved for ``quiet`` seconds (within ``timeout``)."""
    start = last_move = time.monotonic()
    pose = None
    while time.monotonic() - start < timeout:
        now = (*client.camera.position, *client.camera.look_at)
        if pose is None or not np.allclose(now, pose, atol=1e-6):
            pose, last_move = now, time.monotonic()
        elif time.monotonic() - last_move >= quiet:
            return True
        time.sleep(0.1)
    return False
