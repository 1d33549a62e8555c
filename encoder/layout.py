"""What the stream must give back, and the welded mesh the codec works on (issue 11, docs/copies.md).

An exporter's asset has *output* vertices (in its order, seam copies
included), polygons over them and per-corner attributes.  The codec predicts
and codes the *welded* vertices only — one per group of vertices that
coincide in every frame — so seams cost neither bits nor time and decode
bit-identical.  :func:`plan` finds the groups and says whether the stream
needs the Asset profile (docs/bitstream.md 10.1); :class:`Layout` maps
between the two vertex sets.

Coded vertex order is, with ``order`` (``vertex_order_flag`` 1), the
breadth-first traversal of the welded polygon edges
(:func:`famc.bitstream.vertex_order.ordered_index`, docs/copies.md 8.1.5.1),
else output order restricted to each group's first member; either is what
the decoder derives after ``vertex_copies( )`` (8.1.5).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.bitstream.vertex_order import ordered_index
from famc.encoder.welding import coincident_groups


@dataclass(frozen=True)
class FaceOrders:
    """The polygons' coding orders that :mod:`famc.encoder.asset_mesh` searches for a layout.

    The split ones run over the output vertices and the welded ones over the welded
    vertices, so neither depends on the coded vertex order: the layout's other
    vertex order reuses them.  They depend on the face order kept and, through the
    first frame's price of the quads' triangulations, on the grid: a layout coded at
    another grid (rate control) searches them again.
    """
    keep_face_order: bool      # the settings they were searched with: the face order kept,
    position_bits: int | None  # and the first-frame grid the triangulations were priced on
    diagonals: Any             # triangulate.diagonal_order( ) of the cheapest rule, or None
    fans: Any                  # mesh_order.PolygonOrder of the fans
    #: (P,) the fans' corners of ``diagonals``' triangulation (triangulate.fan_rotation of the
    #: cheapest rule; the welded diagonals' form triangulates from them), or None
    rotation: np.ndarray | None = None
    #: mesh_faces( ) + polygon_diagonals( ) + mesh_first_frame( ) bits of ``diagonals``, the
    #: price the rule was chosen by (and the split form's choice reuses), or None
    diagonal_price: float | None = None
    #: asset_mesh._welded_orders( ): (welded fans, their order over the output vertices,
    #: the welded diagonals' form or None); None until searched.
    welded: tuple | None = None
    #: asset_mesh._chosen( ) by (position_bits, polygons_flag): the form coded, its search run
    #: to the end (the orders above are their searches' first passes).
    chosen: dict = field(default_factory=dict)


@dataclass
class Layout:
    """The output side of an asset and its welded, coded side."""
    num_output_vertices: int
    first: np.ndarray          # (Vout,) the first output vertex of each vertex's group
    kept: np.ndarray           # (V,) output index of every coded vertex (the groups' first members)
    coded_index: np.ndarray    # (Vout,) coded vertex of every output vertex
    surface: Surface           # polygons over the output vertices, texcoords, materials
    #: (Vout, 3) the first frame of the output vertices: what the polygons' triangulation is
    #: chosen by (encoder.triangulate); None: by the connectivity only.
    rest: np.ndarray | None = None
    #: vertex_order_flag (8.1.5.1): the coded vertices in traversal order, not output order.
    ordered: bool = False
    #: encoder.asset_mesh's coding orders of the polygons, searched once and shared by the
    #: layout's other vertex order.
    connectivity: FaceOrders | None = field(default=None, repr=False, compare=False)

    @property
    def num_coded_vertices(self) -> int:
        return int(self.kept.size)

    @property
    def has_copies(self) -> bool:
        return self.num_coded_vertices < self.num_output_vertices

    @property
    def has_polygons(self) -> bool:
        return not self.surface.polygons.is_triangles()

    @property
    def needs_asset_profile(self) -> bool:
        """Anything beyond one triangle list over distinct vertices (what Main codes)."""
        return self.has_copies or not self.surface.is_plain()

    def expand(self, coded: np.ndarray) -> np.ndarray:
        """Per-vertex values ``(..., V, k)`` of the coded vertices as ``(..., Vout, k)`` (8.6)."""
        return coded[..., self.coded_index, :]

    def welded(self, triangles: np.ndarray) -> np.ndarray:
        """Triangles over output vertices as triangles over coded vertices."""
        return self.coded_index[np.asarray(triangles, dtype=np.int64)]


def plan(frames: np.ndarray, faces: np.ndarray, surface: Surface | None, weld: bool = True,
         tolerance: float = 0.0, order: bool = True) -> Layout:
    """The layout of ``frames`` (F, Vout, 3) over ``faces`` (T, 3) (the fans of ``surface``'s polygons).

    With ``weld``, vertices equal in every frame (or within ``tolerance`` of each
    other in every frame, transitively) are coded once.
    """
    Vout = int(frames.shape[1])
    if surface is None:
        surface = Surface(Polygons.from_triangles(faces))
    first = coincident_groups(frames, tolerance) if weld else np.arange(Vout, dtype=np.int64)
    heads = np.flatnonzero(first == np.arange(Vout))
    ordered = order and heads.size < Vout
    if ordered:
        index = ordered_index(first, surface.polygons)
    else:
        rank = np.full(Vout, -1, dtype=np.int64)
        rank[heads] = np.arange(heads.size)
        index = rank[first]
    kept = np.empty_like(heads)
    kept[index[heads]] = heads
    return Layout(Vout, first, kept, index, surface, np.asarray(frames[0], dtype=np.float64), ordered)


__all__ = ["Layout", "plan"]
