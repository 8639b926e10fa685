"""Surface terms: gradients and Hessians against central differences, sums, edits, meshes, rays."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surfaces import (
    BarrierObstacle,
    CurveDrive,
    CurveTrough,
    Drive,
    GaussianObstacle,
    GoalBowl,
    Grid,
    HeightField,
    LineTrough,
    PathTrough,
    Surface,
)
from surfaces.colormap import colormap

coord = st.floats(-8, 8, allow_nan=False)
pos = st.floats(0.2, 5, allow_nan=False)
ang = st.floats(-np.pi, np.pi, allow_nan=False)

LOOP = ((0.0, 0.0), (4.0, 1.0), (5.0, 4.0), (1.0, 5.0), (-2.0, 2.5))
S_CURVE = ((-6.0, 0.0), (-3.0, 3.0), (0.0, 0.0), (3.0, -3.0), (6.0, 0.0))

terms = st.one_of(
    st.builds(GoalBowl, coord, coord, pos),
    st.builds(GoalBowl, coord, coord, pos, pos),
    st.builds(LineTrough, coord, coord, ang, pos),
    st.builds(LineTrough, coord, coord, ang, pos, pos),
    st.builds(PathTrough, st.sampled_from(["line", "sine"]), pos, pos, coord, pos),
    st.builds(Drive, pos, ang, pos),
    st.builds(GaussianObstacle, coord, coord, pos, pos, pos),
)


def central_gradient(f, x, y, h=1e-5):
    return (f(x + h, y) - f(x - h, y)) / (2 * h), (f(x, y + h) - f(x, y - h)) / (2 * h)


@given(terms, coord, coord)
def test_gradient_matches_central_differences(term, x, y):
    gx, gy = term.gradient(x, y)
    fx, fy = central_gradient(term.value, x, y)
    scale = 1 + abs(float(term.value(x, y)))
    assert abs(gx - fx) < 1e-5 * scale and abs(gy - fy) < 1e-5 * scale


@given(terms, coord, coord)
def test_hessian_matches_differences_of_the_gradient(term, x, y):
    hxx, hxy, _hyy = term.hessian(x, y)
    h = 1e-5
    gxp, gyp = term.gradient(x + h, y)
    gxm, gym = term.gradient(x - h, y)
    gxq, _ = term.gradient(x, y + h)
    gxr, _ = term.gradient(x, y - h)
    tol = 1e-4 * (1 + abs(float(term.value(x, y))))
    assert abs(hxx - (gxp - gxm) / (2 * h)) < tol
    assert abs(hxy - (gyp - gym) / (2 * h)) < tol
    assert abs(hxy - (gxq - gxr) / (2 * h)) < tol


@given(terms)
def test_terms_are_vectorized_over_scalars_and_arrays(term):
    xs = np.linspace(-3, 3, 12).reshape(3, 4)
    ys = np.linspace(2, -2, 12).reshape(3, 4)
    V = term.value(xs, ys)
    gx, gy = term.gradient(xs, ys)
    assert V.shape == gx.shape == gy.shape == (3, 4)
    assert V[1, 2] == pytest.approx(float(term.value(xs[1, 2], ys[1, 2])), rel=1e-14, abs=1e-14)
    assert np.ndim(term.value(1.0, 2.0)) == 0


def test_line_trough_is_the_report_tan_form_times_cos_squared():
    """ERRATA 7: ½(y − y_f − tan β (x − x_f))² = sec²β · the normal form."""
    line = LineTrough(1.0, -2.0, 0.4)
    x, y = 3.0, 5.0
    tan_form = 0.5 * (y + 2.0 - np.tan(0.4) * (x - 1.0)) ** 2
    assert line.value(x, y) == pytest.approx(np.cos(0.4) ** 2 * tan_form, rel=1e-13)
    vertical = LineTrough(0.0, 0.0, np.pi / 2)  # the report's settle line for θ_f = 0
    assert vertical.value(3.0, 7.0) == pytest.approx(4.5)


def test_report_obstacle_is_too_weak_for_the_drive():
    bump = GaussianObstacle(10, 1, alpha=1, beta=1)
    assert bump.peak_slope() == pytest.approx(np.exp(-0.5) / np.sqrt(2), rel=1e-12)
    assert bump.peak_slope() < 1.0 - 0.5  # about 0.43 < the drive's slope 1
    r = np.linspace(0, 3, 3001)
    slope = np.hypot(*bump.gradient(10 + r, 1 + 0 * r))
    assert slope.max() == pytest.approx(bump.peak_slope(), rel=1e-5)


@given(pos, pos, pos)
def test_truncation_radius_bounds_value_and_gradient(alpha, beta, weight):
    o = GaussianObstacle(0, 0, alpha, beta, weight)
    R = o.radius(1e-12)
    r = R * np.linspace(1.0, 3.0, 200)
    assert np.all(o.value(r, 0) <= 1e-12)
    assert np.all(np.hypot(*o.gradient(r, 0 * r)) <= 1e-12)


@st.composite
def obstacle_fields(draw):
    n = draw(st.integers(0, 30))
    return [
        GaussianObstacle(
            draw(st.floats(-20, 20)), draw(st.floats(-20, 20)), draw(pos), draw(pos), 1.0
        )
        for _ in range(n)
    ]


@settings(max_examples=40)
@given(obstacle_fields())
def test_surface_sum_with_truncation_matches_the_exact_sum(obstacles):
    surface = Surface((Drive(1.0), PathTrough("sine"), *obstacles))
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-25, 25, 300), rng.uniform(-25, 25, 300)
    exact = sum(t.value(x, y) for t in surface.terms)
    exact_gx = sum(t.gradient(x, y)[0] for t in surface.terms)
    bound = 1e-12 * max(1, len(obstacles)) + 1e-12
    np.testing.assert_allclose(surface.value(x, y), exact, rtol=0, atol=bound + 1e-12 * 40)
    np.testing.assert_allclose(surface.gradient(x, y)[0], exact_gx, rtol=0, atol=bound + 1e-12)
    # one point at a time gives the same as the vectorized call
    assert surface.value(x[7], y[7]) == pytest.approx(surface.value(x, y)[7], abs=1e-13)


def test_surface_hessian_is_the_sum_of_term_hessians():
    s = Surface((GoalBowl(1, 2), GaussianObstacle(0, 0, 3, 0.5)))
    h = s.hessian(0.3, -0.2)
    h1 = GoalBowl(1, 2).hessian(0.3, -0.2)
    h2 = GaussianObstacle(0, 0, 3, 0.5).hessian(0.3, -0.2)
    expected = [a + b for a, b in zip(h1, h2, strict=True)]
    np.testing.assert_allclose(h, expected)


# -- curves ----------------------------------------------------------------------------------


@pytest.mark.parametrize("waypoints, closed", [(LOOP, True), (S_CURVE, False)])
def test_curve_trough_gradient_and_distance(waypoints, closed):
    trough = CurveTrough(waypoints, closed=closed)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (200, 2)) + np.array(waypoints)[rng.integers(0, len(waypoints), 200)]
    for x, y in pts:
        gx, gy = trough.gradient(x, y)
        fx, fy = central_gradient(trough.value, x, y, h=1e-6)
        assert abs(gx - fx) < 1e-5 and abs(gy - fy) < 1e-5
    # the distance is the distance to the smooth curve: no dense sample is closer
    dense = trough.curve.points(20000)
    x, y = pts[:, 0], pts[:, 1]
    d_dense = np.min(np.hypot(x[:, None] - dense[:, 0], y[:, None] - dense[:, 1]), axis=1)
    d = np.sqrt(2 * trough.value(x, y))
    assert np.all(d <= d_dense + 1e-9)
    assert np.all(d >= d_dense - 2e-3)  # sampling spacing of the dense reference


def test_curve_passes_through_its_waypoints_and_loops_close():
    trough = CurveTrough(LOOP, closed=True)
    for x, y in LOOP:
        assert trough.value(x, y) < 1e-20
    # a loop is not a graph y = f(x): points above and below at the same x are both on it
    c = trough.curve.points(400)
    assert np.allclose(c[0], c[-1])


def test_curve_drive_gradient_matches_differences_near_the_path():
    drive = CurveDrive(S_CURVE, closed=False, c=1.5)
    trough = CurveTrough(S_CURVE)
    c = trough.curve.points(50)[5:-5]
    rng = np.random.default_rng(2)
    for x, y in c + rng.uniform(-0.3, 0.3, c.shape):
        gx, gy = drive.gradient(x, y)
        fx, fy = central_gradient(drive.value, x, y, h=1e-6)
        assert abs(gx - fx) < 1e-4 and abs(gy - fy) < 1e-4
    # on the path, before its last `ease` of arc length, the drive pushes along the tangent
    # with slope c
    cp = drive.curve.closest(c[:, 0], c[:, 1])
    full = cp.s < drive.curve.length - drive.ease_length
    assert full.sum() > 20
    gx, gy = drive.gradient(c[:, 0], c[:, 1])
    np.testing.assert_allclose(np.hypot(gx, gy)[full], 1.5, rtol=1e-6)
    np.testing.assert_allclose((gx * cp.tx + gy * cp.ty)[full], -1.5, rtol=1e-6)


def test_curve_drive_eases_off_to_zero_at_an_open_end_with_no_kink():
    drive = CurveDrive(S_CURVE, closed=False, c=1.5, ease=2.0)
    curve = drive.curve
    L = curve.length
    # points on the path through the easing stretch and past the end, slightly off it
    s = np.linspace(L - 3.0, L - 1e-6, 60)
    p = np.array([curve.point_at_arc(v) for v in s]) + 0.05
    for x, y in p:
        gx, gy = drive.gradient(x, y)
        fx, fy = central_gradient(drive.value, x, y, h=1e-6)
        assert abs(gx - fx) < 1e-4 and abs(gy - fy) < 1e-4
        assert np.allclose(drive.gradient_at(x, y), (gx, gy), atol=1e-12)
    ex, ey = S_CURVE[-1]
    assert np.hypot(*drive.gradient(ex - 1e-9, ey)) < 1e-6  # zero force at the end...
    assert np.hypot(*drive.gradient(ex + 0.5, ey + 0.5)) == 0.0  # ...and beyond it
    # the slope falls monotonically from c to 0 along the last `ease`
    on = np.array([curve.point_at_arc(v) for v in np.linspace(L - 2.0, L, 40)])
    slope = np.hypot(*drive.gradient(on[:, 0], on[:, 1]))
    assert slope[0] == pytest.approx(1.5, rel=1e-3) and slope[-1] < 1e-6
    assert np.all(np.diff(slope) <= 1e-9)
    # ease = 0 is the abrupt end it replaced
    abrupt = CurveDrive(S_CURVE, closed=False, c=1.5, ease=0.0)
    x, y = curve.point_at_arc(L - 0.01)
    assert np.hypot(*abrupt.gradient(x, y)) == pytest.approx(1.5, rel=1e-2)
    with pytest.raises(ValueError, match="ease"):
        CurveDrive(S_CURVE, ease=-1.0)


def test_curve_rejects_too_few_or_repeated_waypoints():
    with pytest.raises(ValueError, match="needs at least 3"):
        CurveTrough(((0, 0), (1, 1)), closed=True)
    with pytest.raises(ValueError, match="coincide"):
        CurveTrough(((0, 0), (0, 0), (1, 1)))


# -- height fields ---------------------------------------------------------------------------


def make_field(n_obstacles=25, seed=0):
    rng = np.random.default_rng(seed)
    obstacles = [
        GaussianObstacle(*rng.uniform(-9, 9, 2), rng.uniform(0.5, 4), rng.uniform(0.3, 2))
        for _ in range(n_obstacles)
    ]
    surface = Surface((PathTrough("sine"), Drive(1.0), *obstacles))
    return surface, HeightField(surface, Grid(-10, 10, -8, 8, 81, 65))


def full(surface, hf):
    X, Y = np.meshgrid(hf.grid.xs, hf.grid.ys)
    V, gx, gy = surface.value_and_gradient(X, Y)
    return V, gx, gy


def test_height_field_matches_full_evaluation_after_edits():
    surface, hf = make_field()
    rng = np.random.default_rng(5)
    obstacles = list(surface.obstacles)
    for step in range(60):
        action = rng.integers(3)
        if action == 0 or not obstacles:
            o = GaussianObstacle(*rng.uniform(-9, 9, 2), rng.uniform(0.5, 4), rng.uniform(0.3, 2))
            hf.add_obstacle(o)
            obstacles.append(o)
        elif action == 1:
            o = obstacles.pop(rng.integers(len(obstacles)))
            hf.remove_obstacle(o)
        else:
            k = rng.integers(len(obstacles))
            new = GaussianObstacle(*rng.uniform(-9, 9, 2), 2.0, 1.0)
            hf.move_obstacle(obstacles[k], new)
            obstacles[k] = new
        if step % 10 == 9:
            ref = Surface((*surface.base_terms, *obstacles))
            V, gx, gy = full(ref, hf)
            np.testing.assert_allclose(hf.V, V, atol=1e-11)
            np.testing.assert_allclose(hf.gradient[0], gx, atol=1e-11)
            np.testing.assert_allclose(hf.gradient[1], gy, atol=1e-11)
    assert sorted(map(repr, hf.surface.obstacles)) == sorted(map(repr, obstacles))


def test_an_edit_touches_only_the_obstacle_window():
    _surface, hf = make_field(5)
    before = hf.V.copy()
    o = GaussianObstacle(2.0, 1.0, 1.0, 0.2)
    rows, cols = hf.add_obstacle(o)
    changed = np.argwhere(hf.V != before)
    assert changed.size
    assert np.all((changed[:, 0] >= rows.start) & (changed[:, 0] < rows.stop))
    assert np.all((changed[:, 1] >= cols.start) & (changed[:, 1] < cols.stop))
    R = o.radius()
    assert rows.stop - rows.start <= 2 * R / hf.grid.dy + 1
    assert cols.stop - cols.start <= 2 * R / hf.grid.dx + 1
    assert (rows.stop - rows.start) * (cols.stop - cols.start) < 0.1 * hf.V.size


def test_sync_applies_the_difference_and_base_changes():
    surface, hf = make_field(10)
    new = Surface((PathTrough("line"), Drive(2.0), *surface.obstacles[3:], GaussianObstacle(0, 0)))
    hf.sync(new)
    V, _, _ = full(new, hf)
    np.testing.assert_allclose(hf.V, V, atol=1e-11)
    with pytest.raises(KeyError):
        hf.remove_obstacle(GaussianObstacle(123, 456))


def test_mesh_has_vertex_colours_and_consistent_faces():
    _, hf = make_field(3)
    mesh = hf.mesh(z_scale=0.5)
    g = hf.grid
    assert mesh.vertices.shape == (g.nx * g.ny, 3)
    assert mesh.faces.shape == (2 * (g.nx - 1) * (g.ny - 1), 3)
    assert mesh.visual.vertex_colors.shape[0] == g.nx * g.ny
    np.testing.assert_allclose(mesh.vertices[:, 2], 0.5 * hf.V.ravel(), rtol=1e-6, atol=1e-5)
    # faces face up (+z normals) on a flat region
    flat = HeightField(Surface(()), Grid(0, 1, 0, 1, 3, 3)).mesh()
    assert np.all(flat.face_normals[:, 2] > 0.99)


def test_colormap_ends_and_range():
    c = colormap(np.array([0.0, 1.0, 2.0, -1.0, np.nan]))
    assert tuple(c[0]) == (68, 1, 84) and tuple(c[1]) == (253, 231, 37)
    assert tuple(c[2]) == tuple(c[1]) and tuple(c[3]) == tuple(c[0])
    with pytest.raises(ValueError, match="must be one of"):
        colormap(np.zeros(2), "nope")


@given(st.floats(-8, 8), st.floats(-6, 6), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6))
def test_ray_hits_the_surface_under_the_cursor(x, y, tx, ty):
    _, hf = make_field(8)
    z_scale = 0.3
    target_z = z_scale * float(hf.sample(x, y))
    target = np.array([x, y, target_z])
    origin = target + 30 * np.array([tx, ty, 1.0])
    hit = hf.intersect_ray(origin, target - origin, z_scale=z_scale)
    assert hit is not None
    # the first hit may be an occluding hill in front of the target, never something behind it
    along = np.dot(hit - origin, target - origin) / np.linalg.norm(target - origin) ** 2
    assert along <= 1 + 1e-6
    if along > 1 - 1e-6:
        assert np.linalg.norm(hit - target) < 1e-6


def test_ray_that_misses_returns_none():
    _, hf = make_field(2)
    assert hf.intersect_ray([0, 0, 50], [0, 0, 1]) is None  # pointing up
    assert hf.intersect_ray([100, 100, 5], [1, 0, -0.01]) is None  # outside the grid


@given(terms, coord, coord)
def test_one_point_gradient_is_the_vectorized_gradient(term, x, y):
    gx, gy = term.gradient(x, y)
    fx, fy = term.gradient_at(x, y)
    assert isinstance(fx, float) and isinstance(fy, float)
    assert abs(fx - gx) <= 1e-12 * (1 + abs(gx)) and abs(fy - gy) <= 1e-12 * (1 + abs(gy))


@settings(max_examples=30)
@given(obstacle_fields(), st.floats(-25, 25), st.floats(-25, 25))
def test_surface_one_point_gradient_matches_with_curves_and_obstacles(obstacles, x, y):
    surface = Surface((CurveTrough(LOOP, closed=True), CurveDrive(S_CURVE), Drive(), *obstacles))
    gx, gy = surface.gradient(x, y)
    fx, fy = surface.gradient_at(x, y)
    assert abs(fx - gx) < 1e-12 * (1 + abs(gx)) and abs(fy - gy) < 1e-12 * (1 + abs(gy))


def test_slope_limited_line_trough_is_quadratic_near_and_never_steeper_than_its_limit():
    t = LineTrough(0.0, 0.0, 0.3, weight=4.0, max_slope=2.0)
    q = LineTrough(0.0, 0.0, 0.3, weight=4.0)
    assert t.value(0.001, 0.002) == pytest.approx(q.value(0.001, 0.002), rel=1e-5)
    n = np.linspace(-100, 100, 2001)
    x, y = -n * np.sin(0.3), n * np.cos(0.3)
    slope = np.hypot(*t.gradient(x, y))
    assert slope.max() < 2.0 and slope.max() > 1.99


barriers = st.builds(
    BarrierObstacle, coord, coord, st.floats(0.3, 3), st.floats(0.3, 3), st.floats(0.1, 10)
)


@given(barriers, st.floats(0.0, 2 * np.pi), st.floats(0.01, 0.999))
def test_barrier_gradient_matches_differences_and_is_radial(b, ang, frac):
    r = b.radius + frac * b.width  # inside the barrier's ring, away from its inner clamp
    x, y = b.x_o + r * np.cos(ang), b.y_o + r * np.sin(ang)
    gx, gy = b.gradient(x, y)
    h = 1e-7 * (r - b.radius)
    fx, fy = central_gradient(b.value, x, y, h=h)
    scale = 1 + abs(gx) + abs(gy)
    assert abs(gx - fx) < 1e-4 * scale and abs(gy - fy) < 1e-4 * scale
    fx1, fy1 = b.gradient_at(x, y)
    assert abs(fx1 - gx) < 1e-9 * scale and abs(fy1 - gy) < 1e-9 * scale
    assert gx * np.cos(ang) + gy * np.sin(ang) <= 0  # pushes outward


def test_barrier_grows_without_bound_and_vanishes_smoothly():
    b = BarrierObstacle(0, 0, radius=1.0, width=1.0, strength=1.0)
    r = np.array([1.5, 1.1, 1.01, 1.002])
    V = b.value(r, 0 * r)
    assert np.all(np.diff(V) > 0) and V[-1] > 1e5
    assert b.value(2.0, 0) == 0 and b.value(3.0, 0) == 0
    assert abs(b.gradient(2.0 - 1e-9, 0.0)[0]) < 1e-6  # C¹ at the outer edge
    assert b.peak_value() > 9e5
    with pytest.raises(ValueError, match="radius = 0"):
        BarrierObstacle(radius=0)


def test_goal_bowl_slope_limit():
    cone = GoalBowl(1.0, 2.0, weight=1.0, max_slope=1.5)
    far = np.hypot(*cone.gradient(101.0, 2.0))
    assert 1.49 < far < 1.5
    near = cone.gradient(1.001, 2.0)
    assert near[0] == pytest.approx(0.001, rel=1e-3)


def test_colormap_table_is_within_one_level_of_linear_interpolation():
    from surfaces.colormap import _MAPS, COLORMAPS

    t = np.linspace(0.0, 1.0, 5001)
    for name in COLORMAPS:
        table = np.asarray(_MAPS[name], dtype=float)
        x = t * (len(table) - 1)
        i = np.minimum(x.astype(int), len(table) - 2)
        f = (x - i)[:, None]
        exact = table[i] * (1 - f) + table[i + 1] * f
        assert np.max(np.abs(colormap(t, name).astype(float) - exact)) <= 1.0


def test_barriers_on_the_grid_cost_their_window_and_equal_the_whole_grid_evaluation():
    """Keep-out barriers are kept in a layer of their own, each edit only on its square of
    half-side R + width (their support): the grid equals evaluating every term everywhere."""
    from surfaces import BarrierObstacle, GoalBowl
    from surfaces.heightfield import Grid, HeightField

    rng = np.random.default_rng(7)
    barriers = [
        BarrierObstacle(float(x), float(y), radius=float(r), width=float(w))
        for x, y, r, w in zip(
            rng.uniform(-9, 9, 40),
            rng.uniform(-9, 9, 40),
            rng.uniform(0.3, 1.5, 40),
            rng.uniform(0.5, 2.0, 40),
            strict=True,
        )
    ]
    grid = Grid(-10, 10, -10, 10, 90, 90)
    hf = HeightField(Surface((GoalBowl(1.0, 2.0), *barriers)), grid)
    for k in range(25):  # edits: move one; remove one, at the end or inside; insert one inside
        barriers[k] = replace(barriers[k], x_o=barriers[k].x_o + 0.3)
        if k % 5 == 0:
            barriers.pop()
        if k % 7 == 3:
            barriers.pop(k)
        if k % 7 == 5:
            barriers.insert(k, BarrierObstacle(float(k) - 9.0, 0.5 * k - 6.0, 0.6, 1.0))
        if k == 11:  # the order changed (each object kept): nothing to re-sum
            barriers[2], barriers[3] = barriers[3], barriers[2]
        hf.sync(Surface((GoalBowl(1.0, 2.0), *barriers)))
    X, Y = np.meshgrid(grid.xs, grid.ys)
    terms = (GoalBowl(1.0, 2.0), *barriers)
    V = sum(t.value(X, Y) for t in terms)  # every term everywhere (no windows)
    Gx = sum(t.gradient(X, Y)[0] for t in terms)
    Gy = sum(t.gradient(X, Y)[1] for t in terms)
    scale = np.maximum(1.0, np.abs(V))
    assert np.max(np.abs(hf.V - V) / scale) < 1e-9
    assert np.max(np.abs(hf.gradient[0] - Gx) / np.maximum(1.0, np.abs(Gx))) < 1e-9
    assert np.max(np.abs(hf.gradient[1] - Gy) / np.maximum(1.0, np.abs(Gy))) < 1e-9
    # Surface's own evaluation (each barrier on its square) gives the same numbers, on the
    # grid, at the same points in another order, and at one point
    Vs, Gxs, Gys = Surface(terms).value_and_gradient(X, Y)
    assert np.max(np.abs(Vs - V) / scale) < 1e-12
    assert np.max(np.abs(Gxs - Gx) / np.maximum(1.0, np.abs(Gx))) < 1e-12
    assert np.max(np.abs(Gys - Gy) / np.maximum(1.0, np.abs(Gy))) < 1e-12
    flip = Surface(terms).value(X[::-1], Y[::-1])
    assert np.max(np.abs(flip - V[::-1]) / scale[::-1]) < 1e-12
    b = barriers[0]
    x0, y0 = b.x_o + b.radius + 0.3 * b.width, b.y_o
    one = Surface(terms).value_and_gradient(x0, y0)
    assert np.allclose(
        one,
        [sum(t.value(x0, y0) for t in terms), *np.sum([t.gradient(x0, y0) for t in terms], axis=0)],
        rtol=1e-12,
    )
    assert np.ndim(one[0]) == 0 and np.ndim(one[1]) == 0
    hf.sync(Surface((GoalBowl(1.0, 2.0), *barriers, barriers[0])))  # one object twice: rebuilt
    assert np.max(np.abs(hf.V - (V + barriers[0].value(X, Y))) / scale) < 1e-9
    hf.sync(Surface((GoalBowl(1.0, 2.0), *barriers)))
    assert hf.surface.base_terms == (GoalBowl(1.0, 2.0), *barriers)  # in the surface's order


@settings(max_examples=200)
@given(
    st.lists(st.floats(1e-3, 5.0), min_size=1, max_size=30),
    st.floats(-5.0, 5.0),
    st.lists(st.floats(-10.0, 60.0), min_size=1, max_size=50),
)
def test_piece_index_is_bisect(widths, start, us):
    """The table lookup of a piece equals ``searchsorted(knots, u, 'right') − 1`` clipped to the
    pieces, for any knots, at any u, on the knots themselves and next to them."""
    from surfaces.curve import PieceIndex

    knots = start + np.concatenate([[0.0], np.cumsum(widths)])
    u = np.concatenate([us, knots, np.nextafter(knots, np.inf), np.nextafter(knots, -np.inf)])
    expect = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 2)
    assert np.array_equal(PieceIndex(knots)(u), expect)


def test_positional_diff_and_merged_boxes():
    from surfaces.barrier_layer import merged_boxes, positional_diff

    a, b, c, d, e = (object() for _ in range(5))
    assert positional_diff((a, b, c), (a, d, c)) == ([b], [d])  # replaced in place
    assert positional_diff((a, b, c), (a, b, c, d)) == ([], [d])  # added at the end
    assert positional_diff((a, b, c), (a, d, b, c)) == ([], [d])  # inserted
    assert positional_diff((a, b, c), (a, c)) == ([b], [])  # removed
    assert positional_diff((a, b, c), (b, a, c)) == ([], [])  # reordered: no edit
    assert positional_diff((a, b, c), (d, e)) is None  # not one simple edit: the set diff
    boxes = merged_boxes([(0, 2, 0, 2), (1, 3, 1, 3), (10, 11, 10, 11)])
    assert sorted(boxes) == [(0, 3, 0, 3), (10, 11, 10, 11)]


@pytest.mark.parametrize("make", [GoalBowl, lambda **k: LineTrough(0.0, 0.0, 0.0, **k)])
def test_a_slope_cap_on_a_term_of_weight_zero_is_refused_in_one_line(make):
    with pytest.raises(ValueError, match=r"weight = 0\.0: must be non-zero with a slope cap"):
        make(weight=0.0, max_slope=1.0)
    assert make(weight=0.0).weight == 0.0  # (without a cap, a flat term is allowed)
