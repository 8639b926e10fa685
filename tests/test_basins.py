"""Basins of attraction: a grid of starts in one batch, its files, the CLI and the app's job."""

import csv
import math
import time
from dataclasses import replace

import numpy as np
import pytest

from app.cli import main
from app.experiments.basins import basin_map, trap_level
from app.experiments.targets import BasinError, target_distance
from app.scenario.builtins import BUILTINS
from dynamics.batch import batch_for
from dynamics.loop_tables import U2
from dynamics.simulate import LIVE_DT, Stepper
from surfaces import CurveDrive


@pytest.mark.parametrize("name", ["line", "demo", "figure-eight"])
def test_each_start_ends_where_the_live_loop_ends(name):
    """The batch (vectorized closest points on paths) against the live loop (plain floats)."""
    s = BUILTINS[name]
    m = basin_map(s, n=4, t_end=10.0, span=(-8.0, 4.0, -3.0, 5.0))
    assert m.distance.shape == (1, 4, 4)
    _, distance = target_distance(s)
    for i in (0, 3):
        for j in (0, 2):
            y0 = s.initial_state()
            y0[0], y0[1] = m.xs[j], m.ys[i]
            st = Stepper(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
            st.step(round(10.0 / LIVE_DT))
            assert m.distance[0, i, j] == pytest.approx(float(distance(st.y[0], st.y[1])), abs=1e-6)


def test_parking_basin_reaches_and_times_are_consistent():
    s = BUILTINS["park"]
    m = basin_map(s, n=4, t_end=60.0, tol=0.01)
    assert m.reached.sum() >= 12  # the sweep issue measured 200/200 on random starts
    t = m.time[m.reached]
    assert np.all((t >= 0) & (t <= 60.0))
    assert np.all(m.distance[m.reached] <= 0.01)
    assert not np.any(m.stuck & m.reached)
    assert m.disk_steps < 16 * round(60.0 / LIVE_DT)  # finished starts left the batch


def test_headings_multiply_the_starts():
    m = basin_map(BUILTINS["line"], n=3, headings=4, t_end=2.0)
    assert m.distance.shape == (4, 3, 3)
    assert len(set(np.round(m.headings, 9))) == 4


def test_unmappable_scenarios_are_refused():
    with pytest.raises(BasinError, match="no goal or path"):
        basin_map(BUILTINS["obstacles"], n=3, t_end=1.0)


@pytest.mark.parametrize("name", ["park", "line", "bowl", "demo", "figure-eight"])
def test_the_robot_has_basin_maps_and_each_start_is_its_live_run(name):
    """On the compiled loop: every start's end is that start's own run by the live Stepper."""
    s = BUILTINS[name].with_vehicle_kind("robot")
    m = basin_map(s, n=4, t_end=12.0, trap=False)
    assert m.distance.shape == (1, 4, 4) and np.isfinite(m.distance).all()
    _, distance_to = target_distance(s)
    for j, i in ((0, 0), (1, 2), (3, 3)):
        y0 = s.initial_state()
        y0[0], y0[1] = m.xs[i], m.ys[j]
        live = Stepper(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
        live.step(round(12.0 / LIVE_DT))
        end = float(distance_to(live.y[0], live.y[1]))
        if m.reached[0, j, i]:  # left the batch at rest within tol: the live run is there too
            assert end <= m.tol, (name, i, j, end)
        else:  # ran to the end: the same end as the live run
            assert abs(m.distance[0, j, i] - end) < 1e-9, (name, i, j, end)


def test_sweep_scenario_writes_png_and_csv(tmp_path, capsys):
    out = tmp_path / "maps" / "line"
    assert main(["sweep", "line", "--grid", "5", "--t-end", "3", "--out", str(out)]) == 0
    png, table = out.with_suffix(".png"), out.with_suffix(".csv")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 25
    assert {"x", "y", "theta", "final_distance", "time_to_reach", "stuck"} <= set(rows[0])
    assert all(math.isfinite(float(r["final_distance"])) for r in rows)
    assert "25 starts" in capsys.readouterr().out


def test_the_csv_has_a_column_for_every_number_of_a_row(tmp_path):
    """Each row names its numbers: the starts inside a keep-out disc and those that blew up
    each in their own column (the header once lacked ``inside``, so ``blew_up`` read it)."""
    m = basin_map(BUILTINS["keep-out"], n=7, t_end=0.5, span=(-10.0, 0.0, -4.0, 4.0))
    assert m.inside.any() and not m.blew_up.any()  # the check is not vacuous
    path = tmp_path / "b.csv"
    m.write_csv(path)
    rows = list(csv.reader(path.open()))
    assert all(len(r) == len(rows[0]) for r in rows)
    table = list(csv.DictReader(path.open()))
    assert [int(r["inside"]) for r in table] == [int(v) for v in m.inside.ravel()]
    assert [int(r["blew_up"]) for r in table] == [int(v) for v in m.blew_up.ravel()]


@pytest.mark.parametrize(
    "args, says",
    [
        (["sweep", "line", "--grid", "1"], "--grid"),
        (["sweep", "nope"], "'nope'"),
        (["sweep", "obstacles", "--grid", "3"], "no goal or path"),
    ],
)
def test_sweep_rejects_bad_arguments(args, says, capsys):
    try:
        code = main(args)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "error:" in err[-1] and says in err[-1]  # one line (argparse prints its usage first)
    assert sum("error:" in line for line in err) == 1


def test_app_computes_a_basin_map_in_the_background():
    from app.live.state import AppState, EditError

    st = AppState(BUILTINS["line"], resolution=64)
    v0 = st.surface_version
    st.start_basins(10, 5.0)
    with pytest.raises(EditError, match="already"):
        st.start_basins(10, 5.0)
    deadline = time.time() + 120
    while st.basin is None and time.time() < deadline:
        time.sleep(0.1)
    assert st.basin is not None and st.basin.distance.shape == (1, 10, 10)
    assert st.basin_current and st.surface_version > v0
    g = st.display.grid
    assert st.basin.xs[0] == g.x_min and st.basin.xs[-1] == g.x_max
    with pytest.raises(EditError, match="basin grid"):
        st.start_basins(5000, 5.0)
    st.add_obstacle(0.0, 0.0)
    assert not st.basin_current  # the map is kept, and marked as older than the scenario


def test_a_running_basin_map_can_be_cancelled():
    from app.live.state import AppState

    st = AppState(BUILTINS["line"], resolution=64)
    st.start_basins(200, 300.0)  # minutes of work
    job = st.basin_job
    st.cancel_basins()
    deadline = time.time() + 10
    while job.running and time.time() < deadline:
        time.sleep(0.05)
    assert not job.running and st.basin is None
    assert "cancelled" in st.basin_status


def test_worker_processes_give_the_same_map_as_one_batch():
    """jobs = 2 runs every other start on each of two processes: the same outcomes."""
    s = BUILTINS["demo"]
    one = basin_map(s, n=5, t_end=6.0)
    two = basin_map(s, n=5, t_end=6.0, jobs=2)
    assert np.allclose(one.distance, two.distance, rtol=0, atol=1e-9)
    assert np.array_equal(np.isnan(one.time), np.isnan(two.time))
    assert np.array_equal(one.stuck, two.stuck)
    assert one.disk_steps == two.disk_steps


def test_a_start_inside_a_keep_out_disc_is_not_run():
    """No run can start inside a barrier's disc (V* is 1e9 there and more): such starts are
    marked, cost nothing, and count as never reaching."""
    s = BUILTINS["keep-out"]
    m = basin_map(s, n=3, t_end=2.0, span=(-5.4, -4.6, -0.1, 0.7))  # the disc at (-5, 0.3)
    assert m.inside.all() and not m.blew_up.any()
    assert np.all(np.isinf(m.distance)) and not m.reached.any() and not m.stuck.any()
    assert m.disk_steps == 0
    assert "inside a keep-out disc 9 (not run)" in m.summary()
    outside = basin_map(s, n=2, t_end=2.0, span=(-12.0, -11.0, 5.0, 6.0))
    assert not outside.inside.any() and np.all(np.isfinite(outside.distance))


def test_a_start_trapped_at_the_goal_stays_there():
    """Below the trapping level a disk within tol of the goal never leaves the disc (its
    rolling energy W = V* + ½Mφ̇² cannot rise back to the rim's least V*): run on 30 s."""
    s = BUILTINS["demo"]
    strategy = s.strategy_object()
    tol = 0.05
    level = trap_level(s, strategy, tol)
    assert level is not None
    gx, gy = s.goal()
    xs, ys = np.meshgrid(np.linspace(-14, 14, 8), np.linspace(-4, 4, 4))
    y0 = np.tile(s.initial_state(), (xs.size, 1))
    y0[:, 0], y0[:, 1] = xs.ravel(), ys.ravel()
    batch = batch_for(s.vehicle, strategy, y0, LIVE_DT)
    every = np.arange(xs.size)
    half_M = 0.5 * s.vehicle.rolling_inertia()
    trapped = np.zeros(xs.size, dtype=bool)
    for _ in range(60):
        batch.advance(100, every)
        b = batch.b
        W = strategy.phases[-1].surface.value(b[0], b[1]) + half_M * b[U2] ** 2  # (φ̇)
        trapped |= (np.hypot(b[0] - gx, b[1] - gy) <= tol) & (W < level)
    assert trapped.sum() >= 8  # the check is not vacuous
    idx = np.flatnonzero(trapped)
    for _ in range(300):
        batch.advance(10, idx)
        assert np.all(np.hypot(batch.b[0, idx] - gx, batch.b[1, idx] - gy) <= tol)


def test_trapped_starts_leave_the_batch_with_the_same_outcomes():
    s = BUILTINS["demo"]
    kept = basin_map(s, n=6, t_end=50.0, trap=False)
    left = basin_map(s, n=6, t_end=50.0)
    assert left.disk_steps < 0.8 * kept.disk_steps  # they leave, so they cost nothing
    np.testing.assert_array_equal(left.reached, kept.reached)
    np.testing.assert_array_equal(left.time, kept.time)
    assert np.all(left.distance[left.reached] <= left.tol)


def test_no_trapping_without_a_single_valued_potential_or_a_goal():
    assert trap_level(BUILTINS["line"], BUILTINS["line"].strategy_object(), 0.05) is None
    fig8 = BUILTINS["figure-eight"]  # no goal: it follows a closed path
    assert trap_level(fig8, fig8.strategy_object(), 0.05) is None
    loop = CurveDrive(waypoints=((0, 0), (4, 0), (4, 4), (0, 4)), closed=True)  # s jumps
    demo = replace(BUILTINS["demo"], terms=(*BUILTINS["demo"].terms, loop))
    assert trap_level(demo, demo.strategy_object(), 0.05) is None


def test_the_basin_and_study_buttons_follow_their_jobs():
    """Compute / Run wait while their job runs; Cancel acts only then."""
    from app.server import start
    from tests.conftest import wait_for

    app = start(BUILTINS["line"], port=0, resolution=48, wait_for_browser=False)
    try:
        st, v = app.state, app.viewer
        basins, study = v.basins_panel, v.study_panel
        for panel in (basins, study):
            assert wait_for(lambda p=panel: not p.go.disabled and p.cancel.disabled)
        st.start_basins(200, 300.0)  # minutes of work
        assert wait_for(lambda: basins.go.disabled and not basins.cancel.disabled)
        assert not study.go.disabled  # the other job's buttons are its own
        st.cancel_basins()
        assert wait_for(lambda: not basins.go.disabled and basins.cancel.disabled)
        st.study.start((2.0, 6.0), (1.0, 2.0), 8, 500, 120.0)  # minutes of work
        assert wait_for(lambda: study.go.disabled and not study.cancel.disabled)
        st.study.cancel()
        assert wait_for(lambda: not study.go.disabled and study.cancel.disabled)
    finally:
        app.stop()


def test_a_path_map_decides_within_tol_as_measuring_every_start_does():
    """PathSide decides most starts by two bounds (the batch's own closest point above, the
    last measure less the way moved since below): on the figure-eight, each check's side of
    tol is the measured distance's, and few starts are measured."""
    from app.experiments.targets import PathSide, lane_distance
    from dynamics.compiled import CurveDistance

    s = BUILTINS["figure-eight"]
    rng = np.random.default_rng(3)
    n, tol = 300, 0.05
    starts = np.tile(s.initial_state(), (n, 1))
    starts[:, 0] += rng.uniform(-3, 3, n)
    starts[:, 1] += rng.uniform(-2, 2, n)
    batch = batch_for(s.vehicle, s.strategy_object(), starts, LIVE_DT)
    side = lane_distance(s, n, batch)
    assert isinstance(side, PathSide)
    exact = CurveDistance(next(t.curve for t in s.terms if t.kind == "curve"), n)
    lanes = np.arange(n)
    measured, inner = [], side.measure
    side.measure = lambda x, y, lanes: (measured.append(len(lanes)), inner(x, y, lanes))[1]
    near = 0
    for _ in range(150):
        batch.advance(10, lanes)
        x, y = batch.b[0], batch.b[1]
        got = side(x, y, lanes, tol)
        d = exact(x, y, lanes)
        np.testing.assert_array_equal(got > tol, d > tol)
        near += int(np.sum(d <= tol))
    assert near > 0.5 * 150 * n  # most of the checks see starts on the path
    assert sum(measured) < 0.2 * 150 * n  # and most are decided without a measure
    np.testing.assert_allclose(side(x, y, lanes), d, rtol=0, atol=1e-12)  # tol None: measured
