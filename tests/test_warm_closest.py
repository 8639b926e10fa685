"""The warm-started closest point on a curve equals the global search's, along whole runs of the
built-ins that follow paths, through the figure-eight's crossing; and it is mostly warm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.live.simulation import Simulation
from app.scenario.builtins import BUILTINS
from surfaces.curve import Curve


def curves_of(stepper) -> list[Curve]:
    out = []
    for phase in stepper.strategy.phases:
        for term in phase.surface.terms:
            c = getattr(term, "curve", None)
            if isinstance(c, Curve) and all(c is not d for d in out):
                out.append(c)
    return out


@pytest.mark.parametrize("name", ["demo", "figure-eight", "keep-out"])
def test_the_warm_start_gives_the_global_answer_along_the_whole_run(name):
    sim = Simulation()
    sim.start(BUILTINS[name])
    curves = curves_of(sim.stepper)
    assert curves
    twins = [Curve(c.waypoints[:-1] if c.closed else c.waypoints, c.closed) for c in curves]
    before = sum(c.global_searches for c in curves)  # the curves are shared with other runs
    worst, checked, near_crossing = 0.0, 0, 0
    while sim.stepper.t < BUILTINS[name].duration - 1e-9:
        sim.run_steps(5)
        x, y = (float(v) for v in sim.stepper.y[:2])
        for c, twin in zip(curves, twins, strict=True):
            warm = c._closest_scalar(x, y, 6)  # what the run's own (warm) curve answers
            glob = twin.closest_global(x, y)
            du = abs(warm[0] - glob[0])
            if c.closed:
                du = min(du, c.u_end - du)
            worst = max(worst, du, *(abs(a - b) for a, b in zip(warm[1:5], glob[1:5], strict=True)))
            checked += 1
        near_crossing += math.hypot(x, y) < 0.5
    assert worst < 1e-9, worst
    assert checked > 1000
    if name == "figure-eight":
        assert near_crossing > 5  # the run went through the crossing (the lemniscate's centre)
    searches = sum(c.global_searches for c in curves) - before
    stage_points = 4 * round(BUILTINS[name].duration / sim.stepper.dt) * len(curves)
    assert searches < 0.1 * stage_points  # nearly all of the run's closest points start warm


def test_a_jump_falls_back_to_the_global_search():
    c = Curve(np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]), closed=True)
    twin = Curve(np.array([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]), closed=True)
    c._closest_scalar(5.0, -0.5, 6)
    before = c.global_searches
    far = c._closest_scalar(5.0, 10.5, 6)  # the other side: far outside the trusted radius
    assert c.global_searches == before + 1
    assert np.allclose(far, twin.closest_global(5.0, 10.5), atol=1e-12)
    c._closest_scalar(5.01, 10.5, 6)  # a small move: warm
    assert c.global_searches == before + 1


def test_a_far_start_closing_on_the_path_is_checked_within_its_window_not_searched():
    """A start far from the figure-eight (its certified radius tiny: many samples almost as
    near) that drives towards the curve: the nearest sample in the last window beats the bound
    on those outside it at most points, so the global search runs 7-21 times in 400 points, not
    50-68 (the radius alone); every answer is the global search's."""
    from app.scenario.builtins import lemniscate

    c, twin = Curve(np.array(lemniscate()), True), Curve(np.array(lemniscate()), True)
    worst, points = 0.0, 0
    for start in ((9.0, 6.0), (-8.0, -7.0), (0.5, 7.5)):
        c._near = c._warm_u = c._last_scalar = None
        before, again = c.global_searches, c.recertified
        for k in range(400):  # 5 mm a point, towards the lemniscate's lobe at (2, 0)
            f = k / 400
            x, y = (1 - f) * start[0] + f * 2.0, (1 - f) * start[1]
            warm, glob = c._closest_scalar(x, y, 6), twin.closest_global(x, y)
            du = abs(warm[0] - glob[0])
            worst = max(worst, min(du, c.u_end - du), abs(warm[1] - glob[1]))
            points += 1
        assert c.global_searches - before < 25  # (by the radius alone: 50, 68 and 50)
        assert c.recertified - again > 80
    assert worst < 1e-9, worst
    assert points == 1200


