"""The lean GLB writer: what it writes loads back as the same mesh."""

import io
import json

import numpy as np
import trimesh

from app.viewer.glb import mesh_glb, srgb_to_linear


def colour_attribute(data: bytes) -> np.ndarray:
    """COLOR_0 of the file's one primitive, read by the glTF rules (JSON chunk, then BIN)."""
    n = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20 : 20 + n])
    binary = data[20 + n + 8 :]
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"]]
    view = doc["bufferViews"][acc["bufferView"]]
    raw = binary[view["byteOffset"] : view["byteOffset"] + view["byteLength"]]
    return np.frombuffer(raw, dtype=np.uint8).reshape(acc["count"], 4)


def test_glb_loads_back_with_its_vertices_faces_and_colours():
    rng = np.random.default_rng(0)
    V = rng.uniform(-1, 1, (30, 3)).astype(np.float32)
    F = rng.integers(0, 30, (20, 3)).astype(np.uint32)
    C = rng.integers(0, 256, (30, 3)).astype(np.uint8)
    N = np.tile([0.0, 0.0, 1.0], (30, 1))
    data = mesh_glb(V, F, C, N)
    assert data[:4] == b"glTF" and int.from_bytes(data[8:12], "little") == len(data)
    m = trimesh.load(io.BytesIO(data), file_type="glb", force="mesh", process=False)
    np.testing.assert_allclose(m.vertices, V, atol=1e-6)
    np.testing.assert_array_equal(m.faces, F)
    np.testing.assert_array_equal(colour_attribute(data)[:, :3], srgb_to_linear(C))
    # the cached-bytes form of the faces and already-linear colours give the same file
    assert mesh_glb(V, F.tobytes(), srgb_to_linear(C), N, linear=True) == data
