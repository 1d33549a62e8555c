"""glTF 2.0 input, the mesh: every primitive merged into one vertex array, faces, UVs, materials.

glTF 2.0 specification, 3.7 "Meshes":

* a mesh is a list of primitives, each with its own ``attributes``
  (``POSITION`` required; ``TEXCOORD_0``, ``JOINTS_n``/``WEIGHTS_n`` read
  here), optional ``indices``, ``mode`` (4 TRIANGLES by default; 5 strips
  and 6 fans are converted to triangles as 3.7.2.1 defines them; points and
  lines are refused), ``material`` and morph ``targets``;
* all primitives of a mesh have the same number of morph targets;
* texture coordinates have their origin at the image's top-left corner:
  famc's surface (and OBJ) counts ``v`` from the bottom, so ``v`` becomes
  ``1 - v`` (what famc's own GLB writer and Blender's importer do).

Primitives whose attributes and targets are the same accessors share one
block of vertices (famc's writer, and most exporters, draw one primitive per
material over shared vertices); other primitives get their own block and
their indices are offset by it.  The material of a primitive becomes the
material (its glTF ``name``, else ``material_N``) of each of its triangles.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.encoder.formats.gltf_accessors import UNSIGNED, read_accessor
from famc.encoder.formats.gltf_container import Gltf

__all__ = ["MeshData", "read_mesh"]

_FLOAT_OR_QUANTISED = (5126, 5120, 5121, 5122, 5123)      # KHR_mesh_quantization allows the integers
_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP"}


@dataclass
class MeshData:
    """The merged mesh: base ``positions`` (V, 3), morph ``targets`` (W, V, 3), skin attributes."""
    positions: np.ndarray
    targets: np.ndarray
    faces: np.ndarray
    joints: np.ndarray | None             # (V, I) int64 joint indices (into the skin's joints)
    weights: np.ndarray | None            # (V, I) float64
    surface: Surface | None


@dataclass
class _Block:
    positions: np.ndarray
    targets: list[np.ndarray]
    uv: np.ndarray | None
    joints: np.ndarray | None
    weights: np.ndarray | None


def _triangles(gltf: Gltf, prim: dict, count: int, where: str) -> np.ndarray:
    """The primitive's triangles (T, 3) as vertex indices of its own block (3.7.2.1)."""
    mode = prim.get("mode", 4)
    if mode in _MODES:
        raise gltf.fail(f"{where}.mode", f"{mode} ({_MODES[mode]}) is not supported; famc codes "
                        "surfaces: TRIANGLES (4), TRIANGLE_STRIP (5) or TRIANGLE_FAN (6)")
    if mode not in (4, 5, 6):
        raise gltf.fail(f"{where}.mode", f"{mode!r} is not a glTF primitive mode")
    if "indices" in prim:
        idx = read_accessor(gltf, prim["indices"], f"{where}.indices", ("SCALAR",), UNSIGNED)[:, 0]
        if idx.max() >= count:
            k = int(np.argmax(idx >= count))
            raise gltf.fail(f"{where}.indices", f"index {int(idx[k])} (element {k}) out of range: "
                            f"POSITION has {count} vertices")
    else:
        idx = np.arange(count, dtype=np.int64)
    if mode == 4:
        if len(idx) % 3:
            raise gltf.fail(where, f"TRIANGLES need a multiple of 3 indices, got {len(idx)}")
        return idx.reshape(-1, 3)
    i = np.arange(max(len(idx) - 2, 0))
    if mode == 5:                                  # p_i = {v_i, v_i+(1+i%2), v_i+(2-i%2)}
        tris = np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
        # Strips repeat an index to join pieces: those triangles have no area.
        return tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    return np.stack([idx[i + 1], idx[i + 2], np.full(len(i), idx[0])], axis=1)   # fans


