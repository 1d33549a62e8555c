"""Issue 13: ``mesh_faces( )`` and ``mesh_first_frame( )`` are walks over bin sinks.

The bin order is checked directly against element sequences worked out by hand
from docs/mesh.md (7.2.2-7.2.4, 8.1), not only through encode→decode round trips;
the counting sink against the coder; and the element trace for completeness:
the faces and grid coordinates rebuilt from the traced values alone, by a
reading of 8.1 written here, re-encode to the stream's own payload.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from famc.bitstream import mesh_kernels as mk
from famc.bitstream import payloads  # noqa: F401  (registers every unit syntax)
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.mesh import (FACES_CODEC, MESH_PRE_CTX_STATE, MeshPayload, count_faces, count_first_frame,
                                 decode_faces, decode_first_frame, encode_faces, encode_first_frame)
from famc.bitstream.stream import (DecodingContext, parse_payload, parse_stream, read_payload,
                                   write_payload)
from famc.bitstream.surface import Polygons
from famc.bitstream.syntax import SyntaxTracer
from famc.bitstream.units import UnitType

STREAMS = Path(__file__).resolve().parent.parent / "conformance" / "streams"
ADJ, HIT, CACHE, NEW = mk.EL_ADJ, mk.EL_HIT, mk.EL_CACHE, mk.EL_NEW
LEN, MSB, LOW, SIGN = mk.EL_LEN, mk.EL_MSB, mk.EL_LOW, mk.EL_SIGN
BYPASS = None

# ---- a tiny face list -------------------------------------------------------------------
# V = 6 (vertex 4 unused).  Table 7-3: face_adj_idx ctx 0 + 4(j-1), face_cache_hit_flag
# 8 + g, face_cache_idx 10 + 6g (UEG2, uCoff 6), face_new_delta 22 + 4g (UEG2, uCoff 4,
# signed); g = 0 for corner 0, 1 for corners 1 and 2.
FACES = np.array([[0, 1, 2], [2, 1, 3], [0, 2, 5]], dtype=np.int64)
#: (element, f, j, value, ctxIdx or -1 for a multi-bin element) and its bins (ctxIdx or
#: BYPASS, bin), from 8.1.1:
#: face 0: empty cache and no incident corners, so every corner is face_new_delta =
#:   index − (lastNew + 1) = 0; the cache becomes [2, 1, 0].
#: face 1: 2 is cache[0] (hit, face_cache_idx 0).  Corner 1: walks (i0 = 2, shift 2) then
#:   (2, shift 1) over face 0 give cand [1, 0]: face_adj_idx 0.  Corner 2: walks (i1 = 1,
#:   shift 2) → 0, (i0, 1) → 0 again, (i1, 1) → 2 = i0, (i0, 2) → 1 = i1: cand [0]; 3 is not
#:   there: the escape nCand = 1 (TU with cMax 1: a single 1), no cache hit, new delta
#:   3 − (2 + 1) = 0.  Cache [3, 1, 2, 0]; incident(2) = [(1, 0), (0, 2)].
#: face 2: 0 is cache[3] (TU prefix 1110 of UEG2).  Corner 1: cand [2, 1], face_adj_idx 0.
#:   Corner 2: (i1 = 2, shift 2) over faces 1 then 0 gives 3, 1; the other walks only
#:   repeats or i0 / i1: cand [3, 1], escape 2 = cMax (11), no hit, new delta 5 − 4 = 1
#:   (TU prefix 10, sign bypass 0).
EXPECTED_FACES = [
    ((NEW, 0, 0, 0, -1), [(22, 0)]),
    ((NEW, 0, 1, 0, -1), [(26, 0)]),
    ((NEW, 0, 2, 0, -1), [(26, 0)]),
    ((HIT, 1, 0, 1, 8), [(8, 1)]),
    ((CACHE, 1, 0, 0, -1), [(10, 0)]),
    ((ADJ, 1, 1, 0, -1), [(0, 0)]),
    ((ADJ, 1, 2, 1, -1), [(4, 1)]),
    ((HIT, 1, 2, 0, 9), [(9, 0)]),
    ((NEW, 1, 2, 0, -1), [(26, 0)]),
    ((HIT, 2, 0, 1, 8), [(8, 1)]),
    ((CACHE, 2, 0, 3, -1), [(10, 1), (11, 1), (12, 1), (13, 0)]),
    ((ADJ, 2, 1, 0, -1), [(0, 0)]),
    ((ADJ, 2, 2, 2, -1), [(4, 1), (5, 1)]),
    ((HIT, 2, 2, 0, 9), [(9, 0)]),
    ((NEW, 2, 2, 1, -1), [(26, 1), (27, 0), (BYPASS, 0)]),
]

# ---- a tiny first frame -----------------------------------------------------------------
# The first two faces, V = 4, pb = 3 (top 7).  Recipe (8.1.2): v0 CONST; v1 MEAN [0];
# v2 MEAN [0, 1] (the face on edge {0, 1} opposite 2 is not < 2); v3 PARA (2, 1, 0)
# (opp({1, 2}) = min(0, 3)).  res_len ctx 30 + 19·set, res_msb_bit 505 + res_len.
FF_FACES = FACES[:2]
Q1 = np.array([[4, 5, 3], [6, 5, 3], [0, 7, 3], [3, 6, 3]], dtype=np.int64)
#: v0: pred (7 + 1) >> 1 = 4, r = (0, 1, -1), set 24 (ctx 486).
#: v1: pred q0, r = (2, 0, 0); A = 0 + 1 + 1, M = 2 // 3 = 0: set 12 + 0 (ctx 258).
#: v2: pred Floor((2(q0 + q1) + 2) / 4) = (5, 5, 3), r = (-5, 2, 0); A = 2 + 2, M = 4 // 6
#:   = 0: set 12.  |−5| = 101b: res_len 3 = cMax (no terminating 0), msb 0, low bit 1.
#: v3: pred q2 + q1 − q0 = (2, 7, 3), r = (1, -1, 0); A = 7 + 2 + 2, M = 11 // 9 = 1,
#:   cls bitLength(1) = 1: set 1 (ctx 49).
EXPECTED_FIRST_FRAME = [
    ((LEN, 0, 0, -1, 0, -1), [(486, 0)]),
    ((LEN, 0, 1, -1, 1, -1), [(486, 1), (487, 0)]),
    ((SIGN, 0, 1, -1, 0, -1), [(BYPASS, 0)]),
    ((LEN, 0, 2, -1, 1, -1), [(486, 1), (487, 0)]),
    ((SIGN, 0, 2, -1, 1, -1), [(BYPASS, 1)]),
    ((LEN, 1, 0, -1, 2, -1), [(258, 1), (259, 1), (260, 0)]),
    ((MSB, 1, 0, -1, 0, 507), [(507, 0)]),
    ((SIGN, 1, 0, -1, 0, -1), [(BYPASS, 0)]),
    ((LEN, 1, 1, -1, 0, -1), [(258, 0)]),
    ((LEN, 1, 2, -1, 0, -1), [(258, 0)]),
    ((LEN, 2, 0, -1, 3, -1), [(258, 1), (259, 1), (260, 1)]),
    ((MSB, 2, 0, -1, 0, 508), [(508, 0)]),
    ((LOW, 2, 0, 0, 1, -1), [(BYPASS, 1)]),
    ((SIGN, 2, 0, -1, 1, -1), [(BYPASS, 1)]),
    ((LEN, 2, 1, -1, 2, -1), [(258, 1), (259, 1), (260, 0)]),
    ((MSB, 2, 1, -1, 0, 507), [(507, 0)]),
    ((SIGN, 2, 1, -1, 0, -1), [(BYPASS, 0)]),
    ((LEN, 2, 2, -1, 0, -1), [(258, 0)]),
    ((LEN, 3, 0, -1, 1, -1), [(49, 1), (50, 0)]),
    ((SIGN, 3, 0, -1, 0, -1), [(BYPASS, 0)]),
    ((LEN, 3, 1, -1, 1, -1), [(49, 1), (50, 0)]),
    ((SIGN, 3, 1, -1, 1, -1), [(BYPASS, 1)]),
    ((LEN, 3, 2, -1, 0, -1), [(49, 0)]),
]


def _rows(trace: np.ndarray, n: int, cols: list[int]) -> list[tuple[int, ...]]:
    return [tuple(int(x) for x in r[cols]) for r in trace[:n]]


def _by_hand(expected: list) -> bytes:
    """The expected bins coded one by one with the Python coder."""
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    for _, bins in expected:
        for ctx, b in bins:
            enc.bypass(b) if ctx is BYPASS else enc.decision(ctx, b)
    return enc.finish()


def test_the_face_walk_visits_the_hand_computed_elements_in_order():
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    trace = sink.new_trace(64)
    n = encode_faces(enc, FACES, 6, trace)
    cols = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_VALUE, sink.T_CTX]
    assert _rows(trace, n, cols) == [e for e, _ in EXPECTED_FACES]
    assert (trace[:n, sink.T_I2] == -1).all()
    assert enc.finish() == _by_hand(EXPECTED_FACES)


def test_the_first_frame_walk_visits_the_hand_computed_elements_in_order():
    recipe = mk.prediction_recipe(FF_FACES, 4)
    assert recipe.kind.tolist() == [mk.KIND_CONST, mk.KIND_MEAN, mk.KIND_MEAN, mk.KIND_PARA]
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    trace = sink.new_trace(64)
    n = encode_first_frame(enc, Q1, recipe, 3, trace)
    cols = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_I2, sink.T_VALUE, sink.T_CTX]
    assert _rows(trace, n, cols) == [e for e, _ in EXPECTED_FIRST_FRAME]
    assert enc.finish() == _by_hand(EXPECTED_FIRST_FRAME)


def test_decoding_traces_the_same_elements_with_their_costs():
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_faces(enc, FACES, 6)
    encode_first_frame(enc, Q1, mk.prediction_recipe(FF_FACES, 4), 3)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=MESH_PRE_CTX_STATE)
    trace = sink.new_trace(64)
    faces, n = decode_faces(dec, 3, 6, trace)
    assert np.array_equal(faces, FACES) and n == len(EXPECTED_FACES)
    # A bypass bin costs one bit; every decoded row has its bit position.
    bypass_new = trace[n - 1]
    assert bypass_new[sink.T_COST] > sink.ONE_BIT and (trace[:n, sink.T_BITPOS] >= 0).all()
    q1, m, res_abs = decode_first_frame(dec, 4, mk.prediction_recipe(FF_FACES, 4), 3, trace)
    assert np.array_equal(q1, Q1) and m == len(EXPECTED_FIRST_FRAME)
    assert res_abs.tolist() == [[0, 1, 1], [2, 0, 0], [5, 2, 0], [1, 1, 0]]
    signs = trace[:m][trace[:m, sink.T_ELEMENT] == SIGN]
    assert (signs[:, sink.T_COST] == sink.ONE_BIT).all()
    dec.finish()


def _grid(n: int) -> np.ndarray:
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])


@pytest.mark.parametrize("seed", range(3))
def test_the_counting_sink_prices_what_the_coder_spends(seed):
    rng = np.random.default_rng(seed)
    faces = _grid(14)
    faces = faces[rng.permutation(len(faces))] if seed else faces
    V = 15 * 15
    q1 = np.clip(np.cumsum(rng.integers(-40, 41, (V, 3)), axis=0) + 2000, 0, 4095)
    recipe = mk.prediction_recipe(faces, V)
    for code, count in ((lambda e: encode_faces(e, faces, V), lambda c: count_faces(c, faces, V)),
                        (lambda e: encode_first_frame(e, q1, recipe, 12),
                         lambda c: count_first_frame(c, q1, recipe, 12))):
        enc = CabacEncoder(MESH_PRE_CTX_STATE)
        code(enc)
        ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
        estimate = count(ctx)
        assert np.array_equal(ctx, enc.ctx)      # the states advanced exactly as the coder's
        real = 8 * len(enc.finish())
        assert abs(estimate - real) <= 0.02 * real + 16


def _corner_elements(lines: list) -> dict[tuple[int, int], dict[str, int]]:
    """{(f, j): {element name: value}} from the face lines of an element trace
    (face_fan_flag[f] under (f, -1))."""
    out: dict[tuple[int, int], dict[str, int]] = {}
    for line in lines:
        name, _, rest = line.element.partition("[")
        f, j = ([int(x) for x in rest.rstrip("]").split("][")] + [-1])[:2]
        out.setdefault((f, j), {})[name] = int(str(line.value).split()[0])
    return out


def _candidates(incident: dict, faces: list, j: int, i0: int, i1: int) -> list[int]:
    """8.1.1 Candidates, read from the text: the walks in order, at most 16 corners each."""
    walks = [(i0, 2), (i0, 1)] if j == 1 else [(i1, 2), (i0, 1), (i1, 1), (i0, 2)]
    cand: list[int] = []
    for x, shift in walks:
        for f, k in incident.get(x, [])[:16]:
            w = faces[f][(k + shift) % 3]
            if len(cand) < 8 and w not in cand and w != i0 and (j == 1 or w != i1):
                cand.append(w)
    return cand


def _faces_from_trace(lines: list, T: int) -> np.ndarray:
    """8.1.1 run on the traced element values (no bins, no compiled code); a triangle with
    face_fan_flag 1 has corners 0 and 1 of 8.1.4 (corners 0 and 2 of the one before)."""
    corners = _corner_elements(lines)
    faces: list[list[int]] = []
    incident: dict[int, list[tuple[int, int]]] = {}
    cache: list[int] = []
    seen: set[int] = set()
    last_new = -1
    for f in range(T):
        fan = corners.get((f, -1), {}).get("face_fan_flag", 0)
        face: list[int] = [faces[-1][0], faces[-1][2]] if fan else []
        for j in range(len(face), 3):
            el = corners[(f, j)]
            cand = _candidates(incident, faces, j, face[0], face[-1]) if j else []
            if j and cand and el["face_adj_idx"] < len(cand):
                v = cand[el["face_adj_idx"]]
            elif el.get("face_cache_hit_flag", 0):
                v = cache[el["face_cache_idx"]]
            else:
                v = last_new + 1 + el["face_new_delta"]
            face.append(v)
            if v not in seen:
                seen.add(v)
                last_new = v
        faces.append(face)
        for j, v in enumerate(face):
            incident.setdefault(v, []).insert(0, (f, j))
        for v in face:
            if v in cache:
                cache.remove(v)
            cache = [v] + cache[:255]
    return np.array(faces, dtype=np.int64).reshape(-1, 3)


def _q1_from_trace(lines: list, faces: np.ndarray, V: int, pb: int) -> np.ndarray:
    """8.1.3 on the traced residual elements, with the recipe of 8.1.2."""
    res = np.zeros((V, 3), dtype=np.int64)
    low: dict[tuple[int, int], list[int]] = {}
    for line in lines:
        name, _, rest = line.element.partition("[")
        v, c, *i = (int(x) for x in rest.rstrip("]").split("]["))
        value = int(str(line.value).split()[0])
        if name == "res_len":
            res[v, c] = 0 if value == 0 else 1 << (value - 1)
        elif name == "res_msb_bit":
            res[v, c] += value << (int(res[v, c]).bit_length() - 2)
        elif name == "res_low_bit":
            low.setdefault((v, c), []).append(value)
        elif name == "res_sign_flag":
            bits = low.get((v, c), [])
            res[v, c] += sum(b << (len(bits) - 1 - k) for k, b in enumerate(bits))
            res[v, c] = -res[v, c] if value else res[v, c]
    r = mk.prediction_recipe(faces, V)
    q = np.zeros((V, 3), dtype=np.int64)
    top = (1 << pb) - 1
    for v in range(V):
        refs = r.refs[r.ptr[v]:r.ptr[v + 1]]
        if r.kind[v] == mk.KIND_CONST:
            pred = np.full(3, (top + 1) >> 1)
        elif r.kind[v] == mk.KIND_PREV:
            pred = q[v - 1]
        elif r.kind[v] == mk.KIND_MEAN:
            pred = (2 * q[refs].sum(axis=0) + len(refs)) // (2 * len(refs))
        else:
            t = refs.reshape(-1, 3)
            s = (q[t[:, 0]] + q[t[:, 1]] - q[t[:, 2]]).sum(axis=0)
            pred = np.clip((2 * s + len(t)) // (2 * len(t)), 0, top)
        q[v] = pred + res[v]
    return q


@pytest.mark.parametrize("name", ["famc_c06_components", "famc_c13_coarse_grid",
                                  "famc_c14_fine_grid", "famc_c15_no_faces"])
def test_the_element_trace_is_complete(name):
    data = (STREAMS / f"{name}.famc").read_bytes()
    stream = parse_stream(data)
    ctx = DecodingContext()
    meshes = 0
    for unit, payload in zip(stream.units, stream.payloads):
        if unit.unit_type != UnitType.MESH:
            if payload is not None:
                ctx.remember(unit.unit_type, payload)
            continue
        obj, rw = parse_payload(data, unit, ctx, lambda r: SyntaxTracer(r, elements=True))
        face_lines = [ln for ln in rw.lines if ln.element.startswith("face_")]
        res_lines = [ln for ln in rw.lines if ln.element.startswith("res_")]
        V = obj.q1.shape[0]
        faces = _faces_from_trace(face_lines, obj.faces.shape[0])
        q1 = _q1_from_trace(res_lines, faces, V, obj.position_bits)
        assert np.array_equal(faces, obj.faces) and np.array_equal(q1, obj.q1)
        obj.faces, obj.q1 = faces, q1
        assert write_payload(UnitType.MESH, obj) == unit.payload
        meshes += 1
    assert meshes == 1


def test_the_element_trace_of_polygons_is_complete():
    """With polygons_flag the trace adds face_fan_flag[t] (t > 0); the triangles (fans) and
    their fan_start are rebuilt from it alone."""
    quads = [[5 * y + x, 5 * y + x + 1, 5 * y + x + 6, 5 * y + x + 5] for y in range(4) for x in range(4)]
    polygons = quads[:5] + [[0, 1, 6], [6, 5, 0]] + quads[6:] + [[1, 2, 3, 8, 13, 12, 11, 6]]
    tris, fan_start = Polygons.from_lists(polygons).fans()
    seq = DecodingContext(seq=SequenceHeader(num_vertices=25, num_faces=tris.shape[0]))
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    FACES_CODEC.encode(enc, MeshPayload(ctx=seq, polygons_flag=True, fan_start=fan_start), tris)
    s = MeshPayload(ctx=seq, polygons_flag=True)
    dec = CabacDecoder(enc.finish(), pre_ctx_state=MESH_PRE_CTX_STATE)
    faces, lines = FACES_CODEC.decode_elements(dec, s)
    flags = [ln for ln in lines if ln.element.startswith("face_fan_flag")]
    assert len(flags) == tris.shape[0] - 1
    assert [int(str(ln.value).split()[0]) for ln in flags] == (~fan_start[1:]).astype(int).tolist()
    assert np.array_equal(_faces_from_trace(lines, tris.shape[0]), tris) and np.array_equal(faces, tris)
    assert Polygons.from_fans(faces, s.fan_start).to_lists() == polygons


def test_decoding_errors_report_the_value_and_the_allowed_maximum():
    # Faces coded for V = 4 and read with V = 3: face_new_delta gives index 3 > 2.
    ctx4 = DecodingContext(seq=SequenceHeader(num_vertices=4, num_faces=2))
    data = write_payload(UnitType.MESH, MeshPayload(ctx=ctx4, position_bits=3, faces=FF_FACES, q1=Q1))
    ctx3 = DecodingContext(seq=SequenceHeader(num_vertices=3, num_faces=2))
    with pytest.raises(BitstreamError, match=r"vertex index out of range at mesh_faces\[1\]\[2\]") as e:
        read_payload(UnitType.MESH, data, ctx3)
    assert (e.value.value, e.value.allowed) == (3, "0..2")


def test_the_counting_sink_refuses_what_the_walk_would_index_unchecked():
    good = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    recipe = mk.prediction_recipe(FF_FACES, 4)
    for ctx in (good[:-1], good.astype(np.int64), np.asarray(good)[::-1].copy()[::-1]):
        with pytest.raises(ValueError, match="context states"):
            count_faces(ctx, FACES, 6)
    read_only = good.copy()
    read_only.setflags(write=False)
    with pytest.raises(ValueError, match="context states"):
        count_first_frame(read_only, Q1, recipe, 3)
    with pytest.raises(ValueError, match="vertex indices"):
        count_faces(good, FACES, 5)                   # index 5 with V = 5
    with pytest.raises(ValueError, match="grid coordinates"):
        count_first_frame(good, Q1, recipe, 2)         # 7 > 2^2 - 1
    assert count_faces(good, FACES, 6) > 0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_cache_marks_are_the_cache(seed):
    """The walks keep ``seen[v] == CACHED`` exactly for the vertices in the move-to-front cache
    (mesh_kernels.after_face: an absent vertex is found without a scan, so a mark out of step
    would code a wrong position), through evictions from a full cache."""
    rng = np.random.default_rng(seed)
    V = int(rng.integers(3, 700))
    T = int(rng.integers(1, 900))
    faces = rng.integers(0, V, size=(T, 3)).astype(np.int64)     # repeats and degenerate faces too
    head, nxt, cache, cand, seen = (np.empty(V, np.int64), np.empty(3 * T, np.int64),
                                    np.zeros(mk.CACHE_SIZE, np.int64), np.zeros(mk.MAX_CANDIDATES, np.int64),
                                    np.empty(V, np.int64))
    states = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    sink.count_bits(mk.count_faces, states, faces, None, V, head, nxt, cache, cand, seen, np.zeros(4, np.int64),
                    contexts=mk.NUM_MESH_CTX)
    # The cache by its definition (8.1.1): a plain move-to-front list over the faces' corners.
    mtf: list[int] = []
    for f in faces.tolist():
        for v in f:
            if v in mtf:
                mtf.remove(v)
            mtf.insert(0, v)
            del mtf[mk.CACHE_SIZE:]
    assert cache[:len(mtf)].tolist() == mtf
    assert set(np.flatnonzero(seen == mk.CACHED).tolist()) == set(mtf)
    assert set(np.flatnonzero(seen != mk.UNSEEN).tolist()) == set(faces.ravel().tolist())
