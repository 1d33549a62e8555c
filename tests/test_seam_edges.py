"""seam_edges( ): the welded form's seams coded once (seam_edges_flag 1, docs/copies.md 7.2.9, 8.1.9).

mesh_faces( ) over the welded vertices and seam_edges( ) round-trip over random
seamed soups and surfaces numbered vertex by vertex (a group's members following
its head), charts meeting a vertex twice included; the walk's contexts and values
equal a plain-Python reading of 8.1.9; the counting sink prices what the coder
writes; what the form cannot code is refused; damaged blocks raise BitstreamError.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import seam_kernels as sk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.copies import check_first, coded_index
from famc.bitstream.errors import BitstreamError
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, decode_faces, encode_faces
from famc.bitstream.diagonals import initial_states
from famc.bitstream.seams import count_seams, decode_seams, edge_tables, encode_seams


def seam_errors(welded, faces, first) -> str | None:
    """Why seam_edges( ) cannot code ``faces`` over ``welded`` with ``first`` (the counting walk's
    refusal), or None."""
    try:
        count_seams(initial_states(), welded, faces, first)
    except ValueError as e:
        return str(e)
    return None


def _vertex_major(welded: np.ndarray, chart: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(output triangles, first): every welded vertex split once per chart using it, the copies
    numbered right after their head (vertex by vertex), heads in welded order."""
    T = welded.shape[0]
    keys = sorted({(int(w), int(chart[f])) for f in range(T) for w in welded[f]})
    index = {k: i for i, k in enumerate(keys)}
    faces = np.array([[index[(int(w), int(chart[f]))] for w in welded[f]] for f in range(T)], np.int64)
    head = {}
    first = np.array([head.setdefault(w, i) for i, (w, _) in enumerate(keys)], np.int64)
    return faces, check_first(first)


def _grid(n: int) -> np.ndarray:
    """(2n², 3) triangles of an n × n grid of quads (vertices (n + 1)²), consistently oriented."""
    tris = []
    for y in range(n):
        for x in range(n):
            a, b, c, d = y * (n + 1) + x, y * (n + 1) + x + 1, (y + 1) * (n + 1) + x, (y + 1) * (n + 1) + x + 1
            tris += [(a, b, d), (a, d, c)]
    return np.array(tris, np.int64)


