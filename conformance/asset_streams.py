"""Asset-profile conformance streams (docs/mesh.md 7.2.1): what an exporter's character holds.

Each builder takes a procedural sample, makes of it what a glTF/OBJ exporter
writes (:mod:`famc.conformance.evaluation.variants`: UV charts with every
chart-border vertex split once per chart, triangle pairs merged into quads,
a texture coordinate per corner) plus material groups, and encodes it with
the Asset profile, so that every structure of the profile is in the suite:
``face_fan_flag`` fans, ``vertex_copies( )`` with seam candidates, open-list
and explicit sources, ``corner_texcoords( )`` on the grid and lossless and with
entries shared between vertices (``tc_old_delta``), and ``face_materials( )``
with faces of no material.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.encoder.samples import SampleAnimation


def _asset(s: SampleAnimation, charts: int, seed: int, uv_scale: float, vertex_major: bool = False,
           scramble: int | None = None, moved: bool = True, pinch: bool = False) -> tuple[np.ndarray, Surface]:
    """The split frames (F, Vout, 3) and the surface: quads, one UV per split vertex, materials.

    The UVs of :func:`corner_uvs` lie in 0..1; ``uv_scale`` s maps them to (u − 0.5)·s,
    spread over both signs (UV tiles beyond 0..1, mirrored charts).
    """
    # Imported here: the mutation test's copy of the sources leaves the evaluation package out.
    from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
    faces = np.asarray(s.faces, dtype=np.int64)
    chart = grow_charts(faces, charts, seed=seed)
    if pinch:
        chart = _pinched(faces, chart)
    v = split_seams(s.frames, faces, chart)
    if vertex_major:
        v = _vertex_major(v, scramble, moved)
    quads = merge_quads(v.faces, seed=seed)
    polygons = Polygons.from_lists(quads)
    uv = np.array([c for q in corner_uvs(v, quads, seed=seed) for c in q], dtype=np.float32)
    # Index the UVs per split vertex, as an exporter does (corners of one vertex share it).
    texcoords = np.zeros((v.frames.shape[1], 2), dtype=np.float32)
    texcoords[polygons.corners] = (uv - 0.5) * uv_scale
    # Materials in runs, a run of faces before any material (-1), names with a non-ASCII one.
    runs = (np.arange(polygons.count) * 5) // max(polygons.count, 1)
    face_materials = np.array([-1, 0, 1, 2, 0], dtype=np.int64)[runs]
    surface = Surface(polygons, texcoords, polygons.corners.copy(), ["skin", "cloth", "métal"],
                      face_materials, "character.mtl")
    return v.frames, surface


def _pinched(faces: np.ndarray, chart: np.ndarray) -> np.ndarray:
    """``chart`` with two triangles around one vertex, inside one chart and sharing no edge,
    given a new chart together: each of the two charts then meets that vertex twice (two
    wedges, one split vertex), as a chart wrapped around a vertex does."""
    chart = np.array(chart)
    for v in range(int(faces.max()) + 1):
        around = np.flatnonzero((faces == v).any(axis=1))
        if around.size < 4 or np.unique(chart[around]).size > 1:
            continue
        for i in around[1:]:
            if np.intersect1d(faces[around[0]], faces[i]).size == 1:     # only v in common
                chart[[around[0], i]] = chart.max() + 1
                return chart
    return chart


def _vertex_major(v: Any, scramble: int | None = None, moved: bool = True) -> Any:
    """The split variant numbered as Blender's glTF exporter numbers it: each welded vertex's
    copies side by side, in welded order (experiments/asset19_numbering.py), except every
    fifth copy (and the next one when it copies the same group), moved right after the head
    of the group five later (as a material split moves copies away): an explicit source, a
    copy of the same older group after it, then a copy of the latest head.

    ``scramble``: the welded vertices in a random order (seeded) instead of the sample's, as an
    exporter's vertex order that does not follow the surface (vertex_order_flag 1 then pays).
    ``moved`` False: no copy moved, every group's members right after its head."""
    from famc.conformance.evaluation.variants import Variant
    key = v.source
    if scramble is not None:
        key = np.random.default_rng(scramble).permutation(int(v.source.max()) + 1)[v.source]
    major = np.argsort(key, kind="stable")              # vertex by vertex
    src = key[major]
    n = src.size
    head = np.ones(n, dtype=bool)
    head[1:] = src[1:] != src[:-1]
    moved = np.flatnonzero(~head)[::5] if moved else np.zeros(0, dtype=np.int64)
    # With the copy after it when that copies the same group: a copy of an older group right
    # after another (copy_near_idx 0 with nNear 2).
    after = moved[(moved + 1 < n)]
    after = after[~head[after + 1]] + 1
    moved = np.union1d(moved, after)
    group, slot = src.copy(), np.where(head, 0, 2)
    group[moved] = np.minimum(group[moved] + 5, src.max())
    slot[moved] = 1
    # A moved copy still follows its own head (vertex_copies( ) names a group by its first member).
    order = major[np.lexsort((np.arange(n), slot, group))]
    new_of = np.empty_like(order)
    new_of[order] = np.arange(n)
    return Variant(np.ascontiguousarray(v.frames[:, order]), new_of[v.faces], v.source[order], v.charts)


