"""The encoder's triangulation of quads and its neighbourhoods (encoder/triangulate.py, non-normative;
issue 11): the welded surface's regularity restores a source mesh's diagonals, and the
segmentation's graph does not depend on the diagonals coded."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from famc.bitstream.diagonals import polygons_of
from famc.bitstream.surface import Polygons
from famc.conformance.evaluation.variants import merge_quads
from famc.encoder.triangulate import diagonal_order, neighbourhood_triangles, triangulate
from test_diagonals import _cyclic, _polygon_meshes


def _grid_quads(n: int, seed: int) -> tuple[Polygons, np.ndarray]:
    """An n × n grid of squares split by the same diagonal (interior valence 6), its triangles
    paired at random into quads as benchmarks/assets.py does (variants.merge_quads: the source
    diagonal joins corners 1 and 3), the vertices jittered so that lengths say little."""
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    tris = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = idx[i, j], idx[i, j + 1], idx[i + 1, j], idx[i + 1, j + 1]
            tris += [[a, b, c], [c, b, d]]
    rng = np.random.default_rng(seed)
    xy = np.stack(np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0)), axis=-1).reshape(-1, 2)
    rest = np.concatenate([xy + rng.normal(scale=0.15, size=xy.shape), np.zeros((len(xy), 1))], axis=1)
    return Polygons.from_lists(merge_quads(np.array(tris), seed)), rest


def _source_share(polygons: Polygons, tri) -> float:
    """Share of the quads whose triangles are the source's (fan from corner 1 or 3)."""
    first = np.r_[True, tri.polygon[1:] != tri.polygon[:-1]] & (polygons.degrees[tri.polygon] == 4)
    rot = tri.corner[first, 0] - polygons.offsets[tri.polygon[first]]
    return float(np.mean(rot % 2 == 1))


def test_regularity_restores_the_source_diagonals():
    polygons, rest = _grid_quads(14, seed=0)
    shorter = _source_share(polygons, triangulate(polygons, rest))
    regular = _source_share(polygons, triangulate(polygons, rest, groups=np.arange(rest.shape[0])))
    assert regular >= shorter + 0.07             # measured 0.873 against 0.780


def test_annealing_moves_the_chains_of_wrong_diagonals():
    """Single flips only shift a 5-7 pair along a chain of wrong diagonals; the annealed rule
    moves the chains (measured 1.000 against 0.873 regular, 0.780 shorter), "shorter" is the
    rule without the groups, and an unknown rule is refused."""
    polygons, rest = _grid_quads(14, seed=0)
    groups = np.arange(rest.shape[0])
    regular = _source_share(polygons, triangulate(polygons, rest, groups=groups))
    assert _source_share(polygons, triangulate(polygons, rest, groups=groups, rule="annealed")) >= regular + 0.07
    assert np.array_equal(triangulate(polygons, rest, groups=groups, rule="shorter").corner,
                          triangulate(polygons, rest).corner)
    with pytest.raises(ValueError, match="rule must be one of"):
        triangulate(polygons, rest, groups=groups, rule="delaunay")


def test_regularity_reads_the_welded_vertices():
    """The same mesh with every polygon on its own copies of its corners: without the groups
    no vertex has a neighbour outside its polygon and the rule keeps the shorter diagonals;
    with them it sees the welded grid, as over the shared vertices."""
    polygons, rest = _grid_quads(14, seed=0)
    split = Polygons(polygons.offsets, np.arange(polygons.corners.size))
    split_rest = rest[polygons.corners]
    plain = triangulate(split, split_rest)
    alone = triangulate(split, split_rest, groups=np.arange(split.corners.size))
    welded = triangulate(split, split_rest, groups=polygons.corners)
    shared = triangulate(polygons, rest, groups=np.arange(rest.shape[0]))
    assert np.array_equal(alone.corner, plain.corner)
    assert np.array_equal(polygons.corners[welded.corner], polygons.corners[shared.corner])


def test_keep_first_keeps_the_first_corners():
    polygons, rest = _grid_quads(6, seed=1)
    tri = triangulate(polygons, rest, keep_first=True, groups=np.arange(rest.shape[0]))
    assert np.array_equal(tri.corner, triangulate(polygons, rest, keep_first=True).corner)


def _edges(triangles: np.ndarray) -> set:
    t = np.asarray(triangles)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return {tuple(sorted(x)) for x in e.tolist()}


def test_neighbourhood_holds_both_diagonals_of_every_quad():
    lists = [[0, 1, 2], [1, 3, 4, 2], [3, 5, 6, 7, 4]]
    polygons = Polygons.from_lists(lists)
    expected = {tuple(sorted((p[i], p[(i + 1) % len(p)]))) for p in lists for i in range(len(p))}
    expected |= {(1, 4), (2, 3), (3, 6), (3, 7)}          # the quad's two, the pentagon's fan from 3
    assert _edges(neighbourhood_triangles(polygons)) == expected
    # Whatever diagonals a quad's coded fan takes, the neighbourhood is the same.
    rotated = Polygons.from_lists([[0, 1, 2], [3, 4, 2, 1], [3, 5, 6, 7, 4]])
    assert _edges(neighbourhood_triangles(rotated)) == expected