@st.composite
def seamed(draw):
    """(output triangles, first) of a grid or a random soup, cut into random charts."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        welded = _grid(draw(st.integers(1, 6)))
        welded = welded[rng.permutation(welded.shape[0])]
    else:
        V = draw(st.integers(3, 25))
        welded = rng.integers(0, V, (draw(st.integers(1, 40)), 3))
        _, welded = np.unique(welded, return_inverse=True)           # no unused welded vertex
        welded = welded.reshape(-1, 3)
    chart = rng.integers(0, draw(st.integers(1, 6)), welded.shape[0])
    return _vertex_major(welded, chart)


def _round_trip(faces: np.ndarray, first: np.ndarray, trace: np.ndarray | None = None):
    welded = coded_index(first)[faces]
    V = int(coded_index(first).max()) + 1
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_faces(enc, welded, V)
    rows = encode_seams(enc, welded, faces, first, trace=trace)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    got_welded, _ = decode_faces(dec, welded.shape[0], V)
    got_first, got_faces, _ = decode_seams(dec, got_welded, V, first.size)
    dec.finish()
    return data, welded, V, rows, got_first, got_faces


@settings(max_examples=80, deadline=None)
@given(seamed())
def test_round_trip(case):
    faces, first = case
    assert seam_errors(coded_index(first)[faces], faces, first) is None
    _, _, _, _, got_first, got_faces = _round_trip(faces, first)
    assert np.array_equal(got_first, first) and np.array_equal(got_faces, faces)


def _reference(welded: np.ndarray, faces: np.ndarray, first: np.ndarray) -> list[tuple[int, int, int]]:
    """(element, ctxIdx or -1, value) of every element by a plain reading of 8.1.9."""
    T = welded.shape[0]
    V = int(welded.max()) + 1
    rows, seams, known = [], np.zeros(V, int), np.zeros(V, int)
    twin = {}
    half = {}
    for f in range(T):
        for j in range(3):
            half.setdefault((welded[f, j], welded[f, (j + 1) % 3]), []).append((f, j))
    for (a, b), hs in half.items():
        back = half.get((b, a), [])
        if a != b and len(hs) == 1 and len(back) == 1 and back[0][0] != hs[0][0]:
            twin[hs[0]] = back[0]
    degree, border = np.zeros(V, int), np.zeros(V, int)
    for f in range(T):
        for j in range(3):
            if (f, j) in twin:
                degree[welded[f, j]] += 1
            else:
                border[welded[f, j]] = border[welded[f, (j + 1) % 3]] = 1

    def state(x):
        s = min(seams[x], 2)
        if border[x]:
            return 5 + s
        return 4 if s == 2 else 2 * s + int(known[x] + 1 == degree[x])

    parent = list(range(3 * T))

    def find(c):
        while parent[c] != c:
            c = parent[c]
        return c

    for f in range(T):
        for j in range(3):
            if (f, j) not in twin or twin[(f, j)][0] < f:
                continue
            u, k = twin[(f, j)]
            a, b = welded[f, j], welded[f, (j + 1) % 3]
            s = int(faces[f, j] != faces[u, (k + 1) % 3] or faces[f, (j + 1) % 3] != faces[u, k])
            lo, hi = sorted((state(a), state(b)))
            rows.append((sk.EL_SEAM, sk.CTX_SEAM_FLAG + hi * (hi + 1) // 2 + lo, s))
            seams[a] += s
            seams[b] += s
            known[a] += 1
            known[b] += 1
            if not s:
                for c1, c2 in ((3 * f + j, 3 * u + (k + 1) % 3), (3 * f + (j + 1) % 3, 3 * u + k)):
                    r1, r2 = find(c1), find(c2)
                    parent[max(r1, r2)] = min(r1, r2)
    wedges = {}
    for c in range(3 * T):
        if find(c) == c:
            wedges.setdefault(int(welded[c // 3, c % 3]), []).append(c)
    member = np.arange(first.size) - first
    kin = np.bincount(coded_index(first), minlength=V)
    taken = {}
    for g in range(V):
        ws = wedges.get(g, [])
        if len(ws) < 2:
            for c in ws:
                taken[c] = 0
            continue
        mem = [int(member[faces[c // 3, c % 3]]) for c in ws]
        one_each = sorted(mem) == list(range(len(ws))) and kin[g] == len(ws)
        rows.append((sk.EL_MEMBERS, sk.CTX_MEMBERS, int(one_each)))
        if one_each and len(ws) == 2:
            f0 = ws[0] // 3
            ctx = 0
            for i in range(3):
                x = int(welded[f0, i])
                if x < g and len(wedges.get(x, [])) >= 2:
                    ctx = 1 + int(taken[find(3 * f0 + i)] != 0)
                    break
            rows.append((sk.EL_SWAP, sk.CTX_SWAP + ctx, int(mem[0] != 0)))
        elif one_each:
            rest = list(range(len(ws)))
            for m in mem[:-1]:
                rows.append((sk.EL_MEMBER_IDX, -1, rest.index(m)))
                rest.remove(m)
        else:
            rows.append((sk.EL_NUM_MEMBERS, -1, int(kin[g]) - 1))
            rows.extend((sk.EL_MEMBER, -1, m) for m in mem)
        for c, m in zip(ws, mem):
            taken[c] = m
    return rows


@settings(max_examples=60, deadline=None)
@given(seamed())
def test_the_walk_reads_8_1_9(case):
    """Every element's context and value equal a plain reading of 8.1.9."""
    faces, first = case
    trace = sink.new_trace(6 * faces.shape[0] + 2 * first.size + 1)
    rows = _round_trip(faces, first, trace)[3]
    got = [(int(r[sink.T_ELEMENT]), int(r[sink.T_CTX]), int(r[sink.T_VALUE])) for r in trace[:rows]]
    got = [g for g in got if g[0] >= sk.EL_SEAM]
    assert got == _reference(coded_index(first)[faces], faces, first)


