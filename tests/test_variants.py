"""The exporter-like variants of the assets benchmark (issue 11) are what an exporter writes."""
from __future__ import annotations

import numpy as np

from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
from famc.encoder.samples import make_sample


def test_seams_split_into_coincident_copies_one_component_per_chart():
    s = make_sample("articulated_chain")
    charts = grow_charts(s.faces, 12, seed=1)
    assert charts.min() == 0 and len(np.unique(charts)) >= 12
    v = split_seams(s.frames, s.faces, charts)
    pairs = v.seam_pairs
    assert len(pairs) > 0 and v.frames.shape[1] == len(v.source) > s.frames.shape[1]
    assert np.array_equal(v.frames[:, pairs[:, 0]], v.frames[:, pairs[:, 1]])   # every frame
    assert np.array_equal(v.source[v.faces], s.faces)        # the same triangles, welded back
    # No split vertex is shared by two charts.
    chart_of = {}
    for f, tri in enumerate(v.faces.tolist()):
        for x in tri:
            assert chart_of.setdefault(x, charts[f]) == charts[f]


def test_quads_keep_the_orientation_of_their_triangles():
    s = make_sample("articulated_chain")
    polygons = merge_quads(s.faces, seed=2)
    quads = [p for p in polygons if len(p) == 4]
    assert len(quads) > len(s.faces) // 4
    directed = {(a, b) for t in s.faces.tolist() for a, b in zip(t, t[1:] + t[:1])}
    for q in quads:
        # Each outer edge of a quad is an edge of one of its triangles, in the same direction.
        assert all((a, b) in directed for a, b in zip(q, q[1:] + q[:1]))
    assert sum(len(p) - 2 for p in polygons) == len(s.faces)


def test_corner_uvs_are_shared_by_the_corners_of_a_split_vertex():
    s = make_sample("articulated_chain")
    v = split_seams(s.frames, s.faces, grow_charts(s.faces, 6, seed=3))
    polygons = v.faces.tolist()
    uvs = corner_uvs(v, polygons, seed=4)
    seen: dict[int, tuple[float, float]] = {}
    for poly, corners in zip(polygons, uvs):
        for x, uv in zip(poly, corners):
            assert seen.setdefault(x, uv) == uv and 0.0 <= min(uv) and max(uv) <= 1.0
