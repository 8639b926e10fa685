"""A lean binary glTF (GLB) writer for coloured height-field meshes.

trimesh's GLB export of a 256 x 256 mesh costs ~17 ms; the surface changes on every obstacle
click, so this writes the few accessors the viewer needs (positions, normals, vertex colours,
indices) straight from numpy buffers in about a millisecond. Colours are converted from sRGB to
the linear values glTF expects, so the map is not washed out in the browser.
"""

from __future__ import annotations

import json
import struct

import numpy as np
from numpy.typing import NDArray

_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _UNSIGNED_BYTE, _UNSIGNED_INT = 5126, 5121, 5125


def _srgb_to_linear_table() -> NDArray:
    c = np.arange(256, dtype=np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(lin * 255.0).astype(np.uint8)


_LINEAR = _srgb_to_linear_table()


def srgb_to_linear(rgb: NDArray) -> NDArray:
    """sRGB uint8 colours to linear uint8 (the glTF convention for COLOR_0)."""
    return _LINEAR[np.asarray(rgb, dtype=np.uint8)]


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def mesh_glb(
    vertices: NDArray,
    faces: NDArray | bytes,
    colors: NDArray,
    normals: NDArray | None = None,
    *,
    bounds: tuple[list[float], list[float]] | None = None,
    roughness: float = 0.85,
    linear: bool = False,
) -> bytes:
    """GLB bytes of one triangle mesh with per-vertex sRGB colours (uint8, (N, 3) or (N, 4)).

    ``faces`` is an (M, 3) index array, or its uint32 bytes when the caller caches them.

    ``bounds`` = (min xyz, max xyz) of the vertices, when the caller knows them (saves a pass).
    ``linear``: the colours are already linear (see :func:`srgb_to_linear`), not sRGB.
    """
    V = np.ascontiguousarray(vertices, dtype=np.float32)
    F_bytes: bytes | memoryview
    if isinstance(faces, bytes | bytearray):  # already uint32 bytes (a cached index buffer)
        F_bytes, F_size = faces, len(faces) // 4
    else:
        F = np.ascontiguousarray(faces, dtype=np.uint32)
        F_bytes, F_size = F.data.cast("B"), F.size
    rgb = np.asarray(colors)[:, :3] if linear else srgb_to_linear(np.asarray(colors)[:, :3])
    C = np.empty((len(V), 4), dtype=np.uint8)
    C[:, :3] = rgb
    C[:, 3] = 255
    if bounds is None:
        lo, hi = V.min(axis=0).tolist(), V.max(axis=0).tolist()
    else:
        lo, hi = [float(v) for v in bounds[0]], [float(v) for v in bounds[1]]
    parts: list[bytes | memoryview] = [
        V.data.cast("B")
    ]  # views: each buffer is copied once, into the result
    attributes = {"POSITION": 0}
    accessors = [
        {
            "bufferView": 0,
            "componentType": _FLOAT,
            "count": len(V),
            "type": "VEC3",
            "min": lo,
            "max": hi,
        },
    ]
    if normals is not None:
        parts.append(np.ascontiguousarray(normals, dtype=np.float32).data.cast("B"))
        attributes["NORMAL"] = len(accessors)
        accessors.append(
            {"bufferView": len(accessors), "componentType": _FLOAT, "count": len(V), "type": "VEC3"}
        )
    parts.append(C.data.cast("B"))
    attributes["COLOR_0"] = len(accessors)
    accessors.append(
        {
            "bufferView": len(accessors),
            "componentType": _UNSIGNED_BYTE,
            "normalized": True,
            "count": len(V),
            "type": "VEC4",
        }
    )
    parts.append(F_bytes)
    accessors.append(
        {
            "bufferView": len(accessors),
            "componentType": _UNSIGNED_INT,
            "count": F_size,
            "type": "SCALAR",
        }
    )
    views, offset = [], 0
    for k, p in enumerate(parts):
        target = _ELEMENT_ARRAY_BUFFER if k == len(parts) - 1 else _ARRAY_BUFFER
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(p), "target": target})
        offset += len(p)  # every part is a multiple of 4 bytes long
    doc = {
        "asset": {"version": "2.0", "generator": "virtual-surfaces"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [
            {
                "primitives": [
                    {
                        "attributes": attributes,
                        "indices": len(accessors) - 1,
                        "material": 0,
                        "mode": 4,
                    }
                ]
            }
        ],
        "materials": [
            {
                "pbrMetallicRoughness": {
                    "baseColorFactor": [1, 1, 1, 1],
                    "metallicFactor": 0.0,
                    "roughnessFactor": roughness,
                },
                "doubleSided": True,
            }
        ],
        "buffers": [{"byteLength": offset}],
        "bufferViews": views,
        "accessors": accessors,
    }
    js = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    total = 12 + 8 + len(js) + 8 + offset
    head = struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<II", len(js), 0x4E4F534A)
    return b"".join([head, js, struct.pack("<II", offset, 0x004E4942), *parts])
