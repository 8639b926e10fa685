"""The explanations inside the app: V* written out, notes for every built-in, the lesson path."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from app.scenario import guide
from app.scenario.builtins import BUILTINS, REPORT_SCENARIOS
from app.scenario.fields import FIELDS
from app.scenario.model import Scenario
from app.text import plain
from dynamics.vehicles import VEHICLES


@pytest.mark.parametrize("name", list(BUILTINS))
def test_every_builtin_has_a_guide_with_its_description_and_V_star(name):
    s = BUILTINS[name]
    text = guide.guide_text(s)
    md = plain
    assert md(s.description) in text
    note = guide.NOTES[name]
    v = s.vehicle_kind
    assert md(note.try_.replace("{v}", v)) in text and md(note.notice.replace("{v}", v)) in text
    if s.terms:
        assert text.count("\n- ") >= len(s.terms[:12])  # one line of V* per term
    assert md(guide.STRATEGY_TEXT[s.strategy.kind].replace("{v}", v)) in text
    assert "K*" not in text.replace("K\\*", "")  # no bare * to turn into emphasis


def test_formulas_carry_the_reports_equation_numbers():
    assert "(§6.5.2)" in guide.formula(BUILTINS["line"])  # PT-1 (a section of the report)
    assert "PT-2" in guide.formula(BUILTINS["sine"])
    obstacles = guide.formula(BUILTINS["obstacles"])
    assert obstacles.count("(6.5.1") == 3 and "exp(−((x − 10)² + (y − 1)²)/1)" in obstacles
    assert "(Fig 6.4, 6.4.3)" in guide.formula(BUILTINS["bowl"])
    assert "easing off over its last 3 m" in guide.formula(BUILTINS["demo"])


def test_the_reports_five_have_a_caveat_and_the_lesson_path_is_well_formed():
    for name in REPORT_SCENARIOS:
        assert guide.caveat(BUILTINS[name]), name
    assert len(guide.LESSONS) >= 10
    for lesson in guide.LESSONS:
        assert lesson.scenario in BUILTINS and lesson.vehicle in VEHICLES
    robot = [x for x in guide.LESSONS if x.vehicle == "robot"]
    assert robot and "rank 4" in robot[0].title
    assert guide.lesson_index("line", "robot") == guide.LESSONS.index(robot[0])


def test_a_scenario_with_no_terms_says_where_its_surfaces_come_from():
    s = BUILTINS["park"]
    assert isinstance(s, Scenario) and not s.terms
    assert "strategy lays its surfaces" in guide.formula(s)


def test_every_field_has_a_hint():
    missing = [k for k, f in FIELDS.items() if not f.hint and f.widget != "text"]
    assert missing == []


def test_formulas_print_no_round_off_noise():
    """crossing's goal is at 10 cos(3π/2) = −1.8e−15: the formula says x², not (x + 1.84e−15)²."""
    text = guide.guide_text(BUILTINS["crossing"])
    assert "e−15" not in text and "e-15" not in text
    assert "x²" in guide.term_formula(BUILTINS["crossing"].terms[0])
    assert guide._n(-1.84e-15) == "0" and guide._n(-2.5) == "−2.5"


def test_lesson_steps_are_numbered_from_one_by_the_panel_not_the_titles():
    assert all(not lesson.title[0].isdigit() for lesson in guide.LESSONS)
    assert len({lesson.title for lesson in guide.LESSONS}) == len(guide.LESSONS)


@pytest.mark.parametrize("k", range(len(guide.LESSONS)))
def test_each_lesson_step_names_the_vehicle_on_screen(k):
    """The step's text (its words, the built-in's notes, the strategy) speaks of the vehicle
    the step shows, never of the other one; two steps on one built-in say different things."""
    lesson = guide.LESSONS[k]
    s = BUILTINS[lesson.scenario].with_vehicle_kind(lesson.vehicle)
    text = lesson.say + guide.guide_text(s, lesson=lesson)
    other = {"disk": "robot", "robot": "disk"}[lesson.vehicle]
    assert f"the {other}" not in text.lower().replace("keep-out disk", "")
    assert "{v}" not in text
    same = [j for j, o in enumerate(guide.LESSONS) if o.scenario == lesson.scenario and j != k]
    for j in same:
        o = guide.LESSONS[j]
        other_text = guide.guide_text(BUILTINS[o.scenario].with_vehicle_kind(o.vehicle), lesson=o)
        assert other_text != guide.guide_text(s, lesson=lesson)


def test_the_errata_the_lessons_cite_open_on_the_guide_tab(tmp_path):
    """Lessons say "(ERRATA)" and cite equations: the errata and the equations ship with the app
    and the Guide tab opens them."""
    from app.server import start

    text = guide.errata()
    assert text.startswith("# Errata") and "## Equations that are wrong as printed" in text
    assert any("ERRATA" in step.say for step in guide.LESSONS)
    app = start(BUILTINS["demo"], port=0, resolution=48, save_dir=tmp_path)
    try:
        panel = app.viewer.guide_panel
        assert panel.errata.content == text
        assert panel.equations.content == guide.equations()
    finally:
        app.stop()


def _shown_strings() -> str:
    """Every string the app's code writes (not its docstrings, which are for its readers)."""
    texts = []
    for path in (Path(__file__).parents[1] / "app").rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
        }
        texts += [
            n.value
            for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs
        ]
    return "\n".join(texts)


def test_every_equation_the_app_cites_opens_written_out_with_its_errata():
    """An equation cited in a lesson, a hint or the errata, "(6.4.2)", is an entry of the Guide's
    equations; an entry the errata correct says so (a section is cited "§6.5.2")."""
    shown = [_shown_strings(), guide.errata()]
    for lesson in guide.LESSONS:
        s = BUILTINS[lesson.scenario].with_vehicle_kind(lesson.vehicle)
        shown.append(guide.guide_text(s, lesson=lesson))
    shown += [guide.guide_text(s) for s in BUILTINS.values()]
    numbers = set().union(*map(guide.cited, shown))
    assert {"6.2.7", "6.4.2", "5.4.9", "6.5.1"} <= numbers  # (the scan finds what is cited)
    entry = r"\*\*\((\d\.\d\.\d+)\)\*\* (.*?)(?=\n- \*\*|\n\n)"
    entries = dict(re.findall(entry, guide.equations(), re.S))
    assert sorted(numbers - set(entries)) == []
    errata = guide.errata()
    wrong = re.findall(r"^\d+\. [^(\n]*\((\d\.\d\.\d+)\)", errata, re.M)  # each item's first
    assert {"5.4.9", "5.4.4", "5.4.3", "6.5.1", "6.4.1", "3.2.2"} <= set(wrong)
    for number, text in entries.items():  # wrong as printed ⇔ the entry gives the errata's fix
        assert (number in wrong) == ("*ERRATA" in text), number
