"""The surface V* as a shaded, colour-mapped mesh (a lean GLB), and the ground grid under it.

The mesh is z = h(V*) on the display grid (h the display's :class:`HeightShape`), with normals
from the analytic gradient, coloured by V* over the same range through a colour map (or by a
basin map's outcome once there is one), with contour lines of V* at round levels.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import contourpy
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RegularGridInterpolator

from app.live.snapshot import MeshSource
from app.viewer.colour_bar import Bar, label, nice_ticks
from app.viewer.glb import mesh_glb, srgb_to_linear
from app.viewer.markers import segments
from surfaces import Grid
from surfaces.colormap import colormap, lut, lut_index
from surfaces.heightfield import bilinear

COLOUR_MODES = ("V*", "basin: final distance", "basin: time to reach")
"""What the surface's colours show (the basin modes after a basin map is computed)."""


@functools.cache
def linear_lut(name: str) -> NDArray:
    """A colour map's lookup table converted once to glTF's linear colours."""
    return srgb_to_linear(lut(name))


@functools.lru_cache(maxsize=4)
def vertex_template(g: Grid) -> NDArray:
    """Vertices with the grid's x and y filled in (z is set per mesh); read-only."""
    verts = np.zeros((g.ny, g.nx, 3), np.float32)
    verts[..., 0] = np.linspace(g.x_min, g.x_max, g.nx)[None, :]
    verts[..., 1] = np.linspace(g.y_min, g.y_max, g.ny)[:, None]
    verts.flags.writeable = False
    return verts


@functools.lru_cache(maxsize=4)
def face_bytes(nx: int, ny: int) -> bytes:
    """The GLB index buffer of an nx × ny grid (two triangles a cell): the same at every edit."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return (
        np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.uint32).tobytes()
    )


REACHED = (40, 170, 90)
"""The colour of starts that ended within the tolerance (the distance map)."""


def basin_scale(basin, mode: str) -> tuple[float, float, str]:
    """(lo, hi, colour map) of a basin map's colours: log10 of the final distance from the
    tolerance up to the largest (reached starts drawn in REACHED), or the time to reach from
    the 2nd to the 98th percentile of the reached starts' times (so its spread shows)."""
    if mode == COLOUR_MODES[1]:
        lo = math.log10(basin.tol)
        d_max = float(np.max(basin.distance[0]))
        return lo, max(math.log10(max(d_max, 1e-12)), lo + 1.0), "magma"
    times = basin.time[0][basin.reached[0]]
    if times.size == 0:
        return 0.0, basin.t_end, "viridis"
    lo, hi = (float(v) for v in np.percentile(times, [2, 98]))
    return lo, max(hi, lo + 1e-3), "viridis"


def height_colour(src: MeshSource) -> NDArray:
    """The colour map's [0, 1] over the mesh: its height, lowest to highest (so colours and
    heights say the same, compressed or clipped alike)."""
    Z = src.Z
    lo, hi = float(Z.min()), float(Z.max())
    return (Z - lo) * (1.0 / (hi - lo)) if hi > lo else np.zeros_like(Z)


def v_star_ticks(src: MeshSource) -> tuple[tuple[float, str], ...]:
    """Ticks of the V* colour bar: round values of the range that matters, and V*'s lowest and
    highest on the mesh, each where its colour is (beyond the range, heights compress)."""
    Z = src.Z
    lo, hi = float(Z.min()), float(Z.max())
    sh = src.shape
    finite = src.V[np.isfinite(src.V)]
    values = [v for v in nice_ticks(sh.v_lo, sh.v_hi)]
    if finite.size:
        values = [float(finite.min()), *values, float(finite.max())]
    out = []
    for v in sorted(set(values)):
        pos = (float(sh.z(v)) - lo) / (hi - lo) if hi > lo else 0.0
        if -1e-9 <= pos <= 1 + 1e-9:
            out.append((pos, label(v)))
    return tuple(out)


NOT_MAPPED = (235, 235, 235)
"""The colour of the surface beyond a basin map's starts."""

BEYOND = {"compress": "compressed (asinh)", "clip": "clipped"}


