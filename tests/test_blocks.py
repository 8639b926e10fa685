"""The block kernel (dynamics/compiled.py, :func:`_block`): vehicles stepped together in blocks of
one phase are, bit for bit, the same vehicles stepped one at a time, switches (located lane by
lane) and blow-ups included, on every term kind and heading law it writes, both vehicles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from dynamics import compiled
from dynamics.control import Gains, HeadingPotential
from dynamics.kernels import slope
from dynamics.strategies import Descent, Phase
from dynamics.trig import exp, sincos, sincos_array
from surfaces import GoalBowl, Surface

BLOCKED = [
    *("park", "orient-settle", "sine", "obstacles", "compare-keep-out", "line"),
    *("demo", "figure-eight", "keep-out"),  # curves, the path law (follow, navigate)
]


@pytest.fixture(autouse=True, scope="module")
def kernels():
    compiled.prepare()


def many(name: str, kind: str, n: int):
    s = BUILTINS[name].with_vehicle_kind(kind)
    rng = np.random.default_rng(7)
    y0 = np.tile(s.initial_state(), (n, 1))
    y0[:, 0] += rng.uniform(-5, 5, n)
    y0[:, 1] += rng.uniform(-5, 5, n)
    y0[:, 2] += rng.uniform(-3, 3, n)
    return s, y0


@pytest.mark.parametrize("kind", ["disk", "robot"])
@pytest.mark.parametrize("name", BLOCKED)
def test_blocks_are_single_runs_bit_for_bit(name, kind):
    s, y0 = many(name, kind, 600)  # three blocks, the last one short
    law = compiled.law_for(s.vehicle, s.strategy_object())
    assert law is not None and law.blockable.all()
    fleet = compiled.Engine(s.vehicle, law, y0, 0.01)
    for _ in range(30):  # calls of 10 steps, as basin maps make them: phases regroup
        fleet.advance(10)
    for i in (0, 255, 256, 431, 599):
        one = compiled.Engine(s.vehicle, law, y0[i : i + 1], 0.01)
        for _ in range(30):
            one.advance(10)
        assert np.array_equal(one.b[:, 0], fleet.b[:, i]), (i, one.b[:, 0] - fleet.b[:, i])
        assert one.phase[0] == fleet.phase[i] and one.status[0] == fleet.status[i]
        assert np.array_equal(one.switch_t[0], fleet.switch_t[i], equal_nan=True)
    if len(law.laws) > 1:  # the check is not vacuous: vehicles left the block at a switch
        assert np.any(fleet.phase > 0)


def test_a_heading_potential_and_a_blow_up_in_a_block():
    s = BUILTINS["bowl"]
    phase = Phase(
        "hold", Surface((GoalBowl(weight=3e6),)), Gains(0.0, 0.0), HeadingPotential(4.0, 1.0)
    )
    law = compiled.law_for(s.vehicle, Descent(phase.surface, phase.gains, phase.heading))
    assert law is not None and law.blockable.all()
    _, y0 = many("bowl", "disk", 300)
    y0[::2, :2] = 0.0  # half of them at the goal at rest: only their heading turns
    fleet = compiled.Engine(s.vehicle, law, y0, 0.01)
    fleet.advance(400)
    assert 0 < np.count_nonzero(fleet.status) < 300
    for i in (0, 1, 2, 3, 299):
        one = compiled.Engine(s.vehicle, law, y0[i : i + 1], 0.01)
        one.advance(400)
        assert np.array_equal(one.b[:, 0], fleet.b[:, i]) and one.status[0] == fleet.status[i]


def test_sincos_is_within_an_ulp_of_libm():
    x = np.concatenate(
        [np.linspace(-10, 10, 20_001), np.random.default_rng(0).uniform(-1e5, 1e5, 20_000)]
    )
    s, c = sincos_array(x)
    for got, want in ((s, np.sin(x)), (c, np.cos(x))):
        assert np.all(np.abs(got - want) <= np.spacing(np.abs(want)) + 1e-300)
    assert [sincos(float(v)) for v in x[:50]] == list(zip(s[:50], c[:50], strict=True))
    assert sincos(0.0) == (0.0, 1.0)


def test_exp_is_within_an_ulp_of_libm():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-745, 709.7, 20_000), rng.uniform(-40, 0, 20_000)])
    got = np.array([exp(float(v)) for v in x])
    want = np.exp(x)
    assert np.all(np.abs(got - want) <= np.spacing(want))
    assert exp(0.0) == 1.0 and exp(-800.0) == 0.0 and math.isnan(exp(math.nan))
    with np.errstate(over="ignore"):
        assert exp(710.0) == math.inf


def test_the_compiled_exp_is_the_python_one_bit_for_bit():
    """Its 2^k is written into a binary64's bits by numpy's view of a scalar: numba's compiled
    view must give the same bits (near under- and overflow too, where it is two factors)."""
    x = np.concatenate(
        [np.random.default_rng(1).uniform(-760, 720, 2_000), [-745.2, -708.4, 709.7, -0.0]]
    )
    assert hasattr(slope._exp, "py_func")  # numba's (the kernels are prepared)
    with np.errstate(over="ignore"):
        want = [exp(float(v)) for v in x]
        got = [slope._exp(float(v)) for v in x]
    assert got == want


@pytest.mark.parametrize("name", ["demo", "keep-out"])
def test_vehicles_that_leave_a_block_on_curves_leave_the_others_their_own_warm_starts(name):
    """A vehicle that blows up leaves its block, and the block's last lane takes its place,
    with that lane's warm starts and pieces (kept in the block's rows): every vehicle left is,
    bit for bit, the one stepped alone."""
    s, y0 = many(name, "disk", 300)
    gone = y0[::7]  # every 7th: its wheel's angle passes MAX_ABS (10⁸) at steps 2 to ~60
    gone[:, 3] = 1e8 - np.random.default_rng(3).uniform(1e4, 5e5, len(gone))
    gone[:, 7] = 1e6
    y0[::7] = gone
    law = compiled.law_for(s.vehicle, s.strategy_object())
    assert law is not None and law.curves.shape[0] and law.blockable.all()
    fleet = compiled.Engine(s.vehicle, law, y0, 0.01)
    fleet.advance(100)
    assert np.count_nonzero(fleet.status[::7] > 1) == len(gone)  # (they left the block)
    for i in range(300):
        one = compiled.Engine(s.vehicle, law, y0[i : i + 1], 0.01)
        one.advance(100)
        assert np.array_equal(one.b[:, 0], fleet.b[:, i]) and one.status[0] == fleet.status[i], i


@pytest.mark.parametrize("near", [6, 200])
def test_a_barrier_few_or_many_lanes_are_near_is_the_single_runs(near):
    """A block sums a keep-out barrier over its near lanes alone when they are few, over every
    lane (vectorized) when they are many: each lane is, bit for bit, the vehicle stepped alone."""
    s = BUILTINS["compare-keep-out"]
    rng = np.random.default_rng(5)
    y0 = np.tile(s.initial_state(), (256, 1))
    y0[:, 0] = rng.uniform(20.0, 30.0, 256)  # far from every barrier
    y0[:, 1] = rng.uniform(-5.0, 5.0, 256)
    bar = s.terms[0]  # near its rim: inside R + width
    a = rng.uniform(0, 2 * math.pi, near)
    r = bar.radius + rng.uniform(0.05, 0.95, near) * bar.width
    y0[:near, 0], y0[:near, 1] = bar.x_o + r * np.cos(a), bar.y_o + r * np.sin(a)
    law = compiled.law_for(s.vehicle, s.strategy_object())
    assert law is not None and law.blockable.all()
    fleet = compiled.Engine(s.vehicle, law, y0, 0.01)
    fleet.advance(5)
    for i in range(0, 256, 5):
        one = compiled.Engine(s.vehicle, law, y0[i : i + 1], 0.01)
        one.advance(5)
        assert np.array_equal(one.b[:, 0], fleet.b[:, i]), i
