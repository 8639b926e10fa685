"""The compiled closed loop (dynamics/compiled.py) against the reference paths.

* its rates at any state on D equal the generic constrained engine's (4.4.4) under the
  reference controller, both vehicles, to rounding;
* whole runs of every built-in it writes, on both vehicles, equal the reference's (the
  vehicle's accelerations under the reference controller, the same RK4 on D) to 1e-11, with
  switch times to 1e-9;
* random surfaces (curves open and closed among them), gains, strategies (the path heading
  law among them) and vehicles (hypothesis) the same;
* N vehicles at once are N single runs; a blow-up is the reference's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.scenario.build import path_heading
from app.scenario.builtins import BUILTINS, lemniscate
from dynamics import compiled, cores, engine, loop_tables
from dynamics.control import Gains, HeadingPotential, VirtualSurfaceController
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, Stepper
from dynamics.strategies import Descent, OrientSettle, Park, Phase
from dynamics.vehicles import RollingDisk
from surfaces import (
    BarrierObstacle,
    CurveDrive,
    CurveTrough,
    Drive,
    GaussianObstacle,
    GoalBowl,
    LineTrough,
    PathTrough,
    Surface,
)
from tests.strategies import robots, vehicle_states


@pytest.fixture(autouse=True, scope="module")
def kernels():
    """Compiled (or loaded from numba's cache) before any test looks."""
    compiled.prepare()


WRITTEN = [
    name
    for name, s in BUILTINS.items()
    if compiled.law_for(s.vehicle, s.strategy_object()) is not None and not s.others
]


def test_the_engine_writes_every_built_in_of_one_vehicle():
    one = {name for name, s in BUILTINS.items() if not s.others and not s.movers}
    assert one <= set(WRITTEN), one - set(WRITTEN)
    assert {"demo", "figure-eight", "keep-out", "park"} <= set(WRITTEN)


def python(f):
    """The Python source of a kernel's part (the same code numba compiles; calling a compiled
    part from Python would compile it again for Python's types)."""
    return getattr(f, "py_func", f)


@pytest.mark.parametrize("name", ["figure-eight", "park"])
def test_cos_and_sin_rows_are_libms_of_theta(name):
    s = BUILTINS[name]
    law = compiled.law_for(s.vehicle, s.strategy_object())
    eng = compiled.Engine(s.vehicle, law, s.initial_state()[None, :], LIVE_DT)
    eng.advance(3000)
    th = eng.b[loop_tables.TH]
    assert np.array_equal(eng.b[loop_tables.C], np.cos(th))
    assert np.array_equal(eng.b[loop_tables.S], np.sin(th))


def surfaces_():
    return st.sampled_from(
        [
            Surface((GoalBowl(1.0, -2.0),)),
            Surface((GoalBowl(0.5, 0.5, 2.0, max_slope=1.5), GaussianObstacle(-1, 1, 3, 0.7))),
            Surface((LineTrough(0.0, 1.0, 0.4, 1.0, max_slope=2.0), Drive(0.5, 0.3))),
            Surface((PathTrough("sine", 1.2, 0.7, 0.5), Drive(1.0))),
            Surface((PathTrough("line", y0=0.3), BarrierObstacle(2.0, 0.5, 1.0))),
        ]
    )


@settings(max_examples=60)
@given(vehicle_states(), surfaces_(), st.sampled_from(["componentwise", "norm"]))
def test_rates_equal_the_generic_engine_under_the_reference_controller(vs, surface, sat):
    vehicle, q, qdot, _ = vs
    gains = Gains(K_star=3.0, a=1.5, saturation=sat, fade=0.2)
    ctl = VirtualSurfaceController(vehicle, surface, gains)
    tau = ctl.torques(q, qdot)
    B = vehicle.input_matrix()
    generic = engine.constrained_acceleration(vehicle, q, qdot, B @ tau).qddot
    law = compiled.law_for(vehicle, Descent(surface, gains))
    assert law is not None
    compiled._build()
    b = compiled.pack(vehicle, np.concatenate([q, qdot])[None, :])[:, 0]
    rates = compiled.rates(law, 0, b)
    n = vehicle.n
    u_dd = generic[[2, 3]] if isinstance(vehicle, RollingDisk) else generic[[3, 4]]
    want = np.array([qdot[0], qdot[1], qdot[2], *u_dd])
    scale = 1.0 + np.abs(want)
    assert np.all(np.abs(np.array(rates) - want) <= 1e-9 * scale), (rates, want, n)
    eng = compiled.Engine(vehicle, law, np.concatenate([q, qdot])[None, :], LIVE_DT)
    assert np.allclose(eng.torques()[0], tau, rtol=1e-10, atol=1e-10)


def runs(name: str, kind: str, seconds: float, engine_: str):
    s = BUILTINS[name].with_vehicle_kind(kind)
    st_ = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=LIVE_DT, engine=engine_)
    st_.step(round(seconds / LIVE_DT))
    return st_


