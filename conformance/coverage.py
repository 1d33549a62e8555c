"""Which syntax features and decoding branches a stream exercises (docs/conformance.md).

:func:`stream_features` parses a stream (no reconstruction) and returns tags
such as ``"weight_bits=7"`` or ``"segments>1"``; :data:`REQUIRED` lists the
tags the conformance suite as a whole must cover (tests/test_conformance.py).
"""
from __future__ import annotations

import numpy as np

from famc.bitstream import payloads  # noqa: F401  (registers every unit payload)
from famc.bitstream.headers import HashScope
from famc.bitstream.influences import vertex_adjacency
from famc.bitstream.skinning_model import MAX_WEIGHT_BITS
from famc.bitstream.stream import parse_stream
from famc.bitstream.transform_kernels import MAX_MODE, MAX_WEIGHT, NUM_CLASSES
from famc.bitstream.units import UnitType

#: What the suite must exercise together (issue 5's list, and every precision of 7.3 and 7.4).
REQUIRED: frozenset[str] = frozenset(
    ["parts=1", "parts>1", "segments=1", "segments>1", "segment_frames_not_dividing", "frames=1",
     "segment_length=1", "influences_used=1", "influences_used>1", "negative_weight",
     "components>1", "faces=0", "reserved_unit", "crc_present", "crc_absent", "no_hash",
     "hash_animation", "hash_segment", "frame_rate", "no_frame_rate", "residual_nonzero",
     "residual_qstep=1", "residual_qstep=65535",
     # the corners of the face coder and the models (issue 17): a full vertex cache, a walk
     # longer than its cap, more candidates than MAX_CANDIDATES, degenerate and repeated faces,
     # more distinct neighbour labels than part_label_rank ranks
     "vertices>256", "vertex_degree>8", "degenerate_face", "repeated_face", "neighbour_labels>8",
     # the Asset profile's structures (issue 11)
     "asset_profile", "polygons", "vertex_copies", "texcoords_grid", "texcoords_lossless", "materials",
     "faces_without_material", "vertex_order_flag=0", "vertex_order_flag=1", "polygon_diagonals",
     "polygon_fans", "welded_faces_flag=0", "welded_faces_flag=1",
     # the welded form with polygon_diagonals( ) and with vertex_order_flag 1 (7.2.1)
     "welded_faces_flag=1+polygon_diagonals", "welded_faces_flag=1+vertex_order_flag=1",
     # the welded form's seams coded once (7.2.9)
     "seam_edges_flag=0", "seam_edges_flag=1"]
    + [f"weight_bits={w}" for w in range(MAX_WEIGHT_BITS + 1)]
    + [f"transform_linear_bits={b}" for b in range(21)]
    + [f"transform_translation_bits={b}" for b in range(9)]
    + [f"transform_pred_mode[{c}]={m}" for c in range(NUM_CLASSES) for m in range(MAX_MODE + 1)]
    + [f"parent_innovation_weight[{c}]={w}" for c in range(NUM_CLASSES) for w in range(MAX_WEIGHT + 1)])


def _components(faces: np.ndarray, V: int) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    ptr, nbr = vertex_adjacency(faces, V)
    rows = np.repeat(np.arange(V), np.diff(ptr))
    graph = coo_matrix((np.ones(nbr.size), (rows, nbr)), shape=(V, V))
    return int(connected_components(graph, directed=False)[0])


def _mesh_tags(faces: np.ndarray, V: int, labels: np.ndarray) -> set[str]:
    """Tags of the connectivity: sizes and shapes the face coder and part_labels( ) cap."""
    tags = {"vertices>256"} if V > 256 else set()
    if faces.size == 0:
        return tags
    ptr, nbr = vertex_adjacency(faces, V)
    if np.diff(ptr).max(initial=0) > 8:
        tags.add("vertex_degree>8")
    if np.any((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])):
        tags.add("degenerate_face")
    if len(np.unique(np.sort(faces, axis=1), axis=0)) < len(faces):
        tags.add("repeated_face")
    rows = np.repeat(np.arange(V), np.diff(ptr))
    lower = nbr < rows                       # the decoded neighbours of each vertex (8.2.3)
    pairs = np.unique(np.stack([rows[lower], labels[nbr[lower]]], axis=1), axis=0)
    if pairs.size and np.bincount(pairs[:, 0]).max() > 8:
        tags.add("neighbour_labels>8")
    return tags


