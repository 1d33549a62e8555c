"""Polygons in mesh_faces( ) (docs/mesh.md 7.2.2, 8.1.4): face_fan_flag and the encoder's polygon order.

The bins are checked against an element sequence worked out by hand from the
clauses, coded one by one with the Python coder; the counting sink against the
coder; the element trace for completeness (the polygons rebuilt from the traced
values by a reading of 8.1.1 and 8.1.4 written here); round trips of random
polygon soups through the encoder's order; and damaged blocks.

Repeated vertices within a polygon are allowed (the fan then has degenerate
triangles, which the face walk codes like any other): a polygon is any cyclic
sequence of d >= 3 vertex indices, and it comes back as that sequence.
"""
from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import (FACES_CODEC, MESH_PRE_CTX_STATE, MeshPayload, count_faces, decode_faces,
                                 encode_faces)
from famc.bitstream.stream import DecodingContext
from famc.bitstream.surface import Polygons
from famc.encoder.mesh_order import MAX_ROTATED_DEGREE, faces_cost, order_faces, order_polygons
from walk_checks import assert_prices_match

ADJ, HIT, CACHE, NEW, FAN = mk.EL_ADJ, mk.EL_HIT, mk.EL_CACHE, mk.EL_NEW, mk.EL_FAN
F0 = mk.CTX_FAN          # 525: after one triangle of a polygon that follows a triangle
F1, F2, F3 = F0 + 1, F0 + 2, F0 + 3   # ... that follows a larger one / after 2+ / shared edge

# ---- a tiny polygon mesh ------------------------------------------------------------------
# A quad, two triangles, a quad; V = 8.  Fans (8.1.4): t0 (0,1,2), t1 (0,2,3) | t2 (2,4,3) |
# t3 (3,4,5) | t4 (5,4,6), t5 (5,6,7).  Contexts of the face elements as in
# test_mesh_walk.py (adj 0 + 4(j-1), hit 8 + g, cache 10 + 6g, new 22 + 4g).
POLYGONS = [[0, 1, 2, 3], [2, 4, 3], [3, 4, 5], [5, 4, 6, 7]]
#: (element, t, j, value, ctxIdx or -1 for a multi-bin element) and its bins, from 8.1:
#: t0: no face_fan_flag; three new vertices.  Cache [2, 1, 0].
#: t1: flag 1 (continues), ctx: edge {0, 2} of t0 has no other face; one triangle of a polygon
#:   after none (prev 0): F1.  Corners 0 and 1 are (0, 2); corner 2: cand [1] (walk (2, +2)
#:   over t0), 3 is the escape 1, no hit, new delta 3 - 3 = 0.  Cache [3, 2, 0, 1].
#: t2: flag 0 after two triangles (edge {0, 3} of t1: not in t0): F2.  2 = cache[1]
#:   (UEG2 prefix 10); corner 1: cand [0, 1, 3], 4 escapes (111), new delta 0; corner 2:
#:   cand [3, 0, 1] (walks (4, +2) empty, (2, +1) gives 3, 0, then (2, +2) 1): index 0.
#:   Cache [3, 4, 2, 0, 1].
#: t3: flag 0; edge {2, 3} of t2 is in t1 (2 then 3): F3.  3 = cache[0]; corner 1 cand
#:   [4, 2, 0]: 0; corner 2 cand [2, 0]: 5 escapes (11), new delta 0.  Cache [5, 4, 3, 2, 0, 1].
#: t4: flag 0; edge {3, 5} of t3 in no other face; one triangle after a triangle: F0.
#:   5 = cache[0]; corner 1 cand [4, 3]: 0; corner 2 cand [3, 2]: 6 escapes, new delta 0.
#: t5: flag 1, F0 (edge {5, 6} of t4 only there; t4 alone, after the triangle t3); corner 2
#:   cand [4, 3]: 7 escapes, no hit, new delta 0.
EXPECTED = [
    ((NEW, 0, 0, 0, -1), [(22, 0)]),
    ((NEW, 0, 1, 0, -1), [(26, 0)]),
    ((NEW, 0, 2, 0, -1), [(26, 0)]),
    ((FAN, 1, -1, 1, F1), [(F1, 1)]),
    ((ADJ, 1, 2, 1, -1), [(4, 1)]),
    ((HIT, 1, 2, 0, 9), [(9, 0)]),
    ((NEW, 1, 2, 0, -1), [(26, 0)]),
    ((FAN, 2, -1, 0, F2), [(F2, 0)]),
    ((HIT, 2, 0, 1, 8), [(8, 1)]),
    ((CACHE, 2, 0, 1, -1), [(10, 1), (11, 0)]),
    ((ADJ, 2, 1, 3, -1), [(0, 1), (1, 1), (2, 1)]),
    ((HIT, 2, 1, 0, 9), [(9, 0)]),
    ((NEW, 2, 1, 0, -1), [(26, 0)]),
    ((ADJ, 2, 2, 0, -1), [(4, 0)]),
    ((FAN, 3, -1, 0, F3), [(F3, 0)]),
    ((HIT, 3, 0, 1, 8), [(8, 1)]),
    ((CACHE, 3, 0, 0, -1), [(10, 0)]),
    ((ADJ, 3, 1, 0, -1), [(0, 0)]),
    ((ADJ, 3, 2, 2, -1), [(4, 1), (5, 1)]),
    ((HIT, 3, 2, 0, 9), [(9, 0)]),
    ((NEW, 3, 2, 0, -1), [(26, 0)]),
    ((FAN, 4, -1, 0, F0), [(F0, 0)]),
    ((HIT, 4, 0, 1, 8), [(8, 1)]),
    ((CACHE, 4, 0, 0, -1), [(10, 0)]),
    ((ADJ, 4, 1, 0, -1), [(0, 0)]),
    ((ADJ, 4, 2, 2, -1), [(4, 1), (5, 1)]),
    ((HIT, 4, 2, 0, 9), [(9, 0)]),
    ((NEW, 4, 2, 0, -1), [(26, 0)]),
    ((FAN, 5, -1, 1, F0), [(F0, 1)]),
    ((ADJ, 5, 2, 2, -1), [(4, 1), (5, 1)]),
    ((HIT, 5, 2, 0, 9), [(9, 0)]),
    ((NEW, 5, 2, 0, -1), [(26, 0)]),
]


