"""The app's state model without a browser: edits, refused edits, scenario switches, faults."""

from __future__ import annotations

import random
import threading

import numpy as np
import pytest

from app.live.state import AppState, EditError
from app.scenario.builtins import BUILTINS, DEFAULT
from app.scenario.region import fit_region
from surfaces import Surface


@pytest.fixture
def state():
    return AppState(BUILTINS["line"], resolution=64)


def test_default_scenario_has_a_path_obstacles_in_the_way_and_a_goal():
    s = BUILTINS[DEFAULT]
    kinds = {t.kind for t in s.terms}
    assert {"curve", "curve_drive", "goal", "obstacle"} <= kinds
    drive = next(t for t in s.terms if t.kind == "curve_drive")
    for o in s.surface().obstacles:
        assert o.peak_slope() > 2 * drive.c  # strong enough to be avoided
        cp = drive.curve.closest(np.array(o.x_o), np.array(o.y_o))
        assert np.hypot(o.x_o - cp.x, o.y_o - cp.y) < 1.0  # and in the way of the path


def test_adding_an_obstacle_changes_mesh_and_dynamics_at_once(state):
    before_V = state.display.heightfield.V.copy()
    before_v = state.surface_version
    oid = state.add_obstacle(2.0, 0.5, alpha=3.0, beta=0.5)
    assert state.surface_version > before_v
    assert not np.array_equal(state.display.heightfield.V, before_V)
    running = state.stepper.controller.surface
    assert any(t.kind == "obstacle" and t.x_o == 2.0 for t in running.terms)
    assert dict(state.obstacles())[oid].alpha == 3.0


def test_a_refused_edit_changes_nothing(state):
    before = (state.scenario, state.term_ids, state.structure_version, state.surface_version)
    for bad in (
        lambda: state.set_vehicle_param("m", -1.0),
        lambda: state.set_vehicle_param("J_spin", float("nan")),
        lambda: state.set_gain("K_star", 1e9),
        lambda: state.set_gain("a", "2"),
        lambda: state.add_obstacle(1.0, 1.0, beta=0.0),
        lambda: state.update_term(state.term_ids[0], amplitude=1e6),
        lambda: state.remove_obstacle(12345),
        lambda: state.set_start(x=float("inf")),
        lambda: state.set_speed(100.0),
    ):
        with pytest.raises(EditError) as err:
            bad()
        assert "\n" not in str(err.value)
    assert (
        state.scenario,
        state.term_ids,
        state.structure_version,
        state.surface_version,
    ) == before


def test_error_messages_name_field_value_and_range(state):
    with pytest.raises(EditError, match=r"^J_spin = 0: must be a number in \[0.001, 100\]$"):
        state.set_vehicle_param("J_spin", 0)
    with pytest.raises(EditError, match=r"obstacle.beta = -1.0: must be a number in \[0.01, 100\]"):
        state.add_obstacle(0, 0, beta=-1.0)


def test_a_robot_no_one_can_build_is_refused_in_one_line_and_changes_nothing(state):
    state.set_vehicle_kind("robot")
    before = state.scenario
    with pytest.raises(EditError, match=r"^robot J_roll = 2 with m = 2, rho = 1: no rigid robot"):
        state.set_vehicle_param("J_roll", 2.0)
    assert state.scenario == before
    state.set_vehicle_param("J_roll", 0.25)  # one a robot can have
    assert state.scenario.vehicle.J_roll == 0.25


def test_obstacles_by_id_survive_other_removals(state):
    a = state.add_obstacle(1.0, 0.0)
    b = state.add_obstacle(5.0, 0.0)
    c = state.add_obstacle(9.0, 0.0)
    state.remove_obstacle(a)
    state.update_term(c, x_o=10.0)
    assert [o.x_o for _, o in state.obstacles()] == [5.0, 10.0]
    assert state.nearest_obstacle(5.2, 0.1) == b
    assert state.nearest_obstacle(50.0, 50.0) is None
    assert state.clear_obstacles() == 2
    assert state.obstacles() == []


def test_gain_and_vehicle_edits_reach_the_running_controller(state):
    state.set_gain("K_star", 2.5)
    state.set_vehicle_param("J_spin", 0.25)
    assert state.stepper.controller.gains.K_star == 2.5
    assert state.stepper.vehicle.J_spin == 0.25
    t = state.stepper.t
    state.advance(0.1)
    assert state.stepper.t > t  # and it keeps running