@settings(max_examples=30, deadline=None)
@given(seamed())
def test_the_count_prices_what_the_coder_writes(case):
    faces, first = case
    welded = coded_index(first)[faces]
    bits = count_seams(initial_states(), welded, faces, first)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_seams(enc, welded, faces, first)
    real = 8 * len(enc.finish())          # the block's end adds up to two bytes
    assert abs(bits - real) <= 0.02 * real + 16


def test_a_chart_meeting_a_vertex_twice_takes_the_escape():
    """Two wedges of one vertex in one chart (one member): wedge_members_flag 0, then its count."""
    welded = _grid(2)                     # the centre vertex 4 has six triangles around it
    chart = np.zeros(welded.shape[0], np.int64)
    around = [f for f in range(welded.shape[0]) if 4 in welded[f]]
    chart[around[0]] = chart[around[3]] = 1       # two opposite triangles share a chart
    faces, first = _vertex_major(welded, chart)
    trace = sink.new_trace(6 * faces.shape[0] + 2 * first.size + 1)
    _, _, _, rows, got_first, got_faces = _round_trip(faces, first, trace)
    assert np.array_equal(got_first, first) and np.array_equal(got_faces, faces)
    elements = [int(r[sink.T_ELEMENT]) for r in trace[:rows]]
    assert sk.EL_NUM_MEMBERS in elements


def test_what_the_form_cannot_code_is_refused():
    welded = _grid(2)
    chart = (np.arange(welded.shape[0]) % 2).astype(np.int64)
    # chart by chart: the members no longer follow their heads
    T = welded.shape[0]
    keys = sorted({(int(chart[f]), int(w)) for f in range(T) for w in welded[f]})
    index = {k: i for i, k in enumerate(keys)}
    faces = np.array([[index[(int(chart[f]), int(w))] for w in welded[f]] for f in range(T)], np.int64)
    head = {}
    first = check_first(np.array([head.setdefault(w, i) for i, (_, w) in enumerate(keys)], np.int64))
    assert "follow its head" in (seam_errors(coded_index(first)[faces], faces, first) or "")
    # a copy that no corner uses: more members than wedges
    faces, first = _vertex_major(welded, chart)
    extra = np.r_[first, first[-1]]
    assert seam_errors(coded_index(extra)[faces], faces, extra) is not None
    with pytest.raises(ValueError):
        count_seams(initial_states(), coded_index(extra)[faces], faces, extra)


def test_edge_tables():
    """Twins only across an edge met once each way; 2 -> 0 occurs twice, so 0 - 2 is no interior edge."""
    welded = np.array([[0, 1, 2], [2, 1, 3], [0, 2, 4], [4, 2, 0]], np.int64)
    twin, degree, border = edge_tables(welded, 5)
    expected = np.full(12, -1)
    for h, t in ((1, 3), (7, 9), (8, 11)):
        expected[h], expected[t] = t, h
    assert twin.tolist() == expected.tolist()
    assert degree.tolist() == [1, 1, 2, 0, 2]
    assert border.tolist() == [1, 1, 1, 1, 0]


