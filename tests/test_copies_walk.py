"""``vertex_copies( )`` (docs/copies.md 7.2.5, 8.1.5) is one walk over bin sinks.

The element order and contexts are checked against a sequence worked out by hand
from the text; the bins against a plain-Python reading of 8.1.5 (written here,
no compiled code) coded one by one with the Python CabacEncoder; the counting
sink against the coder; the element trace for completeness (the grouping
rebuilt from the traced values alone by the same reading); decoding of damaged
blocks for raising BitstreamError and nothing else.
"""
from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import shared_sequence
from famc.bitstream import copies_kernels as ck
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.copies import (COPIES_CODEC, CopiesCodec, check_first, coded_index, count_copies,
                                   decode_copies, encode_copies, loop_neighbours)
from famc.bitstream.errors import BitstreamError
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.bitstream.mesh_kernels import CTX_COPY

FLAG, CAND, OPEN_FLAG, OPEN_IDX, HEAD_IDX = ck.EL_FLAG, ck.EL_CAND, ck.EL_OPEN_FLAG, ck.EL_OPEN_IDX, ck.EL_HEAD_IDX
C = CTX_COPY
BYPASS = None

# ---- a hand-computed case -----------------------------------------------------------------
# Two triangles (0, 1, 2), (2, 1, 3) sharing edge 1-2, split into two charts: output vertices
# 0, 1, 2 (chart A), 3 = copy of 2, 4 = copy of 1, 5 (chart B); 6 isolated, 7 an isolated
# copy of 6.  Every edge is a boundary edge: next = 0→1→2→0 and 3→4→5→3 (prev the reverse).
FACES = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64)
FIRST = np.array([0, 1, 2, 2, 1, 5, 6, 6], dtype=np.int64)
#: (element, v, value, ctxIdx or -1) and its bins (ctxIdx or BYPASS, bin), from 8.1.5:
#: v1: prev 0 decoded (d 1, a group of one: no entry), next 2 undecoded then 0 (d 2): no
#:     candidate, two decoded sides: flagCtx 4.  v2 likewise.  Open list [0, 1, 2].
#: v3: both walks go round chart B back to 3: flagCtx 2; a copy of 2, open at position 2:
#:     copy_src_open_flag (ctx 11, boundary v) 1, TB(2, n = 3): k 1, u 1, 2 + 1 = 11b.
#:     Group 2 closes: open [0, 1].
#: v4: prev 3 (d 1) has twin 2, prev(2) = 1; next 5 undecoded then 3 (d 2): twin 2,
#:     next(next(2)) = 1.  Entries [1, 1]: one candidate, confirmed: flagCtx 7;
#:     copy_cand_idx 0 (TU cMax 1, ctx 8).  Open [0].
#: v5: prev 4 (twin 1, prev(1) = 0) and next 3 (twin 2, next(2) = 0), both d 1: entries
#:     [0, 0], flagCtx 7, but not a copy.  Open [0, 5].
#: v6: isolated, flagCtx 0, not a copy.  v7: isolated copy of 6: flagCtx 0; 6 is not open
#:     (not a boundary vertex): copy_src_open_flag (ctx 12, v not boundary) 0, heads
#:     [0, 1, 2, 5, 6]: copy_src_head_idx 5 - 1 - 4 = 0 in TB(n = 5): k 2, u 3: 00b.
EXPECTED = [
    ((FLAG, 1, 0, C + 4), [(C + 4, 0)]),
    ((FLAG, 2, 0, C + 4), [(C + 4, 0)]),
    ((FLAG, 3, 1, C + 2), [(C + 2, 1)]),
    ((OPEN_FLAG, 3, 1, C + 11), [(C + 11, 1)]),
    ((OPEN_IDX, 3, 2, -1), [(BYPASS, 1), (BYPASS, 1)]),
    ((FLAG, 4, 1, C + 7), [(C + 7, 1)]),
    ((CAND, 4, 0, -1), [(C + 8, 0)]),
    ((FLAG, 5, 0, C + 7), [(C + 7, 0)]),
    ((FLAG, 6, 0, C + 0), [(C + 0, 0)]),
    ((FLAG, 7, 1, C + 0), [(C + 0, 1)]),
    ((OPEN_FLAG, 7, 0, C + 12), [(C + 12, 0)]),
    ((HEAD_IDX, 7, 0, -1), [(BYPASS, 0), (BYPASS, 0)]),
]
COLS = [sink.T_ELEMENT, sink.T_I0, sink.T_VALUE, sink.T_CTX]