def test_scenario_switch_and_strategy_switch(state):
    state.load(BUILTINS["orient-settle"])
    assert state.stepper.t == 0.0 and state.scenario.name == "orient-settle"
    state.set_strategy_param("epsilon", 0.2)
    assert state.stepper.strategy.epsilon == 0.2
    state.set_strategy_kind("descent")
    assert state.scenario.strategy.kind == "descent"
    with pytest.raises(EditError, match="plain descent has no goal pose"):
        state.set_strategy_param("epsilon", 0.1)
    state.set_strategy_kind("park")
    state.set_goal_pose(1.0, 2.0, 7.0)  # angles are wrapped
    assert state.stepper.strategy.theta_f == pytest.approx(7.0 - 2 * np.pi)
    assert state.stepper.strategy.x_f == 1.0
    with pytest.raises(EditError, match="epsilon: not a parameter of park"):
        state.set_strategy_param("epsilon", 0.1)


def test_start_pose_restarts_the_run(state):
    state.advance(0.2)
    state.set_start(x=3.0, y=-1.0)
    assert state.stepper.t == 0.0
    assert state.stepper.y[0] == 3.0 and state.stepper.y[1] == -1.0


def blow_up(state) -> None:
    """a/J_spin · dt = 250 makes the fixed step unstable: run until the run pauses."""
    state.set_vehicle_param("J_spin", 0.001)
    state.set_gain("a", 50.0)
    state.set_start(theta=1.0)
    for _ in range(200):
        state.advance(0.05)
        if not state.playing:
            break


def test_blow_up_pauses_with_a_message_and_reset_recovers(state):
    """a/J_spin · dt = 250 makes the fixed step unstable: the run must pause, not return NaN."""
    blow_up(state)
    assert not state.playing
    assert state.status.startswith("paused: the simulation blew up at t =")
    assert (
        "likely cause: the heading's time constant J_spin/a = 2e-05 s is shorter than"
        in state.status
    )
    assert np.all(np.isfinite(state.stepper.y))  # the last good state is kept
    state.set_vehicle_param("J_spin", 1.0)
    state.reset()
    state.set_playing(True)
    state.advance(0.5)
    assert state.playing and state.stepper.t > 0


def test_speed_readout_tracks_the_requested_speed(state):
    state.set_speed(2.0)
    for _ in range(20):
        state.advance(1 / 40)
    assert state.sim.actual_speed() == pytest.approx(2.0, rel=0.05)


def test_memory_is_bounded_by_ring_buffers(state):
    state.set_speed(10.0)
    for _ in range(3000):
        state.advance(1 / 40)
    assert len(state.sim.trail.rows()) <= state.sim.trail.size
    assert state.ended and state.stepper.t == pytest.approx(state.scenario.duration)


def test_the_run_stops_at_its_duration_or_loops(state):
    state.set_speed(10.0)
    duration = state.scenario.duration
    while not state.ended:
        state.advance(0.25)
    assert not state.playing and state.stepper.t == pytest.approx(duration, abs=1e-9)
    assert state.status.startswith(f"ended at t = {duration:.1f} s")
    state.set_playing(True)  # play after the end starts again
    assert state.stepper.t == 0.0 and state.playing and not state.ended
    state.set_loop(True)
    for _ in range(int(duration / 2.5) + 20):
        state.advance(0.25)
    assert state.playing and 0 < state.stepper.t < duration and "looped" in state.status
    with pytest.raises(EditError, match=r"Loop = .yes.: must be true or false"):
        state.set_loop("yes")


def test_the_run_record_keeps_the_whole_run_in_bounded_memory():
    from app.live.history import RunRecord

    rec = RunRecord(3, capacity=100, sample_dt=0.01)
    for k in range(100_000):  # 1000 s at a 0.01 s step
        rec.append([k * 0.01, k, -k])
    rows = rec.rows()
    assert 50 <= len(rows) <= 100
    assert rows[0, 0] == 0.0 and rows[-1, 0] > 990.0  # the start and the end both kept
    gaps = np.diff(rows[:, 0])
    assert np.allclose(gaps, gaps[0])  # evenly spread
    assert len(rec.decimated(20)) <= 20 and rec.decimated(20)[-1, 0] == rows[-1, 0]