def _fans(polygons: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    return Polygons.from_lists(polygons).fans()


def _encode(tris: np.ndarray, fan_start: np.ndarray | None, V: int,
            trace: np.ndarray | None = None) -> tuple[bytes, int]:
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=16)
    n = encode_faces(enc, tris, V, trace, fan_start=fan_start)
    return enc.finish(), n


def _decode(data: bytes, T: int, V: int, trace: np.ndarray | None = None) -> tuple[Polygons, int]:
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    fan_start = np.zeros(T, dtype=bool)
    tris, n = decode_faces(dec, T, V, trace, fan_start=fan_start)
    dec.finish()
    return Polygons.from_fans(tris, fan_start), n


def _rows(trace: np.ndarray, n: int) -> list[tuple[int, ...]]:
    cols = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_VALUE, sink.T_CTX]
    return [tuple(int(x) for x in r[cols]) for r in trace[:n]]


def test_the_walk_visits_the_hand_computed_elements_in_order():
    tris, fan_start = _fans(POLYGONS)
    assert fan_start.tolist() == [True, False, True, True, True, False]
    trace = sink.new_trace(64)
    data, n = _encode(tris, fan_start, 8, trace)
    assert _rows(trace, n) == [e for e, _ in EXPECTED]
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    for _, bins in EXPECTED:
        for ctx, b in bins:
            enc.decision(ctx, b)
    assert data == enc.finish()
    # Decoding traces the same elements, with bit positions, and gives the polygons back.
    trace2 = sink.new_trace(64)
    polygons, m = _decode(data, tris.shape[0], 8, trace2)
    assert polygons.to_lists() == POLYGONS and _rows(trace2, m) == [e for e, _ in EXPECTED]
    assert (trace2[:m, sink.T_BITPOS] >= 0).all()


def test_an_encode_rerun_after_a_full_buffer_traces_each_element_once():
    tris, fan_start = Polygons.from_lists(_quad_grid(12)).fans()
    big = sink.new_trace(mk.MAX_POLYGON_FACE_ELEMENTS * tris.shape[0])
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=1)
    n = encode_faces(enc, tris, 13 * 13, big, fan_start=fan_start)
    again, m = _encode(tris, fan_start, 13 * 13, sink.new_trace(big.shape[0]))
    assert enc.finish() == again and n == m