def _rows(trace: np.ndarray, n: int) -> list[tuple[int, ...]]:
    return [tuple(int(x) for x in r[COLS]) for r in trace[:n]]


def _code_bins(bins: list[tuple[int | None, int]]) -> bytes:
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    for ctx, b in bins:
        enc.bypass(b) if ctx is BYPASS else enc.decision(ctx, b)
    return enc.finish()


def _encode(faces: np.ndarray, first: np.ndarray, trace: np.ndarray | None = None,
            capacity: int = 1024) -> tuple[bytes, int]:
    enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=capacity)
    rows = encode_copies(enc, faces, first, trace)
    return enc.finish(), rows


def _decode(data: bytes, faces: np.ndarray, vout: int, **kw) -> tuple[np.ndarray, int]:
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    first, rows = decode_copies(dec, faces, vout, **kw)
    dec.finish()
    return first, rows


def test_the_walk_visits_the_hand_computed_elements_in_order():
    prv, nxt, vclass = loop_neighbours(FACES, 8)
    assert nxt.tolist() == [1, 2, 0, 4, 5, 3, -1, -1] and prv.tolist() == [2, 0, 1, 5, 3, 4, -1, -1]
    assert vclass.tolist() == [ck.CLASS_BOUNDARY] * 6 + [ck.CLASS_ISOLATED] * 2
    trace = sink.new_trace(64)
    data, n = _encode(FACES, FIRST, trace)
    assert _rows(trace, n) == [e for e, _ in EXPECTED]
    assert data == _code_bins([b for _, bins in EXPECTED for b in bins])
    # Decoding traces the same elements, each with its bit position and cost.
    trace2 = sink.new_trace(64)
    first, m = _decode(data, FACES, 8, num_coded=5, trace=trace2)
    assert np.array_equal(first, FIRST) and _rows(trace2, m) == [e for e, _ in EXPECTED]
    assert (trace2[:m, sink.T_BITPOS] >= 0).all()
    tb = trace2[:m][trace2[:m, sink.T_ELEMENT] == OPEN_IDX]
    assert (tb[:, sink.T_COST] == 2 * sink.ONE_BIT).all()


def test_an_encode_rerun_after_a_full_buffer_traces_each_element_once():
    faces, first = _seam_sample(40)
    trace = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size)
    small, n_small = _encode(faces, first, trace, capacity=1)
    big, n_big = _encode(faces, first, sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size))
    assert small == big and n_small == n_big and len(big) > 16


# ---- a reading of 8.1.5 in plain Python (no compiled code) --------------------------------

def _ref_loops(faces: np.ndarray, vout: int) -> tuple[list[int], list[int], list[int]]:
    """Boundary loops and vertex classes, face-edge by face-edge."""
    uses: dict[tuple[int, int], int] = {}
    edges = []
    for f, tri in enumerate(faces.tolist()):
        for j in range(3):
            a, b = tri[j], tri[(j + 1) % 3]
            if a != b:
                uses[(min(a, b), max(a, b))] = uses.get((min(a, b), max(a, b)), 0) + 1
                edges.append((a, b))
    nxt, prv = [-1] * vout, [-1] * vout
    for a, b in edges:                                     # in order of c = 3f + j
        if uses[(min(a, b), max(a, b))] == 1:
            if nxt[a] < 0:
                nxt[a] = b
            if prv[b] < 0:
                prv[b] = a
    used = set(faces.reshape(-1).tolist())
    cls = [2 if nxt[v] >= 0 or prv[v] >= 0 else (1 if v in used else 0) for v in range(vout)]
    return prv, nxt, cls


def _ref_candidates(v, prv, nxt, cls, first, members):
    """(cand heads, flagCtx) of 8.1.5."""
    if cls[v] != 2:
        return [], cls[v]
    sides = []
    for step in (prv, nxt):
        x, found = v, (0, -1)
        for d in range(1, ck.MAX_STEPS + 1):
            x = step[x]
            if x < 0 or x == v:
                break
            if x < v:
                found = (d, x)
                break
        sides.append((found, step))
    if sides[1][0][0] > 0 and (sides[0][0][0] == 0 or sides[1][0][0] < sides[0][0][0]):
        sides.reverse()
    entries, d0 = [], 0
    for (d, x), step in sides:
        if d == 0 or len(members[first[x]]) < 2:
            continue
        before = len(entries)
        for m in [m for m in members[first[x]] if m != x][:ck.MAX_TWINS]:
            y = m
            for _ in range(d):
                y = step[y] if y >= 0 else -1
            if 0 <= y < v:
                entries.append(first[y])
        if len(entries) > before and d0 == 0:
            d0 = d
    if not entries:
        return [], 2 + (sides[0][0][0] > 0) + (sides[1][0][0] > 0)
    distinct = list(dict.fromkeys(entries))
    cand = ([h for h in distinct if len(members[h]) == 1] + [h for h in distinct if len(members[h]) > 1])
    cand = cand[:ck.MAX_COPY_CAND]
    if entries.count(cand[0]) >= 2:
        return cand, 7
    return cand, 5 if d0 == 1 else 6


