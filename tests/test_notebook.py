"""The notebook API, and the README's snippet run as written."""

from __future__ import annotations

import re
import webbrowser
from pathlib import Path

import numpy as np
import pytest

from app.notebook import simulate
from app.scenario.builtins import BUILTINS

README = Path(__file__).resolve().parent.parent / "docs" / "guide" / "python.md"
"""The page with the notebook snippet (the README links to it)."""


def test_simulate_gives_the_columns_of_the_cli_and_the_end_state():
    run = simulate("park", t_end=20.0, sample_dt=0.05)
    assert run.columns[:5] == ("t", "x", "y", "theta", "phi")
    assert run.t[-1] == pytest.approx(20.0) and len(run.t) == 401
    assert np.hypot(*run.q[-1, :2]) < 0.05  # parked at the origin
    table = run.table
    assert list(table.keys())[:3] == ["t", "x", "y"] and len(table["t"]) == 401
    assert run.switches and run.switches[0][1] == "turn"
    with pytest.raises(ValueError, match="sample_dt"):
        simulate(BUILTINS["line"], t_end=1.0, sample_dt=2.0)


def test_the_readme_snippet_runs_and_show_writes_a_replay(monkeypatch):
    block = re.search(r"## From a notebook.*?```python\n(.*?)```", README.read_text(), re.S)
    assert block, "docs/guide/python.md has a 'From a notebook' snippet"
    opened: list[str] = []
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url) or True)
    namespace: dict = {}
    exec(compile(block.group(1), "README snippet", "exec"), namespace)
    run = namespace["run"]
    assert run.t[-1] == pytest.approx(30.0)
    assert len(opened) == 1 and opened[0].startswith("file://")
    page = Path(opened[0][len("file://") :]).read_text()
    assert "__VISER_EMBED_DATA__" in page and len(page) > 500_000
