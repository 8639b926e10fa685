"""A scenario file runs no script: every string it carries is shown as text, in every tab.

viser renders Markdown with raw HTML, unsanitised; a file's description once ran script in the
app's own origin (reliability round 3, item 1). The file below tries every way in, in every
string field a file has (name, description, a ghost's label); the page is opened in headless
Chromium, every tab is opened, and no script has run and the text is shown literally.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from app.scenario.builtins import BUILTINS
from app.scenario.model import GhostSpec
from app.scenario.toml import dumps, loads
from app.server import start
from app.text import plain
from tests.conftest import wait_for

pytestmark = pytest.mark.browser

TABS = ("Run", "Guide", "Vehicle", "Surface", "Obstacles", "Scenario", "Plots", "Basins")

WAYS_IN = (
    "<script>top.__ran = (top.__ran || 0) + 1</script>",
    '<img src="x" onerror="top.__ran = (top.__ran || 0) + 1">',
    '<iframe srcdoc="<script>parent.__ran = (parent.__ran || 0) + 1</script>"></iframe>',
    "[press me](javascript:top.__ran=1)",
    '<svg onload="top.__ran = (top.__ran || 0) + 1"></svg>',
    '<a href="javascript:top.__ran=1">link</a>',
    '<details open ontoggle="top.__ran = (top.__ran || 0) + 1">x</details>',
)


def hostile(where: str) -> str:
    return " ".join(f"{where}{i}: {w}" for i, w in enumerate(WAYS_IN))


def hostile_file() -> str:
    """The text of a scenario file (the built-in bowl) whose every string tries a way in."""
    s = replace(
        BUILTINS["bowl"],
        name="N " + WAYS_IN[0] + WAYS_IN[1],
        description=hostile("D"),
        ghosts=(GhostSpec(label="G " + WAYS_IN[2]),),
    )
    return dumps(s)


def test_plain_shows_every_way_in_literally():
    for w in WAYS_IN:
        out = plain(w)
        assert "<" not in out.replace("\\<", "")  # no bare '<': no tag can start
        assert "[" not in out.replace("\\[", "") and "(" not in out.replace("\\(", "")
    assert plain("K*_x\n    code?\r\n# h") == "K\\*\\_x\ncode\\?\n\\# h"
    assert plain("a\x00b\x1bc") == "a b c"  # control characters shown as spaces


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    scenario = loads(hostile_file())  # as --scenario FILE or an upload reads it
    app = start(scenario, port=0, resolution=32, save_dir=tmp_path_factory.mktemp("saved"))
    app.state.set_playing(False)
    app.state.load(scenario)  # the status line quotes the name: "loaded ..."
    yield app
    app.stop()


def test_a_hostile_file_runs_no_script_in_any_tab(chromium, live):
    ctx = chromium.new_context(viewport={"width": 1000, "height": 800})
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    response = page.goto(f"http://127.0.0.1:{live.port}/")
    policy = response.headers.get("content-security-policy", "") if response else ""
    script_src = next(p for p in policy.split("; ") if p.startswith("script-src"))
    assert "'unsafe-inline'" not in script_src and "frame-src 'none'" in policy
    page.get_by_text("Connected").first.wait_for(timeout=60_000)
    try:
        for tab in TABS:
            page.get_by_role("tab", name=tab).click()
            page.wait_for_timeout(400)
            assert page.evaluate("() => window.__ran") is None, f"script ran in the {tab} tab"
            found = page.evaluate(
                """() => [...document.querySelectorAll('*')]
                    .filter(e => [...e.attributes].some(a => a.value.includes('__ran')
                        && (a.name.startsWith('on') || ['src', 'srcdoc', 'href'].includes(a.name))))
                    .map(e => e.outerHTML.slice(0, 120))"""
            )
            assert found == [], (tab, found)  # no element carries a file's markup
        # and the text is shown as it was written (the Scenario tab names and describes the file)
        page.get_by_role("tab", name="Scenario").click()
        text = page.locator("body").inner_text()
        assert wait_for(lambda: WAYS_IN[2] in page.locator("body").inner_text(), 20), text[:2000]
        body = page.locator("body").inner_text()
        for w in WAYS_IN:
            assert w in body, w
        assert "N " + WAYS_IN[0] in body  # the name, in the Scenario tab and the status line
        page.get_by_role("tab", name="Run").click()
        assert wait_for(lambda: "G " + WAYS_IN[2] in page.locator("body").inner_text(), 20)
        assert page.evaluate("() => window.__ran") is None
        assert errors == []  # the page runs under its policy without an error
    finally:
        ctx.close()