def _tb_bins(value: int, n: int) -> list[tuple[None, int]]:
    k = n.bit_length() - 1
    u = (1 << (k + 1)) - n
    code, nb = (value, k) if value < u else (value + u, k + 1)
    return [(BYPASS, (code >> i) & 1) for i in range(nb - 1, -1, -1)]


def _ref_walk(faces: np.ndarray, vout: int, first: np.ndarray | None = None,
              values: dict | None = None) -> tuple[list, list[int]]:
    """8.1.5 from ``first`` (giving the elements and their bins) or from the traced element
    ``values`` {(element, v): value} (giving ``first``)."""
    prv, nxt, cls = _ref_loops(faces, vout)
    out: list = []
    got: list[int] = []
    members: dict[int, list[int]] = {}
    heads: list[int] = []
    open_list: list[int] = []

    def element(el, v, value, bins_of, ctx=-1):
        if values is not None:
            value = values[(el, v)]
        out.append(((el, v, value, ctx), bins_of(value)))
        return value

    for v in range(vout):
        h = v
        if v > 0:
            cand, fctx = _ref_candidates(v, prv, nxt, cls, got, members)
            want = None if values is not None else int(first[v])
            c = C + fctx
            if element(FLAG, v, int(want != v) if want is not None else 0, lambda b: [(c, b)], c):
                n = len(cand)
                p = n if want is None or want not in cand else cand.index(want)
                if n:
                    base = C + 8 if n == 1 else C + 9
                    p = element(CAND, v, p, lambda p: [(base + min(i, 0 if n == 1 else 1), int(i < p))
                                                        for i in range(min(p + 1, n))])
                if p < n:
                    h = cand[p]
                else:
                    is_open = 0
                    if open_list:
                        oc = C + 11 if cls[v] == 2 else C + 12
                        is_open = element(OPEN_FLAG, v, int(want in open_list), lambda b: [(oc, b)], oc)
                    if is_open:
                        i = open_list.index(want) if want is not None else 0
                        h = open_list[element(OPEN_IDX, v, i, lambda i: _tb_bins(i, len(open_list)))]
                    else:
                        i = len(heads) - 1 - heads.index(want) if want is not None else 0
                        h = heads[len(heads) - 1 - element(HEAD_IDX, v, i, lambda i: _tb_bins(i, len(heads)))]
        got.append(h)
        if h == v:
            heads.append(v)
            members[v] = [v]
            if cls[v] == 2:
                open_list.append(v)
        else:
            if len(members[h]) == 1 and h in open_list:
                p = open_list.index(h)
                last = open_list.pop()
                if last != h:
                    open_list[p] = last
            members[h].append(v)
    return out, got


# ---- random inputs -----------------------------------------------------------------------

@st.composite
def soups(draw):
    """A random triangle soup over Vout vertices (degenerate and non-manifold faces, isolated
    vertices, T = 0 included) and a random valid grouping of its vertices."""
    vout = draw(st.integers(0, 40))
    T = draw(st.integers(0, 30)) if vout else 0
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, max(vout, 1), (T, 3)).astype(np.int64)
    p_copy = draw(st.sampled_from([0.0, 0.3, 0.8]))
    first = np.arange(vout)
    for v in range(1, vout):
        if rng.random() < p_copy:
            first[v] = first[rng.integers(0, v)]
    return faces, first


def _seam_sample(charts: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    from famc.encoder.samples import make_sample
    from famc.encoder.welding import coincident_groups
    s = make_sample("articulated_chain")
    v = split_seams(s.frames, s.faces, grow_charts(s.faces, charts, seed=seed))
    return v.faces, coincident_groups(v.frames)


def _check_round_trip(faces: np.ndarray, first: np.ndarray) -> None:
    trace = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size + 1)
    data, n = _encode(faces, first, trace)
    expected, _ = _ref_walk(faces, first.size, first=first)
    assert _rows(trace, n) == [e for e, _ in expected]
    assert data == _code_bins([b for _, bins in expected for b in bins])
    V = int(np.count_nonzero(first == np.arange(first.size)))
    got, _ = _decode(data, faces, first.size, num_coded=V)
    assert np.array_equal(got, first)


