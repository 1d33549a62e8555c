"""The Asset profile's surface in famc's GLB: UV-split vertices, TEXCOORD_0, one primitive per material.

glTF has one set of attributes per vertex ("Meshes": every attribute
accessor has the vertex count), where OBJ and famc have a texture
coordinate per polygon *corner*.  So a vertex whose corners have different
UVs (a UV seam) becomes one glTF vertex per distinct UV: the GLB may have
more vertices than the stream (``source`` maps each glTF vertex to the
stream's vertex, sorted, every stream vertex at least once; a vertex no
corner uses keeps the UV (0, 0)).  Positions and morph targets are the
stream vertex's, copied (:func:`split_chunk`), so split vertices move
together and the quantised error bound holds for each.

``TEXCOORD_0`` is ``(u, 1 - v)`` in float32: glTF puts the UV origin at the
top-left corner of the image, OBJ at the bottom-left ("Meshes", texture
coordinates; what Blender's and other exporters do).  ``u`` is exact; ``1 - v``
is the float32 subtraction, exact for every ``v`` in [0.5, 2] and within
half a float32 ulp of 1 (2^-24) elsewhere.

Polygons are drawn as their fan triangles (8.1.4); the triangles of each
material form one primitive (faces without a material first, with glTF's
default material), all primitives sharing the chunk's POSITION, TEXCOORD_0
and morph targets.  Materials are named as in the OBJ, with no textures
and ``metallicFactor`` 0 (glTF's default of 1 renders an untextured
material as black metal in most viewers).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.decoder.formats.gltf_quant import Chunk, Target

__all__ = ["Layout", "layout", "split_chunk", "materials_json"]


@dataclass
class Layout:
    """The glTF vertices and primitives of a surface over ``V`` stream vertices."""
    source: np.ndarray                          # (V',) stream vertex of each glTF vertex, non-decreasing
    texcoords: np.ndarray | None                # (V', 2) float32 TEXCOORD_0, or None
    primitives: list[tuple[int, np.ndarray]]    # (material or -1, (t, 3) glTF vertex indices)

    @property
    def is_split(self) -> bool:
        return self.source.size != 0 and not np.array_equal(self.source, np.arange(self.source.size))


def _vertices(surface: Surface, n_vertices: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(source, TEXCOORD_0, glTF vertex of each corner): one glTF vertex per (vertex, distinct UV)."""
    corners = np.asarray(surface.polygons.corners, dtype=np.int64)
    if surface.texcoords is None:
        return np.arange(n_vertices), None, corners
    uv = np.ascontiguousarray(surface.texcoords, dtype=np.float32)
    # Equal UVs (as bits) under different vt indices are one UV: no needless split.
    bits, canon = np.unique(uv.view(np.uint64).ravel(), return_inverse=True)
    M = bits.size + 1                           # M - 1: "no corner", the UV (0, 0)
    keys = corners * M + canon[np.asarray(surface.corner_texcoords, dtype=np.int64)]
    unused = np.setdiff1d(np.arange(n_vertices), corners)
    table = np.unique(np.concatenate([keys, unused * M + M - 1]))
    source, which = table // M, table % M
    values = np.concatenate([bits, np.zeros(1, np.uint64)]).view(np.float32).reshape(-1, 2)[which]
    values[:, 1] = np.float32(1) - values[:, 1]
    return source, values, np.searchsorted(table, keys)


def layout(surface: Surface, n_vertices: int) -> Layout:
    """The glTF vertices, TEXCOORD_0 and per-material triangle lists of ``surface``."""
    source, texcoords, gltf_corner = _vertices(surface, n_vertices)
    p = surface.polygons
    # Fans over corner positions, so that each triangle corner finds its glTF vertex.
    fans = Polygons(np.asarray(p.offsets, dtype=np.int64), np.arange(p.corners.shape[0])).fans()[0]
    tris = gltf_corner[fans]
    if surface.face_materials is None:
        return Layout(source, texcoords, [(-1, tris)])
    per_tri = np.repeat(np.asarray(surface.face_materials, dtype=np.int64), p.degrees - 2)
    return Layout(source, texcoords, [(int(m), tris[per_tri == m]) for m in np.unique(per_tri).tolist()])


def _split_target(t: Target, source: np.ndarray, starts: np.ndarray) -> Target:
    if t.indices is None:
        return replace(t, values=t.values[source])
    # Sparse: every glTF copy of a listed vertex, in order (source is sorted).
    lo, hi = starts[t.indices], starts[t.indices.astype(np.int64) + 1]
    n = hi - lo
    rows = np.repeat(lo - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))
    return replace(t, values=np.repeat(t.values, n, axis=0), indices=rows.astype(np.uint32))


def split_chunk(chunk: Chunk, source: np.ndarray) -> Chunk:
    """``chunk`` over the glTF vertices: base and targets of the stream vertex each one copies."""
    starts = np.searchsorted(source, np.arange(len(chunk.base) + 1))
    return replace(chunk, base=chunk.base[source],
                   targets=[_split_target(t, source, starts) for t in chunk.targets])


def materials_json(names: list[str]) -> list[dict]:
    """glTF materials named as in the OBJ: untextured, non-metallic (see the module docstring)."""
    return [{"name": n, "pbrMetallicRoughness": {"metallicFactor": 0.0}} for n in names]
