"""Several vehicles and moving obstacles."""

import math
import re
import time

import numpy as np
import pytest

from dynamics.control import Gains
from dynamics.fleet import Fleet, Separation
from dynamics.strategies import Descent, with_terms
from dynamics.vehicles import RollingDisk
from surfaces import BarrierObstacle, Drive, GoalBowl, Surface
from surfaces.moving import Mover, MovingBarriers
from tests.conftest import assert_round_trips


def test_moving_barriers_are_barrier_obstacles_at_their_centres():
    mb = MovingBarriers([1.0, 0.5], [2.0, 1.0], [1.0, 3.0])
    mb.set([[0.0, 0.0], [3.0, 1.0]])
    static = Surface((BarrierObstacle(0, 0, 1.0, 2.0, 1.0), BarrierObstacle(3, 1, 0.5, 1.0, 3.0)))
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-3, 5, 200), rng.uniform(-3, 4, 200)
    np.testing.assert_allclose(mb.value(x, y), static.value(x, y), atol=1e-12)
    for a, b in zip(mb.gradient(x, y), static.gradient(x, y), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    for xi, yi in zip(x[:50], y[:50], strict=True):
        np.testing.assert_allclose(
            mb.gradient_at(xi, yi), static.gradient_at(xi, yi), rtol=1e-12, atol=1e-12
        )
    assert mb.min_clearance(0.0, 2.0) == pytest.approx(1.0)


def test_gradient_of_moving_barriers_matches_finite_differences():
    mb = MovingBarriers([1.0], [2.0], [1.5])
    mb.set([[0.5, -0.5]])
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(50):
        r, a = rng.uniform(1.1, 2.9), rng.uniform(0, 2 * np.pi)
        x, y = 0.5 + r * math.cos(a), -0.5 + r * math.sin(a)
        gx, gy = mb.gradient_at(x, y)
        fx = (mb.value(x + h, y) - mb.value(x - h, y)) / (2 * h)
        fy = (mb.value(x, y + h) - mb.value(x, y - h)) / (2 * h)
        assert gx == pytest.approx(float(fx), rel=1e-5, abs=1e-7)
        assert gy == pytest.approx(float(fy), rel=1e-5, abs=1e-7)


def test_mover_moves_at_constant_velocity_or_along_its_path():
    m = Mover(1.0, 2.0, 0.5, -1.0)
    assert m.centre(2.0) == pytest.approx((2.0, 0.0))
    line = Mover(waypoints=((0.0, 0.0), (4.0, 0.0)), speed=2.0)
    assert line.centre(1.0) == pytest.approx((2.0, 0.0), abs=1e-9)
    assert line.centre(2.0) == pytest.approx((4.0, 0.0), abs=1e-9)
    assert line.centre(3.0) == pytest.approx((2.0, 0.0), abs=1e-9)  # back again
    loop = Mover(waypoints=((1, 0), (0, 1), (-1, 0), (0, -1)), closed=True, speed=1.0)
    for t in (0.3, 1.7, 4.0):
        x, y = loop.centre(t)
        assert 0.9 < math.hypot(x, y) < 1.1
    with pytest.raises(ValueError, match="radius"):
        Mover(radius=0.0)


def test_with_terms_adds_to_every_phase():
    from app.scenario.builtins import BUILTINS

    strategy = BUILTINS["park"].strategy_object()
    extra = Drive(0.5)
    out = with_terms(strategy, extra)
    assert all(p.surface.terms[-1] is extra for p in out.phases)
    assert [p.name for p in out.phases] == [p.name for p in strategy.phases]


def test_a_vehicle_goes_round_another_and_never_inside_its_keep_out_radius():
    """A parked vehicle a little off the straight route: the other rolls round it to its goal.

    (Exactly head-on is a saddle of the summed surface: it stops at the barrier and stays.)
    """
    disk = RollingDisk()
    g = Gains(6.0, 2.0, "norm")
    going = Descent(Surface((GoalBowl(10.0, 0.0, 1.0, 1.0),)), g)
    parked = Descent(Surface((GoalBowl(0.0, 0.3),)), g)
    y_go = np.zeros(8)
    y_go[0] = -10.0
    y_go[7] = 3.0  # rolling fast, straight at it
    y_go[4] = 3.0
    sep = Separation(radius=2.5, width=3.0, strength=1.0)
    y_parked = np.zeros(8)
    y_parked[1] = 0.3
    fleet = Fleet([(disk, going, y_go), (disk, parked, y_parked)], MovingBarriers, separation=sep)
    fleet.step(round(60 / fleet.dt))
    assert fleet.closest > sep.radius
    assert math.hypot(fleet.steppers[0].y[0] - 10.0, fleet.steppers[0].y[1]) < 0.05


def test_a_vehicle_keeps_out_of_a_mover():
    disk = RollingDisk()
    y0 = np.zeros(8)
    y0[0] = -8.0
    strategy = Descent(Surface((GoalBowl(8.0, 0.0, 1.0, 1.0),)), Gains(6.0, 2.0, "norm"))
    mover = Mover(0.0, -6.0, 0.0, 0.6, radius=1.5, width=2.0)  # crosses its route
    fleet = Fleet([(disk, strategy, y0)], MovingBarriers, movers=[mover])
    fleet.step(round(40 / fleet.dt))
    assert fleet.closest_mover > 0.0
    assert math.hypot(fleet.steppers[0].y[0] - 8.0, fleet.steppers[0].y[1]) < 0.5


def test_crossing_builtin_runs_in_the_app_state_without_contact():
    from app.live.state import AppState
    from app.scenario.builtins import BUILTINS

    st = AppState(BUILTINS["crossing"], resolution=64)
    st.speed = 10.0
    for _ in range(400):  # 133 s simulated
        st.advance(1 / 30, budget=1.0)
    assert st.fleet is not None and len(st.fleet.steppers) == 5
    assert st.fleet.closest > st.scenario.separation.radius
    assert st.fleet.closest_mover > 0.0
    goals = [st.scenario.goal(), *((o.x_f, o.y_f) for o in st.scenario.others)]
    P = st.fleet.positions()
    assert max(math.hypot(p[0] - g[0], p[1] - g[1]) for p, g in zip(P, goals, strict=True)) < 0.1
    # the moving barriers are not baked into the mesh
    assert not any(isinstance(t, MovingBarriers) for t in st.display_surface().terms)
    # the end says how the fleet did: all five reached, and the closest two came (recorded
    # every few steps: no nearer than the fleet's own step-by-step closest)
    summary = st.sim.fleet_summary()
    assert summary.startswith("fleet: 5 of 5 reached their goals; closest approach ")
    gap = float(summary.split("closest approach ")[1].split(" m")[0])
    assert st.fleet.closest - 0.01 <= gap <= st.fleet.closest + 0.05
    assert summary in st.sim.end_message()


def test_fleet_scenario_round_trips_and_refuses_bad_tables():
    from app.scenario import ScenarioError, dumps, loads
    from app.scenario.builtins import BUILTINS

    s = BUILTINS["crossing"]
    assert_round_trips(s)
    text = dumps(s)
    for bad, says in [
        (text + "\n[[others]]\nx = 1.0\ny = 2.0\n", "others[4].x_f"),
        (text.replace("speed = 0.8", "speed = -1.0"), "movers[0].speed"),
        (text + "\n[separation]\nradius = 0.0\n", "separation.radius"),
        (text + "\n[[movers]]\nradius = 1.0\nwaypoints = [[0.0, 0.0]]\n", "movers[1].waypoints"),
    ]:
        with pytest.raises(ScenarioError, match=re.escape(says)):
            loads(bad)


@pytest.mark.parametrize("kind", ["disk", "robot"])
def test_app_draws_the_other_vehicles_and_movers(tmp_path, kind):
    from app.scenario.builtins import BUILTINS
    from app.server import start

    scenario = BUILTINS["crossing"].with_vehicle_kind(kind)
    app = start(scenario, port=0, resolution=64, save_dir=tmp_path, wait_for_browser=False)
    try:
        t0 = time.time()
        while time.time() - t0 < 10 and len(app.viewer.fleet.others) < 4:
            time.sleep(0.05)
        v = app.viewer
        assert len(v.fleet.others) == 4 and len(v.fleet.movers) == 1
        assert all(bool(o[0].wheels) == (kind == "robot") for o in v.fleet.others)  # wheels to turn
        p0 = np.array(v.fleet.movers[0].position)
        time.sleep(1.0)
        assert not np.allclose(np.array(v.fleet.movers[0].position), p0)  # it moves
    finally:
        app.stop()


def test_another_vehicle_can_follow_a_path_instead_of_a_goal():
    from dataclasses import replace

    from app.live.state import AppState
    from app.scenario import OtherSpec
    from app.scenario.builtins import BUILTINS

    s = BUILTINS["crossing"]
    wp = ((-14.0, 13.0), (0.0, 14.0), (14.0, 13.0))
    s = replace(s, others=(*s.others, OtherSpec(x=-14.0, y=13.0, waypoints=wp)))
    assert_round_trips(s)
    st = AppState(s, resolution=64)
    st.speed = 10.0
    for _ in range(300):
        st.advance(1 / 30, budget=1.0)
    end = st.fleet.positions()[-1]
    assert math.hypot(end[0] - 14.0, end[1] - 13.0) < 0.1  # at the path's end
    assert st.fleet.closest > s.separation.radius


def test_vehicles_and_movers_are_added_moved_and_removed_in_the_app():
    from app.live.state import AppState, EditError
    from app.scenario.builtins import BUILTINS

    st = AppState(BUILTINS["demo"], resolution=32)
    assert not st.scenario.is_fleet and len(st.sim.run_records) == 1
    k = st.add_other(-10.0, -5.0)
    assert k == 0 and st.scenario.others[0].x == -10.0 and len(st.sim.steppers) == 2
    st.update_other(0, x_f=12.0, y_f=6.0)
    assert st.scenario.others[0].goal == (12.0, 6.0)
    st.add_mover([(-5.0, -6.0), (5.0, -6.0)])
    assert len(st.scenario.movers) == 1
    for _ in range(20):
        st.advance(0.05)
    rows, _ = st.history(100, vehicle=1)  # the other vehicle's own record
    assert len(rows) > 5 and rows[-1, 1] != st.history(100, vehicle=0)[0][-1, 1]
    assert st.csv(1).splitlines()[0].startswith("t,x,y,theta,phi")
    with pytest.raises(EditError, match="vehicle 3: no such vehicle"):
        st.update_other(1, x=0.0)
    with pytest.raises(EditError, match="vehicle 2 x = 900"):
        st.update_other(0, x=900.0)
    st.remove_mover(0)
    st.remove_other(0)
    assert not st.scenario.is_fleet
    st.undo()
    assert len(st.scenario.others) == 1  # undo brings it back


def fleet_run(name: str, kind: str, engine: str, steps: int, calls: int = 100):
    from app.scenario.build import run_for
    from app.scenario.builtins import BUILTINS
    from dynamics import controller

    s = BUILTINS[name].with_vehicle_kind(kind)
    was, controller.ENGINE = controller.ENGINE, engine
    try:
        _, fleet = run_for(s, s.strategy_object(), s.initial_state())
    finally:
        controller.ENGINE = was
    assert fleet is not None and fleet.loop.startswith(engine)
    for _ in range(steps // calls):
        fleet.step(calls)
    return fleet


@pytest.mark.parametrize("kind", ["disk", "robot"])
def test_the_compiled_fleet_is_the_reference_fleet(kind):
    """One call of the compiled loop steps the whole fleet: every vehicle's state, phase and
    the closest approaches equal the reference's (a Stepper each, barriers moved between
    steps), call sizes apart."""
    from dynamics import compiled

    compiled.prepare()
    fast = fleet_run("crossing", kind, "compiled", 2000, calls=250)
    ref = fleet_run("crossing", kind, "reference", 2000, calls=1)
    assert fast._law is not None and ref._law is None
    assert abs(fast.t - ref.t) < 1e-9
    for a, b in zip(fast.steppers, ref.steppers, strict=True):
        assert np.max(np.abs(a.y - b.y)) <= 1e-9, np.max(np.abs(a.y - b.y))
        assert a.phase == b.phase and abs(a.t - b.t) < 1e-9
    assert abs(fast.closest - ref.closest) < 1e-9 and fast.closest < 10.0
    assert abs(fast.closest_mover - ref.closest_mover) < 1e-9
    # the barriers each vehicle sees are where the others are now
    for i, mb in enumerate(fast.barriers):
        others = [st.y[:2] for j, st in enumerate(fast.steppers) if j != i]
        np.testing.assert_array_equal(mb.centres[: len(others)], np.array(others))


def test_a_fleet_member_that_blows_up_raises_as_the_reference():
    from dynamics import compiled, controller
    from dynamics.integrate import BlowUpError

    compiled.prepare()
    disk = RollingDisk()
    strong = Descent(Surface((GoalBowl(weight=1e7),)), Gains(0.0, 0.0))
    calm = Descent(Surface((GoalBowl(5.0, 5.0),)), Gains(1.0, 1.0))
    y0 = np.zeros(8)
    y0[0] = 1.0
    y1 = y0.copy()
    y1[0] = 8.0
    seen = []
    for engine in ("compiled", "reference"):
        was, controller.ENGINE = controller.ENGINE, engine
        try:
            fleet = Fleet([(disk, strong, y0), (disk, calm, y1)], MovingBarriers)
        finally:
            controller.ENGINE = was
        assert (fleet._law is not None) == (engine == "compiled")
        with pytest.raises(BlowUpError) as info:
            fleet.step(10_000)
        assert all(np.isfinite(st.y).all() for st in fleet.steppers)
        seen.append((info.value.t, info.value.reason, [st.y.copy() for st in fleet.steppers]))
    (t1, why1, y_1), (t2, why2, y_2) = seen
    assert 0.0 < t1 < 100.0 and abs(t1 - t2) < 1e-9 and why1 == why2
    for a, b in zip(y_1, y_2, strict=True):
        assert np.max(np.abs(a - b)) <= 1e-9 * (1.0 + np.max(np.abs(b)))