def _asset_tags(mesh) -> set[str]:
    """Tags of the Asset profile's mesh structures (7.2.1)."""
    tags = set()
    if mesh.ctx.seq.profile_idc == 2:
        tags.add("asset_profile")
    if mesh.polygons_flag and not mesh.polygons.is_triangles():
        tags.add("polygons")
    if mesh.vertex_copies_flag:
        tags.add("vertex_copies")
        tags.add(f"vertex_order_flag={int(mesh.vertex_order_flag)}")
        tags.add(f"welded_faces_flag={int(mesh.welded_faces_flag)}")
        if mesh.welded_faces_flag and mesh.polygon_diagonals_flag:
            tags.add("welded_faces_flag=1+polygon_diagonals")
        if mesh.welded_faces_flag and mesh.vertex_order_flag:
            tags.add("welded_faces_flag=1+vertex_order_flag=1")
        if mesh.welded_faces_flag:
            tags.add(f"seam_edges_flag={int(mesh.seam_edges_flag)}")
    if mesh.polygons_flag:
        tags.add("polygon_diagonals" if mesh.polygon_diagonals_flag else "polygon_fans")
    if mesh.texcoords_flag:
        tags.add("texcoords_lossless" if mesh.texcoord_header.texcoord_lossless_flag else "texcoords_grid")
    if mesh.materials_flag:
        tags.add("materials")
        if np.any(mesh.surface().face_materials < 0):
            tags.add("faces_without_material")
    return tags


def stream_features(data: bytes) -> set[str]:
    """The feature tags of one stream (see :data:`REQUIRED`)."""
    parsed = parse_stream(data)
    seq = parsed.sequence_header
    mesh = parsed.of_type(UnitType.MESH)[0]
    skin = parsed.of_type(UnitType.SKINNING_MODEL)[0]
    tags = {"parts=1" if skin.num_parts == 1 else "parts>1",
            "segments=1" if seq.num_segments == 1 else "segments>1",
            f"weight_bits={skin.weight_bits}",
            "frame_rate" if seq.frame_rate_present_flag else "no_frame_rate"}
    if seq.num_frames % seq.segment_frames:
        tags.add("segment_frames_not_dividing")
    if seq.num_frames == 1:
        tags.add("frames=1")
    if seq.num_faces == 0:
        tags.add("faces=0")
    elif _components(mesh.coded_faces, seq.num_vertices) > 1:
        tags.add("components>1")
    tags |= _mesh_tags(np.asarray(mesh.coded_faces, dtype=np.int64), seq.num_vertices,
                       np.asarray(skin.labels, dtype=np.int64))
    tags |= _asset_tags(mesh)
    used = (np.asarray(skin.influences) >= 0).sum(axis=1).max()
    tags.add("influences_used=1" if used == 1 else "influences_used>1")
    if (np.asarray(skin.weights) < 0).any():
        tags.add("negative_weight")
    for unit in parsed.units:
        tags.add("crc_present" if unit.crc_present else "crc_absent")
        if unit.unit_type not in set(UnitType):
            tags.add("reserved_unit")
    hashes = parsed.of_type(UnitType.DECODED_HASH)
    tags |= {"hash_segment" if h.hash_scope == HashScope.SEGMENT else "hash_animation" for h in hashes}
    if not hashes:
        tags.add("no_hash")
    for seg in parsed.of_type(UnitType.ANIMATION_SEGMENT):
        bl, bt = seg.transform_linear_bits, seg.transform_translation_bits
        tags |= {f"transform_linear_bits={bl}", f"transform_translation_bits={bt}",
                 f"residual_qstep={seg.residual_qstep}"}
        if seg.tq.shape[0] == 1:
            tags.add("segment_length=1")
        if np.any(seg.levels):
            tags.add("residual_nonzero")
        tags |= {f"transform_pred_mode[{c}]={int(m)}" for c, m in enumerate(seg.transform_pred_mode)}
        tags |= {f"parent_innovation_weight[{c}]={int(w)}" for c, w in enumerate(seg.parent_innovation_weight)}
    return tags


__all__ = ["REQUIRED", "stream_features"]