def test_polygons_flag_0_codes_exactly_the_main_profile_walk():
    """Without fan_start the walk is the Main-profile one; triangles with the flag add only
    face_fan_flag = 0 bins (the other elements are the same)."""
    tris = np.array([[0, 1, 2], [2, 1, 3], [0, 2, 5]], dtype=np.int64)
    t_main = sink.new_trace(64)
    main, n = _encode(tris, None, 6, t_main)
    t_poly = sink.new_trace(64)
    _, m = _encode(tris, np.ones(3, dtype=bool), 6, t_poly)
    rows = _rows(t_poly, m)
    assert [r for r in rows if r[0] != FAN] == _rows(t_main, n)
    assert [r[1] for r in rows if r[0] == FAN] == [1, 2] and all(r[3] == 0 for r in rows if r[0] == FAN)


# ---- a reading of 8.1.1 and 8.1.4 in plain Python (no compiled code) -----------------------

def _walk(incident: dict, faces: list, x: int, shift: int) -> list[int]:
    """The vertex ``shift`` corners after x in its 16 most recent incident corners."""
    return [faces[f][(k + shift) % 3] for f, k in incident.get(x, [])[:16]]


def _candidates(incident: dict, faces: list, j: int, i0: int, i1: int) -> list[int]:
    walks = [(i0, 2), (i0, 1)] if j == 1 else [(i1, 2), (i0, 1), (i1, 1), (i0, 2)]
    cand: list[int] = []
    for x, shift in walks:
        for w in _walk(incident, faces, x, shift):
            if len(cand) < 8 and w not in cand and w != i0 and (j == 1 or w != i1):
                cand.append(w)
    return cand


def _fan_ctx(incident: dict, faces: list, run: int, prev: int) -> int:
    """8.1.4: ctxIdx of face_fan_flag after the face faces[-1]."""
    g = len(faces) - 1
    a, c = faces[g][0], faces[g][2]
    for f, k in incident.get(a, [])[:16]:
        if f != g and c in (faces[f][(k + 1) % 3], faces[f][(k + 2) % 3]):
            return F3
    return (F0 if prev == 1 else F1) if run == 1 else F2


def _polygons_from_trace(rows: list[tuple[int, ...]], T: int) -> tuple[Polygons, list[int]]:
    """The polygons from the traced element values alone, and the face_fan_flag contexts
    8.1.4 gives (to compare with the traced ones)."""
    el = {(r[1], r[2] if r[0] != FAN else -1, r[0]): r[3] for r in rows}
    faces: list[list[int]] = []
    starts: list[bool] = []
    fan_ctx: list[int] = []
    incident: dict[int, list[tuple[int, int]]] = {}
    cache: list[int] = []
    seen: set[int] = set()
    last_new, run, prev = -1, 0, 0
    for t in range(T):
        fan = 0
        if t > 0:
            fan_ctx.append(_fan_ctx(incident, faces, run, prev))
            fan = el[(t, -1, FAN)]
        face = [faces[-1][0], faces[-1][2]] if fan else []
        for j in range(len(face), 3):
            cand = _candidates(incident, faces, j, face[0], face[-1]) if j else []
            if j and cand and el[(t, j, ADJ)] < len(cand):
                v = cand[el[(t, j, ADJ)]]
            elif el.get((t, j, HIT), 0):
                v = cache[el[(t, j, CACHE)]]
            else:
                v = last_new + 1 + el[(t, j, NEW)]
            face.append(v)
            if v not in seen:
                seen.add(v)
                last_new = v
        run, prev = (run + 1, prev) if fan else (1, run)
        faces.append(face)
        starts.append(not fan)
        for j, v in enumerate(face):
            incident.setdefault(v, []).insert(0, (t, j))
        for v in face:
            if v in cache:
                cache.remove(v)
            cache = [v] + cache[:255]
    tris = np.array(faces, dtype=np.int64).reshape(-1, 3)
    return Polygons.from_fans(tris, np.array(starts, dtype=bool)), fan_ctx


def test_the_reading_of_the_clauses_gives_the_hand_computed_contexts():
    rows = [e for e, _ in EXPECTED]
    polygons, ctx = _polygons_from_trace(rows, 6)
    assert polygons.to_lists() == POLYGONS
    assert ctx == [r[4] for r in rows if r[0] == FAN]


