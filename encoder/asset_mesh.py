"""The Asset profile's MESH payload fields (docs/mesh.md 7.2.1): polygons, copies, texcoords, materials.

Given the :class:`~famc.encoder.layout.Layout` of an asset, :func:`coded_surface`
chooses how the polygons are coded — by default a free triangulation, order and
rotation plus ``polygon_diagonals( )`` (:func:`~famc.encoder.triangulate.diagonal_order`,
8.1.4.2), fans (:func:`~famc.encoder.mesh_order.order_polygons`, 8.1.4.1) where the
diagonals' rule cannot rebuild the polygons or where the fans cost less (both
priced by the counting sink) —, permutes the per-corner and
per-polygon attributes with them, quantises the texture coordinates
(:mod:`famc.encoder.texcoords`) and returns the payload's fields.  The
decoder gives back the polygons in that order (with ``keep_face_order`` in the
input's order and first corners).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream.materials import MaterialHeader
from famc.bitstream.surface import Polygons
from famc.encoder.config import EncoderConfig
from famc.encoder.layout import Layout
from famc.encoder.mesh_order import faces_cost, order_polygons
from famc.encoder.triangulate import RULES, diagonal_bits, diagonal_order


def coded_surface(layout: Layout, cfg: EncoderConfig) -> tuple[np.ndarray, dict[str, Any]]:
    """The output triangles (T, 3) in coding order and the MeshPayload fields of ``layout``."""
    surface = layout.surface
    polygons = surface.polygons
    polygons_flag = not polygons.is_triangles()
    diagonals, fans = _candidates(layout, cfg.keep_face_order, cfg)
    # Fans are searched too (in a fixed order they code the same triangles and infer two
    # corners of every continuing one; in free order a fan-friendly mesh may prefer them):
    # both are priced by the counting sink and the cheaper kept.  The price includes the
    # first frame, whose parallelograms run over the triangulation: a fan's long diagonals
    # saved 46 B of faces and cost 547 B of first frame on the held-out chicken.
    if diagonals is not None:
        V = layout.num_output_vertices
        fan_bits = faces_cost(fans.triangles, V, fans.fan_start) + _first_frame_bits(layout, fans.triangles, cfg)
        diagonal_total = (diagonal_bits(diagonals[0], diagonals[1], V)
                          + _first_frame_bits(layout, diagonals[0], cfg))
        if fan_bits <= diagonal_total:
            diagonals = None
    if diagonals is not None:
        triangles, label, order = diagonals
    else:
        order = fans
        triangles, label = order.triangles, None
    welded = _welded_form(layout, cfg, polygons_flag, triangles, label, order)
    if welded is not None:
        order, triangles, label = welded, welded.triangles, None
    fields: dict[str, Any] = {"polygons_flag": polygons_flag,
                              "polygon_diagonals_flag": label is not None,
                              "polygon_label": label,
                              "fan_start": order.fan_start if polygons_flag and label is None else None,
                              "vertex_copies_flag": layout.has_copies,
                              "num_output_vertices": layout.num_output_vertices,
                              "vertex_order_flag": layout.has_copies and layout.ordered,
                              "first": layout.first if layout.has_copies else None,
                              "welded_faces_flag": welded is not None}
    coded = order.polygons(polygons)
    corners = order.corner_order(polygons)
    fields.update(_texcoord_fields(layout, coded, corners, cfg))
    fields.update(_material_fields(surface, order.order))
    return triangles, fields


def _welded_form(layout: Layout, cfg: EncoderConfig, polygons_flag: bool, triangles: np.ndarray,
                 label: np.ndarray | None, order: Any) -> Any:
    """The PolygonOrder of the welded form (welded_faces_flag 1, docs/copies.md 8.1.8) when it
    prices below the split form chosen (``triangles``, diagonals ``label``, ``order``), else None.

    The welded form orders the polygons over the welded vertices (the groups numbered by their
    first member in output order, what its mesh_faces( ) indexes) and codes fans.  Both are
    priced by the counting sinks from the block's initial states (each structure has its own
    contexts, so that is what the block charges): the faces, the diagonals, vertex_copies( ) in
    its form, corner_copies( ) and the first frame over the triangles in their order;
    corner_texcoords( ) is not priced.  Ties: the split form (today's streams unchanged).
    """
    if not layout.has_copies or not cfg.welded_faces:
        return None
    welded, form = _welded_order(layout, cfg.keep_face_order)
    # One choice per connectivity and grid, shared by the layout's other vertex order (which
    # prices the first frame in its own numbering): the same triangles let vertex_order_choice
    # renumber the model instead of fitting it again.
    choices = layout.connectivity[3]
    key = (cfg.position_bits, polygons_flag)
    if key not in choices:
        choices[key] = _welded_cheaper(layout, cfg, polygons_flag, triangles, label, order, welded, form)
    return form if choices[key] else None


def _welded_cheaper(layout: Layout, cfg: EncoderConfig, polygons_flag: bool, triangles: np.ndarray,
                    label: np.ndarray | None, order: Any, welded: Any, form: Any) -> bool:
    """Whether the welded form (``welded`` over the welded vertices, ``form`` over the output
    ones) prices below the split form (see :func:`_welded_form`)."""
    from famc.bitstream.copies import count_copies
    from famc.bitstream.corner_copies import count_corner_copies, count_welded_copies
    from famc.bitstream.diagonals import initial_states
    V, Vout = layout.num_coded_vertices, layout.num_output_vertices
    fan = form.fan_start if polygons_flag else None
    if label is not None:
        split = diagonal_bits(triangles, label, Vout)
    else:
        split = faces_cost(triangles, Vout, order.fan_start if polygons_flag else None)
    split += count_copies(initial_states(), triangles, layout.first) + _first_frame_bits(layout, triangles, cfg)
    weld = (faces_cost(welded.triangles, V, fan) + count_welded_copies(initial_states(), layout.first)
            + count_corner_copies(initial_states(), welded.triangles, form.triangles, layout.first, fan)
            + _first_frame_bits(layout, form.triangles, cfg))
    return weld < split


def _welded_order(layout: Layout, keep_order: bool) -> tuple[Any, Any]:
    """(order of the welded polygons, the same order of the output polygons): fans over the
    welded vertices, searched once per layout (kept in ``layout.connectivity``)."""
    _candidates(layout, keep_order)
    if len(layout.connectivity) > 2:          # shared with the layout's other vertex order
        return layout.connectivity[2]
    from famc.bitstream.copies import coded_index
    from famc.encoder.mesh_order import arrange
    polygons = layout.surface.polygons
    rank = coded_index(layout.first)
    welded = order_polygons(Polygons(polygons.offsets, rank[polygons.corners]), layout.num_coded_vertices,
                            keep_order=keep_order, polygons_flag=not polygons.is_triangles())
    result = (welded, arrange(polygons, welded.order, welded.rotation))
    layout.connectivity = (*layout.connectivity[:2], result, {})
    return result


def _candidates(layout: Layout, keep_order: bool, cfg: EncoderConfig | None = None) -> tuple[Any, Any]:
    """The diagonals' and the fans' orders of ``layout``'s polygons (over the output vertices,
    so the same for either coded vertex order: kept in ``layout.connectivity`` for the other)."""
    key = bool(keep_order)
    if layout.connectivity is not None and layout.connectivity[0] == key:
        return layout.connectivity[1]
    polygons = layout.surface.polygons
    polygons_flag = not polygons.is_triangles()
    diagonals = None
    if polygons_flag:
        diagonals = _cheapest_diagonals(layout, keep_order, cfg)
    fans = order_polygons(polygons, layout.num_output_vertices, keep_order=keep_order,
                          polygons_flag=polygons_flag)
    layout.connectivity = (key, (diagonals, fans))
    return diagonals, fans


def _cheapest_diagonals(layout: Layout, keep_order: bool, cfg: EncoderConfig | None) -> Any:
    """diagonal_order( ) of the quads' triangulation rule (encoder.triangulate.RULES: the shorter
    diagonals, made regular over the welded vertices, annealed) whose mesh_faces( ),
    polygon_diagonals( ) and (given ``cfg``) mesh_first_frame( ) price least; ties: the earlier
    rule.  The rules guess the source mesh's diagonals (their misses cost dance faces, first
    frame and residuals, experiments/quad20_substitution.py); the price keeps a rule from
    an irregular mesh whose source they do not find.  keep_face_order: the shorter diagonals
    (the fans start at the input's first corners)."""
    V = layout.num_output_vertices
    quads = bool(np.any(layout.surface.polygons.degrees == 4))
    # With texture coordinates the shorter diagonals only: the welded form's choice
    # (_welded_cheaper) does not price corner_texcoords( ), and a split form made cheaper in
    # what it prices flipped it the wrong way (tests/test_copies_welded.py's asset: 2634 B
    # welded against 2566 B split).
    uvs = layout.surface.texcoords is not None
    rules = RULES if quads and not keep_order and not uvs and layout.rest is not None else RULES[:1]
    best, best_bits = None, np.inf
    for rule in rules:
        got = diagonal_order(layout.surface.polygons, V, layout.rest, keep_order, groups=layout.first, rule=rule)
        if got is None:
            continue
        bits = diagonal_bits(got[0], got[1], V)
        if cfg is not None:
            bits += _first_frame_bits(layout, got[0], cfg)
        if bits < best_bits:
            best, best_bits = got, bits
    return best


def _first_frame_bits(layout: Layout, triangles: np.ndarray, cfg: EncoderConfig) -> float:
    """Bits of mesh_first_frame( ) (fresh states) predicted over ``triangles`` welded (8.1.2)."""
    from famc.bitstream import mesh_kernels as mk
    from famc.bitstream.mesh import MESH_PRE_CTX_STATE, count_first_frame
    from famc.encoder.geometry import quantise_first_frame
    bits = cfg.position_bits
    if layout.rest is None or bits is None:          # no geometry to price (the caller's plan)
        return 0.0
    _, _, q1 = quantise_first_frame(layout.rest[layout.kept], bits)
    recipe = mk.prediction_recipe(layout.welded(triangles), layout.num_coded_vertices)
    return count_first_frame(MESH_PRE_CTX_STATE.copy(), q1, recipe, bits)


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
