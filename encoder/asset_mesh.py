"""The Asset profile's MESH payload fields (docs/mesh.md 7.2.1): polygons, copies, texcoords, materials.

Given the :class:`~famc.encoder.layout.Layout` of an asset, :func:`coded_surface`
chooses how the polygons are coded — by default a free triangulation, order and
rotation plus ``polygon_diagonals( )`` (:func:`~famc.encoder.triangulate.diagonal_order`,
8.1.4.2), fans (:func:`~famc.encoder.mesh_order.order_polygons`, 8.1.4.1) where the
diagonals' rule cannot rebuild the polygons or where the fans cost less (both
priced by the counting sink) —, with copies whether the welded form
(welded_faces_flag 1, docs/copies.md 8.1.8: fans or diagonals over the welded
vertices) prices below it, permutes the per-corner and per-polygon attributes
with them, quantises the texture coordinates (:mod:`famc.encoder.texcoords`)
and returns the payload's fields.  The
decoder gives back the polygons in that order (with ``keep_face_order`` in the
input's order and first corners).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from famc.bitstream.materials import MaterialHeader
from famc.bitstream.surface import Polygons
from famc.encoder.config import EncoderConfig
from famc.encoder.layout import FaceOrders, Layout
from famc.encoder.mesh_order import MAX_PASSES, arrange, faces_cost, order_polygons
from famc.encoder.triangulate import RULES, diagonal_bits, diagonal_order, fan_rotation


#: Greedy passes of every form's face-order search before the forms are priced
#: (mesh_order.order_polygons' ``passes``); only the form chosen is searched on to the end.
#: Later passes gain 0.1-0.5 % of mesh_faces( ) (up to 6 % on one welded form of dance),
#: nearly alike across the forms, while a quads asset searches six of them (three rules of
#: the split diagonals, the split fans, the welded fans and diagonals): horse-gallop's took
#: 23 greedy passes of 0.09 s where the chosen form needs 3-7.
PRICING_PASSES = 1
#: The forms of :func:`_chosen`, in the order ties keep.
SPLIT_DIAGONALS, SPLIT_FANS, WELDED_FANS, WELDED_DIAGONALS = "split diagonals", "split fans", "welded fans", "welded diagonals"


def coded_surface(layout: Layout, cfg: EncoderConfig) -> tuple[np.ndarray, dict[str, Any]]:
    """The output triangles (T, 3) in coding order and the MeshPayload fields of ``layout``."""
    surface = layout.surface
    polygons = surface.polygons
    polygons_flag = not polygons.is_triangles()
    order, triangles, label, welded, seams = _chosen(layout, cfg, polygons_flag)
    fields: dict[str, Any] = {"polygons_flag": polygons_flag,
                              "polygon_diagonals_flag": label is not None,
                              "polygon_label": label,
                              "fan_start": order.fan_start if polygons_flag and label is None else None,
                              "vertex_copies_flag": layout.has_copies,
                              "num_output_vertices": layout.num_output_vertices,
                              "vertex_order_flag": layout.has_copies and layout.ordered,
                              "first": layout.first if layout.has_copies else None,
                              "welded_faces_flag": welded,
                              "seam_edges_flag": seams}
    coded = order.polygons(polygons)
    corners = order.corner_order(polygons)
    fields.update(_texcoord_fields(layout, coded, corners, cfg))
    fields.update(_material_fields(surface, order.order))
    return triangles, fields


def _chosen(layout: Layout, cfg: EncoderConfig,
            polygons_flag: bool) -> tuple[Any, np.ndarray, np.ndarray | None, bool, bool]:
    """``(order, output triangles, diagonals' label or None, welded_faces_flag, seam_edges_flag)``
    of the form coded.

    Every form's face order is searched for :data:`PRICING_PASSES` greedy passes and the
    forms are priced on those orders: the split form's diagonals or fans (:func:`_split_form`),
    then the welded forms against it (:func:`_welded_form`).  The chosen form's search then
    runs to its end (:func:`_searched_on`).  One choice per connectivity and grid, shared
    by the layout's other vertex order (kept in ``layout.connectivity``): the same triangles
    let vertex_order_choice renumber the model instead of fitting it again.
    """
    _candidates(layout, cfg)
    chosen = layout.connectivity.chosen
    key = (cfg.position_bits, polygons_flag)
    if key not in chosen:
        kind, form, price = _split_form(layout, cfg)
        kind, form, seams = _welded_form(layout, cfg, polygons_flag, kind, form, price)
        chosen[key] = (*_searched_on(layout, cfg, polygons_flag, kind, form), kind in (WELDED_FANS, WELDED_DIAGONALS),
                       seams)
    return chosen[key]


def _split_form(layout: Layout, cfg: EncoderConfig) -> tuple[str, tuple[Any, np.ndarray, np.ndarray | None], float | None]:
    """``(kind, (order, triangles, label or None), price)``: the polygons over the output vertices
    as the cheaper of their diagonals' triangulation and their fans, and its price (faces,
    diagonals, first frame; None where there was no choice to price).

    Fans are searched too (in a fixed order they code the same triangles and infer two
    corners of every continuing one; in free order a fan-friendly mesh may prefer them):
    both are priced by the counting sink.  The price includes the first frame, whose
    parallelograms run over the triangulation: a fan's long diagonals saved 46 B of faces
    and cost 547 B of first frame on the held-out chicken.
    """
    diagonals, fans = _candidates(layout, cfg)
    if diagonals is None:
        return SPLIT_FANS, (fans, fans.triangles, None), None
    V = layout.num_output_vertices
    fan_bits = faces_cost(fans.triangles, V, fans.fan_start) + _first_frame_bits(layout, fans.triangles, cfg)
    diagonal_total = layout.connectivity.diagonal_price        # _cheapest_diagonals' price of them
    if diagonal_total < fan_bits:
        return SPLIT_DIAGONALS, (diagonals[2], diagonals[0], diagonals[1]), diagonal_total
    return SPLIT_FANS, (fans, fans.triangles, None), fan_bits


def _searched_on(layout: Layout, cfg: EncoderConfig, polygons_flag: bool, kind: str,
                 form: tuple[Any, np.ndarray, np.ndarray | None]) -> tuple[Any, np.ndarray, np.ndarray | None]:
    """``form`` of ``kind`` with its face order searched to the end (all greedy passes; the
    searches of its first passes go on, mesh_order.order_polygons); ``form`` itself where the
    diagonals' rule cannot rebuild the polygons from the longer search's order."""
    keep = bool(cfg.keep_face_order)
    polygons = layout.surface.polygons
    if kind == SPLIT_FANS:
        fans = order_polygons(polygons, layout.num_output_vertices, keep_order=keep, polygons_flag=polygons_flag)
        return fans, fans.triangles, None
    if kind == SPLIT_DIAGONALS:
        got = diagonal_order(polygons, layout.num_output_vertices, layout.rest, keep,
                             rotation=layout.connectivity.rotation)
        return form if got is None else (got[2], got[0], got[1])
    over_welded, rank = _over_welded(layout)
    if kind == WELDED_FANS:
        welded = order_polygons(over_welded, layout.num_coded_vertices, keep_order=keep, polygons_flag=polygons_flag)
        fans = arrange(polygons, welded.order, welded.rotation)
        return fans, fans.triangles, None
    got = _welded_diagonals(layout, over_welded, rank, keep, layout.connectivity.rotation)
    return form if got is None else (got[3], got[1], got[2])


def _welded_form(layout: Layout, cfg: EncoderConfig, polygons_flag: bool, kind: str,
                 form: tuple[Any, np.ndarray, np.ndarray | None],
                 price: float | None) -> tuple[str, tuple[Any, np.ndarray, np.ndarray | None], bool]:
    """``(kind, (order, output triangles, diagonals' label or None), seam_edges_flag)`` of the
    cheapest of the split form chosen (``kind``, ``form``; ``price``: its faces, diagonals and
    first frame, None: not priced yet) and the welded forms (welded_faces_flag 1, docs/copies.md
    8.1.8), each with its copies as vertex_copies( ) + corner_copies( ) or, where the numbering
    allows it, as seam_edges( ) (8.1.9).

    The welded form orders the polygons over the welded vertices (the groups numbered by their
    first member in output order, what its mesh_faces( ) indexes) and codes them as fans or, with
    polygons, as a free triangulation plus polygon_diagonals( ) over the rebuilt output
    triangles (8.1.4.2).  Every form is priced by the counting sinks from the block's initial
    states (each structure has its own contexts, so that is what the block charges): the faces,
    the diagonals, the copies in their form, the first frame over the triangles in their order
    and corner_texcoords( ) over the corners in their order.  Ties keep the earlier of split,
    welded fans, welded diagonals, and the two copies' structures before seam_edges( ).
    """
    if not layout.has_copies or not cfg.welded_faces:
        return kind, form, False
    from famc.bitstream.copies import count_copies
    from famc.bitstream.corner_copies import count_welded_copies
    from famc.bitstream.diagonals import count_diagonals, initial_states
    V, Vout = layout.num_coded_vertices, layout.num_output_vertices
    welded, fans, diagonal = _welded_orders(layout, cfg)
    order, triangles, label = form
    if price is None:
        price = (faces_cost(triangles, Vout, order.fan_start if polygons_flag else None)
                 + _first_frame_bits(layout, triangles, cfg))
    best = price + count_copies(initial_states(), triangles, layout.first) + _texcoord_bits(layout, order, cfg)
    seams = False
    shared = count_welded_copies(initial_states(), layout.first)    # both welded forms' groups
    fan = fans.fan_start if polygons_flag else None
    common = (faces_cost(welded.triangles, V, fan) + _first_frame_bits(layout, fans.triangles, cfg)
              + _texcoord_bits(layout, fans, cfg))
    weld, with_seams = _copies_bits(layout, cfg, shared, welded.triangles, fans.triangles, fan)
    if common + weld < best:
        kind, form, best, seams = WELDED_FANS, (fans, fans.triangles, None), common + weld, with_seams
    if polygons_flag and diagonal is not None and cfg.welded_choice == "full":
        w, out, lab, coded = diagonal
        common = (faces_cost(w, V) + count_diagonals(initial_states(), out, lab, Vout)
                  + _first_frame_bits(layout, out, cfg) + _texcoord_bits(layout, coded, cfg))
        weld, with_seams = _copies_bits(layout, cfg, shared, w, out, None)
        if common + weld < best:
            kind, form, seams = WELDED_DIAGONALS, (coded, out, lab), with_seams
    return kind, form, seams


def _copies_bits(layout: Layout, cfg: EncoderConfig, shared: float, welded: np.ndarray, out: np.ndarray,
                 fan: np.ndarray | None) -> tuple[float, bool]:
    """``(bits, seam_edges_flag)`` of the welded form's copies over the welded triangles ``welded``
    (output triangles ``out``): welded_vertex_copies( ) (``shared``: its bits, the same for every
    welded form) + corner_copies( ), or seam_edges( ) when it codes them and costs less
    (``cfg.seam_edges``, with the full welded choice)."""
    from famc.bitstream.corner_copies import count_corner_copies
    from famc.bitstream.diagonals import initial_states
    from famc.bitstream.seams import count_seams, groups_follow_heads
    bits = shared + count_corner_copies(initial_states(), welded, out, layout.first, fan)
    if not (cfg.seam_edges and cfg.welded_choice == "full" and groups_follow_heads(layout.first)):
        return bits, False
    try:
        seam_bits = count_seams(initial_states(), welded, out, layout.first)
    except ValueError:                 # a copy no corner uses, or one wedge with several copies
        return bits, False
    return (seam_bits, True) if seam_bits < bits else (bits, False)


def _over_welded(layout: Layout) -> tuple[Polygons, np.ndarray]:
    """The polygons over the welded vertices (each group numbered by its first member in output
    order, what the welded form's mesh_faces( ) indexes) and that numbering of every vertex."""
    from famc.bitstream.copies import coded_index
    polygons = layout.surface.polygons
    rank = coded_index(layout.first)
    return Polygons(polygons.offsets, rank[polygons.corners]), rank


def _welded_orders(layout: Layout, cfg: EncoderConfig) -> tuple[Any, Any, Any]:
    """(fans of the welded polygons, the same order of the output polygons, the welded
    diagonals' form (:func:`_welded_diagonals`) or None), their searches' first
    :data:`PRICING_PASSES` passes: searched once per layout and settings (kept in
    ``layout.connectivity``, shared with the layout's other vertex order)."""
    keep_order = cfg.keep_face_order
    _candidates(layout, cfg)
    if layout.connectivity.welded is not None:
        return layout.connectivity.welded
    polygons = layout.surface.polygons
    over_welded, rank = _over_welded(layout)
    welded = order_polygons(over_welded, layout.num_coded_vertices, keep_order=keep_order,
                            polygons_flag=not polygons.is_triangles(), passes=PRICING_PASSES)
    diagonal = None if polygons.is_triangles() else \
        _welded_diagonals(layout, over_welded, rank, keep_order, layout.connectivity.rotation, PRICING_PASSES)
    result = (welded, arrange(polygons, welded.order, welded.rotation), diagonal)
    layout.connectivity = replace(layout.connectivity, welded=result)
    return result


def _welded_diagonals(layout: Layout, over_welded: Polygons, rank: np.ndarray, keep_order: bool,
                      rotation: np.ndarray | None, passes: int = MAX_PASSES) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any] | None:
    """``(welded triangles, output triangles, label, order)`` of the welded form with
    polygon_diagonals( ): the polygons triangulated from the split form's fan corners
    ``rotation`` (the rule its price chose; None: the shorter diagonals), the order searched
    over the welded vertices,
    every corner then the polygon's own output vertex, the diagonals coded over those output
    triangles (8.1.4.2); None if a polygon has two corners on one welded vertex or the rule
    rebuilds other polygons from the output triangles (the fans are then the welded form).
    ``passes``: of the order's search (mesh_order.order_polygons)."""
    from famc.bitstream.diagonals import canonical_labels, polygons_of
    from famc.encoder.mesh_order import PolygonOrder
    polygons = layout.surface.polygons
    V, Vout = layout.num_coded_vertices, layout.num_output_vertices
    heads = np.flatnonzero(layout.first == np.arange(Vout))
    rest = None if layout.rest is None else layout.rest[heads]      # group g's head is heads[g]
    # The split form's triangulation itself: the same polygons, corner for corner, over the
    # welded vertices (not its rule run again).
    found = diagonal_order(over_welded, V, rest, keep_order, rotation=rotation, passes=passes)
    if found is None:
        return None
    welded, label = found[0], found[1]
    # The input corner of every welded triangle corner: polygon label[t]'s corner on that vertex.
    key = np.repeat(np.arange(polygons.count), polygons.degrees) * V + over_welded.corners
    by_key = np.argsort(key, kind="stable")
    sorted_key = key[by_key]
    if np.any(sorted_key[1:] == sorted_key[:-1]):
        return None
    corner = by_key[np.searchsorted(sorted_key, label[:, None] * V + welded)]
    out = np.ascontiguousarray(polygons.corners[corner])
    src, rep = polygons_of(out, label, Vout, values=corner)
    T = out.shape[0]
    if src.count != polygons.count or not np.array_equal(rep, canonical_labels(label)):
        return None
    order = label[np.flatnonzero(rep == np.arange(T))]
    rotation = src.corners[src.offsets[:-1]] - polygons.offsets[order]
    if np.any((rotation < 0) | (rotation >= polygons.degrees[order])):
        return None
    coded = PolygonOrder(out, np.ones(T, dtype=bool), order, rotation)
    if not np.array_equal(coded.corner_order(polygons), src.corners):
        return None
    return welded, out, label, coded


def _candidates(layout: Layout, cfg: EncoderConfig) -> tuple[Any, Any]:
    """The diagonals' and the fans' orders of ``layout``'s polygons (over the output vertices,
    so the same for either coded vertex order: kept in ``layout.connectivity`` for the other),
    their searches' first :data:`PRICING_PASSES` passes."""
    keep_order = bool(cfg.keep_face_order)
    key = (keep_order, cfg.position_bits)
    found = layout.connectivity
    if found is not None and (found.keep_face_order, found.position_bits) == key:
        return found.diagonals, found.fans
    polygons = layout.surface.polygons
    polygons_flag = not polygons.is_triangles()
    diagonals, rotation, price = None, None, None
    if polygons_flag:
        diagonals, rotation, price = _cheapest_diagonals(layout, keep_order, cfg)
    fans = order_polygons(polygons, layout.num_output_vertices, keep_order=keep_order,
                          polygons_flag=polygons_flag, passes=PRICING_PASSES)
    layout.connectivity = FaceOrders(*key, diagonals, fans, rotation, price)
    return diagonals, fans


def _cheapest_diagonals(layout: Layout, keep_order: bool, cfg: EncoderConfig) -> tuple[Any, np.ndarray | None, float]:
    """(diagonal_order( ), its fans' corners, that price) of the quads' triangulation rule (encoder.triangulate.RULES: the shorter
    diagonals, made regular over the welded vertices, annealed) whose mesh_faces( ),
    polygon_diagonals( ) and mesh_first_frame( ) (at ``cfg``'s grid) price least; ties: the earlier
    rule.  The rules guess the source mesh's diagonals (their misses cost dance faces, first
    frame and residuals, experiments/quad20_substitution.py); the price keeps a rule from
    an irregular mesh whose source they do not find.  keep_face_order: the shorter diagonals
    (the fans start at the input's first corners)."""
    V = layout.num_output_vertices
    quads = bool(np.any(layout.surface.polygons.degrees == 4))
    # With texture coordinates the shorter diagonals only: the rules' price leaves out
    # corner_texcoords( ), and a split form made cheaper in what it prices flipped the form
    # choice the wrong way before that choice priced the texcoords (tests/test_copies_welded.py's
    # asset: 2634 B welded against 2566 B split); the rules were measured without UVs only.
    uvs = layout.surface.texcoords is not None
    rules = RULES if quads and not keep_order and not uvs and layout.rest is not None else RULES[:1]
    polygons = layout.surface.polygons
    best, best_rotation, best_bits = None, None, np.inf
    for rule in rules:
        rotation = fan_rotation(polygons, layout.rest, keep_order, layout.first, rule)
        got = diagonal_order(polygons, V, layout.rest, keep_order, rotation=rotation, passes=PRICING_PASSES)
        if got is None:
            continue
        bits = diagonal_bits(got[0], got[1], V) + _first_frame_bits(layout, got[0], cfg)
        if bits < best_bits:
            best, best_rotation, best_bits = got, rotation, bits
    return best, best_rotation, best_bits


def _first_frame_bits(layout: Layout, triangles: np.ndarray, cfg: EncoderConfig) -> float:
    """Bits of mesh_first_frame( ) (the block's initial states) predicted over ``triangles`` welded (8.1.2)."""
    from famc.bitstream import mesh_kernels as mk
    from famc.bitstream.diagonals import initial_states
    from famc.bitstream.mesh import count_first_frame
    from famc.encoder.geometry import quantise_first_frame
    bits = cfg.position_bits
    if layout.rest is None or bits is None:          # no geometry to price (the caller's plan)
        return 0.0
    _, _, q1 = quantise_first_frame(layout.rest[layout.kept], bits)
    recipe = mk.prediction_recipe(layout.welded(triangles), layout.num_coded_vertices)
    # From the initialised states, as every other price here (the raw preCtxState values
    # read as states made a different start for this one structure).
    return count_first_frame(initial_states(), q1, recipe, bits)


def _texcoord_bits(layout: Layout, order: Any, cfg: EncoderConfig) -> float:
    """Bits of corner_texcoords( ) (fresh states) with the polygons coded in ``order`` (8.1.6): the
    forms order the corners differently, and the texcoords predict along them."""
    if (cfg.welded_choice != "full" or layout.surface.texcoords is None or layout.rest is None
            or cfg.position_bits is None):
        return 0.0
    from famc.bitstream.diagonals import initial_states
    from famc.bitstream.texcoords import count_corner_texcoords
    from famc.encoder.geometry import quantise_first_frame
    polygons = layout.surface.polygons
    coded = order.polygons(polygons)
    fields = _texcoord_fields(layout, coded, order.corner_order(polygons), cfg)
    _, _, q1 = quantise_first_frame(layout.rest[layout.kept], cfg.position_bits)
    return count_corner_texcoords(initial_states(), coded, layout.coded_index, q1,
                                  fields["texcoord_header"].texcoord_bits, fields["texcoords"])


def _texcoord_fields(layout: Layout, coded: Polygons, corners: np.ndarray,
                     cfg: EncoderConfig) -> dict[str, Any]:
    """texcoords_flag, texcoord_header( ) and corner_texcoords( )'s value, corners in coding order."""
    surface = layout.surface
    if surface.texcoords is None:
        return {"texcoords_flag": False}
    from famc.encoder.texcoords import quantise_texcoords
    precision = cfg.texcoord_precision if cfg.texcoord_precision > 0 else None
    q = quantise_texcoords(surface.texcoords, surface.corner_texcoords[corners], precision=precision,
                           lossless=cfg.texcoord_precision == 0)
    return {"texcoords_flag": True, "texcoord_header": q.header, "texcoords": q.value}


def _material_fields(surface: Any, order: np.ndarray) -> dict[str, Any]:
    """materials_flag, material_header( ) and face_materials( )'s value, polygons in coding order."""
    if surface.face_materials is None:
        return {"materials_flag": False}
    header = MaterialHeader.from_names(surface.materials, surface.mtllib)
    coded = np.asarray(surface.face_materials, dtype=np.int64)[order]
    return {"materials_flag": True, "material_header": header,
            "face_materials": materials_to_wire(coded, header.num_materials)}


def materials_to_wire(face_materials: np.ndarray, num_materials: int) -> np.ndarray:
    """Surface's per-polygon materials (−1: none) as coded in face_materials( ) (M: none; the
    decoder's inverse is famc.bitstream.materials.from_wire)."""
    f = np.asarray(face_materials, dtype=np.int64)
    return np.where(f < 0, int(num_materials), f)


__all__ = ["coded_surface", "materials_to_wire"]
