"""The batch closed loop: the live loop's dynamics for many disks at once."""

import os
from dataclasses import replace

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from app.scenario.model import DescentSpec
from dynamics.batch import DiskBatch, pack, unpack
from dynamics.control import Gains
from dynamics.simulate import LIVE_DT, Stepper, simulate
from dynamics.strategies import Descent
from dynamics.vehicles import RollingDisk
from surfaces import GaussianObstacle, GoalBowl, LineTrough, Surface


def test_pack_and_unpack_are_inverse_on_D():
    rng = np.random.default_rng(0)
    disk = RollingDisk(rho=0.7)
    y = rng.normal(size=(5, 8))
    y[:, 4], y[:, 5] = disk.rho * np.cos(y[:, 2]) * y[:, 7], disk.rho * np.sin(y[:, 2]) * y[:, 7]
    np.testing.assert_allclose(unpack(pack(y), disk.rho), y, atol=1e-15)


@pytest.mark.parametrize(
    ("saturation", "fade"), [("componentwise", 0.0), ("norm", 0.0), ("norm", 0.5)]
)
def test_batch_derivative_is_the_closed_loop(saturation, fade):
    """Each column's rates are those of the vectorized closed loop (held to the engine elsewhere)."""
    from dynamics.control import VirtualSurfaceController
    from dynamics.integrate import vehicle_rhs

    disk = RollingDisk(m=1.5, rho=0.7, J_spin=0.4, J_roll=1.3)
    surface = Surface((GoalBowl(1.0, -2.0), GaussianObstacle(0.5, 0.5, 3.0, 0.8)))
    gains = Gains(4.0, 1.5, saturation, fade)
    rng = np.random.default_rng(1)
    y = rng.uniform(-3, 3, size=(50, 8))
    y[:, 4], y[:, 5] = disk.rho * np.cos(y[:, 2]) * y[:, 7], disk.rho * np.sin(y[:, 2]) * y[:, 7]
    batch = DiskBatch(disk, Descent(surface, gains), y)
    d = batch.derivative(batch.b, batch._laws[0], np.empty_like(batch.b))
    want = vehicle_rhs(disk, VirtualSurfaceController(disk, surface, gains))(0.0, y)
    np.testing.assert_allclose(d[[0, 1, 2, 3, 4, 5]].T, want[:, [0, 1, 2, 3, 6, 7]], atol=1e-12)
    np.testing.assert_allclose(d[6], -np.sin(y[:, 2]) * y[:, 6], atol=1e-12)  # d cos θ / dt
    np.testing.assert_allclose(d[7], np.cos(y[:, 2]) * y[:, 6], atol=1e-12)