@settings(max_examples=40, deadline=None)
@given(seamed(), st.integers(0, 2**32 - 1))
def test_damaged_blocks_raise_bitstream_errors_only(case, seed):
    faces, first = case
    data, welded, V, *_ = _round_trip(faces, first)
    rng = np.random.default_rng(seed)
    bad = bytearray(data)
    for _ in range(1 + len(bad) // 8):
        bad[rng.integers(len(bad))] ^= 1 << int(rng.integers(8))
    dec = CabacDecoder(bytes(bad), pre_ctx_state=MESH_PRE_CTX_STATE)
    try:
        got_welded, _ = decode_faces(dec, welded.shape[0], V)
        got_first, got_faces, _ = decode_seams(dec, got_welded, V, first.size)
        dec.finish()
    except BitstreamError:
        return
    assert got_faces.shape == faces.shape and got_first.size == first.size


# ---- the encoder's choice and the whole stream ----------------------------------------------

@pytest.mark.parametrize("moved", [False, True])
def test_the_encoder_codes_the_seams_once_where_the_numbering_allows_and_the_asset_round_trips(moved):
    """Copies right after their vertex: seam_edges_flag 1, smaller than with the flag refused,
    the same decoded asset; a copy moved away from its head (c23's numbering): the flag stays 0."""
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    from famc.conformance.asset_streams import _asset
    from famc.decoder import decode
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    from famc.encoder.samples import make_sample
    frames, surface = _asset(make_sample("elastic_wave", frames=4), charts=30, seed=13, uv_scale=1.0,
                             vertex_major=True, moved=moved, pinch=True)
    got = {}
    for allowed in (False, True):
        cfg = EncoderConfig(qp=18, segment_frames=4, jobs=1, seam_edges=allowed)
        r = encode_animation(frames, surface.polygons.fans()[0], cfg, surface=surface)
        mesh = parse_stream(r.data).of_type(UnitType.MESH)[0]
        out = decode(r.data)
        assert mesh.welded_faces_flag
        got[allowed] = (len(r.data), bool(mesh.seam_edges_flag), out)
        groups = coded_index(mesh.first)
        for g in np.unique(groups):          # copies decode bit-identical, in every frame
            members = np.flatnonzero(groups == g)
            assert (out.frames[:, members] == out.frames[:, members[:1]]).all()
    assert got[False][1] is False and got[True][1] is (not moved)
    if not moved:
        assert got[True][0] < got[False][0]
    a, b = got[False][2], got[True][2]
    assert np.array_equal(a.frames, b.frames)
    assert a.surface.polygons.to_lists() == b.surface.polygons.to_lists()


def _fan(n: int, chart_of) -> tuple[np.ndarray, np.ndarray]:
    """A closed fan of n triangles around vertex 0 (rim vertices 1..n), triangle i in chart_of(i)."""
    welded = np.array([(0, 1 + i, 1 + (i + 1) % n) for i in range(n)], np.int64)
    return _vertex_major(welded, np.array([chart_of(i) for i in range(n)], np.int64))


def test_more_than_64_wedges_take_the_escape_and_one_member_each_is_refused():
    """Above MAX_ONE_EACH wedges wedge_members_flag is inferred 0: two charts alternating around a
    vertex of 70 wedges round-trip through the escape; 70 charts (one member per wedge) cannot
    be coded, and the decoder's work stays bounded."""
    faces, first = _fan(70, lambda i: i % 2)
    trace = sink.new_trace(6 * faces.shape[0] + 2 * first.size + 1)
    _, _, _, rows, got_first, got_faces = _round_trip(faces, first, trace)
    assert np.array_equal(got_first, first) and np.array_equal(got_faces, faces)
    centre = [r for r in trace[:rows] if r[sink.T_I0] == 0 and r[sink.T_ELEMENT] in (sk.EL_MEMBERS, sk.EL_NUM_MEMBERS)]
    assert [int(r[sink.T_ELEMENT]) for r in centre] == [sk.EL_NUM_MEMBERS]
    faces, first = _fan(70, lambda i: i)
    assert "one per wedge" in (seam_errors(coded_index(first)[faces], faces, first) or "")
    faces, first = _fan(64, lambda i: i)          # at the cap: one member each, coded
    _, _, _, _, got_first, got_faces = _round_trip(faces, first)
    assert np.array_equal(got_first, first) and np.array_equal(got_faces, faces)
