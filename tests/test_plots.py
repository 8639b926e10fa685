"""The Plots tab: phase switches drawn as vertical lines, legends without '--'."""

from __future__ import annotations

import numpy as np

from app.scenario.builtins import BUILTINS, PARK
from app.server import start
from app.viewer.panels.plots import NO_VALUES, SWITCH, with_switches
from tests.conftest import wait_for


def test_a_switch_is_a_vertical_line_and_the_other_columns_run_through_it():
    t = np.linspace(0.0, 10.0, 11)
    x = t**2
    tt, (xx,), mark = with_switches(t, [x], [2.5, 7.0, 12.0])  # 12 s is past the run: left out
    assert len(tt) == len(t) + 6 and np.all(np.diff(tt) >= 0)
    assert np.array_equal(tt[mark == 1.0], [2.5, 7.0])
    assert set(np.unique(mark)) == {0.0, 1.0}
    assert np.allclose(xx, np.interp(tt, t, x))  # the series are unchanged, only sampled more
    # a 0, 1, 0 at the switch's own time (after a sample already there): up and down in one place
    assert np.array_equal(mark[tt == 2.5], [0.0, 1.0, 0.0])
    assert np.array_equal(mark[tt == 7.0], [0.0, 0.0, 1.0, 0.0])
    same, cols, none = with_switches(t, [x], [])
    assert same is t and cols[0] is x and not none.any()


def drawn_switches(plot) -> list[float]:
    t, marker = plot.data[0], plot.data[-1]
    return [float(v) for v in t[marker == 1.0]]


def test_parks_plots_draw_its_switches_and_name_them():
    app = start(PARK, port=0, resolution=48, wait_for_browser=False)
    try:
        st, panel = app.state, app.viewer.plots_panel
        while st.snapshot().t < 12.0:  # past both switches (8.55 s and 11.11 s)
            st.advance_exactly(0.02)
        at = [ts for ts, _, kind in st.marks_so_far() if kind == "switch"]
        assert len(at) == 2
        for plot in (panel.state_plot, panel.torque_plot):
            assert plot.series[-1]["label"] == SWITCH
            assert wait_for(lambda p=plot: drawn_switches(p) == at)
            assert plot.legend == NO_VALUES
        assert wait_for(lambda: "Phase switches (grey lines): turn at 8.55 s" in panel.info.content)
    finally:
        app.stop()


def test_a_strategy_that_never_switches_has_no_marker():
    app = start(BUILTINS["line"], port=0, resolution=48, wait_for_browser=False)
    try:
        panel = app.viewer.plots_panel
        assert wait_for(lambda: panel.key is not None)
        assert all(s["label"] != SWITCH for s in panel.state_plot.series)
        # room above the y range and right of t's end: a round top tick (10 on park's
        # configuration plot at 1280 x 900) was drawn half under the title with uPlot's default
        for plot in panel.handles:
            top, right, _, _ = plot.padding
            assert top >= 12 and right >= 12
    finally:
        app.stop()


def test_the_distance_to_the_goal_is_plotted_with_the_tolerance_and_when_it_was_reached():
    from app.live.history import GOAL_TOLERANCE

    app = start(PARK, port=0, resolution=48, wait_for_browser=False)
    try:
        st, panel = app.state, app.viewer.plots_panel
        assert panel.distance_plot.visible
        while st.sim.reached is None and st.snapshot().t < 30.0:
            st.advance_exactly(0.05)
        assert st.sim.reached is not None
        reached = st.sim.reached[0]
        assert wait_for(lambda: "reached at" in panel.distance_plot.title, 10)
        assert f"t = {reached:.1f} s" in panel.distance_plot.title
        _, d, tol = panel.distance_plot.data
        gx, gy = st.scenario.goal()
        rows, _ = st.history(2000)
        assert np.allclose(d[0], np.hypot(rows[0, 1] - gx, rows[0, 2] - gy))
        assert np.all(tol == GOAL_TOLERANCE) and d[-1] < GOAL_TOLERANCE < d[0]
        st.load(BUILTINS["sine"])  # a drive with no goal: no distance to plot
        assert wait_for(lambda: not panel.distance_plot.visible, 10)
    finally:
        app.stop()