@settings(max_examples=150)
@given(soups())
def test_round_trip_and_reference_bins_on_random_soups(case):
    _check_round_trip(*case)


@pytest.mark.parametrize("charts,seed", [(5, 0), (20, 1), (60, 2)])
def test_round_trip_and_reference_bins_on_split_seams(charts, seed):
    faces, first = _seam_sample(charts, seed)
    assert np.count_nonzero(first != np.arange(first.size)) > 0
    _check_round_trip(faces, first)
    # Any valid grouping of the same vertices codes too (the source may be any group).
    rng = np.random.default_rng(seed)
    other = np.arange(first.size)
    for v in range(1, first.size):
        if rng.random() < 0.1:
            other[v] = other[rng.integers(0, v)]
    _check_round_trip(faces, other)


def test_round_trip_on_a_real_variant():
    from famc.conformance.evaluation.variants import grow_charts, split_seams
    from famc.encoder.formats import read_animation
    from famc.encoder.welding import coincident_groups
    a = read_animation(*shared_sequence("horse-gallop"))
    v = split_seams(a.frames[:2], a.faces, grow_charts(a.faces, 100, seed=0))
    first = coincident_groups(v.frames)
    data, _ = _encode(v.faces, first)
    got, _ = _decode(data, v.faces, first.size, num_coded=a.frames.shape[1])
    assert np.array_equal(got, first)
    assert len(data) < 660          # 1 % of the stream this variant makes (docs/copies.md)


@pytest.mark.parametrize("charts", [8, 40])
def test_the_counting_sink_prices_what_the_coder_spends(charts):
    faces, first = _seam_sample(charts)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_copies(enc, faces, first)
    ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    estimate = count_copies(ctx, faces, first)
    assert np.array_equal(ctx, enc.ctx)          # the states advanced exactly as the coder's
    real = 8 * len(enc.finish())
    assert abs(estimate - real) <= 0.02 * real + 16
    # Traced, the count records the coder's elements with their costs.
    trace = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size)
    assert count_copies(np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx), faces, first, trace) == estimate
    traced = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size)
    n = encode_copies(CabacEncoder(MESH_PRE_CTX_STATE), faces, first, traced)
    assert np.array_equal(trace[:n, :sink.T_BITPOS], traced[:n, :sink.T_BITPOS])
    assert trace[:n, sink.T_COST].sum() / sink.ONE_BIT == estimate


# ---- the block codec and its element trace ------------------------------------------------

class _Payload:
    def __init__(self, faces: np.ndarray, vout: int, num_vertices: int) -> None:
        self.faces, self.num_output_vertices, self.num_vertices = faces, vout, num_vertices


def _values(lines: list) -> dict[tuple[int, int], int]:
    ids = {name: el for el, name in ck.ELEMENT_NAMES.items()}
    out = {}
    for line in lines:
        name, _, rest = line.element.partition("[")
        out[(ids[name], int(rest.rstrip("]")))] = int(str(line.value).split()[0])
    return out


@pytest.mark.parametrize("case", ["hand", "seams", "soup"])
def test_the_element_trace_is_complete(case):
    if case == "hand":
        faces, first = FACES, FIRST
    elif case == "seams":
        faces, first = _seam_sample(30, 3)
    else:
        rng = np.random.default_rng(5)
        faces = rng.integers(0, 50, (40, 3))
        first = np.arange(50)
        first[rng.random(50) < 0.4] = 0
        first[0] = 0
    V = int(np.count_nonzero(first == np.arange(first.size)))
    s = _Payload(faces, first.size, V)
    codec = CopiesCodec(num_coded="num_vertices")
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    codec.encode(enc, s, first)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    got, lines = codec.decode_elements(dec, s)
    dec.finish()
    assert np.array_equal(got, first)
    rebuilt = np.array(_ref_walk(faces, first.size, values=_values(lines))[1], dtype=np.int64)
    assert np.array_equal(rebuilt, first)
    assert codec.summary(got) == f"{first.size} output vertices, {first.size - V} copies"
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    assert np.array_equal(COPIES_CODEC.decode(dec, s), first)


# ---- damaged blocks ------------------------------------------------------------------------

