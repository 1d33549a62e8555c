"""The polygons coded as free triangles plus their diagonals (docs/mesh.md 8.1.4.2; non-normative).

With polygon_diagonals_flag the encoder chooses every polygon's triangulation
and codes the triangles in any order and rotation, like a triangle mesh;
``polygon_diagonals( )`` then joins them back.  This module

* triangulates the polygons (:func:`triangulate`): a quad by its shorter
  diagonal in the first frame — an exporter's quads are mostly triangle pairs
  of a source mesh, and that choice comes close to the source's cost
  (horse-gallop at 300 charts: 7.2 bits a triangle, 9.0 with the other
  diagonal, 6.5 with the source's own; ``experiments/polygon_diagonals.py``) —,
  a larger polygon as the fan of its corner with the shortest diagonals;
* orders the triangles as :func:`famc.encoder.mesh_order.order_polygons` does
  triangles (or keeps the input order, each polygon from its first corner);
* reads off, with the normative walk itself, which polygons the decoder will
  rebuild and in what order and rotation (:func:`diagonal_order`), so that the
  per-corner and per-polygon attributes follow them.  None if the rule of
  8.1.4.2 rebuilds other polygons (a partner beyond the MAX_WALK most recent
  corners of a vertex, say): the caller then codes fans.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from famc.bitstream.diagonals import canonical_labels, count_diagonals, initial_states, polygons_of
from famc.bitstream.surface import Polygons
from famc.encoder.mesh_order import MAX_ROTATED_DEGREE, PolygonOrder, faces_cost, order_polygons


@dataclass(frozen=True)
class Triangulation:
    """T triangles of the polygons: ``corner[t, j]`` the input corner (index into
    ``polygons.corners``) of corner j of triangle t, ``polygon[t]`` its polygon."""
    corner: np.ndarray     # (T, 3) int64
    polygon: np.ndarray    # (T,) int64


def _fan_rotation(polygons: Polygons, rest: np.ndarray | None, keep_first: bool) -> np.ndarray:
    """(P,) the corner each polygon's fan starts from: the one whose diagonals are shortest in
    ``rest`` (0 if ``keep_first``, without positions, for triangles and beyond
    MAX_ROTATED_DEGREE corners)."""
    P = polygons.count
    d = polygons.degrees
    rotation = np.zeros(P, dtype=np.int64)
    if keep_first or rest is None:
        return rotation
    x = rest[polygons.corners]
    for r in np.unique(d[(d > 3) & (d <= MAX_ROTATED_DEGREE)]):     # larger: d² lengths, fan from 0
        sel = np.flatnonzero(d == r)
        pts = x[polygons.offsets[sel][:, None] + np.arange(r)]            # (n, r, 3)
        # Fan from corner s: diagonals s - (s + 2 .. s + r - 2).
        lengths = np.zeros((sel.size, r))
        for s in range(r):
            others = (s + np.arange(2, r - 1)) % r
            lengths[:, s] = np.linalg.norm(pts[:, others] - pts[:, s:s + 1], axis=2).sum(axis=1)
        rotation[sel] = np.argmin(lengths, axis=1)
    return rotation


def triangulate(polygons: Polygons, rest: np.ndarray | None = None, keep_first: bool = False) -> Triangulation:
    """The fans of the polygons from the corners :func:`_fan_rotation` chooses, in polygon order."""
    d = polygons.degrees
    rot = _fan_rotation(polygons, rest, keep_first)
    tri_per = d - 2
    poly = np.repeat(np.arange(polygons.count), tri_per)
    first = np.zeros(polygons.count + 1, dtype=np.int64)
    np.cumsum(tri_per, out=first[1:])
    k = np.arange(int(first[-1])) - first[poly] + 1
    base, dd, r = polygons.offsets[poly], d[poly], rot[poly]
    corner = np.stack([base + r % dd, base + (r + k) % dd, base + (r + k + 1) % dd], axis=1)
    return Triangulation(corner.astype(np.int64), poly.astype(np.int64))


def diagonal_order(polygons: Polygons, num_vertices: int, rest: np.ndarray | None = None,
                   keep_order: bool = False) -> tuple[np.ndarray, np.ndarray, PolygonOrder] | None:
    """``(triangles, label, order)`` of polygon_diagonals_flag 1: the triangles in coding order,
    each one's polygon label, and the polygons' order and rotation as the decoder rebuilds
    them; None if the diagonals' rule cannot rebuild these polygons (see the module doc)."""
    tri = triangulate(polygons, rest, keep_first=keep_order)
    faces = polygons.corners[tri.corner]
    pick = order_polygons(Polygons.from_triangles(faces), num_vertices, keep_order=keep_order,
                          polygons_flag=False)
    q = np.arange(3)[None, :]
    corner = tri.corner[pick.order[:, None], (pick.rotation[:, None] + q) % 3]     # (T, 3) input corners
    triangles = np.ascontiguousarray(polygons.corners[corner])
    label = tri.polygon[pick.order]
    rebuilt, rep = polygons_of(triangles, label, num_vertices)
    # The input corner of every rebuilt corner: the same walk, its lists read through ``corner``.
    src_lists = polygons_of(triangles, label, num_vertices, values=corner)[0]
    if src_lists.count != polygons.count:
        return None
    T = triangles.shape[0]
    if not np.array_equal(rep, canonical_labels(label)):
        return None
    offsets, src = src_lists.offsets, src_lists.corners
    order = label[np.flatnonzero(rep == np.arange(T))]
    rotation = src[offsets[:-1]] - polygons.offsets[order]
    if np.any((rotation < 0) | (rotation >= polygons.degrees[order])):
        return None
    coded = PolygonOrder(triangles, np.ones(T, dtype=bool), order, rotation)
    if not (np.array_equal(coded.corner_order(polygons), src)
            and np.array_equal(rebuilt.corners, polygons.corners[src])):
        return None
    return triangles, label, coded


def diagonal_bits(triangles: np.ndarray, label: np.ndarray, num_vertices: int) -> float:
    """Bits of mesh_faces( ) and polygon_diagonals( ) for polygon_diagonals_flag 1 (fresh states)."""
    return faces_cost(triangles, num_vertices) + count_diagonals(initial_states(), triangles, label, num_vertices)


__all__ = ["Triangulation", "triangulate", "diagonal_order", "diagonal_bits"]
