"""The explanations inside the app: V* written out, notes for every built-in, the lesson path."""

from __future__ import annotations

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
    assert md(guide.NOTES[name].try_) in text and md(guide.NOTES[name].notice) in text
    if s.terms:
        assert text.count("\n- ") >= len(s.terms[:12])  # one line of V* per term
    assert md(guide.STRATEGY_TEXT[s.strategy.kind]) in text
    assert "K*" not in text.replace("K\\*", "")  # no bare * to turn into emphasis


def test_formulas_carry_the_reports_equation_numbers():
    assert "(6.5.2)" in guide.formula(BUILTINS["line"])  # PT-1
    assert "PT-2" in guide.formula(BUILTINS["sine"])
    obstacles = guide.formula(BUILTINS["obstacles"])
    assert obstacles.count("(6.5.1") == 3 and "exp(−((x − 10)² + (y − 1)²)/1)" in obstacles
    assert "(Fig 6.4, 6.4.3)" in guide.formula(BUILTINS["bowl"])
    assert "easing off over its last 3 m" in guide.formula(BUILTINS["demo"])


def test_the_reports_five_have_a_caveat_and_the_lesson_path_is_well_formed():
    for name in REPORT_SCENARIOS:
        assert guide.caveat(name), name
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