def v_star_bar(src: MeshSource) -> Bar:
    """The V* colour bar with its caption: the bar runs from V*'s lowest to its highest on the
    mesh, and the caption says so with the same numbers, then which part is drawn to scale."""
    sh = src.shape
    finite = src.V[np.isfinite(src.V)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (sh.v_lo, sh.v_hi)
    a, b = max(sh.v_lo, lo), min(sh.v_hi, hi)
    caption = f"V* from {label(lo)} to {label(hi)} on this surface (colour = height)"
    if sh.mode == "linear" or (a <= lo and b >= hi):
        caption += ", all drawn to scale."
    else:
        caption += f"; drawn to scale from {label(a)} to {label(b)}, beyond {BEYOND[sh.mode]}."
    ticks = v_star_ticks(src)
    return Bar("V* (colour = height)", ticks, below="lower", above="higher", caption=caption)


def surface_colours(src: MeshSource, mode: str) -> NDArray:
    """Per-vertex linear colours (glTF's): V* through the colour map, or a basin map."""
    basin, g = src.basin, src.grid
    if mode == COLOUR_MODES[0] or basin is None:
        return linear_lut("viridis")[lut_index(height_colour(src).ravel())]
    X, Y = np.meshgrid(np.linspace(g.x_min, g.x_max, g.nx), np.linspace(g.y_min, g.y_max, g.ny))
    pts = np.column_stack([Y.ravel(), X.ravel()])

    def on_mesh(values, method):
        f = RegularGridInterpolator(
            (basin.ys, basin.xs), values, method=method, bounds_error=False, fill_value=None
        )
        return f(pts)

    lo, hi, cmap = basin_scale(basin, mode)
    if mode == COLOUR_MODES[1]:
        d = np.log10(np.maximum(basin.distance[0], 1e-12))
        colors = colormap(np.clip((on_mesh(d, "linear") - lo) / (hi - lo), 0, 1), cmap)
        near = on_mesh(basin.distance[0], "linear") <= basin.tol
        colors[near] = REACHED
    else:
        reached = on_mesh(basin.reached[0].astype(float), "nearest") > 0.5
        t = np.where(basin.reached[0], basin.time[0], hi)
        colors = colormap(np.clip((on_mesh(t, "linear") - lo) / (hi - lo), 0, 1), cmap)
        colors[~reached] = (150, 150, 150)
    colors[on_mesh(basin.stuck[0].astype(float), "nearest") > 0.5] = (220, 30, 30)
    # beyond the map's starts (the region grew to keep the vehicle in view): not mapped
    dx = (basin.xs[-1] - basin.xs[0]) / max(len(basin.xs) - 1, 1)
    dy = (basin.ys[-1] - basin.ys[0]) / max(len(basin.ys) - 1, 1)
    x, y = pts[:, 1], pts[:, 0]
    beyond = (x < basin.xs[0] - dx) | (x > basin.xs[-1] + dx)
    colors[beyond | (y < basin.ys[0] - dy) | (y > basin.ys[-1] + dy)] = NOT_MAPPED
    return srgb_to_linear(colors)


MAX_LEVELS = 30
CONTOUR_NODES = 128
"""Contours are traced on at most this many nodes a side (every 2nd of a 256² mesh's)."""


def contour_levels(src: MeshSource, count: int = 16) -> NDArray:
    """Round levels of V* across the range that matters (about ``count``), continued at the same
    spacing for four more levels each way where the heights are compressed."""
    sh = src.shape
    inner = nice_ticks(sh.v_lo, sh.v_hi, count)
    step = float(inner[1] - inner[0]) if len(inner) > 1 else 1.0
    finite = src.V[np.isfinite(src.V)]
    v_min, v_max = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    levels = list(inner)
    if sh.mode != "clip":
        k = 1
        while (
            k <= 4
            and len(levels) < MAX_LEVELS
            and (inner[0] - k * step > v_min or inner[-1] + k * step < v_max)
        ):
            if inner[-1] + k * step < v_max:
                levels.append(inner[-1] + k * step)
            if inner[0] - k * step > v_min:
                levels.append(inner[0] - k * step)
            k += 1
    out = np.array(sorted(levels))
    return out[(out > v_min) & (out < v_max)]


def contour_segments(src: MeshSource, levels: NDArray, lift: float) -> NDArray:
    """Line segments (N, 2, 3) of the contours of V* at ``levels``, ``lift`` above the mesh."""
    g = src.grid
    step = max(1, round(max(g.nx, g.ny) / CONTOUR_NODES))  # a 256² mesh: contours on 128²
    V = np.where(np.isfinite(src.V), src.V, np.nan)[::step, ::step]
    xs = np.linspace(g.x_min, g.x_max, g.nx)[::step]
    ys = np.linspace(g.y_min, g.y_max, g.ny)[::step]
    gen = contourpy.contour_generator(xs, ys, V)
    out = []
    for level, z in zip(levels, src.shape.z(levels) + lift, strict=True):
        for line in gen.lines(float(level)):
            line = np.asarray(line)
            if len(line) < 2:
                continue
            P = np.column_stack([line, np.full(len(line), z)])
            out.append(np.stack([P[:-1], P[1:]], axis=1))
    if not out:
        return np.zeros((1, 2, 3), np.float32)
    return np.concatenate(out).astype(np.float32)


def gradient_arrows(src: MeshSource, lift: float, per_side: int = 16) -> NDArray:
    """Arrows of −∇V* on a coarse grid, on the mesh: length grows with the slope (capped)."""
    g = src.grid
    size = max(g.x_max - g.x_min, g.y_max - g.y_min)
    xs = np.linspace(g.x_min, g.x_max, per_side + 2)[1:-1]
    ys = np.linspace(g.y_min, g.y_max, per_side + 2)[1:-1]
    X, Y = (a.ravel() for a in np.meshgrid(xs, ys))
    gx, gy = bilinear(g, src.gradient[0], X, Y), bilinear(g, src.gradient[1], X, Y)
    norm = np.hypot(gx, gy)
    ok = np.isfinite(norm) & (norm > 1e-9)
    X, Y, gx, gy, norm = X[ok], Y[ok], gx[ok], gy[ok], norm[ok]
    cell = size / per_side
    length = 0.8 * cell * np.minimum(norm / max(float(np.median(norm)), 1e-9), 1.0)
    ux, uy = -gx / norm * length, -gy / norm * length
    z = src.height(X, Y) + lift
    z2 = src.height(X + ux, Y + uy) + lift
    if len(X) == 0:
        return np.zeros((1, 2, 3), np.float32)
    return np.stack(
        [np.column_stack([X, Y, z]), np.column_stack([X + ux, Y + uy, z2])], axis=1
    ).astype(np.float32)


def surface_glb(src: MeshSource, mode: str = COLOUR_MODES[0]) -> bytes:
    """GLB bytes of the surface mesh: vertices, analytic normals, colours, the cached faces."""
    g = src.grid
    gx, gy = src.gradient
    verts = vertex_template(g).copy()
    z = src.Z
    verts[..., 2] = z
    # unit normals of z = h(V): (−h' V_x, −h' V_y, 1) / |…|
    zs = src.shape.slope(src.V)
    with np.errstate(over="ignore", invalid="ignore"):
        sx, sy = np.nan_to_num(zs * gx), np.nan_to_num(zs * gy)
        k = 1.0 / np.sqrt(1.0 + sx * sx + sy * sy)
    normals = np.empty_like(verts)
    normals[..., 2] = k
    normals[..., 0] = -sx * k
    normals[..., 1] = -sy * k
    colors = surface_colours(src, mode)
    bounds = ([g.x_min, g.y_min, float(z.min())], [g.x_max, g.y_max, float(z.max())])
    return mesh_glb(
        verts.reshape(-1, 3),
        face_bytes(g.nx, g.ny),
        colors,
        normals.reshape(-1, 3),
        bounds=bounds,
        linear=True,
    )


CONTOUR_COLOUR = (25, 25, 35)
ARROW_COLOUR = (200, 30, 200)


class SurfaceMesh:
    """The mesh node, its contour lines, the −∇V* arrows and the ground grid under it, redrawn
    when the surface or the colours change."""

    def __init__(self, scene, src: MeshSource, mode: str = COLOUR_MODES[0]):
        self.scene = scene
        self.mode = mode
        self.show_contours = True
        self.show_arrows = False
        self.handle = scene.add_glb("/surface", surface_glb(src, mode))
        self.contours = segments(scene, "/contours", CONTOUR_COLOUR, 1.2, visible=True)
        self.arrows = scene.add_arrows(
            "/gradient_arrows",
            np.zeros((1, 2, 3), np.float32),
            ARROW_COLOUR,
            shaft_radius=0.03,
            head_radius=0.09,
            head_length=0.2,
            visible=False,
        )
        self.levels: NDArray = np.zeros(0)
        self._overlays_due: MeshSource | None = None
        self.key: tuple | None = None
        self.ground: Any = None
        self._ground_key: tuple | None = None
        self.redraw(src, mode)
        self.draw_overlays()

    def redraw(self, src: MeshSource, mode: str) -> bool:
        """Hand viser a new mesh if the surface, the colour mode or the overlays changed; True
        if the mesh itself was sent."""
        key = (src.version, mode, self.show_contours, self.show_arrows)
        if key == self.key:
            return False
        if self.key is None or self.key[:2] != key[:2]:
            self.handle.glb_data = surface_glb(src, mode)
        self.key, self.mode = key, mode
        self._overlays_due = src
        return True

    def draw_overlays(self) -> None:
        """The contours, the arrows and the ground of the mesh last sent (after it: a click
        waits for the mesh, not for these)."""
        src = self._overlays_due
        if src is None:
            return
        self._overlays_due = None
        g = src.grid
        lift = 0.004 * max(g.x_max - g.x_min, g.y_max - g.y_min)
        if self.show_contours:
            self.levels = contour_levels(src)
            self.contours.points = contour_segments(src, self.levels, lift)
        self.contours.visible = self.show_contours
        if self.show_arrows:
            self.arrows.points = gradient_arrows(src, 2 * lift)
        self.arrows.visible = self.show_arrows
        self.place_ground(src)

    def place_ground(self, src: MeshSource) -> None:
        """A grid of 1 m cells just under the surface's lowest point."""
        g = src.grid
        z0 = float(src.Z.min()) - 0.05
        key = (g, round(z0, 6))
        if self.ground is not None and key == self._ground_key:
            return  # the same ground: nothing to send
        self._ground_key = key
        if self.ground is not None:
            self.ground.remove()
        self.ground = self.scene.add_grid(
            "/ground",
            width=g.x_max - g.x_min,
            height=g.y_max - g.y_min,
            plane="xy",
            cell_size=1.0,
            section_size=5.0,
            position=((g.x_min + g.x_max) / 2, (g.y_min + g.y_max) / 2, z0),
        )
