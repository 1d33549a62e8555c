"""The asset's static surface beyond triangles: polygons, texture coordinates, materials.

What the MESH unit of the Asset profile (docs/mesh.md 7.2, 8.1) carries besides
the triangles the codec predicts with, and what ``famc-decode`` writes back:

* :class:`Polygons` — the faces as the input had them (quads, n-gons), in CSR
  form over the *output* vertices.  Their triangles are the fans of 8.1.4:
  polygon (c0, c1, ..., c(d-1)) is the triangles (c0, ck, ck+1), k = 1..d-2,
  in that order, the first one flagged as starting the polygon;
* :class:`Surface` — polygons plus optional per-corner texture coordinates
  (an indexed list, as OBJ ``vt`` and glTF ``TEXCOORD_0`` after de-indexing)
  and optional material groups (OBJ ``usemtl`` names per polygon, ``mtllib``).

Both encoder and decoder use these types, so they live in the normative
package; the fan rule is normative (the decoder rebuilds polygons with it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from famc.bitstream.errors import BitstreamError


@dataclass
class Polygons:
    """P polygons: polygon p is ``corners[offsets[p]:offsets[p + 1]]`` (vertex indices), d >= 3."""
    offsets: np.ndarray     # (P + 1,) int64, offsets[0] = 0, strictly increasing by >= 3
    corners: np.ndarray     # (C,) int64 vertex index of every corner, C = offsets[-1]

    @property
    def count(self) -> int:
        return int(self.offsets.shape[0] - 1)

    @property
    def degrees(self) -> np.ndarray:
        """(P,) corners per polygon."""
        return np.diff(self.offsets)

    @property
    def num_triangles(self) -> int:
        """Triangles of the fans (8.1.4): sum of d - 2."""
        return int(self.corners.shape[0] - 2 * self.count)

    def is_triangles(self) -> bool:
        return bool(np.all(self.degrees == 3))

    @classmethod
    def from_triangles(cls, faces: np.ndarray) -> "Polygons":
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        return cls(np.arange(0, 3 * faces.shape[0] + 1, 3, dtype=np.int64), faces.reshape(-1).copy())

    @classmethod
    def from_lists(cls, polygons: list[list[int]]) -> "Polygons":
        sizes = np.array([len(p) for p in polygons], dtype=np.int64)
        offsets = np.zeros(sizes.size + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        corners = np.fromiter((v for p in polygons for v in p), dtype=np.int64, count=int(offsets[-1]))
        return cls(offsets, corners)

    def to_lists(self) -> list[list[int]]:
        c = self.corners.tolist()
        o = self.offsets.tolist()
        return [c[o[p]:o[p + 1]] for p in range(self.count)]

    def fans(self) -> tuple[np.ndarray, np.ndarray]:
        """8.1.4: the fan triangles (T, 3) and ``fan_start`` (T,) bool (True: a polygon's first)."""
        d = self.degrees
        tri_per = d - 2
        T = int(tri_per.sum())
        poly = np.repeat(np.arange(self.count), tri_per)
        first = np.zeros(self.count + 1, dtype=np.int64)
        np.cumsum(tri_per, out=first[1:])
        k = np.arange(T) - first[poly] + 1                  # 1 .. d-2 within the polygon
        base = self.offsets[poly]
        tris = np.stack([self.corners[base], self.corners[base + k], self.corners[base + k + 1]], axis=1)
        start = k == 1
        return tris, start

    @classmethod
    def from_fans(cls, triangles: np.ndarray, fan_start: np.ndarray) -> "Polygons":
        """8.1.4 inverse: polygons from fan triangles and their start flags.

        Triangle t with ``fan_start[t]`` False continues the polygon of t - 1: it
        is (c0, c(k), c(k+1)) where (c0, c(k)) are corners 0 and 2 of t - 1.  The
        caller (the faces walk) guarantees that; it is not re-checked here except
        for the first triangle, which must start a polygon.
        """
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        start = np.asarray(fan_start, dtype=bool)
        if tris.shape[0] and not start[0]:
            raise BitstreamError("the first triangle does not start a polygon", element="face_fan_flag",
                                 value=1, allowed="0 for the first triangle")
        starts = np.flatnonzero(start)
        P = starts.size
        T = tris.shape[0]
        tri_per = np.diff(np.append(starts, T))
        offsets = np.zeros(P + 1, dtype=np.int64)
        np.cumsum(tri_per + 2, out=offsets[1:])
        corners = np.empty(int(offsets[-1]), dtype=np.int64)
        # Each polygon: corners 0, 1, 2 of its first triangle, then corner 2 of each further one.
        corners[offsets[:-1]] = tris[starts, 0]
        corners[offsets[:-1] + 1] = tris[starts, 1]
        poly = np.cumsum(start) - 1
        k = np.arange(T) - starts[poly]                     # 0 .. d-3 within the polygon
        corners[offsets[poly] + 2 + k] = tris[:, 2]
        return cls(offsets, corners)


@dataclass
class Surface:
    """Polygons and the static per-corner and per-polygon attributes of an asset.

    ``texcoords`` (N, 2) float32 with ``corner_texcoords`` (C,) int64 indices into
    it (one per polygon corner, in ``polygons.corners`` order); ``materials``
    the names, ``face_materials`` (P,) int64 an index into them or -1 (no
    material, e.g. OBJ faces before any ``usemtl``); ``mtllib`` the material
    library the OBJ named, if any.
    """
    polygons: Polygons
    texcoords: np.ndarray | None = None
    corner_texcoords: np.ndarray | None = None
    materials: list[str] = field(default_factory=list)
    face_materials: np.ndarray | None = None
    mtllib: str | None = None

    @property
    def has_texcoords(self) -> bool:
        return self.texcoords is not None

    @property
    def has_materials(self) -> bool:
        return self.face_materials is not None

    def is_plain(self) -> bool:
        """Triangles only, nothing else: what the Main profile codes."""
        return self.polygons.is_triangles() and not self.has_texcoords and not self.has_materials


__all__ = ["Polygons", "Surface"]