def test_concurrent_edits_are_never_lost_or_torn(state):
    """8 threads edit while the loop runs: the count is adds minus removes; states stay valid."""
    stop = threading.Event()
    errors = []

    def loop():
        while not stop.is_set():
            state.advance(0.01)
            with state.lock:  # the simulation's surface is always the scenario's surface
                if state.stepper.strategy.phases[0].surface.terms != state.scenario.surface().terms:
                    errors.append("torn")

    adds = [0] * 8
    removes = [0] * 8

    def editor(k):
        rng = random.Random(k)
        for _ in range(60):
            if rng.random() < 0.6:
                state.add_obstacle(rng.uniform(-5, 5), rng.uniform(-3, 3))
                adds[k] += 1
            else:
                obs = state.obstacles()
                if obs:
                    try:
                        state.remove_obstacle(rng.choice(obs)[0])
                        removes[k] += 1
                    except EditError:
                        pass  # another thread removed it first
            state.set_gain("K_star", rng.uniform(0, 10))

    t = threading.Thread(target=loop)
    t.start()
    threads = [threading.Thread(target=editor, args=(k,)) for k in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    stop.set()
    t.join()
    assert not errors
    assert len(state.obstacles()) == sum(adds) - sum(removes)
    assert Counter_of(state.display.heightfield.surface) == Counter_of(state.scenario.surface())


def Counter_of(surface: Surface):
    from collections import Counter

    return Counter(surface.obstacles)


def test_fit_region_contains_start_goal_and_obstacles():
    s = BUILTINS[DEFAULT]
    x0, x1, y0, y1 = fit_region(s)
    for o in s.surface().obstacles:
        assert x0 < o.x_o < x1 and y0 < o.y_o < y1
    assert x0 < -14 < x1 and x0 < 16 < x1


@pytest.mark.parametrize("mode", ["compress", "clip", "linear"])
def test_display_height_and_ray_hit_agree(state, mode):
    state.set_height_mode(mode)
    src = state.mesh_source()
    for x, y in [(1.5, 0.7), (-10.0, 4.0), (15.0, -3.0)]:
        z = float(src.height(x, y))
        hit = state.hit_point(np.array([x, y, z + 20]), np.array([0, 0, -1.0]))
        assert np.hypot(hit[0] - x, hit[1] - y) < 1e-9
        assert abs(hit[2] - z) < 1e-6 * max(1.0, abs(z))
        # an oblique ray from a camera above and to the south lands on the mesh, at or before
        # the point aimed at (a ridge in front may hide it)
        origin = np.array([x, y - 30.0, z + 30.0])
        hit = state.hit_point(origin, np.array([x, y, z]) - origin)
        assert abs(hit[2] - float(src.height(hit[0], hit[1]))) < 1e-6 * max(1.0, abs(z))
        assert np.linalg.norm(hit - origin) <= np.linalg.norm([0, 30.0, 30.0]) + 1e-6


@pytest.mark.parametrize("name", list(BUILTINS))
def test_a_default_click_raises_a_bump_a_teacher_can_see(name):
    """The displayed height at a new default bump's apex rises by at least 5 % of the displayed
    height range, for clicks near the start, the goal, the paths and the obstacles (not inside
    a keep-out disk, where V* is unbounded)."""
    from app.scenario.region import key_points

    st = AppState(BUILTINS[name], resolution=128)
    src = st.mesh_source()
    span = float(src.Z.max() - src.Z.min())
    barriers = [t for t in st.scenario.terms if t.kind == "barrier"]
    g = src.grid
    centre = ((g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2)
    P = np.vstack([key_points(st.scenario), [centre]]) + 0.5
    P = [
        p for p in P if all(np.hypot(*(p - (b.x_o, b.y_o))) > b.radius + b.width for b in barriers)
    ]
    assert len(P) >= 2
    for x, y in P[:: max(1, len(P) // 8)]:
        before = float(src.height(x, y))
        st.add_obstacle(float(x), float(y))
        rise = float(st.mesh_source().height(x, y)) - before
        assert rise >= 0.05 * span, (name, x, y, rise / span)
        st.remove_obstacle(st.obstacles()[-1][0])


def test_height_shapes_are_increasing_and_smooth_at_the_knees():
    from app.live.display import HeightShape

    V = np.linspace(-50, 80, 20001)
    for mode in ("compress", "clip", "linear"):
        sh = HeightShape(mode, -2.0, 6.0, 1.5)
        z = sh.z(V)
        assert np.all(np.diff(z) >= 0)
        away = (np.abs(V + 2.0) > 0.02) & (np.abs(V - 6.0) > 0.02)  # clip has kinks there
        away[[0, -1]] = False
        np.testing.assert_allclose(np.gradient(z, V)[away], sh.slope(V)[away], atol=2e-2)
        inside = (V > -2) & (V < 6)
        np.testing.assert_allclose(z[inside], 1.5 * (V[inside] + 2.0))  # V* as it is there
        assert sh.colour(-10.0) == 0.0 and sh.colour(100.0) == 1.0
    compress = HeightShape("compress", -2.0, 6.0, 1.5)
    assert compress.z(1e300) < 1e6 and np.isfinite(compress.z(np.inf))  # walls stay in view
    assert compress.z(80.0) < 0.25 * HeightShape("linear", -2.0, 6.0, 1.5).z(80.0)


def test_the_mesh_follows_the_phase_in_force():
    st = AppState(BUILTINS["park"], resolution=64)
    v0 = st.surface_version
    for _ in range(1000):
        st.advance(0.05)
        if st.stepper.phase == 2:
            break
    assert st.stepper.phase == 2  # approach and turn share a surface; roll adds a trough
    assert st.status.startswith("switched to roll at t =")
    assert st.surface_version > v0
    assert st.display.heightfield.surface.base_terms == st.display_surface().base_terms


def test_every_editable_field_is_in_the_table_of_fields():
    """Each term's, vehicle's, strategy's, other vehicle's and mover's field has an entry."""
    from dataclasses import fields

    from app.scenario.fields import STRATEGIES, TERMS, VEHICLE_KINDS, field
    from app.scenario.model import OtherSpec
    from dynamics.control import Gains
    from dynamics.fleet import Separation
    from surfaces.moving import Mover

    owners = [
        *((k, c) for k, c in TERMS.items()),
        *((k, c) for k, c in VEHICLE_KINDS.items()),
        *((k, c) for k, c in STRATEGIES.items()),
        ("others", OtherSpec),
        ("movers", Mover),
        ("separation", Separation),
        ("descent", Gains),
    ]
    for owner, cls in owners:
        for f in fields(cls):
            if f.type in ("Gains", Gains):
                continue
            spec = field(owner, f.name)  # raises KeyError when missing
            default = getattr(cls(), f.name)
            if isinstance(default, float):  # every default is a value the GUI can show
                assert spec.low <= default <= spec.high, (owner, f.name, default)


def test_stuck_in_front_of_a_barrier_is_detected_and_said():
    from app.scenario import DescentSpec, Scenario
    from dynamics.control import Gains
    from dynamics.vehicles import RollingDisk
    from surfaces import BarrierObstacle, GoalBowl

    start = (
        ("x", -8.0),
        ("y", 0.0),
        ("theta", 0.0),
        ("phi", 0.0),
        ("thetadot", 0.0),
        ("phidot", 0.0),
    )
    # a barrier exactly on the axis: the disk comes to rest at the saddle in front of it
    s = Scenario(
        "stuck",
        "",
        RollingDisk(),
        start,
        DescentSpec(Gains(6.0, 2.0)),
        (GoalBowl(8.0, 0.0, 1.0, max_slope=1.0), BarrierObstacle(0.0, 0.0, 1.0)),
        600.0,
    )
    st = AppState(s, resolution=32)
    st.set_speed(10.0)
    for _ in range(2000):
        st.advance(1 / 40)
        if st.stuck:
            break
    assert st.stuck
    assert st.status.startswith("stuck (") and "at (-1." in st.status
    assert "the keep-out barrier at (0, 0) pushes back" in st.status  # what holds it
    st.reset()  # moving again clears it
    st.advance(0.1)
    assert not st.stuck


def test_every_term_kind_has_a_label_in_the_app():
    from app.scenario.fields import TERM_LABELS
    from surfaces import TERM_KINDS

    assert set(TERM_LABELS) == set(TERM_KINDS)


def test_drawn_path_replaces_the_path_terms_and_can_be_followed():
    st = AppState(BUILTINS["line"], resolution=32)
    with pytest.raises(EditError, match="draw a path first"):
        st.set_strategy_kind("follow")
    with pytest.raises(EditError, match="a closed path needs at least 3"):
        st.set_path([(0, 0), (1, 1)], closed=True)
    st.set_path([(-6, 4), (0, 0), (6, 2), (10, -3)], closed=False, speed=0.5)
    kinds = [t.kind for t in st.scenario.terms]
    assert kinds == ["curve", "curve_drive"]  # the line trough and -x drive are replaced
    st.set_strategy_kind("follow")
    assert st.scenario.strategy.kind == "follow"
    st.advance(0.5)
    assert st.stepper.t > 0


def test_switching_strategy_keeps_the_terms_remembers_gains_and_says_what_is_unused():
    st = AppState(BUILTINS["demo"], resolution=32)
    terms = st.scenario.terms
    st.set_gain("K_star", 4.5)
    st.set_strategy_kind("orient-settle")
    assert st.scenario.terms == terms  # nothing replaced
    assert "not used now" in st.status and "curve trough" in st.status
    assert "Gaussian obstacle" not in st.status.split("not used now")[1]
    # Orient-Settle builds on the obstacles only (its own troughs toward the goal)
    kinds = {t.kind for p in st.stepper.strategy.phases for t in p.surface.terms}
    assert "curve" not in kinds and "obstacle" in kinds
    st.set_strategy_param("epsilon", 0.2)
    for kind in ("park", "navigate", "descent"):
        st.set_strategy_kind(kind)
    assert st.scenario.strategy.gains.K_star == 4.5  # remembered, not reset to 1
    st.set_strategy_kind("orient-settle")
    assert st.scenario.strategy.epsilon == 0.2
    st.undo()  # back to descent
    assert st.scenario.strategy.kind == "descent"


def test_undo_restores_a_removed_obstacle_and_redo_removes_it_again():
    st = AppState(BUILTINS["demo"], resolution=32)
    before = st.obstacles()
    oid = before[0][0]
    st.remove_obstacle(oid)
    assert oid not in dict(st.obstacles())
    st.undo()
    assert st.obstacles() == before and "undid" in st.status
    st.redo()
    assert oid not in dict(st.obstacles())
    with pytest.raises(EditError, match="nothing to redo"):
        st.redo()
    new = st.add_obstacle(3.0, 3.0)
    assert new not in dict(before)  # a fresh id, never one in use


def test_undo_keeps_the_last_50_edits_and_crosses_a_load():
    from app.live.state_core import MAX_UNDO

    st = AppState(BUILTINS["line"], resolution=32)
    for k in range(MAX_UNDO + 10):
        st.set_gain("K_star", 1.0 + 0.01 * k)
    assert st.can_undo == MAX_UNDO
    st.load(BUILTINS["park"])
    assert [i for i, _ in st.terms()] == []
    st.load(BUILTINS["demo"])
    assert [i for i, _ in st.terms()] == list(
        range(1, 1 + len(BUILTINS["demo"].terms))
    )  # ids from 1
    st.undo()
    assert st.scenario.name == "park"
    st.undo()
    assert st.scenario.name == "line" and st.scenario.strategy.gains.K_star == pytest.approx(1.59)


def test_a_drawn_path_carries_the_goal_and_editing_its_waypoints_edits_trough_and_drive():
    st = AppState(BUILTINS["demo"], resolution=32)
    pts = [(-10.0, -2.0), (-3.0, 2.0), (4.0, -2.0), (11.0, 1.0)]
    st.set_path(pts, closed=False)
    assert st.scenario.goal() == (11.0, 1.0) and "goal moved" in st.status
    bowls = [t for t in st.scenario.terms if t.kind == "goal"]
    assert all((b.x_f, b.y_f) == (11.0, 1.0) for b in bowls)
    trough_id = next(i for i, t in st.terms() if t.kind == "curve")
    new = ((-10.0, -2.0), (0.0, 3.0), (8.0, 4.0))
    st.update_term(trough_id, waypoints=new)
    curves = [t for t in st.scenario.terms if t.kind in ("curve", "curve_drive")]
    assert len(curves) == 2 and all(t.waypoints == new for t in curves)
    assert st.scenario.goal() == (8.0, 4.0)


@pytest.mark.parametrize("name", ["demo", "park", "line", "figure-eight"])
def test_set_goal_moves_whatever_holds_the_goal(name):
    st = AppState(BUILTINS[name], resolution=32)
    st.set_goal(3.0, -2.0)
    assert st.scenario.goal() == (3.0, -2.0)
    if name in ("line", "figure-eight"):  # no goal: one is added, and the status says so
        assert "added a goal bowl" in st.status


def test_the_trail_keeps_the_path_while_the_vehicle_rests():
    st = AppState(BUILTINS["park"], resolution=32)
    st.set_speed(10.0)
    while not st.ended:
        st.advance(0.05)
    trail = st.sim.trail.rows()
    assert np.ptp(trail[:, 0]) > 3.0  # the approach is still drawn, not 12 s of rest at the goal
    steps = np.hypot(*np.diff(trail, axis=0).T)
    assert steps.min() >= 0.02 - 1e-12


def test_the_status_line_is_the_state_now_in_two_lines(state):
    """What an edit did shows for NOTICE_SECONDS, then goes; a condition (a blow-up's pause)
    stays until the next thing said; always two lines, however many warnings and ghosts."""
    from app.live.state_core import NOTICE_SECONDS, STATUS_CHARS

    now = [1000.0]
    state.clock = lambda: now[0]
    state.add_obstacle(3.0, 1.0)
    lines = state.snapshot().status.split("  \n")
    assert len(lines) == 2 and "placed" in lines[0]
    now[0] += NOTICE_SECONDS + 0.1
    assert "placed" not in state.snapshot().status  # "undid edit" no longer stays
    assert state.snapshot().status.split("  \n")[0] == "\u00a0"  # the line keeps its height
    blow_up(state)
    now[0] += 10 * NOTICE_SECONDS
    assert "blew up" in state.snapshot().status  # a condition stays
    state.set_vehicle_param("J_spin", 1.0)  # the cause fixed: the next thing said replaces it
    assert "blew up" not in state.snapshot().status
    for k in range(4):
        state.warn(f"w{k}", f"warning {k} " + "x" * 300)
    lines = state.snapshot().status.split("  \n")
    assert len(lines) == 2 and "(4 warnings)" in lines[1] and len(lines[1]) <= STATUS_CHARS


def test_a_drawn_path_is_followed_and_the_run_restarts_on_the_edits_that_change_the_plan():
    """Seen: on bowl, Finish path moved the goal but descent cut across; nothing said so."""
    st = AppState(BUILTINS["bowl"], resolution=32)
    st.advance(0.5)
    assert st.stepper.t > 0
    st.set_path([(-6, 4), (0, 0), (6, 2), (10, -3)], closed=False)
    assert st.scenario.strategy.kind == "follow" and "strategy follow" in st.status
    assert "undo to keep it" in st.status
    assert st.stepper.t == 0.0  # Restart on edit (on by default)
    st.undo()  # one edit: the path and the switch together
    assert st.scenario.strategy.kind == "descent"
    assert [t.kind for t in st.scenario.terms] == ["goal"]
    st.redo()
    st.advance(0.5)
    t = st.stepper.t
    st.add_obstacle(2.0, 1.0)  # re-routing from where it is: no restart
    assert st.stepper.t == t
    st.set_goal(9.0, -2.0)
    assert st.stepper.t == 0.0
    st.set_restart_on_edit(False)
    st.advance(0.5)
    t = st.stepper.t
    st.set_goal(8.0, -2.0)
    assert st.stepper.t == t > 0
    with pytest.raises(EditError, match="Restart on edit"):
        st.set_restart_on_edit("yes")


def test_the_end_message_is_of_the_scenario_as_it_is():
    """The bowl's caveat (θ never settles, as the report states it) is for the bowl as built;
    after a drawn path it is not said."""
    from app.scenario import guide

    st = AppState(BUILTINS["bowl"], resolution=32)
    assert guide.caveat(st.scenario)
    st.set_gain("K_star", 2.0)
    assert not guide.caveat(st.scenario)
    st.undo()
    assert guide.caveat(st.scenario)


def test_a_trap_is_named_with_what_holds_the_vehicle():
    """Seen: one default click on the demo's path (at -4.62, 2.51) held the disk ~45 s rocking,
    with no word. Now: stuck, where, and which term pushes back against which."""
    from app.live.state_core import STATUS_CHARS

    st = AppState(BUILTINS["demo"], resolution=32)
    st.add_obstacle(-4.62, 2.51)
    said = []
    for _ in range(120):
        st.advance_exactly(0.5)
        said.append(st.status)
        if st.sim.stuck:
            break
    assert st.sim.stuck, said[-3:]
    assert (
        st.status.startswith("stuck (no nearer) in a local minimum")
        and "from the goal" in st.status
    )
    assert "pushes back" in st.status and "the bump at (" in st.status
    assert len(st.status) <= STATUS_CHARS  # the whole of it on its line
    assert "stuck" in st.snapshot().status  # a condition: it stays
    assert st.marks().stuck_at is not None  # ringed on the surface
    st.remove_obstacle(max(i for i, t in st.terms() if t.kind == "obstacle"))
    assert "stuck" not in st.snapshot().status.split("  \n")[0]
    assert st.marks().stuck_at is None


@pytest.mark.parametrize("name", ["bowl", "park", "demo", "keep-out", "compare-gains"])
def test_runs_that_reach_their_goal_are_never_called_stuck(name):
    st = AppState(BUILTINS[name], resolution=32)
    for _ in range(round(BUILTINS[name].duration / 0.5)):
        st.advance_exactly(0.5)
        assert not st.sim.stuck, (name, st.stepper.t, st.status)


def test_the_region_grows_to_keep_a_vehicle_near_its_edge_in_view():
    """Framing: a run that leaves the fitted region (the report's Orient-Settle ends 4.6 m
    south of its goal, at the region's edge) makes the region grow to hold it; Reset keeps it,
    a load fits the region to the new scenario again."""
    st = AppState(BUILTINS["orient-settle"], resolution=32)
    g = st.display.grid
    assert not st.keep_in_view(0.5 * (g.x_min + g.x_max), 0.5 * (g.y_min + g.y_max))
    version = st.surface_version
    x, y = 0.5 * (g.x_min + g.x_max), g.y_min + 0.01 * (g.y_max - g.y_min)
    assert st.keep_in_view(x, y)
    assert st.surface_version > version
    h = st.display.grid
    assert h.y_min <= y - 4.9 and not st.display.near_edge(x, y)
    assert not st.keep_in_view(float("nan"), 0.0) and not st.keep_in_view(5e3, 0.0)
    st.reset()
    assert st.display.grid == h
    st.load(BUILTINS["orient-settle"])
    assert st.display.grid == g


@pytest.mark.parametrize("name, kind", [("demo", "park"), ("line", "park"), ("figure-eight", "")])
def test_a_surface_is_drawn_with_its_own_height_range_and_never_as_a_wall(name, kind):
    """Switching strategy lays another surface: its heights are fitted to it (park's trough
    drawn with the demo's range stood as an edge-on wall), and a deep trough is drawn no
    steeper than MAX_SLOPE where it matters (the figure-eight's walls hid the disk)."""
    from app.live.display import MAX_SLOPE

    st = AppState(BUILTINS[name], resolution=64)
    if kind:
        before = st.display.local_range
        st.set_strategy_kind(kind)
        assert st.display.local_range != before
    d = st.display
    g, shape = d.grid, d.shape
    gy, gx = np.gradient(shape.z(d.heightfield.V), g.ys, g.xs)
    drawn = np.hypot(gx, gy)[d._mask]
    assert np.percentile(drawn, 75) <= MAX_SLOPE * (1 + 1e-6)
    assert np.percentile(drawn, 75) > 0.2  # not flattened either


@pytest.mark.parametrize("before", ["bowl", "keep-out", "figure-eight"])
def test_what_is_drawn_of_a_scenario_does_not_depend_on_the_scenario_before(before):
    """Whether a drive is drawn depends on the grid; the region is placed first, so loading
    demo after another scenario draws what loading it first draws (it used the last grid)."""
    fresh = AppState(BUILTINS["demo"], resolution=64)
    other = AppState(BUILTINS[before], resolution=64)
    other.load(BUILTINS["demo"])
    assert other.display.grid == fresh.display.grid
    assert np.array_equal(other.display.heightfield.V, fresh.display.heightfield.V)
    assert other.display.local_range == fresh.display.local_range