@pytest.mark.parametrize("kind", ["disk", "robot"])
@pytest.mark.parametrize("name", WRITTEN)
def test_whole_runs_equal_the_reference(name, kind):
    seconds = min(BUILTINS[name].duration, 60.0)
    fast = runs(name, kind, seconds, "compiled")
    ref = runs(name, kind, seconds, "reference")
    assert fast._law is not None and ref._law is None
    assert np.max(np.abs(fast.y - ref.y)) <= 1e-11, np.max(np.abs(fast.y - ref.y))
    assert fast.phase == ref.phase and len(fast.switches) == len(ref.switches)
    for (tf, nf), (tr, nr) in zip(fast.switches, ref.switches, strict=True):
        assert nf == nr and abs(tf - tr) <= 1e-9, (tf, tr)
    assert np.allclose(fast.switch_points, ref.switch_points, atol=1e-9)
    assert abs(fast.t - ref.t) <= 1e-9


finite = st.floats(-3.0, 3.0, allow_nan=False)
positive = st.floats(0.2, 5.0, allow_nan=False)


PATHS = [
    (((-3.0, 0.0), (0.0, 1.0), (3.0, -1.0)), False),
    (BUILTINS["demo"].path().waypoints, False),
    (tuple((2.5 * math.cos(a), 1.5 * math.sin(a)) for a in np.linspace(0, 6, 7)), True),
    (lemniscate(3.0, 24), True),
]
"""Open and closed curves (an ellipse, a figure eight that crosses itself)."""


@st.composite
def table_scenarios(draw):
    """A vehicle, a strategy of any kind the engine writes, a surface of table terms."""
    vehicle = draw(
        st.one_of(
            st.builds(RollingDisk, m=positive, rho=positive, J_spin=positive, J_roll=positive),
            robots(),
        )
    )
    kinds = draw(st.lists(st.sampled_from(range(9)), min_size=1, max_size=5))
    path = draw(st.sampled_from(PATHS))
    terms = []
    for k in kinds:
        if k == 0:
            terms.append(
                GoalBowl(
                    draw(finite),
                    draw(finite),
                    draw(positive),
                    draw(st.sampled_from([0.0, 1.0, 3.0])),
                )
            )
        elif k == 1:
            terms.append(
                LineTrough(
                    draw(finite),
                    draw(finite),
                    draw(finite),
                    draw(positive),
                    draw(st.sampled_from([0.0, 2.0])),
                )
            )
        elif k == 2:
            terms.append(PathTrough("line", y0=draw(finite)))
        elif k == 3:
            terms.append(PathTrough("sine", draw(positive), draw(positive), draw(finite)))
        elif k == 4:
            terms.append(Drive(draw(positive), draw(finite)))
        elif k == 5:
            terms.append(
                GaussianObstacle(draw(finite), draw(finite), draw(positive), draw(positive))
            )
        elif k == 7:
            terms.append(CurveTrough(*path, weight=draw(positive)))
        elif k == 8:
            ease = draw(st.sampled_from([0.0, 1.0, 3.0]))
            terms.append(CurveDrive(*path, weight=draw(positive), c=draw(positive), ease=ease))
        else:
            # away from every start (x, y in [-3, 3]): a start inside a keep-out disc is
            # flung out chaotically, and rounding alone then parts any two runs
            terms.append(BarrierObstacle(draw(finite) + 15.0, draw(finite), draw(positive)))
    surface = Surface(tuple(terms))
    gains = Gains(draw(st.floats(0.0, 8.0)), draw(st.floats(0.1, 4.0)), draw(st.sampled_from(["componentwise", "norm"])), draw(st.sampled_from([0.0, 0.3])))  # fmt: skip
    which = draw(st.sampled_from(["descent", "heading", "orient-settle", "park", "follow"]))
    theta_f = draw(finite)
    if which == "descent":
        strategy = Descent(surface, gains)
    elif which == "follow":  # the path heading law on the path (it need not be a term)
        law = path_heading(CurveTrough(*path).curve, 100.0 * draw(positive), 14.0, 2.0, 2.0)
        strategy = Descent(surface, gains, law)
    elif which == "heading":
        strategy = Descent(surface, gains, HeadingPotential(theta_f, draw(positive)))
    elif which == "orient-settle":
        strategy = OrientSettle(Phase("orient", surface, gains), Phase("settle", Surface((GoalBowl(),)), Gains(0.0, 2.0)), theta_f, 0.3)  # fmt: skip
    else:
        head = HeadingPotential(theta_f, 4.0)
        strategy = Park(Phase("approach", surface, gains), Phase("turn", surface, gains, head), Phase("roll", Surface((GoalBowl(),)), gains, head), 0.0, 0.0, theta_f, 0.2, 0.3, 0.2, 0.3)  # fmt: skip
    y0 = np.zeros(2 * vehicle.n)
    y0[0], y0[1], y0[2] = draw(finite), draw(finite), draw(finite)
    q, qd = y0[: vehicle.n], y0[vehicle.n :]
    qd[:] = engine.project_velocity(vehicle, q, np.array([draw(finite) for _ in range(vehicle.n)]))
    return vehicle, strategy, y0


