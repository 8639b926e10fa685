"""Many starts at once (dynamics/batch.py): the compiled engine and the reference batch are
read the same way and give the same runs; only the lanes asked for move."""

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from dynamics import compiled
from dynamics.batch import ReferenceBatch, batch_for
from dynamics.simulate import LIVE_DT, Stepper


def starts(name: str, kind: str, n: int):
    s = BUILTINS[name].with_vehicle_kind(kind)
    rng = np.random.default_rng(2)
    y0 = np.tile(s.initial_state(), (n, 1))
    y0[:, 0] += rng.uniform(-3, 3, n)
    y0[:, 1] += rng.uniform(-3, 3, n)
    return s, y0


@pytest.mark.parametrize("kind", ["disk", "robot"])
@pytest.mark.parametrize("name", ["park", "demo", "keep-out"])
def test_the_compiled_batch_is_the_reference_batch(name, kind):
    s, y0 = starts(name, kind, 3)
    fast = batch_for(s.vehicle, s.strategy_object(), y0, LIVE_DT, "compiled")
    ref = batch_for(s.vehicle, s.strategy_object(), y0, LIVE_DT, "reference")
    assert isinstance(fast, compiled.Engine) and isinstance(ref, ReferenceBatch)
    lanes = np.arange(3)
    for _ in range(4):
        fast.advance(100, lanes)
        ref.advance(100, lanes)
        assert fast.t == pytest.approx(ref.t, abs=1e-12)
        np.testing.assert_allclose(fast.b[:2], ref.b, rtol=0, atol=1e-10)
        np.testing.assert_array_equal(fast.phase, ref.phase)
        np.testing.assert_allclose(fast.speed(lanes), ref.speed(lanes), atol=1e-10)
        np.testing.assert_allclose(fast.turn_rate(lanes), ref.turn_rate(lanes), atol=1e-10)
        np.testing.assert_allclose(fast.torques(lanes), ref.torques(lanes), atol=1e-9)


def test_a_reference_start_is_its_stepper():
    s, y0 = starts("park", "disk", 2)
    ref = ReferenceBatch(s.vehicle, s.strategy_object(), y0, LIVE_DT)
    ref.advance(300, np.arange(2))
    st = Stepper(s.vehicle, s.strategy_object(), y0[1], dt=LIVE_DT, engine="reference")
    st.step(300)
    np.testing.assert_array_equal(ref.y[1], st.y)
    assert ref.phase[1] == st.phase


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_only_the_lanes_asked_for_move(engine):
    s, y0 = starts("demo", "disk", 4)
    batch = batch_for(s.vehicle, s.strategy_object(), y0, LIVE_DT, engine)
    before = batch.b[:2].copy()
    batch.advance(50, np.array([1, 3]))
    after = batch.b[:2]
    np.testing.assert_array_equal(after[:, [0, 2]], before[:, [0, 2]])
    assert np.all(np.abs(after[:, [1, 3]] - before[:, [1, 3]]).sum(axis=0) > 1e-6)