def _skin_attributes(gltf: Gltf, attrs: dict, count: int, where: str
                     ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """JOINTS_n and WEIGHTS_n, n = 0, 1, ... side by side: ``(V, 4n)`` each, or ``None``."""
    joints, weights, n = [], [], 0
    while f"JOINTS_{n}" in attrs or f"WEIGHTS_{n}" in attrs:
        if f"JOINTS_{n}" not in attrs or f"WEIGHTS_{n}" not in attrs:
            raise gltf.fail(f"{where}.attributes", f"JOINTS_{n} and WEIGHTS_{n} go together")
        joints.append(read_accessor(gltf, attrs[f"JOINTS_{n}"], f"{where}.attributes.JOINTS_{n}",
                                    ("VEC4",), (5121, 5123)))
        weights.append(read_accessor(gltf, attrs[f"WEIGHTS_{n}"], f"{where}.attributes.WEIGHTS_{n}",
                                     ("VEC4",), (5126, 5121, 5123)))
        if weights[-1].dtype.kind != "f":
            raise gltf.fail(f"{where}.attributes.WEIGHTS_{n}", "integer weights must be normalized")
        n += 1
    if not n:
        return None, None
    j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
    if len(j) != count or len(w) != count:
        raise gltf.fail(f"{where}.attributes", f"JOINTS/WEIGHTS must have POSITION's count {count}")
    return j, w


def _block(gltf: Gltf, prim: dict, where: str) -> _Block:
    """Read the vertex attributes and morph targets of one primitive."""
    attrs = prim.get("attributes")
    if not isinstance(attrs, dict) or "POSITION" not in attrs:
        raise gltf.fail(f"{where}.attributes", "a primitive needs a POSITION attribute")
    pos = read_accessor(gltf, attrs["POSITION"], f"{where}.attributes.POSITION", ("VEC3",),
                        _FLOAT_OR_QUANTISED)
    count = len(pos)

    def same_count(a: np.ndarray, what: str) -> np.ndarray:
        if len(a) != count:
            raise gltf.fail(f"{where}.{what}", f"has {len(a)} elements, POSITION has {count}")
        return a.astype(np.float64)

    uv = None
    if "TEXCOORD_0" in attrs:
        uv = same_count(read_accessor(gltf, attrs["TEXCOORD_0"], f"{where}.attributes.TEXCOORD_0",
                                      ("VEC2",), _FLOAT_OR_QUANTISED), "attributes.TEXCOORD_0")
    targets = []
    for k, target in enumerate(prim.get("targets", [])):
        if not isinstance(target, dict):
            raise gltf.fail(f"{where}.targets[{k}]", "must be an object")
        targets.append(np.zeros((count, 3)) if "POSITION" not in target else same_count(
            read_accessor(gltf, target["POSITION"], f"{where}.targets[{k}].POSITION", ("VEC3",),
                          _FLOAT_OR_QUANTISED), f"targets[{k}].POSITION"))
    joints, weights = _skin_attributes(gltf, attrs, count, where)
    return _Block(pos.astype(np.float64), targets, uv, joints, weights)


def _stack(parts: list[np.ndarray | None], counts: list[int], width: int, fill: float) -> np.ndarray | None:
    """Concatenate per-block arrays; blocks without one get ``fill``; ``None`` when none has one."""
    if all(p is None for p in parts):
        return None
    width = max(p.shape[1] for p in parts if p is not None) if width < 0 else width
    rows = []
    for p, n in zip(parts, counts):
        r = np.full((n, width), fill)
        if p is not None:
            r[:, :p.shape[1]] = p
        rows.append(r)
    return np.concatenate(rows)


def _material_names(gltf: Gltf, used: list[int]) -> list[str]:
    names = []
    for m in used:
        name = gltf.item("materials", m, "primitive.material").get("name")
        names.append(name if isinstance(name, str) and name else f"material_{m}")
    return names


def _surface(gltf: Gltf, faces: np.ndarray, uv: np.ndarray | None, face_mat: np.ndarray,
             mtllib: str | None) -> Surface | None:
    """The :class:`Surface` of the merged triangles, or ``None`` for plain triangles."""
    has_materials = bool(np.any(face_mat >= 0))
    if uv is None and not has_materials:
        return None
    corners = faces.reshape(-1)
    texcoords = corner_texcoords = None
    if uv is not None:
        # One texture coordinate per used vertex, numbered in first-use order (as the OBJ reader).
        _, first = np.unique(corners, return_index=True)
        order = corners[np.sort(first)]
        remap = np.empty(len(uv), dtype=np.int64)
        remap[order] = np.arange(len(order))
        texcoords = np.stack([uv[order, 0], 1.0 - uv[order, 1]], axis=1).astype(np.float32)
        corner_texcoords = remap[corners]
    materials, face_materials = [], None
    if has_materials:
        used_ids, first = np.unique(face_mat[face_mat >= 0], return_index=True)
        used = used_ids[np.argsort(first)].tolist()
        materials = _material_names(gltf, used)
        lookup = {m: i for i, m in enumerate(used)}
        face_materials = np.array([lookup.get(m, -1) for m in face_mat.tolist()], dtype=np.int64)
    return Surface(Polygons.from_triangles(faces), texcoords, corner_texcoords, materials,
                   face_materials, mtllib)


def read_mesh(gltf: Gltf, index: int, mtllib: str | None = None) -> MeshData:
    """Merge the primitives of ``meshes[index]`` (module docstring)."""
    mesh = gltf.item("meshes", index, "meshes")
    prims = mesh.get("primitives")
    if not isinstance(prims, list) or not prims:
        raise gltf.fail(f"meshes[{index}]", "a mesh needs a non-empty 'primitives' array")
    blocks: list[_Block] = []
    start: dict[str, int] = {}                       # shared attributes -> their block
    faces, face_mat = [], []
    for p, prim in enumerate(prims):
        where = f"meshes[{index}].primitives[{p}]"
        if not isinstance(prim, dict):
            raise gltf.fail(where, "must be an object")
        key = json.dumps([prim.get("attributes"), prim.get("targets")], sort_keys=True)
        if key not in start:
            start[key] = len(blocks)
            blocks.append(_block(gltf, prim, where))
            if len(blocks[-1].targets) != len(blocks[0].targets):
                raise gltf.fail(where, f"has {len(blocks[-1].targets)} morph targets, primitive 0 "
                                f"has {len(blocks[0].targets)}; they must be equal (3.7.2.2)")
        b = start[key]
        tris = _triangles(gltf, prim, len(blocks[b].positions), where)
        offset = sum(len(blk.positions) for blk in blocks[:b])
        faces.append(tris + offset)
        material = prim.get("material", -1)
        if material != -1:
            gltf.item("materials", material, f"{where}.material")
        face_mat.append(np.full(len(tris), material, dtype=np.int64))
    counts = [len(b.positions) for b in blocks]
    all_faces, all_mat = np.concatenate(faces).astype(np.int64), np.concatenate(face_mat)
    targets = np.stack([np.concatenate([b.targets[k] for b in blocks])
                        for k in range(len(blocks[0].targets))]) if blocks[0].targets else np.zeros((0, sum(counts), 3))
    joints = _stack([b.joints for b in blocks], counts, -1, 0)
    weights = _stack([b.weights for b in blocks], counts, -1, 0.0)
    return MeshData(np.concatenate([b.positions for b in blocks]), targets, all_faces,
                    None if joints is None else joints.astype(np.int64), weights,
                    _surface(gltf, all_faces, _stack([b.uv for b in blocks], counts, 2, 0.0), all_mat, mtllib))