@settings(max_examples=40)
@given(table_scenarios())
def test_random_scenarios_equal_the_reference(case):
    vehicle, strategy, y0 = case
    runs_ = []
    for which in ("compiled", "reference"):
        st_ = Stepper(vehicle, strategy, y0, dt=LIVE_DT, engine=which)
        try:
            st_.step(500)
            runs_.append((st_.y, st_.phase, [n for _, n in st_.switches], None))
        except BlowUpError as exc:
            runs_.append((exc.state, st_.phase, [n for _, n in st_.switches], exc.t))
    (yf, pf, sf, bf), (yr, pr, sr, br) = runs_
    assert bf == br or abs(bf - br) < 1e-9
    assert pf == pr and sf == sr
    scale = 1.0 + np.max(np.abs(yr))
    assert np.max(np.abs(yf - yr)) <= 1e-9 * scale


def test_many_vehicles_at_once_are_single_runs():
    s = BUILTINS["park"].with_vehicle_kind("robot")
    rng = np.random.default_rng(0)
    y0 = np.tile(s.initial_state(), (37, 1))
    y0[:, 0] += rng.uniform(-3, 3, 37)
    y0[:, 1] += rng.uniform(-3, 3, 37)
    law = compiled.law_for(s.vehicle, s.strategy_object())
    many = compiled.Engine(s.vehicle, law, y0, LIVE_DT)
    many.advance(1500)
    for i in (0, 11, 36):
        one = compiled.Engine(s.vehicle, law, y0[i : i + 1], LIVE_DT)
        one.advance(1500)
        assert np.array_equal(one.y[0], many.y[i]) and one.phase[0] == many.phase[i]
        assert np.array_equal(one.switch_t[0], many.switch_t[i], equal_nan=True)


def test_a_blow_up_is_the_references():
    s = BUILTINS["bowl"]
    strategy = Descent(Surface((GoalBowl(weight=1e7),)), Gains(0.0, 0.0))
    out = []
    for which in ("compiled", "reference"):
        st_ = Stepper(s.vehicle, strategy, s.initial_state(), dt=LIVE_DT, engine=which)
        with pytest.raises(BlowUpError) as info:
            st_.step(100_000)
        out.append((info.value.t, info.value.reason, st_.t))
    assert out[0][1] == out[1][1]  # the same reason
    assert abs(out[0][0] - out[1][0]) < 1e-9 and abs(out[0][2] - out[1][2]) < 1e-9


def test_the_machine_code_is_named_by_every_source_it_is_compiled_from(tmp_path):
    """numba checks a cached kernel against its own file only: a change in a function it
    inlines from another file (closest.py into blocked.py's kernel, say) would load stale
    code. The cache's directory is named by all of them, so such a change is a new build."""
    files = []
    for name, text in (("closest.py", "a = 1\n"), ("blocked.py", "b = 2\n")):
        files.append(tmp_path / name)
        files[-1].write_text(text)
    key = compiled.cache_key(files, "0.68.1")
    assert key == compiled.cache_key(files, "0.68.1")
    files[0].write_text("a = 2\n")  # the inlined file changes, the caller's does not
    assert compiled.cache_key(files, "0.68.1") != key
    files[0].write_text("a = 1\n")
    assert compiled.cache_key(files, "0.68.1") == key
    assert compiled.cache_key(files, "0.69.0") != key  # another numba, another build
    # other options (which numba's own check does not see): another build
    ours = compiled.cache_key(files, "0.68.1", repr(sorted(compiled.JIT.items())))
    fast = repr(sorted({**compiled.JIT, "fastmath": True}.items()))
    assert compiled.cache_key(files, "0.68.1", fast) != ours
    here = compiled.cache_dir()
    assert here.name.startswith("loop-") and compiled.cached()  # (the kernels are loaded)
    assert any(here.rglob("blocked._block-*.nbi"))


def test_a_first_compile_runs_in_child_processes_that_fill_the_cache():
    """A first start compiles the two halves of the kernels at once, a child process each
    (here they find the cache full and load it): each imports these sources and exits 0."""
    compiled.prepare()
    codes = compiled._compile_apart()
    assert codes and all(code == 0 for code in codes)
    assert len(codes) == (len(compiled.PARTS) if cores.count() >= 2 else 1)
    assert compiled.cached()
