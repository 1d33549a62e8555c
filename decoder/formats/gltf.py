"""glTF 2.0 binary (``.glb``) of a decoded animation: one mesh, one morph target per frame.

The choice (docs/evaluation.md): the first frame is the mesh's POSITION;
frame t (t = 2..F) is morph target t-1, stored as the displacement from the
first frame; one animation channel drives the mesh's morph ``weights`` with
a LINEAR sampler whose key t is the one-hot vector of frame t (key 1 all
zero).  Blender imports this as shape keys with animated values and
three.js's GLTFLoader as morph targets; both play it back frame by frame
(interpolating between neighbouring frames, which is what a point cache
player does too).  The alternative, one mesh per frame shown by animating
node scales with STEP keys, duplicates the index buffer's users and breaks
Blender's timeline (F objects); morph targets keep one object.

Limits: the weights keys take ``F·(F-1)`` floats (1.5 MB at F = 640, 16 MB
at F = 2000); three.js keeps all targets in one texture array (WebGL 2
guarantees 256 layers, desktop GPUs allow 2048), so very long animations
should be cut with ``famc-decode --frames``.  Positions are float32, as
decoded; no normals are written (viewers compute flat or smooth normals).
Times are ``(t - 1) / fps`` seconds (fps from the stream, else 25).
"""
from __future__ import annotations

import json
import os
import struct

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write

__all__ = ["write_glb", "build_glb", "GLB_MAGIC"]

GLB_MAGIC = 0x46546C67          # "glTF"
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_FLOAT, _UINT32 = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def _pad4(b: bytes, fill: bytes) -> bytes:
    return b + fill * (-len(b) % 4)


class _Builder:
    """Collects bufferViews and accessors over one binary buffer (4-byte aligned)."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, component: int, target: int | None = None,
            minmax: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob += _pad4(data, b"\0")
        self.views.append(view)
        count = array.shape[0] if kind != "SCALAR" or array.ndim == 1 else array.size
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": int(count),
               "type": kind}
        if minmax:
            flat = array.reshape(int(count), -1)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def build_glb(frames: object, faces: object, fps: float | None = None) -> bytes:
    """The ``.glb`` bytes of ``frames`` (F, V, 3) over ``faces`` (T, 3) (see the module doc)."""
    a = np.asarray(frames, dtype=np.float32)
    f = np.asarray(faces)
    if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape[:2]:
        raise OutputError(f"frames must be a non-empty (F, V, 3) array, got shape {a.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= a.shape[1])):
        raise OutputError(f"faces must be (T, 3) indices of the {a.shape[1]} vertices")
    F = a.shape[0]
    rate = 25.0 if not fps else float(fps)
    b = _Builder()
    prim: dict = {"attributes": {"POSITION": b.add(a[0], "VEC3", _FLOAT, _ARRAY_BUFFER, True)},
                  "mode": 4}
    if len(f):
        prim["indices"] = b.add(f.astype(np.uint32).reshape(-1), "SCALAR", _UINT32,
                                _ELEMENT_ARRAY_BUFFER)
    mesh: dict = {"name": "famc", "primitives": [prim]}
    gltf: dict = {"asset": {"version": "2.0", "generator": "famc-decode"}, "scene": 0,
                  "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "name": "famc"}]}
    if F > 1:
        prim["targets"] = [{"POSITION": b.add(a[t] - a[0], "VEC3", _FLOAT, _ARRAY_BUFFER, True)}
                           for t in range(1, F)]
        mesh["weights"] = [0.0] * (F - 1)
        times = (np.arange(F, dtype=np.float64) / rate).astype(np.float32)
        weights = np.zeros((F, F - 1), dtype=np.float32)
        weights[np.arange(1, F), np.arange(F - 1)] = 1.0
        sampler = {"input": b.add(times, "SCALAR", _FLOAT, minmax=True),
                   "output": b.add(weights.reshape(-1), "SCALAR", _FLOAT), "interpolation": "LINEAR"}
        gltf["animations"] = [{"name": "famc", "samplers": [sampler],
                               "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    gltf["meshes"] = [mesh]
    gltf["accessors"], gltf["bufferViews"] = b.accessors, b.views
    gltf["buffers"] = [{"byteLength": len(b.blob)}]
    js = _pad4(json.dumps(gltf, separators=(",", ":")).encode("utf-8"), b" ")
    body = bytes(b.blob)
    total = 12 + 8 + len(js) + 8 + len(body)
    return (struct.pack("<III", GLB_MAGIC, 2, total) + struct.pack("<II", len(js), _JSON) + js
            + struct.pack("<II", len(body), _BIN) + body)


def write_glb(path: str | os.PathLike, frames: object, faces: object, fps: float | None = None) -> None:
    """Write :func:`build_glb` of the animation to ``path`` (atomically)."""
    data = build_glb(frames, faces, fps)
    with atomic_write(path) as fh:
        fh.write(data)