def _shared_uvs(surface: Surface, grid: float) -> Surface:
    """The texture coordinates rounded to multiples of ``grid`` and listed once each, as an
    exporter that merges equal ``vt`` lines writes them: corners of different vertices then share
    an entry (7.2.6 ``tc_old_delta``: an entry allocated before by another vertex)."""
    rounded = np.round(surface.texcoords / grid) * grid
    entries, index = np.unique(rounded, axis=0, return_inverse=True)
    return Surface(surface.polygons, entries.astype(np.float32),
                   index.reshape(-1)[surface.corner_texcoords], surface.materials,
                   surface.face_materials, surface.mtllib)


def encode_asset(spec: Any, charts: int, seed: int, uv_scale: float = 1.0, uv_grid: float | None = None,
                 vertex_major: bool = False, scramble: int | None = None, moved: bool = True,
                 pinch: bool = False) -> bytes:
    """The stream of ``spec``'s sample as an exporter's asset (labels: the sample's, per output
    vertex); ``uv_grid``: texture coordinates shared between vertices (:func:`_shared_uvs`)."""
    from famc.encoder.pipeline import encode_animation
    s = spec.animation()
    frames, surface = _asset(s, charts, seed, uv_scale, vertex_major, scramble, moved, pinch)
    if uv_grid is not None:
        surface = _shared_uvs(surface, uv_grid)
    return encode_animation(frames, surface.polygons.fans()[0], spec.config, fps=spec.fps,
                            surface=surface).data


def asset_seams(spec: Any) -> bytes:
    """Seams, quads, UVs on the default grid, materials; the encoder's own polygon order."""
    return encode_asset(spec, charts=12, seed=5)


def asset_lossless(spec: Any) -> bytes:
    """Many small charts (more copies than coded vertices on some seams), lossless UVs, the input's
    polygon order and first corners."""
    return encode_asset(spec, charts=40, seed=9, uv_scale=-3.0)


def asset_shared_uvs(spec: Any) -> bytes:
    """Texture coordinate entries shared by corners of different vertices (merged ``vt``)."""
    return encode_asset(spec, charts=6, seed=22, uv_grid=1 / 16)


def asset_welded(spec: Any) -> bytes:
    """The split vertices numbered vertex by vertex (as Blender's glTF exporter writes them), so
    that the faces over the welded vertices plus corner_copies( ) price below the split faces
    (welded_faces_flag 1, docs/copies.md 8.1.8)."""
    return encode_asset(spec, charts=30, seed=13, vertex_major=True)


def asset_welded_diagonals(spec: Any) -> bytes:
    """c23's split vertices numbered vertex by vertex, the welded vertices in a scrambled order:
    the welded form with its triangles joined by polygon_diagonals( ) and the coded vertices in
    traversal order (welded_faces_flag 1 with polygon_diagonals_flag 1 and vertex_order_flag 1)."""
    return encode_asset(spec, charts=30, seed=13, vertex_major=True, scramble=1)


def asset_seam_edges(spec: Any) -> bytes:
    """The split vertices numbered vertex by vertex with every copy right after its vertex: the
    seams coded once (seam_edges_flag 1, docs/copies.md 8.1.9); one vertex met twice by each of
    two charts (the escape)."""
    return encode_asset(spec, charts=30, seed=13, vertex_major=True, moved=False, pinch=True)


ASSET_BUILDERS = {"asset_seams": asset_seams, "asset_lossless": asset_lossless,
                  "asset_shared_uvs": asset_shared_uvs, "asset_welded": asset_welded,
                  "asset_welded_diagonals": asset_welded_diagonals, "asset_seam_edges": asset_seam_edges}

__all__ = ["ASSET_BUILDERS", "encode_asset"]
