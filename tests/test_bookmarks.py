"""Bookmarks, a lesson's steps: a time of the run and a view, saved with the scenario; pure
edits (app/scenario/edits.py), the file's [[bookmarks]], and going to one in the live state."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.live.state import AppState, EditError
from app.scenario import edits
from app.scenario.builtins import BUILTINS
from app.scenario.fields import MAX_BOOKMARKS, FieldError
from app.scenario.model import Bookmark, ScenarioError
from app.scenario.toml import dumps, loads

VIEW = (0.0, -20.0, 12.0, 0.0, 0.0, 0.0)


def test_bookmarks_go_to_the_file_and_back():
    s = replace(BUILTINS["demo"], bookmarks=(Bookmark("before the bump", 12.5, VIEW), Bookmark()))
    text = dumps(s)
    assert "[[bookmarks]]" in text and 'title = "before the bump"' in text
    assert loads(text).bookmarks == s.bookmarks and dumps(loads(text)) == text


@pytest.mark.parametrize(
    "table, said",
    [
        ("camera = [1, 2]", "bookmarks[0]: camera: 2 numbers; must be 6"),
        ("camera = [1, 2, 3, 1, 2, 3]", "the position and the look-at point coincide"),
        ("camera = [1, 2, 3, 4, 5, 1e300]", "bookmarks[0].camera = [1, 2, 3, 4, 5, 1e+300]"),
        ('camera = "x"', "bookmarks[0].camera = 'x': must be a list of at most 16 numbers"),
        ("t = -1", "bookmarks[0].t = -1: must be a number in [0, 10000]"),
        ("title = 3", "bookmarks[0].title = 3: must be a string"),
        ("where = 1", "bookmarks[0].where: unknown key"),
    ],
)
def test_a_bad_bookmark_in_a_file_is_one_line_naming_it(table, said):
    text = dumps(BUILTINS["bowl"]) + f"\n[[bookmarks]]\n{table}\n"
    with pytest.raises(ScenarioError) as e:
        loads(text)
    assert said in str(e.value) and "\n" not in str(e.value)


def test_the_edits_are_pure_and_checked():
    s = BUILTINS["bowl"]
    a, b = edits.new_bookmark("a", 1.0, VIEW), edits.new_bookmark("b", 2.0)
    s1 = edits.add_bookmark(edits.add_bookmark(s, a), b)
    assert s.bookmarks == () and s1.bookmarks == (a, b)
    assert edits.add_bookmark(s1, b, at=0).bookmarks == (a, b, b)
    assert edits.replace_bookmark(s1, 1, a).bookmarks == (a, a)
    assert edits.remove_bookmark(s1, 0).bookmarks == (b,)
    for bad in (lambda: edits.remove_bookmark(s1, 2), lambda: edits.remove_bookmark(s, 0)):
        with pytest.raises(FieldError):
            bad()
    with pytest.raises(FieldError, match="bookmark t = -1"):
        edits.new_bookmark("x", -1.0)
    with pytest.raises(FieldError, match="bookmark camera: 3 numbers"):
        edits.new_bookmark("x", 1.0, (1.0, 2.0, 3.0))
    full = replace(s, bookmarks=(a,) * MAX_BOOKMARKS)
    with pytest.raises(FieldError, match=f"at most {MAX_BOOKMARKS}"):
        edits.add_bookmark(full, a)


@pytest.mark.parametrize("name", ["demo", "crossing", "park"])
def test_going_to_a_bookmark_is_the_same_state_every_time(name):
    """The run from the start to the bookmark's time: its state as it was when bookmarked
    (a fleet's every vehicle, a multi-phase strategy's phase), paused, whatever ran since."""
    st = AppState(BUILTINS[name], resolution=32)
    st.set_playing(True)
    for _ in range(40):
        st.advance_exactly(0.1)
    ys = [s.y.copy() for s in st.sim.steppers]
    phase = st.stepper.phase
    k = st.add_bookmark(VIEW, "here")
    for _ in range(20):
        st.advance_exactly(0.1)
    for _ in range(2):
        b = st.go_to_bookmark(k)
        assert b.camera == VIEW and not st.playing and abs(st.stepper.t - 4.0) < 1e-9
        assert st.stepper.phase == phase
        for s, y in zip(st.sim.steppers, ys, strict=True):
            assert np.allclose(s.y, y, rtol=0, atol=1e-9)
        assert "bookmark 1 of 1, 'here': t = 4.00 s" in st.status


def test_bookmark_edits_undo_and_refuse_in_one_line():
    st = AppState(BUILTINS["bowl"], resolution=32)
    with pytest.raises(EditError, match="bookmarks: none yet"):
        st.go_to_bookmark(0)
    st.add_bookmark(VIEW)
    st.add_bookmark((), "second")
    assert [b.title for b in st.scenario.bookmarks] == ["step 1", "second"]
    st.update_bookmark(0, title="first")
    assert st.scenario.bookmarks[0] == Bookmark("first", 0.0, VIEW)
    st.remove_bookmark(1)
    assert len(st.scenario.bookmarks) == 1 and st.bookmark == 0
    st.undo()
    assert [b.title for b in st.scenario.bookmarks] == ["first", "second"]
    with pytest.raises(EditError, match="bookmark 5: no such bookmark"):
        st.remove_bookmark(5)
    with pytest.raises(EditError, match="camera: the position and the look-at point coincide"):
        st.add_bookmark((1.0, 1.0, 1.0, 1.0, 1.0, 1.0))
    assert len(st.scenario.bookmarks) == 2  # nothing half-applied
    st.load(BUILTINS["line"])
    assert st.bookmark is None and st.scenario.bookmarks == ()
