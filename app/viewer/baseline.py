"""The benchmark's baseline page: the least a viser page can do for a click on a surface.

One mesh of n × n vertices written as the app writes its surface (GLB with per-vertex colours
and normals, :func:`app.viewer.glb.mesh_glb`), under a camera like the app's. A click anywhere
raises a bump where the click's ray meets z = 0 and hands viser the whole new mesh: one scene
message, nothing else (no markers, contours, lists or status). ``virtual-surfaces bench``
times click → changed pixels on it and on the app in the same browser.

:class:`SceneTap` counts what a server sends to the scene (messages by type, binary bytes).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import viser

from app.viewer.glb import mesh_glb, srgb_to_linear
from app.viewer.surface_mesh import face_bytes
from surfaces.colormap import colormap


class BaselinePage:
    """A viser server on 127.0.0.1 with one n × n mesh that a click raises."""

    def __init__(self, n: int = 128, half: float = 10.0):
        self.server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.port = self.server.get_port()
        xs = np.linspace(-half, half, n)
        self.X, self.Y = np.meshgrid(xs, xs)
        self.n, self.half = n, half
        self.faces = face_bytes(n, n)
        self.Z = np.zeros_like(self.X)
        self.clicks = 0
        self.server.initial_camera.position = (0.0, -1.9 * half, 1.5 * half)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        self.handle = self.server.scene.add_glb("/surface", self.glb())
        self.server.scene.on_click()(self.clicked)

    @property
    def vertex_count(self) -> int:
        return self.n * self.n

    def glb(self) -> bytes:
        """The mesh as GLB: heights, normals from finite differences, viridis colours."""
        Z = self.Z
        step = 2 * self.half / (self.n - 1)
        zy, zx = np.gradient(Z, step)
        k = 1.0 / np.sqrt(1.0 + zx * zx + zy * zy)
        normals = np.stack([-zx * k, -zy * k, k], axis=-1).reshape(-1, 3).astype(np.float32)
        verts = np.stack([self.X, self.Y, Z], axis=-1).reshape(-1, 3).astype(np.float32)
        span = float(Z.max() - Z.min()) or 1.0
        colors = srgb_to_linear(colormap(((Z - Z.min()) / span).ravel()))
        lo, hi = verts.min(axis=0).tolist(), verts.max(axis=0).tolist()
        return mesh_glb(verts, self.faces, colors, normals, bounds=(lo, hi), linear=True)

    def clicked(self, event) -> None:
        """Raise a bump where the ray meets z = 0 and send the mesh again."""
        (ox, oy, oz), (dx, dy, dz) = event.ray_origin, event.ray_direction
        if dz >= 0:
            return
        t = -oz / dz
        x, y = ox + t * dx, oy + t * dy
        self.Z = self.Z + 3.0 * np.exp(-((self.X - x) ** 2 + (self.Y - y) ** 2) / 2.0)
        self.handle.glb_data = self.glb()
        self.clicks += 1

    def stop(self) -> None:
        self.server.stop()


class SceneTap:
    """What ``server`` sends to the scene from now on: messages by type and binary bytes
    (through viser's scene recorder, which sees every scene message; GUI ones are left out)."""

    def __init__(self, server: viser.ViserServer):
        self._recorder = server.get_scene_serializer()
        self._start = (0, 0)
        self.mark()

    def mark(self) -> None:
        """Count from here."""
        self._start = (len(self._recorder._messages), len(self._recorder._binary_buffers))

    def since_mark(self) -> tuple[Counter, int]:
        """(messages by type, bytes of binary payload: meshes, arrays) since :meth:`mark`."""
        messages = self._recorder._messages[self._start[0] :]
        buffers = self._recorder._binary_buffers[self._start[1] :]
        kinds = Counter(m.get("type", "?") for _, m in messages)
        return kinds, sum(b.nbytes for b in buffers) + sum(_payload(m) for _, m in messages)


def _payload(value) -> int:
    """Bytes held in a message's binary fields (a GLB, an array), at any depth."""
    if isinstance(value, bytes | bytearray | memoryview):
        return len(value)
    if isinstance(value, dict):
        return sum(_payload(v) for v in value.values())
    if isinstance(value, list | tuple):
        return sum(_payload(v) for v in value)
    return 0