# ---- random polygon soups -----------------------------------------------------------------

@st.composite
def soups(draw: st.DrawFn) -> tuple[list[list[int]], int]:
    """Polygons of 3..8 corners over V vertices, with shared and repeated vertices."""
    V = draw(st.integers(1, 40))
    degrees = draw(st.lists(st.integers(3, 8), min_size=0, max_size=30))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return [rng.integers(0, V, d).tolist() for d in degrees], V


def _canonical(polygons: Polygons) -> list[tuple[int, ...]]:
    """Each polygon as its smallest rotation (the cyclic order kept), sorted."""
    out = []
    for p in polygons.to_lists():
        out.append(min(tuple(p[r:] + p[:r]) for r in range(len(p))))
    return sorted(out)


def _round_trip(polygons: Polygons, V: int, keep_order: bool) -> None:
    order = order_polygons(polygons, V, keep_order=keep_order, polygons_flag=True)
    coded = order.polygons(polygons)
    trace = sink.new_trace(mk.MAX_POLYGON_FACE_ELEMENTS * order.triangles.shape[0])
    data, n = _encode(order.triangles, order.fan_start, V, trace)
    back, m = _decode(data, order.triangles.shape[0], V)
    # Exactly the coded polygons: same corners in the same cyclic order and first corner.
    assert np.array_equal(back.offsets, coded.offsets) and np.array_equal(back.corners, coded.corners)
    assert _canonical(back) == _canonical(polygons)
    if keep_order:
        assert back.to_lists() == polygons.to_lists()
    assert np.array_equal(polygons.corners[order.corner_order(polygons)], back.corners)
    # The trace alone rebuilds them, with the contexts of 8.1.4.
    rows = _rows(trace, n)
    rebuilt, ctx = _polygons_from_trace(rows, order.triangles.shape[0])
    assert rebuilt.to_lists() == back.to_lists()
    assert ctx == [r[4] for r in rows if r[0] == FAN]
    # The counting sink tracks the coder.
    cost = faces_cost(order.triangles, V, order.fan_start)
    assert_prices_match(cost, 8 * len(data))


@settings(max_examples=60, deadline=None)
@given(soups(), st.booleans())
def test_random_polygon_soups_come_back_as_the_same_polygons(case, keep_order):
    polygons, V = case
    _round_trip(Polygons.from_lists(polygons), V, keep_order)


def _quad_grid(n: int) -> list[list[int]]:
    """An n × n grid of consistently oriented quads, vertices row by row."""
    return [[y * (n + 1) + x, y * (n + 1) + x + 1, (y + 1) * (n + 1) + x + 1, (y + 1) * (n + 1) + x]
            for y in range(n) for x in range(n)]


def test_a_mixed_grid_round_trips_in_both_orders_and_reordering_pays():
    rng = np.random.default_rng(5)
    quads = _quad_grid(10)
    polygons = []
    for q in (quads[i] for i in rng.permutation(len(quads))):
        r = int(rng.integers(0, 4))
        q = q[r:] + q[:r]
        # A fifth of the quads as two triangles; a hexagon with a repeated vertex, and a
        # 20-gon (above MAX_ROTATED_DEGREE: the search keeps its newest rotation).
        polygons += [q[:3], [q[0], q[2], q[3]]] if rng.random() < 0.2 else [q]
    polygons += [[3, 4, 5, 4, 17, 16], list(range(100, 110)) + list(range(120, 110, -1))]
    P = Polygons.from_lists(polygons)
    V = 11 * 11
    assert P.degrees.max() > MAX_ROTATED_DEGREE
    _round_trip(P, V, keep_order=True)
    _round_trip(P, V, keep_order=False)
    kept = order_polygons(P, V, keep_order=True)
    chosen = order_polygons(P, V)
    assert (faces_cost(chosen.triangles, V, chosen.fan_start)
            < 0.5 * faces_cost(kept.triangles, V, kept.fan_start))


