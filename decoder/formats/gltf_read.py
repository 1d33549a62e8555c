"""Read back what a viewer shows from a famc GLB: for tests and benchmarks, not a general glTF loader.

It follows the glTF 2.0 spec for what famc writes: the GLB container,
dense (strided) and sparse accessors ("Accessors", "Sparse Accessors"),
LINEAR and STEP samplers ("Animations", Appendix C "Interpolation"), morph
targets ("Applying Morph Data") and node translation and scale.  ``dtype``
chooses the arithmetic: float64 is the file's exact meaning, float32 what a
GPU computes.
"""
from __future__ import annotations

import json
import struct

import numpy as np

from famc.decoder.formats.gltf_buffer import GLB_MAGIC

__all__ = ["parse_glb", "read_accessor", "sample", "positions", "visible_nodes"]

_DTYPE = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def parse_glb(data: bytes) -> tuple[dict, bytes]:
    """The JSON and the BIN chunk of a GLB, after checking the header and chunk layout."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    if (magic, version, length) != (GLB_MAGIC, 2, len(data)):
        raise ValueError("not a GLB 2.0 container of this length")
    jlen, jtype = struct.unpack_from("<II", data, 12)
    blen, btype = struct.unpack_from("<II", data, 20 + jlen)
    if jtype != 0x4E4F534A or btype != 0x004E4942 or jlen % 4 or blen % 4 or 28 + jlen + blen != len(data):
        raise ValueError("GLB chunks are not JSON then BIN, 4-byte aligned, filling the file")
    return json.loads(data[20:20 + jlen]), data[28 + jlen:]


def _view(gltf: dict, blob: bytes, index: int, offset: int, dtype: str, count: int, n: int,
          stride: int | None = None) -> np.ndarray:
    view = gltf["bufferViews"][index]
    start = view.get("byteOffset", 0) + offset
    item = np.dtype(dtype).itemsize * n
    step = stride or view.get("byteStride") or item
    if count and start + step * (count - 1) + item > view.get("byteOffset", 0) + view["byteLength"]:
        raise ValueError(f"accessor runs past bufferView {index}")
    raw = np.frombuffer(blob, dtype=np.uint8, count=step * (count - 1) + item if count else 0, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (count, item), (step, 1)) if count else raw.reshape(0, item)
    return np.ascontiguousarray(rows).view(dtype).reshape(count, n)


def read_accessor(gltf: dict, blob: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` as (count, components) values (normalised integers converted to floats)."""
    acc = gltf["accessors"][index]
    dtype, n, count = _DTYPE[acc["componentType"]], _COMPONENTS[acc["type"]], acc["count"]
    if "bufferView" in acc:
        out = _view(gltf, blob, acc["bufferView"], acc.get("byteOffset", 0), dtype, count, n).copy()
    else:
        out = np.zeros((count, n), dtype=dtype)
    if "sparse" in acc:
        sp = acc["sparse"]
        idx = _view(gltf, blob, sp["indices"]["bufferView"], sp["indices"].get("byteOffset", 0),
                    _DTYPE[sp["indices"]["componentType"]], sp["count"], 1, 0)[:, 0]
        if np.any(np.diff(idx.astype(np.int64)) <= 0) or (len(idx) and idx.max() >= count):
            raise ValueError(f"sparse indices of accessor {index} not increasing or out of range")
        out[idx] = _view(gltf, blob, sp["values"]["bufferView"], sp["values"].get("byteOffset", 0),
                         dtype, sp["count"], n, 0)
    if acc.get("normalized"):
        top = float(np.iinfo(out.dtype).max)
        return np.maximum(out / top, -1.0)
    return out


def sample(gltf: dict, blob: bytes, sampler: dict, t: float, dtype: type = np.float64) -> np.ndarray:
    """The sampler's output at time ``t`` (clamped outside its keys; LINEAR or STEP)."""
    times = read_accessor(gltf, blob, sampler["input"])[:, 0].astype(np.float64)
    out = read_accessor(gltf, blob, sampler["output"]).astype(dtype).reshape(len(times), -1)
    k = int(np.searchsorted(times, t, side="right")) - 1
    if k < 0:
        return out[0]
    if k >= len(times) - 1 or sampler.get("interpolation", "LINEAR") == "STEP":
        return out[min(k, len(times) - 1)]
    u = dtype((t - times[k]) / (times[k + 1] - times[k]))
    return out[k] * (dtype(1) - u) + out[k + 1] * u


def _animated(gltf: dict, blob: bytes, node: int, path: str, t: float | None, dtype: type):
    for anim in gltf.get("animations", [])[:1] if t is not None else []:
        for ch in anim["channels"]:
            if ch["target"] == {"node": node, "path": path}:
                return sample(gltf, blob, anim["samplers"][ch["sampler"]], t, dtype)
    return None


def visible_nodes(gltf: dict, blob: bytes, t: float | None) -> list[int]:
    """The scene's nodes whose scale is not zero at time ``t`` (``None``: without animation)."""
    out = []
    for n in gltf["scenes"][gltf.get("scene", 0)]["nodes"]:
        scale = _animated(gltf, blob, n, "scale", t, np.float64)
        scale = gltf["nodes"][n].get("scale", [1.0] * 3) if scale is None else scale
        if np.any(np.asarray(scale) != 0):
            out.append(n)
    return out


def positions(gltf: dict, blob: bytes, t: float | None, dtype: type = np.float64) -> np.ndarray:
    """The world positions (V, 3) of the one visible node at time ``t``: scale · morphed + translation."""
    nodes = visible_nodes(gltf, blob, t)
    if len(nodes) != 1:
        raise ValueError(f"{len(nodes)} nodes visible at t = {t}, expected one")
    node = gltf["nodes"][nodes[0]]
    mesh = gltf["meshes"][node["mesh"]]
    prim = mesh["primitives"][0]
    p = read_accessor(gltf, blob, prim["attributes"]["POSITION"]).astype(dtype)
    weights = _animated(gltf, blob, nodes[0], "weights", t, dtype)
    weights = np.asarray(mesh.get("weights", []), dtype=dtype) if weights is None else weights
    for w, target in zip(weights, prim.get("targets", [])):
        if w:
            p = p + dtype(w) * read_accessor(gltf, blob, target["POSITION"]).astype(dtype)
    scale = _animated(gltf, blob, nodes[0], "scale", t, dtype)
    scale = np.asarray(node.get("scale", [1.0] * 3), dtype=dtype) if scale is None else scale
    return p * scale + np.asarray(node.get("translation", [0.0] * 3), dtype=dtype)