def _damaged_reads(data: bytes, faces: np.ndarray, vout: int, V: int, rng: random.Random, n: int) -> int:
    rejected = 0
    for i in range(n):
        buf = bytearray(data)
        if i % 3 == 0:
            buf = buf[:rng.randrange(len(buf))]
        elif i % 3 == 1:
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        else:
            p = rng.randrange(len(buf))
            buf[p:p + 4] = bytes(rng.randrange(256) for _ in range(4))
        try:
            got, _ = _decode(bytes(buf), faces, vout, num_coded=V)
        except BitstreamError:
            rejected += 1
            continue
        check_first(got)               # whatever decodes is a valid grouping
    return rejected


def test_truncated_or_corrupt_blocks_raise_only_bitstream_errors():
    faces, first = _seam_sample(30)
    V = int(np.count_nonzero(first == np.arange(first.size)))
    data, _ = _encode(faces, first)
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            _decode(data[:n], faces, first.size, num_coded=V)
    assert _damaged_reads(data, faces, first.size, V, random.Random(7), 300) > 200


@settings(max_examples=60)
@given(soups(), st.integers(0, 2**32 - 1))
def test_damaged_blocks_of_random_soups_raise_only_bitstream_errors(case, seed):
    faces, first = case
    V = int(np.count_nonzero(first == np.arange(first.size)))
    data, _ = _encode(faces, first)
    _damaged_reads(data, faces, first.size, V, random.Random(seed), 6)


def test_a_wrong_number_of_coded_vertices_is_named():
    data, _ = _encode(FACES, FIRST)
    with pytest.raises(BitstreamError, match="num_vertices") as e:
        _decode(data, FACES, 8, num_coded=6)
    assert (e.value.element, e.value.value, e.value.allowed) == ("vertex_copies", 5, "6")


# ---- derived maps and validation -----------------------------------------------------------

@settings(max_examples=100)
@given(soups())
def test_coded_index_and_welded_triangles(case):
    from famc.encoder.welding import welded
    faces, first = case
    index = coded_index(first)
    head = first == np.arange(first.size)
    V = int(head.sum())
    assert index.shape == first.shape and (index.size == 0 or index.max() == V - 1)
    assert np.array_equal(index[head], np.arange(V))            # non-copies in output order
    assert np.array_equal(index, index[first])                  # a copy takes its group's number
    assert np.array_equal(np.unique(index), np.arange(V))
    kept, wfaces = welded(first, faces)
    # the decoder's welded triangles (MeshPayload.coded_faces, 8.1.5): every corner by its coded index
    assert np.array_equal(index[np.asarray(faces, dtype=np.int64)], wfaces) and np.array_equal(kept, np.flatnonzero(head))
    prv, nxt, vclass = loop_neighbours(faces, first.size)
    ref = _ref_loops(faces, first.size)
    assert (prv.tolist(), nxt.tolist(), vclass.tolist()) == ref


def test_the_loops_ignore_the_order_and_rotation_of_manifold_faces():
    faces, _ = _seam_sample(20)
    rng = np.random.default_rng(1)
    shuffled = np.roll(faces[rng.permutation(len(faces))], 1, axis=1)
    vout = int(faces.max()) + 1
    assert all(np.array_equal(a, b) for a, b in zip(loop_neighbours(faces, vout),
                                                    loop_neighbours(shuffled, vout)))


@pytest.mark.parametrize("first,match", [
    ([0, 2, 2], r"first\[1\] = 2 is not in 0..1"),
    ([0, -1], r"first\[1\] = -1"),
    ([0, 1, 1, 2], r"first\[3\] = 2 but first\[2\] = 1"),
    ([[0]], "1-D integer array"),
    ([0.0, 1.0], "1-D integer array"),
])
def test_an_invalid_grouping_is_refused_by_name(first, match):
    with pytest.raises(ValueError, match=match):
        check_first(np.array(first))
    with pytest.raises(ValueError, match=match):
        count_copies(np.array(MESH_PRE_CTX_STATE), np.zeros((0, 3), np.int64), np.array(first))


def test_bad_faces_and_context_arrays_are_refused():
    good = np.array(MESH_PRE_CTX_STATE)
    with pytest.raises(ValueError, match="face indices"):
        count_copies(good, FACES, FIRST[:5])
    with pytest.raises(ValueError, match="context states"):
        count_copies(good[:-1], FACES, FIRST)
    with pytest.raises(BitstreamError, match="first"):
        COPIES_CODEC.encode(CabacEncoder(MESH_PRE_CTX_STATE), _Payload(FACES, 8, 5), np.array([1] * 8))
    assert count_copies(good, np.zeros((0, 3), np.int64), np.zeros(0, np.int64)) == 0
