"""Ghost runs: a ghost is exactly its scenario run alone, stepped with the vehicle (which it does
not touch); the status says who reached the goal first; ghosts are edits (undo, files); in the
app they are drawn and plotted."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.live.state import AppState, EditError
from app.scenario.builtins import BUILTINS, COMPARISONS, KEEP_OUT, PARK
from app.scenario.fields import MAX_GHOSTS
from app.scenario.model import GhostSpec, ScenarioError
from app.scenario.toml import dumps, loads
from app.server import start
from tests.conftest import assert_round_trips, wait_for
from tests.test_reliability import press


def run(s, seconds: float) -> AppState:
    st = AppState(s, resolution=64)
    for _ in range(round(seconds / 0.02)):
        st.advance_exactly(0.02)
    return st


@pytest.mark.parametrize("name", COMPARISONS)
def test_a_ghost_is_its_scenario_run_alone_and_leaves_the_vehicle_alone(name):
    s = BUILTINS[name]
    both = run(s, 20.0)
    alone = run(replace(s, ghosts=()), 20.0)
    ghost_alone = run(s.ghost(0), 20.0)
    assert np.allclose(both.stepper.y, alone.stepper.y, rtol=0, atol=1e-12)
    g = both.sim.ghosts[0]
    assert g.stepper.t == pytest.approx(20.0, abs=1e-9)
    assert np.allclose(g.stepper.y, ghost_alone.stepper.y, rtol=0, atol=1e-12)
    assert g.record.count == both.sim.run_record.count  # recorded at the same times


def test_a_comparisons_ghost_is_the_built_in_that_settles():
    """The calm built-ins (test_run_end) are the ghosts of compare-park and compare-keep-out."""
    assert BUILTINS["compare-park"].ghost(0).strategy == PARK.strategy
    assert BUILTINS["compare-keep-out"].ghost(0).strategy == KEEP_OUT.strategy
    park = run(BUILTINS["compare-park"], 30.0).sim.ghosts[0]
    assert park.reached is not None and park.reached[1] < 0.05


def test_the_built_in_comparisons_end_saying_who_reached_first():
    st = run(BUILTINS["compare-park"], 60.0)
    assert st.ended
    assert "'park' reached the goal at 14.7 s, the vehicle has not; ended 4.90 m apart" in st.status
    st = run(BUILTINS["compare-keep-out"], 80.0)
    assert "'navigate' reached the goal at" in st.status and "the vehicle has not" in st.status
    gains = run(BUILTINS["compare-gains"], 10.0)
    y_1, y_6 = abs(gains.stepper.y[1]), abs(gains.sim.ghosts[0].stepper.y[1])
    assert y_6 < y_1  # the stronger heading torque reaches the line sooner
    assert "vs ghost 'K* = 6'" in gains.snapshot().status


def test_both_reaching_says_which_was_first():
    s = replace(
        BUILTINS["park"], ghosts=(GhostSpec("slow", "", replace(BUILTINS["park"].strategy, a=8.0)),)
    )
    st = run(s, 60.0)
    assert st.sim.reached is not None and st.sim.ghosts[0].reached is not None
    first = "the vehicle" if st.sim.reached[0] <= st.sim.ghosts[0].reached[0] else "'slow'"
    assert f"{first} reached the goal first" in st.status


def test_adding_and_removing_ghosts_are_edits():
    st = run(BUILTINS["line"], 2.0)
    k = st.add_ghost(K_star=1.0)
    assert k == 0 and st.scenario.ghosts[0].label == "K* = 1"
    assert st.stepper.t == 0.0  # both start again from the start
    st.add_ghost(vehicle="robot")
    for _ in range(100):
        st.advance_exactly(0.02)
    robot = st.sim.ghosts[1]
    assert robot.scenario.vehicle_kind == "robot"
    assert robot.record.width == 1 + 5 + 5 + 2 + 2  # t, q (5), q̇ (5), τ_R, τ_L, E, W
    kept = robot.stepper.y.copy()
    st.remove_ghost(0)
    assert [g.label for g in st.scenario.ghosts] == ["robot"]
    assert np.array_equal(st.sim.ghosts[0].stepper.y, kept)  # the other ghost rolls on
    st.undo()
    assert [g.label for g in st.scenario.ghosts] == ["K* = 1", "robot"]


def test_bad_ghosts_are_refused_in_one_line():
    st = AppState(BUILTINS["line"], resolution=64)
    with pytest.raises(EditError, match="choose another strategy, K\\* or vehicle"):
        st.add_ghost()
    with pytest.raises(EditError, match="ghost strategy = 'fly'"):
        st.add_ghost("fly")
    with pytest.raises(EditError, match="ghost K\\* = 99"):
        st.add_ghost(K_star=99.0)
    with pytest.raises(EditError, match="ghost vehicle = 'boat'"):
        st.add_ghost(vehicle="boat")
    for K in range(MAX_GHOSTS):
        st.add_ghost(K_star=float(K + 1))
    with pytest.raises(EditError, match=f"{MAX_GHOSTS} ghosts already"):
        st.add_ghost(K_star=0.5)
    with pytest.raises(EditError, match="no such ghost"):
        st.remove_ghost(9)
    assert len(st.scenario.ghosts) == MAX_GHOSTS  # nothing half-applied


@pytest.mark.parametrize("name", COMPARISONS)
def test_comparisons_round_trip_through_files(name):
    assert_round_trips(BUILTINS[name])
    assert loads(dumps(BUILTINS[name])).ghosts == BUILTINS[name].ghosts


@pytest.mark.parametrize(
    "table, message",
    [
        ('label = "x"\nspeed = 1.0', "compare\\[0\\].speed: unknown key"),
        ('vehicle = "boat"', "compare\\[0\\].vehicle = 'boat'"),
        ('[compare.strategy]\nkind = "fly"', "compare\\[0\\].strategy.kind = 'fly'"),
    ],
)
def test_bad_compare_tables_name_the_field(table, message):
    text = dumps(BUILTINS["line"]) + "\n[[compare]]\n" + table + "\n"
    with pytest.raises(ScenarioError, match=message):
        loads(text)


def test_too_many_ghosts_in_a_file_are_refused():
    text = dumps(BUILTINS["line"]) + '\n[[compare]]\nvehicle = "robot"\n' * (MAX_GHOSTS + 1)
    with pytest.raises(ScenarioError, match=f"compare: {MAX_GHOSTS + 1} given; at most"):
        loads(text)


def test_a_ghost_that_blows_up_stops_and_the_vehicle_goes_on():
    strategy = replace(
        BUILTINS["line"].strategy, gains=replace(BUILTINS["line"].strategy.gains, K_star=50.0)
    )
    tiny = replace(BUILTINS["line"], ghosts=(GhostSpec("wild", "", strategy),))
    st = AppState(tiny, resolution=64)
    st.sim.ghosts[0].stepper.y[6] = np.nan  # what a step past any bound leaves
    for _ in range(50):
        st.advance_exactly(0.02)
    assert st.playing and st.stepper.t == pytest.approx(1.0, abs=1e-9)
    assert "ghost 'wild' blew up" in st.snapshot().status


def test_resuming_from_the_timeline_resumes_the_ghosts_exactly():
    fresh = run(BUILTINS["compare-park"], 20.0)
    st = run(BUILTINS["compare-park"], 20.0)
    st.scrub(5.0)
    assert len(st.snapshot().ghosts) == 1
    st.resume_from_here()
    for _ in range(750):
        st.advance_exactly(0.02)
    a, b = st.sim.ghosts[0].stepper, fresh.sim.ghosts[0].stepper
    assert np.allclose(a.y, b.y, rtol=0, atol=1e-12) and a.phase == b.phase


def test_the_app_draws_plots_and_adds_ghosts():
    app = start(BUILTINS["compare-park"], port=0, resolution=64, wait_for_browser=False)
    try:
        v, st = app.viewer, app.state
        assert wait_for(lambda: len(v.ghosts.models) == 1 and st.stepper.t > 0.5)
        assert v.ghosts.labels[0].text == "ghost: park"
        # + the ghost's x, y and the phase-switch marker (the vehicle runs Orient-Settle)
        assert wait_for(lambda: len(v.plots_panel.state_plot.data) == 5 + 2 + 1)
        assert wait_for(lambda: np.isfinite(v.plots_panel.state_plot.data[5]).sum() > 10)
        panel = v.run_panel.compare
        panel.vehicle.value = "robot"
        press(panel.add)
        assert wait_for(lambda: len(v.ghosts.models) == 2)
        assert wait_for(lambda: "robot" in panel.listing.content)
        panel.pick.value = "park"
        press(panel.remove)
        assert wait_for(lambda: [g.label for g in st.scenario.ghosts] == ["robot"])
        assert wait_for(lambda: len(v.ghosts.models) == 1)
    finally:
        app.stop()


def test_labels_of_vehicles_side_by_side_stack_instead_of_overlapping():
    from app.viewer.ghosts import label_levels

    assert label_levels([(0.0, 0.0), (0.1, 0.0), (0.0, 0.2)], 1.0) == [0, 1, 2]  # together
    assert label_levels([(0.0, 0.0), (5.0, 0.0), (0.2, 0.0)], 1.0) == [0, 0, 1]  # apart: level 0
    assert label_levels([], 1.0) == []