@pytest.mark.parametrize("name", ["line", "bowl", "sine"])
def test_batch_columns_follow_the_live_loop_and_a_tight_solve(name):
    s = BUILTINS[name]
    y0 = s.initial_state()
    shifts = np.array([[0, 0, 0], [0.5, -0.3, 0.4], [-1, 1, -1]])
    starts = np.tile(y0, (3, 1))
    starts[:, :3] += shifts
    batch = DiskBatch(s.vehicle, s.strategy_object(), starts, dt=LIVE_DT)
    per = round(0.1 / LIVE_DT)
    refs = [
        simulate(s.vehicle, s.strategy_object(), y, 20.0, sample_dt=0.1, rtol=1e-12, atol=1e-13)
        for y in starts
    ]
    live = Stepper(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
    worst_ref = worst_live = 0.0
    for k in range(1, 201):
        batch.step(per)
        live.step(per)
        y = batch.y
        worst_ref = max(worst_ref, max(np.max(np.abs(y[i] - r.y[k])) for i, r in enumerate(refs)))
        worst_live = max(worst_live, np.max(np.abs(y[0] - live.y)))
    assert worst_ref < 1e-6
    assert worst_live < 1e-7  # the same RK4 but cos θ, sin θ carried as states


def test_each_disk_switches_phase_on_its_own():
    s = BUILTINS["park"]
    y0 = s.initial_state()
    starts = np.array([y0, y0 + np.array([3, -2, 1, 0, 0, 0, 0, 0])])
    batch = DiskBatch(s.vehicle, s.strategy_object(), starts, dt=LIVE_DT)
    seen = [set(), set()]
    for _ in range(int(40 / LIVE_DT)):
        batch.step()
        for i in range(2):
            seen[i].add(int(batch.phase[i]))
    assert seen == [{0, 1, 2}, {0, 1, 2}]
    for i, y in enumerate(starts):
        live = Stepper(s.vehicle, s.strategy_object(), y, dt=LIVE_DT)
        live.step(int(40 / LIVE_DT))
        # switch times agree to a step, so the end states are close, not equal
        np.testing.assert_allclose(batch.y[i, :3], live.y[:3], atol=1e-3)


def test_only_active_disks_move():
    s = BUILTINS["line"]
    y0 = s.initial_state()
    batch = DiskBatch(s.vehicle, s.strategy_object(), np.array([y0, y0, y0]))
    batch.step(10, active=np.array([0, 2]))
    np.testing.assert_array_equal(batch.y[1], unpack(pack(y0[None]), s.vehicle.rho)[0])
    np.testing.assert_array_equal(batch.y[0], batch.y[2])
    assert not np.array_equal(batch.y[0], batch.y[1])


def test_vectorized_path_frames_match_the_scalar_ones():
    from surfaces.terms import shared_curve

    wp = ((-5.0, 0.0), (0.0, 2.0), (5.0, -1.0), (9.0, 1.0))
    rng = np.random.default_rng(5)
    for closed in (False, True):
        c = shared_curve(wp, closed)
        x, y = rng.uniform(-8, 12, 300), rng.uniform(-4, 5, 300)
        tx, ty, k, n, d = c.frames(x, y)
        for i in range(300):
            want = c.frame_at(float(x[i]), float(y[i]))
            if abs(abs(n[i]) - abs(want[3])) > 1e-6:  # two closest points (equidistant): skip
                continue
            np.testing.assert_allclose([tx[i], ty[i], k[i], n[i]], want[:4], atol=1e-8)
            assert bool(d[i]) == want[4]


@pytest.mark.parametrize("name", ["demo", "keep-out"])
def test_batch_follows_the_live_loop_under_a_path_heading_law(name):
    s = BUILTINS[name]
    y0 = s.initial_state()
    batch = DiskBatch(s.vehicle, s.strategy_object(), y0[None, :], dt=LIVE_DT)
    live = Stepper(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
    for _ in range(20):
        batch.step(50)
        live.step(50)
    np.testing.assert_allclose(batch.y[0], live.y, atol=1e-6)


SLOPED = replace(
    BUILTINS["line"],
    name="sloped",
    terms=(  # the slope-limited line trough and goal bowl, and the other saturation
        LineTrough(1.0, -0.5, beta=0.4, weight=2.0, max_slope=1.5),
        GoalBowl(3.0, 1.0, weight=0.5, max_slope=1.0),
    ),
    strategy=DescentSpec(Gains(K_star=6.0, a=2.0, saturation="norm", fade=0.2)),
)


def needs_numba() -> None:
    from dynamics.numba_batch import available

    if not available():
        if os.environ.get("CI") == "true":
            raise AssertionError("numba (the numba extra, in the test extra) is missing in CI")
        pytest.skip("needs numba (pip install 'virtual-surfaces[numba]')")


@pytest.mark.parametrize(
    "name", ["line", "sine", "bowl", "obstacles", "compare-keep-out", "sloped"]
)
def test_the_numba_kernel_equals_the_numpy_batch_over_a_whole_run(name):
    """The optional compiled batch (dynamics/numba_batch.py): the same states as the numpy
    batch over the scenario's whole duration, for a thousand random starts (every term kind it
    writes: bowls and line troughs plain and slope-limited, PT-1, PT-2, drives, bumps, barriers;
    both saturations and the fade)."""
    from dynamics.numba_batch import kernel_for

    needs_numba()
    s = SLOPED if name == "sloped" else BUILTINS[name]
    rng = np.random.default_rng(5)
    n = 1000
    y0 = np.tile(s.initial_state(), (n, 1))
    y0[:, 0] += rng.uniform(-5, 5, n)
    y0[:, 1] += rng.uniform(-5, 5, n)
    y0[:, 2] += rng.uniform(-3, 3, n)
    numpy_batch = DiskBatch(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
    compiled = DiskBatch(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT, compiled=True)
    assert compiled.kernel is not None
    steps = round(s.duration / LIVE_DT)
    numpy_batch.step(steps)
    compiled.step(steps // 2)
    compiled.step(steps - steps // 2, active=np.arange(n))
    assert np.max(np.abs(compiled.b - numpy_batch.b) / np.maximum(1, np.abs(numpy_batch.b))) < 1e-12
    assert compiled.t == pytest.approx(numpy_batch.t, abs=1e-12)
    some = np.arange(0, n, 3)  # the torques now, compiled too (studies check them)
    for a, b in zip(compiled.torques(some), numpy_batch.torques(some), strict=True):
        assert np.max(np.abs(a - b) / np.maximum(1, np.abs(b))) < 1e-12
    # what it does not write goes to numpy: several phases, curves, heading laws
    for other in ("park", "demo", "figure-eight"):
        o = BUILTINS[other]
        assert kernel_for(o.vehicle, o.strategy_object()) is None


def test_the_numba_kernel_steps_only_the_active_disks():
    """Blocks of 256: a set of active disks that is not a whole number of blocks, in no order."""
    needs_numba()
    s = BUILTINS["obstacles"]
    rng = np.random.default_rng(8)
    n = 700
    y0 = np.tile(s.initial_state(), (n, 1))
    y0[:, 0] += rng.uniform(-5, 5, n)
    y0[:, 1] += rng.uniform(-5, 5, n)
    numpy_batch = DiskBatch(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT)
    compiled = DiskBatch(s.vehicle, s.strategy_object(), y0, dt=LIVE_DT, compiled=True)
    active = rng.permutation(n)[:300]
    numpy_batch.step(200, active=active)
    compiled.step(200, active=active)
    assert np.array_equal(compiled.b, numpy_batch.b)
    still = np.setdiff1d(np.arange(n), active)
    assert np.array_equal(
        compiled.b[:, still], DiskBatch(s.vehicle, s.strategy_object(), y0).b[:, still]
    )
