"""The surface V* as a shaded, colour-mapped mesh (a lean GLB), and the ground grid under it.

The mesh is z = z_scale (V − v_ref) on the display grid, with normals from the analytic
gradient, coloured by V* through a colour map, or by a basin map's outcome once there is one.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RegularGridInterpolator

from app.live.snapshot import MeshSource
from app.viewer.glb import mesh_glb, srgb_to_linear
from surfaces import Grid
from surfaces.colormap import colormap, lut, lut_index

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


def surface_colours(src: MeshSource, mode: str) -> NDArray:
    """Per-vertex linear colours (glTF's): V* through the colour map, or a basin map."""
    basin, g, V = src.basin, src.grid, src.V
    if mode == COLOUR_MODES[0] or basin is None:
        lo, hi = src.v_range
        t = (V - lo) * (1.0 / (hi - lo)) if hi > lo else np.zeros_like(V)
        return linear_lut("viridis")[lut_index(t.ravel())]
    X, Y = np.meshgrid(np.linspace(g.x_min, g.x_max, g.nx), np.linspace(g.y_min, g.y_max, g.ny))
    pts = np.column_stack([Y.ravel(), X.ravel()])

    def on_mesh(values, method):
        f = RegularGridInterpolator(
            (basin.ys, basin.xs), values, method=method, bounds_error=False, fill_value=None
        )
        return f(pts)

    if mode == COLOUR_MODES[1]:
        d = np.log10(np.maximum(basin.distance[0], 1e-6))
        lo_d = math.log10(basin.tol) - 1.0
        hi_d = max(float(d.max()), lo_d + 1.0)
        colors = colormap(np.clip((on_mesh(d, "linear") - lo_d) / (hi_d - lo_d), 0, 1))
    else:
        reached = on_mesh(basin.reached[0].astype(float), "nearest") > 0.5
        t = np.where(basin.reached[0], basin.time[0], 0.0) / basin.t_end
        colors = colormap(np.clip(on_mesh(t, "linear"), 0, 1), "coolwarm")
        colors[~reached] = (150, 150, 150)
    colors[on_mesh(basin.stuck[0].astype(float), "nearest") > 0.5] = (220, 30, 30)
    return srgb_to_linear(colors)


def surface_glb(src: MeshSource, mode: str = COLOUR_MODES[0]) -> bytes:
    """GLB bytes of the surface mesh: vertices, analytic normals, colours, the cached faces."""
    g, zs = src.grid, src.z_scale
    gx, gy = src.gradient
    verts = vertex_template(g).copy()
    z = src.clip(zs * (src.V - src.v_ref))
    verts[..., 2] = z
    # unit normals of z = zs V: (−zs V_x, −zs V_y, 1) / |…|
    normals = np.empty_like(verts)
    k = 1.0 / np.sqrt(1.0 + (zs * zs) * (gx * gx + gy * gy))
    normals[..., 2] = k
    normals[..., 0] = (-zs) * gx * k
    normals[..., 1] = (-zs) * gy * k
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


class SurfaceMesh:
    """The mesh node and the ground grid under it, redrawn when the surface or colours change."""

    def __init__(self, scene, src: MeshSource, mode: str = COLOUR_MODES[0]):
        self.scene = scene
        self.mode = mode
        self.handle = scene.add_glb("/surface", surface_glb(src, mode))
        self.key: tuple[int, str] | None = (src.version, mode)
        self.ground: Any = None
        self._ground_key: tuple | None = None
        self.place_ground(src)

    def redraw(self, src: MeshSource, mode: str) -> bool:
        """Hand viser a new mesh if the surface or the colour mode changed; True if it did."""
        key = (src.version, mode)
        if key == self.key:
            return False
        self.handle.glb_data = surface_glb(src, mode)
        self.key, self.mode = key, mode
        self.place_ground(src)
        return True

    def place_ground(self, src: MeshSource) -> None:
        """A grid of 1 m cells just under the surface's lowest point."""
        g = src.grid
        z0 = float(src.z_scale * (src.V.min() - src.v_ref)) - 0.05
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
