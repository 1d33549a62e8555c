"""polygon_diagonals( ) (docs/mesh.md 7.2.2, 8.1.4.2): bins by hand, a reference of the rule,
the encoder's triangulation and order round trip over random polygon soups, trace completeness."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.cabac import sink
from famc.bitstream.diagonals import (canonical_labels, count_diagonals, decode_diagonals, encode_diagonals,
                                      initial_states, label_errors, polygons_of)
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.bitstream.surface import Polygons
from famc.encoder.triangulate import diagonal_order, triangulate
from walk_checks import assert_prices_match, element

# Two quads side by side: A = (0, 1, 4, 3), B = (1, 2, 5, 4), as fans from their first corners.
TWO_QUADS = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]], dtype=np.int64)
TWO_QUADS_LABEL = np.array([7, 7, 9, 9], dtype=np.int64)


def _coded(faces: np.ndarray, label: np.ndarray, V: int) -> tuple[bytes, list]:
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=256)
    trace = sink.new_trace(3 * faces.shape[0])
    rows = encode_diagonals(enc, faces, label, V, trace)
    return enc.finish(), sink.element_lines(trace, rows, mk.ELEMENT_NAMES)


def test_bins_by_hand():
    """8.1.4.2 on TWO_QUADS: t1's edge 0→4 has its twin 4→0 in t0 (u = t − 1: diagCtx 1), flag 1;
    t3's edge 1→5 twins t2's 5→1 (diagCtx 1), flag 1; its edge 4→1 twins t0's 1→4, in
    another polygon of size 2, t3 already joined: diagCtx 4 + 2 = 6, flag 0.  No other edge
    has a boundary twin."""
    _, lines = _coded(TWO_QUADS, TWO_QUADS_LABEL, 6)
    got = [(ln.element, str(ln.value).split("  ")[0], str(ln.value).split("ctx ")[1].split(",")[0]) for ln in lines]
    base = mk.CTX_DIAG
    assert got == [("diagonal_flag[1][0][0]", "1", str(base + 1)), ("diagonal_flag[3][0][2]", "1", str(base + 1)),
                   ("diagonal_flag[3][2][0]", "0", str(base + 6))]


def test_decoded_polygons_and_labels():
    data, _ = _coded(TWO_QUADS, TWO_QUADS_LABEL, 6)
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    label, _ = decode_diagonals(dec, TWO_QUADS, 6)
    assert label.tolist() == [0, 0, 2, 2]
    polygons, rep = polygons_of(TWO_QUADS, label, 6)
    assert polygons.to_lists() == [[0, 1, 4, 3], [1, 2, 5, 4]]     # first corners kept
    assert rep.tolist() == [0, 0, 2, 2]


def test_start_moves_off_a_diagonal():
    """The first triangle's half-edge 0 is the diagonal: the start moves to the half-edge after
    its twin (8.1.4.2), which leaves the same vertex."""
    faces = np.array([[2, 0, 1], [0, 2, 3]], dtype=np.int64)    # quad (0, 1, 2, 3), diagonal 2-0
    polygons, _ = polygons_of(faces, np.zeros(2, np.int64), 4)
    assert polygons.to_lists() == [[2, 3, 0, 1]]


def test_a_duplicate_triangle_does_not_hide_the_partner():
    """Quad (0, 1, 2, 3) as (0, 1, 2), (0, 2, 3), and a triangle (2, 0, 4) of another polygon coded
    between them, whose edge 2 → 0 is the most recent twin of the second's 0 → 2: a flag 0 for
    it, then a flag 1 for the partner (as horse-gallop's double-sided slivers need)."""
    faces = np.array([[0, 1, 2], [2, 0, 4], [0, 2, 3]], dtype=np.int64)
    label = np.array([0, 1, 0], dtype=np.int64)
    _, lines = _coded(faces, label, 5)
    assert [(ln.element, str(ln.value).split("  ")[0]) for ln in lines] == [
        ("diagonal_flag[2][0][1]", "0"), ("diagonal_flag[2][0][0]", "1")]
    assert polygons_of(faces, label, 5)[0].to_lists() == [[0, 1, 2, 3], [2, 0, 4]]


def test_unrebuildable_labels_are_refused():
    """Two triangles with one label but no shared edge: no flag can join them."""
    faces = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64)
    assert label_errors(faces, np.zeros(2, np.int64), 6) is not None
    with pytest.raises(ValueError):
        _coded(faces, np.zeros(2, np.int64), 6)


def test_count_sink_prices_as_the_coder():
    faces, label = _soup_triangles(np.random.default_rng(3), 40)
    data, lines = _coded(faces, label, int(faces.max()) + 1)
    bits = count_diagonals(initial_states(), faces, label, int(faces.max()) + 1)
    assert_prices_match(bits, 8 * len(data))
    assert abs(bits - sum(element(ln).bits for ln in lines)) < 0.01 * bits + 0.1


# ---- a reference of the rule, written from the clause (sets of edges, no cycles) -----------