@pytest.mark.parametrize("name", ["demo", "figure-eight"])
def test_a_batch_of_moving_points_gets_the_global_answer_every_step(name):
    """The batch path (basin maps): each point warm within its trusted radius, else global."""
    from app.scenario.builtins import lemniscate

    wp = (
        lemniscate()
        if name == "figure-eight"
        else ((-14.0, 0.0), (-4.0, 2.0), (6.0, -2.0), (16.0, 0.0))
    )
    closed = name == "figure-eight"
    warm, cold = Curve(np.array(wp), closed), Curve(np.array(wp), closed)
    cold.warm_start = False
    rng = np.random.default_rng(11)
    p = rng.uniform(-12, 12, (400, 2)) * (0.6 if closed else 1.0)
    v = rng.normal(size=(400, 2)) * 0.01  # about what a batch step moves (10 ms at 1 m/s)
    v[:50] = -p[:50] / 100  # these pass through the figure-eight's crossing at (0, 0)
    worst = 0.0
    for _ in range(200):
        p = p + v
        a, b = warm._closest_u(p, 6)[0], cold._closest_u(p, 6)[0]
        d = np.abs(a - b)
        if closed:
            d = np.minimum(d, warm.u_end - d)
        worst = max(worst, float(d.max()))
    assert worst < 1e-9, worst
    # the trusted radius is half the gap to the samples beyond 8 of the nearest: wide on the
    # demo's long segments, narrow on the figure-eight's dense samples away from the curve
    assert warm.global_searches < (0.98 if closed else 0.3) * cold.global_searches


@pytest.mark.parametrize("name", ["demo", "keep-out"])
def test_the_drive_skips_the_arc_length_only_where_easing_cannot_start(name):
    """Short of u_short_of(s) the arc length is below s (so the drive's easing, from L − ease
    on, need not be looked at there); the drive's gradient is the array path's to rounding."""
    drive = next(
        t
        for t in BUILTINS[name].strategy_object().phases[-1].surface.terms
        if t.kind == "curve_drive"
    )
    c = drive.curve
    ease_from = c.length - drive.ease_length
    u_from = c.u_short_of(ease_from)
    assert 0.5 * c.u_end < u_from < c.u_end  # it skips most of the path, not the end
    u = np.linspace(0.0, u_from, 20001)[:-1]
    assert max(c.arc_of(float(v), 0.0, 0.0) for v in u[u > 0]) < ease_from
    rng = np.random.default_rng(5)
    pts = c.points(400) + rng.normal(scale=0.3, size=(400, 2))
    gx, gy = drive.gradient(pts[:, 0], pts[:, 1])
    for (x, y), ax, ay in zip(pts, gx, gy, strict=True):
        bx, by = drive.gradient_at(float(x), float(y))
        assert bx == pytest.approx(ax, abs=1e-9) and by == pytest.approx(ay, abs=1e-9)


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


def test_a_long_straight_path_of_500_waypoints_is_searched_in_bounded_blocks():
    """Round 3, item 7: a nearly straight path of 500 waypoints has a window of ~8,000 dense
    samples; the batch's search asked the k-d tree for 16,000 neighbours of every point (a
    170 s hang while loading). It asks for at most NEIGHBOURS now, in blocks of points: the
    nearest sample is the same, and the radius it trusts is one that holds (at most the exact
    one)."""
    from surfaces.curve import NEIGHBOURS

    x = np.linspace(-1000.0, 1000.0, 500)
    c = Curve(np.column_stack([x, 0.001 * np.sin(x / 50)]))
    assert 2 * c.window + 2 > NEIGHBOURS  # the case the cap is for
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-1100, 1100, 5000), rng.uniform(-60, 60, 5000)])
    u, radius = c._global_batch(p)  # 5,000 points: the k-d tree, capped and in blocks
    for j in rng.choice(len(p), 40, replace=False):
        exact_u, exact_r = c._global_batch(p[j : j + 1])  # one point: every sample, d_far exact
        assert u[j] == exact_u[0] and 0.0 <= radius[j] <= exact_r[0] + 1e-12
    ux, uy = c.closest(p[:, 0], p[:, 1]).x, c.closest(p[:, 0], p[:, 1]).y
    assert np.all(np.isfinite(ux)) and np.all(np.isfinite(uy))


@pytest.mark.parametrize("name", ["figure-eight", "demo"])
def test_curve_distance_from_warm_starts_equals_the_global_distance(name):
    """Basin maps measure against a path by dynamics.compiled.CurveDistance: each point's
    closest point from its last one, skipping chunks of samples; the global search's answer."""
    from dynamics.compiled import CurveDistance

    curve = next(t.curve for t in BUILTINS[name].terms if t.kind == "curve")
    rng = np.random.default_rng(1)
    n = 500
    x, y = rng.uniform(-6, 6, n), rng.uniform(-6, 6, n)
    measure = CurveDistance(curve, n)
    lanes = np.arange(n)
    for _ in range(30):  # points that move a little (warm) or jump (global) between calls
        x += rng.normal(0, 0.05, n) + (rng.random(n) < 0.1) * rng.normal(0, 3, n)
        y += rng.normal(0, 0.05, n)
        got = measure(x, y, lanes)
        cp = curve.closest(x, y)
        assert np.allclose(got, np.hypot(x - cp.x, y - cp.y), rtol=0, atol=1e-9)
