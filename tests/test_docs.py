"""The documentation: its generated pages are current, the site builds strictly, every block
marked runnable runs, and the README is a front page (short, with its pictures, all small)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import webbrowser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
RUN = re.compile(r"<!-- run -->\n```(python|sh)\n(.*?)```", re.S)


def test_the_generated_pages_are_current():
    """The scenario-field and command-line references, the examples, the tutorials and the
    errata are made from the code: a new field or option without its docs fails here."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "generate.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr


def test_the_site_builds_strictly(tmp_path):
    """`mkdocs build --strict`: a broken link, a missing picture or a docstring the API pages
    cannot read fails the build."""
    if shutil.which("mkdocs") is None and os.environ.get("CI") != "true":
        pytest.skip("mkdocs is not installed (pip install -e '.[docs]')")
    out = subprocess.run(
        ["mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "site" / "reference" / "api" / "index.html").exists()


def runnable_blocks():
    for page in PAGES:
        for kind, code in RUN.findall(page.read_text()):
            yield pytest.param(kind, code, id=f"{page.relative_to(ROOT)}:{code.splitlines()[0]}")


@pytest.mark.parametrize("kind, code", list(runnable_blocks()))
def test_every_block_marked_runnable_runs(kind, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if kind == "python":
        opened: list[str] = []
        monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url) or True)
        exec(compile(code, "a docs block", "exec"), {})
        return
    for line in code.strip().splitlines():
        cmd = line.replace("virtual-surfaces", f"{sys.executable} -m app", 1)
        out = subprocess.run(
            cmd, shell=True, capture_output=True, text=True, timeout=600, env=dict(os.environ)
        )
        assert out.returncode == 0, f"{line}: {out.stderr}"


def test_there_are_runnable_blocks():
    assert len(list(runnable_blocks())) >= 3


def test_the_readme_is_a_front_page_with_small_pictures_that_exist():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert pictures and pictures[0].endswith(".gif")  # the demo moving, on the first screen
    for page in PAGES:
        for ref in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            path = (page.parent / ref).resolve()
            assert path.exists(), f"{page.name}: {ref}"
            assert path.stat().st_size <= 1_000_000, f"{ref}: over 1 MB"
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).exists(), link