def _reference(faces: np.ndarray, flags: dict[tuple[int, int, int], int]) -> list[int]:
    """Canonical labels from 8.1.4.2 read literally: boundary half-edges as a set, polygons as
    a union-find keyed by first triangle (the cycle order is checked by test_decoded_polygons)."""
    rep = list(range(len(faces)))

    def find(t):
        while rep[t] != t:
            t = rep[t]
        return t
    boundary, incident = set(), {}
    for t, f in enumerate(faces.tolist()):
        boundary |= {3 * t, 3 * t + 1, 3 * t + 2}
        for j in range(3):
            a, b = f[j], f[(j + 1) % 3]
            for u, k in incident.get(a, [])[:mk.MAX_WALK]:
                h = 3 * u + (k + 2) % 3
                if faces[u][(k + 2) % 3] != b or h not in boundary or find(u) == find(t):
                    continue
                if flags.get((t, j, u), 0):
                    boundary -= {3 * t + j, h}
                    x, y = sorted((find(u), find(t)))
                    rep[y] = x
                    break
        for j, v in enumerate(f):
            incident.setdefault(v, []).insert(0, (t, j))
    return [find(t) for t in range(len(faces))]


def _soup_triangles(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A grid of quads, some merged, some split, shuffled and rotated: (faces, labels)."""
    w = 6
    quads = [[i * w + j, i * w + j + 1, (i + 1) * w + j + 1, (i + 1) * w + j]
             for i in range(w - 1) for j in range(w - 1)][:n]
    polygons = Polygons.from_lists(quads)
    tri = triangulate(polygons)
    faces = polygons.corners[tri.corner]
    label = tri.polygon.copy()
    split = rng.random(polygons.count) < 0.3          # these quads are two triangles
    label = np.where(split[label], label * 2 + np.arange(label.size) % 2 + 1000, label)
    perm = rng.permutation(faces.shape[0])
    faces = np.array([np.roll(f, int(rng.integers(3))) for f in faces[perm]], dtype=np.int64)
    return faces, label[perm]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_walk_matches_the_reference(seed):
    faces, label = _soup_triangles(np.random.default_rng(seed), 25)
    V = int(faces.max()) + 1
    _, lines = _coded(faces, label, V)
    flags = {}
    for ln in lines:
        t, j, u = (int(x) for x in ln.element[len("diagonal_flag["):-1].split("]["))
        flags[(t, j, u)] = int(str(ln.value).split("  ")[0])
    assert _reference(faces, flags) == canonical_labels(label).tolist()
    assert polygons_of(faces, label, V)[1].tolist() == canonical_labels(label).tolist()


# ---- the encoder's triangulation and order over random polygon soups ------------------------

def _cyclic(p: list[int]) -> tuple[int, ...]:
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


@st.composite
def _polygon_meshes(draw):
    """A strip of convex polygons sharing edges (a manifold surface), random degrees 3..7."""
    n = draw(st.integers(1, 12))
    degrees = draw(st.lists(st.integers(3, 7), min_size=n, max_size=n))
    polygons, nxt = [], 2
    left, right = 0, 1                     # the shared edge, left → right in the last polygon
    for d in degrees:
        inner = list(range(nxt, nxt + d - 2))
        nxt += d - 2
        polygons.append([right, left] + inner)        # reversed shared edge: consistent orientation
        left, right = inner[-1], inner[-2] if d > 3 else right
    return polygons, nxt


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_polygon_meshes(), st.booleans(), st.integers(0, 2 ** 16))
def test_encoder_order_rebuilds_the_polygons(mesh, keep, seed):
    lists, V = mesh
    polygons = Polygons.from_lists(lists)
    rest = np.random.default_rng(seed).normal(size=(V, 3))
    got = diagonal_order(polygons, V, rest, keep_order=keep)
    assert got is not None
    triangles, label, order = got
    rebuilt = polygons_of(triangles, label, V)[0]
    assert rebuilt.to_lists() == order.polygons(polygons).to_lists()
    assert sorted(map(_cyclic, rebuilt.to_lists())) == sorted(map(_cyclic, lists))
    if keep:
        assert rebuilt.to_lists() == lists           # order and first corners too


def test_trace_holds_every_diagonal_flag():
    """c20 codes polygon_diagonals( ): its labels rebuilt from the traced diagonal_flag elements
    by the plain reading above equal the decoded ones, and the unit re-encodes to its bytes."""
    from famc.bitstream.units import UnitType
    from walk_checks import check_trace_complete

    def rebuilt(obj, found):
        flags = {e.idx: e.value for e in found}
        return {"polygon_label": np.array(_reference(obj.faces, flags), dtype=np.int64)}
    found = check_trace_complete("famc_c20_asset_seams", UnitType.MESH, ["diagonal_flag"], rebuilt)
    assert {e.value for e in found} == {0, 1} and {e.ctx for e in found} <= set(range(mk.CTX_DIAG, mk.CTX_DIAG + 8))