def test_triangles_keep_the_main_profile_order():
    """Triangle-only input without polygons_flag is ordered exactly as order_faces orders it."""
    tris = np.array([q[:3] for q in _quad_grid(8)] + [[q[0], q[2], q[3]] for q in _quad_grid(8)])
    tris = tris[np.random.default_rng(2).permutation(len(tris))]
    order = order_polygons(Polygons.from_triangles(tris), 81)
    assert np.array_equal(order.triangles, order_faces(tris, 81)) and order.fan_start.all()
    with pytest.raises(ValueError, match="polygons_flag"):
        order_polygons(Polygons.from_lists(_quad_grid(2)), 9, polygons_flag=False)


# ---- refusals and damaged blocks -----------------------------------------------------------

def test_fans_that_do_not_continue_are_refused_before_coding():
    tris, fan_start = _fans(POLYGONS)
    bad = tris.copy()
    bad[1, 1] = 1                                   # t1 continues t0 but is (0, 1, 3)
    ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    for faces, starts, why in ((bad, fan_start, "triangle 1 continues"), (tris, ~fan_start, "first triangle"),
                               (tris, fan_start[:-1], "shape")):
        with pytest.raises(ValueError, match=why):
            count_faces(ctx, faces, 8, starts)
        with pytest.raises(ValueError, match=why):
            encode_faces(CabacEncoder(MESH_PRE_CTX_STATE), faces, 8, fan_start=starts)
    seq = DecodingContext(seq=SequenceHeader(num_vertices=8, num_faces=6))
    s = MeshPayload(ctx=seq, polygons_flag=True, fan_start=~fan_start)
    with pytest.raises(BitstreamError, match="first triangle") as e:
        FACES_CODEC.encode(CabacEncoder(MESH_PRE_CTX_STATE), s, tris)
    assert e.value.element == "face_fan_flag"


def test_the_codec_decodes_fan_start_into_the_payload_and_traces_the_flag():
    tris, fan_start = _fans(POLYGONS)
    seq = DecodingContext(seq=SequenceHeader(num_vertices=8, num_faces=6))
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    FACES_CODEC.encode(enc, MeshPayload(ctx=seq, polygons_flag=True, fan_start=fan_start), tris)
    data = enc.finish()
    s = MeshPayload(ctx=seq, polygons_flag=True)
    faces, lines = FACES_CODEC.decode_elements(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), s)
    assert np.array_equal(faces, tris) and np.array_equal(s.fan_start, fan_start)
    flags = [ln.element for ln in lines if ln.element.startswith("face_fan_flag")]
    assert flags == [f"face_fan_flag[{t}]" for t in range(1, 6)]
    assert len(lines) == len(EXPECTED)


def _damaged(data: bytes, rng: random.Random) -> bytes:
    buf = bytearray(data)
    kind = rng.randrange(3)
    if kind == 0:
        return bytes(buf[:rng.randrange(len(buf))])
    if kind == 1:
        p = rng.randrange(8 * len(buf))
        buf[p // 8] ^= 1 << (p % 8)
    else:
        p = rng.randrange(len(buf))
        buf[p:p + 3] = bytes(rng.randrange(256) for _ in range(3))
    return bytes(buf)


def _read(data: bytes, T: int, V: int) -> None:
    """Decode, or raise BitstreamError; whatever decodes is a set of valid fans."""
    try:
        polygons, _ = _decode(data, T, V)
    except BitstreamError:
        return
    assert polygons.num_triangles == T and (polygons.degrees >= 3).all()
    assert polygons.corners.size == 0 or 0 <= polygons.corners.min() <= polygons.corners.max() < V


def test_truncated_or_corrupt_blocks_raise_only_bitstream_errors():
    tris, fan_start = Polygons.from_lists(_quad_grid(6)).fans()
    data, _ = _encode(tris, fan_start, 49)
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            _decode(data[:n], tris.shape[0], 49)
    rng = random.Random(3)
    for _ in range(300):
        _read(_damaged(data, rng), tris.shape[0], 49)


@settings(max_examples=60, deadline=None)
@given(soups(), st.integers(0, 2**32 - 1))
def test_damaged_blocks_of_random_soups_raise_only_bitstream_errors(case, seed):
    polygons, V = case
    tris, fan_start = Polygons.from_lists(polygons).fans()
    data, _ = _encode(tris, fan_start, V)
    rng = random.Random(seed)
    for _ in range(6):
        _read(_damaged(data, rng), tris.shape[0], V)
        _read(_damaged(data, rng), tris.shape[0] + rng.randrange(3), max(1, V - rng.randrange(3)))
