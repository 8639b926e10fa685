"""The timeline: looking back through the run pauses it and shows the recorded state; resuming
from a time continues exactly as the run went from there; edits and switches are marked."""

from __future__ import annotations

import numpy as np
import pytest

from app.live.state import AppState, EditError
from app.scenario.builtins import BUILTINS
from app.viewer.panels.run import timeline_marks


def run(name: str, seconds: float) -> AppState:
    st = AppState(BUILTINS[name], resolution=64)
    for _ in range(round(seconds / 0.02)):
        st.advance_exactly(0.02)
    return st


def test_looking_back_pauses_and_shows_the_recorded_state_and_trail():
    st = run("demo", 10.0)
    rows = st.sim.run_record.rows()
    st.scrub(4.0)
    assert not st.playing and st.scrubbed == pytest.approx(4.0, abs=1e-9)
    snap = st.snapshot()
    k = int(np.argmin(abs(rows[:, 0] - 4.0)))
    assert snap.t == pytest.approx(4.0, abs=1e-9)
    assert np.array_equal(snap.y, rows[k, 1:9])  # the disk: q = (x, y, θ, φ) and q̇
    assert np.allclose(snap.trail[-1], rows[k, 1:3], atol=0.021)  # the trail ends at the vehicle
    assert snap.trail[:, 0].max() < rows[:, 1].max() - 1.0  # and not where it went later
    history, _ = st.history()
    assert history[-1, 0] == pytest.approx(4.0, abs=1e-9)  # the plots stop there too
    assert st.stepper.t == pytest.approx(10.0, abs=1e-9)  # the run itself is where it was


@pytest.mark.parametrize("name, t_back", [("demo", 6.0), ("park", 3.0), ("park", 25.0)])
def test_resuming_from_a_time_continues_exactly_as_the_run_went(name, t_back):
    """From the recorded state (phase and switches included), the same steps give the same run:
    a park resumed before its switch switches again at the same time; after it, stays switched."""
    fresh = run(name, 30.0)
    st = run(name, 30.0)
    st.scrub(t_back)
    st.resume_from_here()
    assert st.playing and st.scrubbed is None
    assert st.stepper.t == pytest.approx(t_back, abs=1e-9)
    assert st.sim.run_record.t_end == pytest.approx(t_back, abs=1e-9)  # the rest was dropped
    for _ in range(round((30.0 - t_back) / 0.02)):
        st.advance_exactly(0.02)
    assert st.stepper.t == pytest.approx(30.0, abs=1e-9)
    assert np.allclose(st.stepper.y, fresh.stepper.y, rtol=0, atol=1e-12)
    assert st.stepper.phase == fresh.stepper.phase
    assert [round(t, 9) for t, _ in st.stepper.switches] == [
        round(t, 9) for t, _ in fresh.stepper.switches
    ]


def test_resuming_a_fleet_restores_every_vehicle():
    fresh = run("crossing", 8.0)
    st = run("crossing", 8.0)
    st.scrub(3.0)
    assert len(st.snapshot().others) == len(BUILTINS["crossing"].others)
    st.resume_from_here()
    for _ in range(250):
        st.advance_exactly(0.02)
    for a, b in zip(st.sim.steppers, fresh.sim.steppers, strict=True):
        assert np.allclose(a.y, b.y, rtol=0, atol=1e-12)


def test_play_while_looking_back_goes_back_to_where_the_run_was():
    st = run("demo", 5.0)
    st.scrub(1.0)
    st.set_playing(True)
    assert st.scrubbed is None and st.snapshot().t == pytest.approx(5.0, abs=1e-9)


def test_edits_and_switches_are_marked_on_the_timeline():
    st = run("park", 4.0)
    st.add_obstacle(1.0, 1.0)
    for _ in range(1500):
        st.advance_exactly(0.02)
    marks = st.marks_so_far()
    assert (4.0, "edit") in [(round(t, 6), kind) for t, _, kind in marks]
    assert any(kind == "switch" for _, _, kind in marks)
    shown = timeline_marks(marks, st.scenario.duration)
    assert len(shown) == len(marks)
    assert "✎" in [m.label for m in shown]
    assert any(m.label == name for m in shown for _, name, kind in marks if kind == "switch")


def test_a_new_run_forgets_the_time_looked_at():
    st = run("demo", 3.0)
    st.scrub(1.0)
    st.reset()
    assert st.scrubbed is None and st.moment() is None


def test_a_bad_time_is_refused_in_one_line():
    st = AppState(BUILTINS["demo"], resolution=64)
    with pytest.raises(EditError, match=r"Timeline.*-1"):
        st.scrub(-1.0)
    st.sim.clear()
    with pytest.raises(EditError, match="nothing recorded yet"):
        st.scrub(1.0)
    assert st.scrubbed is None


def test_looking_back_at_a_fleet_shows_every_trail_as_it_was():
    st = run("crossing", 8.0)
    live = st.snapshot()
    assert live.other_trails is None  # drawn from the viewer's own trails while running
    st.scrub(3.0)
    snap = st.snapshot()
    assert len(snap.other_trails) == len(snap.others) == len(BUILTINS["crossing"].others)
    for trail, q in zip(snap.other_trails, snap.others, strict=True):
        assert np.hypot(*(trail[-1] - q[:2])) < 0.05  # each ends where its vehicle was then
