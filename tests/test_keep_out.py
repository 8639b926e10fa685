"""Obstacles in the way: barriers whose keep-out disks no motion enters (energy argument)."""

from __future__ import annotations

import numpy as np
import pytest

from app.scenario import DescentSpec, Scenario
from dynamics.control import Gains, rolling_energy
from dynamics.simulate import simulate
from dynamics.vehicles import RollingDisk
from surfaces import BarrierObstacle, Drive, GaussianObstacle, GoalBowl, Surface

BARRIERS = (
    BarrierObstacle(-5.0, 0.6, 1.0),
    BarrierObstacle(1.0, -0.7, 1.2),
    BarrierObstacle(6.5, 0.4, 0.8),
)


def scenario(drive, terms, y=0.0):
    start = (
        ("x", -12.0),
        ("y", y),
        ("theta", 0.0),
        ("phi", 0.0),
        ("thetadot", 0.0),
        ("phidot", 0.0),
    )
    return Scenario(
        "k",
        "",
        RollingDisk(),
        start,
        DescentSpec(Gains(6.0, 2.0)),
        (GoalBowl(12.0, 0.0, 1.0, max_slope=drive), *terms),
    )


def clearance(tr, barriers):
    return min(
        np.min(np.hypot(tr.q[:, 0] - b.x_o, tr.q[:, 1] - b.y_o) - b.radius) for b in barriers
    )


@pytest.mark.parametrize("drive, speed", [(1.0, 0.0), (2.0, 0.0), (1.0, 3.0), (20.0, 3.0)])
def test_no_keep_out_disk_is_entered_whatever_the_drive_and_start_speed(drive, speed):
    s = scenario(drive, BARRIERS)
    y0 = s.initial_state()
    y0[4], y0[7] = speed, speed  # rolling forward at θ = 0, straight at the first barrier
    tr = simulate(s.vehicle, s.strategy_object(), y0, 40.0, 0.01)
    assert clearance(tr, BARRIERS) > 0.0
    W = rolling_energy(s.vehicle, s.surface(), tr.q, tr.qdot)
    assert np.all(np.diff(W) < 1e-9)  # the energy argument behind the guarantee, checked
    assert np.all(s.surface().value(tr.q[:, 0], tr.q[:, 1]) <= W[0] + 1e-9)


def test_a_bump_is_rolled_over_where_a_barrier_holds():
    """The report's α = β = 1 bump is climbed at drive 2 head-on; a barrier in its place is not."""
    for obstacle, enters in (
        (GaussianObstacle(0.0, 0.0, 1.0, 1.0), True),
        (BarrierObstacle(0.0, 0.0, radius=0.5), False),
    ):
        start = (
            ("x", -6.0),
            ("y", 0.0),
            ("theta", 0.0),
            ("phi", 0.0),
            ("thetadot", 0.0),
            ("phidot", 0.0),
        )
        s = Scenario(
            "h", "", RollingDisk(), start, DescentSpec(Gains(6.0, 2.0)), (Drive(2.0), obstacle)
        )
        tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), 20.0, 0.01)
        assert (np.min(np.hypot(tr.q[:, 0], tr.q[:, 1])) < 0.5) == enters


def test_a_keep_out_ring_is_drawn_level_and_never_under_the_mesh(tmp_path):
    """On a barrier's steep wall the mesh's height along a circle swings between its cells'
    corners; the ring (just outside R) is drawn level at the highest of them, not as a zig-zag."""
    import numpy as np

    from app.scenario.builtins import BUILTINS
    from app.server import build
    from app.viewer.markers import circle

    server, state, viewer = build(BUILTINS["keep-out"], port=0, resolution=96, save_dir=tmp_path)
    try:
        viewer.render()
        src, rings = viewer._src, state.marks().rings
        seg = np.asarray(viewer.markers.rings.points)
        assert len(rings) == 5 and seg.shape == (5 * 128, 2, 3)
        g = src.grid
        lift = 0.006 * max(g.x_max - g.x_min, g.y_max - g.y_min)
        for k, (x, y, R) in enumerate(rings):
            ring = seg[128 * k : 128 * (k + 1)]
            r = np.hypot(ring[..., 0] - x, ring[..., 1] - y)
            assert np.allclose(r, 1.02 * R, rtol=1e-5)
            z = ring[..., 2]
            assert np.ptp(z) < 1e-4  # level
            P = circle(x, y, 1.02 * R, 2048)
            mesh = src.height(P[:, 0], P[:, 1])
            assert np.ptp(mesh) > 1.0  # the wall the ring goes round is steep (a zig-zag before)
            assert z.min() >= mesh.max() + 0.5 * lift  # above the mesh all the way round
    finally:
        server.stop()


def test_few_points_meet_every_barrier_at_once_with_the_same_numbers():
    """The integrator's one point against 200 barriers goes through one array operation
    (surfaces.surface.add_barriers_at_once: 10x faster there); the same V* and ∇V* as the
    barrier by barrier path, inside, on the rim, beyond and at a centre."""
    from surfaces.surface import add_barriers, add_barriers_at_once, barrier_table

    rng = np.random.default_rng(3)
    bars = tuple(
        BarrierObstacle(x_o=float(x), y_o=float(y), radius=0.5)
        for x, y in rng.uniform(-10, 10, (200, 2))
    )
    x = np.concatenate([rng.uniform(-10, 10, 300), [bars[0].x_o, bars[1].x_o + 0.5]])
    y = np.concatenate([rng.uniform(-10, 10, 300), [bars[0].y_o, bars[1].y_o]])
    one = [np.zeros_like(x) for _ in range(3)]
    every = [np.zeros_like(x) for _ in range(3)]
    add_barriers(bars, x, y, *one)
    add_barriers_at_once(barrier_table(bars), x, y, *every)
    for a, b in zip(one, every, strict=True):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    s = Surface(bars)
    gx, gy = s.gradient(x[:1], y[:1])
    assert np.allclose([gx[0], gy[0]], s.gradient_at(float(x[0]), float(y[0])), rtol=1e-12)