def test_neighbourhood_of_triangles_is_the_triangles():
    polygons = Polygons.from_lists([[0, 1, 2], [2, 1, 3]])
    assert np.array_equal(neighbourhood_triangles(polygons), polygons.fans()[0])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_polygon_meshes(), st.integers(0, 2 ** 16))
def test_regular_diagonals_rebuild_the_polygons(mesh, seed):
    """diagonal_order with copy groups (any grouping: the rule only chooses) still codes
    triangles from which polygon_diagonals( ) rebuilds the input polygons."""
    lists, V = mesh
    polygons = Polygons.from_lists(lists)
    rng = np.random.default_rng(seed)
    rest = rng.normal(size=(V, 3))
    groups = np.minimum(np.arange(V), rng.integers(0, V, size=V))
    got = diagonal_order(polygons, V, rest, groups=groups)
    assert got is not None
    triangles, label, order = got
    rebuilt = polygons_of(triangles, label, V)[0]
    assert rebuilt.to_lists() == order.polygons(polygons).to_lists()
    assert sorted(map(_cyclic, rebuilt.to_lists())) == sorted(map(_cyclic, lists))


def test_a_layout_coded_at_another_grid_searches_its_triangulation_again():
    """The quads' triangulation is priced with the first frame at the grid (position_bits), so
    a layout coded at two grids (rate control reuses one) must choose at each as a fresh one
    would: the cached orders say which grid they were searched for.  On this grid of quads the
    triangulation chosen at position_bits 8 is not the one chosen at 16 (an order-dependent
    stream before the orders were keyed by the grid)."""
    from famc.bitstream.surface import Surface
    from famc.encoder.asset_mesh import coded_surface
    from famc.encoder.config import EncoderConfig
    from famc.encoder.layout import plan
    polygons, rest = _grid_quads(4, seed=5)
    frames = np.stack([rest, rest * 1.01 + 0.1]).astype(np.float32)
    faces = polygons.fans()[0]
    coarse, fine = EncoderConfig(position_bits=8, jobs=1), EncoderConfig(position_bits=16, jobs=1)
    fresh = coded_surface(plan(frames, faces, Surface(polygons)), fine)[0]
    shared = plan(frames, faces, Surface(polygons))
    coded_surface(shared, coarse)
    assert np.array_equal(coded_surface(shared, fine)[0], fresh)


def _diagonal_pairs(triangles: np.ndarray, label: np.ndarray, groups: np.ndarray) -> set:
    """Every quad's coded diagonal as (polygon, welded end, welded end): the edge its two
    triangles share, the vertices read through ``groups``."""
    pairs = set()
    for p in np.unique(label):
        t = triangles[label == p]
        if t.shape[0] == 2:
            shared = sorted(int(groups[v]) for v in set(t[0]) & set(t[1]))
            pairs.add((int(p), *shared))
    return pairs


def test_the_welded_diagonals_triangulate_by_the_split_forms_rule():
    """The welded form with polygon_diagonals( ) (docs/copies.md 8.1.8) triangulates the quads
    from the fan corners of the rule whose price the split form chose (recorded in FaceOrders),
    not always by the shorter diagonals: on Blender-numbered quads the welded form is the one coded, and its faces
    follow the source triangles the rule recovers (benchmarks/assets.py dance quads 300, vertex
    numbering: 1.056 -> 1.032 x the welded original).  Seamed jittered grid of quads; for every
    rule the welded triangles join the quads' corners as the split form's do."""
    from dataclasses import replace

    from famc.bitstream.surface import Surface
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    from famc.encoder.asset_mesh import _candidates, _welded_orders
    from famc.encoder.config import EncoderConfig
    from famc.encoder.layout import plan
    from famc.encoder.triangulate import RULES, fan_rotation
    polygons, rest = _grid_quads(14, seed=0)
    src_tris = polygons.fans()[0]
    frames = np.stack([rest, rest * 1.01 + 0.1]).astype(np.float32)
    v = split_seams(frames, src_tris, grow_charts(src_tris, 6, seed=1))
    quads = Polygons.from_lists(merge_quads(v.faces, seed=0))
    cfg = EncoderConfig(position_bits=12, jobs=1).resolved()
    layout = plan(v.frames, quads.fans()[0], Surface(quads))
    assert layout.has_copies
    _candidates(layout, cfg)
    searched = layout.connectivity
    pairs = {}
    for rule in RULES:
        rotation = fan_rotation(layout.surface.polygons, layout.rest, groups=layout.first, rule=rule)
        split = diagonal_order(layout.surface.polygons, layout.num_output_vertices, layout.rest,
                               groups=layout.first, rule=rule)
        layout.connectivity = replace(searched, rotation=rotation, welded=None)
        welded = _welded_orders(layout, cfg)[2]
        assert welded is not None
        pairs[rule] = _diagonal_pairs(split[0], split[1], layout.first)
        assert _diagonal_pairs(welded[1], welded[2], layout.first) == pairs[rule]
    assert pairs["regular"] != pairs["shorter"] != pairs["annealed"]    # else this checks little
