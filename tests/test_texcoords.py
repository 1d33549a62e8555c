"""Per-corner texture coordinates (docs/texcoords.md 7.2.6, 8.1.6): one walk over bin sinks.

The element order and contexts against a sequence worked out by hand from the text;
the bins against a plain-Python reading of 8.1.6 (tests/texcoord_reference.py) coded
one by one; the counting sink against the coder; the element trace for completeness;
damaged blocks raise BitstreamError and nothing else; texcoord_header( ) and the
encoder's grid (bound, lossless bit-exactness, refusal of NaN / infinity).
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import texcoord_reference as ref
from famc.bitstream import texcoord_kernels as tk
from famc.bitstream.bitio import BitReader
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.errors import BitstreamError
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.bitstream.surface import Polygons
from famc.bitstream.syntax import SyntaxWriter, read_structure
from famc.bitstream.texcoords import (CornerTexcoords, TexcoordHeader, TexcoordsCodec, count_corner_texcoords,
                                      decode_corner_texcoords, decode_corner_texcoords_full, dequantise_texcoords,
                                      encode_corner_texcoords, key_to_float32, texcoord_header)
from famc.encoder.errors import InputError, OptionError
from famc.encoder.texcoords import float32_to_key, quantise_texcoords

VIDX, NEWF, NEWD, OLDD = tk.EL_VIDX, tk.EL_NEWF, tk.EL_NEWD, tk.EL_OLDD
LEN, MSB, LOW, SIGN = tk.EL_LEN, tk.EL_MSB, tk.EL_LOW, tk.EL_SIGN
T = tk.CTX_VIDX
BYPASS = None

# ---- a hand-computed case ------------------------------------------------------------------
# Polygons: quad [0 1 2 3], triangles [1 4 2], [4 5 2], [6 7 8]; corners c0..c12.  Output
# vertices = coded vertices.  Entries e0..e7 in first-use order, except that corner c9 (vertex
# 2) starts a new entry e6 (a UV seam) and c10 / c12 (vertices 6, 8) reuse e0 / e3 (mirrored
# UVs).  Table 7-3 from T = CTX_TEXCOORD: tc_vertex_idx bin 0 T + 3·(nList > 1) + state,
# tc_new_flag T + 8 + (nList > 0), tc_new_delta T + 10 (UEG2, uCoff 2), tc_old_delta T + 12
# (UEG2, uCoff 4), tc_res_len T + 16 + 8·set (+ Min(bin, 7)), tc_res_msb_bit T + 120 +
# Min(len, 9) − 2.  texcoord_bits 4 (top 15).
POLYS = Polygons.from_lists([[0, 1, 2, 3], [1, 4, 2], [4, 5, 2], [6, 7, 8]])
CODED = np.arange(9)
Q1 = np.array([[4, 0, 0], [8, 0, 0], [8, 4, 0], [4, 4, 0], [12, 2, 0], [14, 6, 0], [4, 0, 8], [0, 2, 8],
               [4, 4, 8]], dtype=np.int64)
CTC = np.array([0, 1, 2, 3, 1, 4, 2, 4, 5, 6, 0, 7, 3])
VALUES = np.array([[2, 2], [6, 2], [6, 6], [2, 6], [11, 4], [12, 8], [15, 0], [0, 4]])


def _res(c, i, r, cset, ctx_len_bins=None):
    """Rows and bins of one residual, as 7.2.6 lists them (set `cset`)."""
    n = abs(r).bit_length()
    base = tk.CTX_TLEN + 8 * cset
    rows = [((LEN, c, i, -1, n, -1), [(base + min(b, 7), 1 if b < n else 0) for b in range(min(n + 1, 4))])]
    if n >= 2:
        rows.append(((MSB, c, i, -1, (abs(r) >> (n - 2)) & 1, tk.CTX_TMSB + min(n, 9) - 2),
                     [(tk.CTX_TMSB + min(n, 9) - 2, (abs(r) >> (n - 2)) & 1)]))
        for j, b in enumerate(range(n - 3, -1, -1)):
            rows.append(((LOW, c, i, j, (abs(r) >> b) & 1, -1), [(BYPASS, (abs(r) >> b) & 1)]))
    if n:
        rows.append(((SIGN, c, i, -1, int(r < 0), -1), [(BYPASS, int(r < 0))]))
    return rows


def _idx(el, c, value, bins, ctx=-1):
    return [((el, c, -1, -1, value, ctx), bins)]


#: P0 (all new): c0 new inferred (nothing allocated), tc_new_delta 0; c1..c3 tc_new_flag 1
#:   (ctx T + 8), delta 0.  Values: c0 no reference, no known neighbour, no entry before:
#:   pred (8, 8), r (−6, −6), sets 5 / 12.  c1: references (triangle 1, a = c2 unknown)
#:   none; mean of c0: (2, 2), r (4, 0), sets 4 / 11.  c2: triangle 1 (0, 1, 2): edge
#:   (c0, c1) is a polygon edge, no registered triangle; triangle 2 needs c3; mean of c1,
#:   c0 (c3 unknown): Floor((2·8 + 2) / 4) = 4, Floor((2·4 + 2) / 4) = 2: r (2, 4).
#:   c3: triangle 2 (0, 2, 3), edge (c0, c2) a diagonal, o = c1: unfold a = (4,0,0),
#:   b = (8,4,0), o = (8,0,0), x = (4,4,0): ee 32, de 16, ge 16, |d×e| = |g×e| = 16:
#:   tx = to = 0.5, rho = 1: cb = 1, co = 1, pred = U0 + U2 − U1 = (2, 6), r 0; class
#:   Σ|r| of e0, e2, e1 = 22, Floor(22 / 6) = 3, BitLength 2: set 2; then set 6 + 0.
#: P1: c4 vertex 1 lists [e1], k = 0: state 0, tc_vertex_idx 0 (ctx T + 0).  c5 new e4.
#:   c6 vertex 2 lists [e2]: prevEntry e4 has no triangle: state 2, 0 (ctx T + 2).
#:   c5's value: triangle 1 (c4, c5, c6), k = m = 1: a = c6 (e2), b = c4 (e1); the edge is a
#:   polygon edge: opposite(e2, e1) walks e2's corners (triangle 1 of P0, then 0): in
#:   triangle 0 e1 precedes e2, o = e0.  a = (8,4,0), b = (8,0,0), o = (4,0,0), x =
#:   (12,2,0): tx 0.5, to 1, rho 1: cb 1.5, co 1: pred u 6 + Floor((0 + 4·65536 + 32768)
#:   / 65536) = 10, v 6 + Floor((−4·98304 + 4·65536 + 32768) / 65536) = 6 − 2 = 4; U4 =
#:   (11, 4): r (1, 0), set 2 (refs e2, e1, e0 again), then 6 + Min(1, 4) = 7.
#: P2: c7 vertex 4 lists [e4], linked to prevEntry e2 (triangle of P1): state 0, 0.
#:   c8 new e5.  c9 vertex 2 lists [e2], not linked to e5: state 2, escape 1 (ctx T + 2),
#:   tc_new_flag 1 with ctx T + 9, delta 0: e6.  c8's value: triangle (c7, c8, c9) needs
#:   c9: mean of c7 (c9 unknown): (11, 4), r (1, 4).  c9's: triangle, edge (c7, c8) has no
#:   opposite; mean of c8, c7: (12, 6), U6 = (15, 0): r (3, −6).
#: P3: c10 vertex 6 (no list), tc_new_flag 0 (old): tc_old_delta 0 − (6 + 1) = −7: prefix
#:   1111, EG2 of 3: 0 then 11, sign 1.  c11 new e7 (flag 1, delta 0).  c12: all 8 entries
#:   allocated: old inferred, tc_old_delta 3 − 8 = −5: 1111, EG2 of 1: 0, 01, sign 1.
#:   c11's value: triangle, k = m = 1: a = c12 (e3), b = c10 (e0), polygon edge:
#:   opposite(e3, e0): e3's only triangle (P0's 2nd) has e2 before e3, not e0; the other
#:   orientation: e0 after e3: o = c2 (e2).  a = (4,4,8), b = (4,0,8), o = (8,4,0), x =
#:   (0,2,8): ee 16, de 8, ge 0, |d×e|² = 256, |g×e|² = 1280: IntSqrt 35; tx 32768, to 0,
#:   rho = Floor(16·65536 / 35) = 29959: u 2 + Floor((0 − 29959·4 + 32768) / 65536) = 0,
#:   v 6 + Floor((32768·(−4) + 32768) / 65536) = 4: U7 = (0, 4), r 0; class Σ = 0 + 12 + 6
#:   = 18: set 2, then 6.
EXPECTED = (
    _idx(NEWD, 0, 0, [(tk.CTX_NEWD, 0)])
    + sum((_idx(NEWF, c, 1, [(tk.CTX_NEWF, 1)], tk.CTX_NEWF) + _idx(NEWD, c, 0, [(tk.CTX_NEWD, 0)])
           for c in (1, 2, 3)), [])
    + _res(0, 0, -6, 5) + _res(0, 1, -6, 12) + _res(1, 0, 4, 4) + _res(1, 1, 0, 11)
    + _res(2, 0, 2, 4) + _res(2, 1, 4, 11) + _res(3, 0, 0, 2) + _res(3, 1, 0, 6)
    + _idx(VIDX, 4, 0, [(T + 0, 0)])
    + _idx(NEWF, 5, 1, [(tk.CTX_NEWF, 1)], tk.CTX_NEWF) + _idx(NEWD, 5, 0, [(tk.CTX_NEWD, 0)])
    + _idx(VIDX, 6, 0, [(T + 2, 0)])
    + _res(5, 0, 1, 2) + _res(5, 1, 0, 7)
    + _idx(VIDX, 7, 0, [(T + 0, 0)])
    + _idx(NEWF, 8, 1, [(tk.CTX_NEWF, 1)], tk.CTX_NEWF) + _idx(NEWD, 8, 0, [(tk.CTX_NEWD, 0)])
    + _idx(VIDX, 9, 1, [(T + 2, 1)])
    + _idx(NEWF, 9, 1, [(tk.CTX_NEWF + 1, 1)], tk.CTX_NEWF + 1) + _idx(NEWD, 9, 0, [(tk.CTX_NEWD, 0)])
    + _res(8, 0, 1, 4) + _res(8, 1, 4, 11) + _res(9, 0, 3, 4) + _res(9, 1, -6, 11)
    + _idx(NEWF, 10, 0, [(tk.CTX_NEWF, 0)], tk.CTX_NEWF)
    + _idx(OLDD, 10, -7, [(tk.CTX_OLDD + i, 1) for i in range(4)] + [(BYPASS, b) for b in (0, 1, 1, 1)])
    + _idx(NEWF, 11, 1, [(tk.CTX_NEWF, 1)], tk.CTX_NEWF) + _idx(NEWD, 11, 0, [(tk.CTX_NEWD, 0)])
    + _idx(OLDD, 12, -5, [(tk.CTX_OLDD + i, 1) for i in range(4)] + [(BYPASS, b) for b in (0, 0, 1, 1)])
    + _res(11, 0, 0, 2) + _res(11, 1, 0, 6)
)
COLS = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_I2, sink.T_VALUE, sink.T_CTX]


def _by_hand(bins) -> bytes:
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    for ctx, b in bins:
        enc.bypass(b) if ctx is BYPASS else enc.decision(ctx, b)
    return enc.finish()


def _encode(polys, coded, q1, bits, tc, trace=None) -> tuple[bytes, int]:
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    n = encode_corner_texcoords(enc, polys, coded, q1, bits, tc, trace)
    return enc.finish(), n


def test_the_walk_visits_the_hand_computed_elements_in_order():
    trace = sink.new_trace(200)
    data, n = _encode(POLYS, CODED, Q1, 4, CornerTexcoords(CTC, VALUES), trace)
    got = [tuple(int(x) for x in r[COLS]) for r in trace[:n]]
    assert got == [e for e, _ in EXPECTED]
    assert data == _by_hand([b for _, bins in EXPECTED for b in bins])
    assert data == _by_hand(ref.reference_bins(POLYS, CODED, Q1, 4, CTC, VALUES))


def test_decoding_rebuilds_the_hand_case_and_traces_the_same_elements():
    data, _ = _encode(POLYS, CODED, Q1, 4, CornerTexcoords(CTC, VALUES))
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    trace = sink.new_trace(200)
    tc, n, res_abs = decode_corner_texcoords_full(dec, POLYS, CODED, Q1, 4, 8, trace)
    dec.finish()
    assert np.array_equal(tc.corner_tc, CTC) and np.array_equal(tc.values, VALUES)
    assert [tuple(int(x) for x in r[COLS]) for r in trace[:n]] == [e for e, _ in EXPECTED]
    assert (trace[:n, sink.T_BITPOS] >= 0).all()
    assert res_abs[6].tolist() == [3, 6]


# ---- random assets: quads and triangles, seams, mirrored entries ---------------------------------

def random_asset(seed: int, n: int = 9, bits: int = 12):
    """A grid of quads (some split into triangles), two charts with a seam, welded output
    vertices with a copy map, UVs affine per chart plus noise, polygons partly shuffled."""
    rng = np.random.default_rng(seed)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    polys, chart = [], []
    for i in range(n):
        for j in range(n):
            a, b, c, d = idx[i, j], idx[i, j + 1], idx[i + 1, j + 1], idx[i + 1, j]
            ch = int(j >= n // 2)
            if rng.random() < 0.3:
                polys += [[a, b, c], [a, c, d]]
                chart += [ch, ch]
            else:
                polys.append([a, b, c, d])
                chart.append(ch)
    order = np.argsort(np.arange(len(polys)) + rng.integers(0, 6, len(polys)), kind="stable")
    polys = [polys[p] for p in order]
    chart = [chart[p] for p in order]
    V = (n + 1) ** 2
    yy, xx = np.divmod(np.arange(V), n + 1)
    z = rng.integers(0, 3, V)
    q1 = np.stack([40 * xx + rng.integers(0, 5, V), 40 * yy, 10 * z], axis=1).astype(np.int64)
    Vout = V + rng.integers(0, 4)                     # a few unused output vertices
    coded = np.concatenate([np.arange(V), rng.integers(0, V, Vout - V)])
    entry: dict[tuple[int, int], int] = {}
    corner_tc, uv = [], []
    top = (1 << bits) - 1
    for p, ch in zip(polys, chart):
        for v in p:
            key = (int(v), ch) if rng.random() > 0.03 else (int(v), 1 - ch)   # rare mirrored reuse
            if key not in entry:
                entry[key] = len(uv)
                base = 100 * xx[v] + 7 * yy[v] + 1500 * key[1]
                uv.append([min(max(base + rng.integers(-3, 4), 0), top),
                           min(max(90 * yy[v] + rng.integers(-3, 4), 0), top)])
            corner_tc.append(entry[key])
    P = Polygons.from_lists(polys)
    return P, coded, q1, bits, CornerTexcoords(np.array(corner_tc), np.array(uv, dtype=np.int64))


@pytest.mark.parametrize("seed", range(4))
def test_the_bins_are_those_of_the_text_and_the_counting_sink_prices_them(seed):
    P, coded, q1, bits, tc = random_asset(seed)
    data, _ = _encode(P, coded, q1, bits, tc)
    assert data == _by_hand(ref.reference_bins(P, coded, q1, bits, tc.corner_tc, tc.values))
    ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    estimate = count_corner_texcoords(ctx, P, coded, q1, bits, tc)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_corner_texcoords(enc, P, coded, q1, bits, tc)
    assert np.array_equal(ctx, enc.ctx)          # the states advanced exactly as the coder's
    real = 8 * len(enc.finish())
    assert abs(estimate - real) <= 0.02 * real + 16
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    got = decode_corner_texcoords(dec, P, coded, q1, bits, tc.values.shape[0])
    dec.finish()
    assert np.array_equal(got.corner_tc, tc.corner_tc) and np.array_equal(got.values, tc.values)


class _Payload:
    def __init__(self, P, coded, q1, bits, N, lossless=False):
        self.polygons, self.coded_of_output, self.q1 = P, coded, q1
        self.texcoord_header = TexcoordHeader(texcoord_lossless_flag=lossless, texcoord_bits=bits, num_texcoords=N)


@pytest.mark.parametrize("seed", range(3))
def test_the_element_trace_is_complete(seed):
    P, coded, q1, bits, tc = random_asset(10 + seed)
    data, _ = _encode(P, coded, q1, bits, tc)
    codec = TexcoordsCodec()
    s = _Payload(P, coded, q1, bits, tc.values.shape[0])
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    value, lines = codec.decode_elements(dec, s)
    dec.finish()
    ctc, vals = ref.from_elements(lines, P, coded, q1, bits, tc.values.shape[0])
    assert np.array_equal(ctc, tc.corner_tc) and np.array_equal(vals, tc.values)
    assert np.array_equal(value.corner_tc, ctc) and np.array_equal(value.values, vals)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    codec.encode(enc, s, CornerTexcoords(ctc, vals))
    assert enc.finish() == data
    assert codec.summary(value) == f"{P.corners.size} corners, {vals.shape[0]} texture coordinates"


@pytest.mark.parametrize("name", ["famc_c20_asset_seams", "famc_c22_asset_shared_uvs"])
def test_the_element_trace_of_a_conformance_stream_is_complete(name):
    """The texture coordinates of a stream's MESH unit rebuilt from its traced elements alone
    (c22 with tc_old_delta: entries shared between vertices), and the unit re-encoded from them."""
    from walk_checks import traced_units
    from famc.bitstream.stream import write_payload
    from famc.bitstream.units import UnitType
    names = set(tk.ELEMENT_NAMES.values())
    for unit, obj, lines in traced_units(name, UnitType.MESH):
        mine = [ln for ln in lines if ln.element.partition("[")[0] in names]
        h = obj.texcoord_header
        ctc, vals = ref.from_elements(mine, obj.polygons, obj.coded_of_output, obj.q1, h.texcoord_bits,
                                      h.num_texcoords)
        assert np.array_equal(ctc, obj.texcoords.corner_tc) and np.array_equal(vals, obj.texcoords.values)
        obj.texcoords = CornerTexcoords(ctc, vals)
        assert write_payload(UnitType.MESH, obj) == unit.payload
        if name.endswith("shared_uvs"):
            assert any(ln.element.startswith("tc_old_delta") for ln in mine)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 3), cut=st.integers(0, 400), flips=st.lists(st.integers(0, 10 ** 6), max_size=4),
       n_delta=st.integers(-3, 3))
def test_damaged_blocks_raise_bitstream_errors_only(seed, cut, flips, n_delta):
    P, coded, q1, bits, tc = random_asset(seed, n=5)
    data = bytearray(_encode(P, coded, q1, bits, tc)[0])
    for f in flips:
        data[f % len(data)] ^= 1 << (f % 8)
    data = bytes(data[:max(1, len(data) - cut % max(len(data), 1))])
    N = tc.values.shape[0] + n_delta
    try:
        dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
        got = decode_corner_texcoords(dec, P, coded, q1, bits, N)
        dec.finish()
    except BitstreamError:
        return
    assert got.values.min() >= 0 and got.values.max() < 1 << bits
    assert sorted(set(got.corner_tc.tolist())) == list(range(N))


def test_decoding_errors_name_the_place_the_value_and_the_range():
    tri = Polygons.from_lists([[0, 1, 2]])
    coded, q1 = np.arange(3), np.zeros((3, 3), np.int64)
    # Corner 0: tc_new_delta 5 (UEG2, uCoff 2: 11, EG2 of 3: 0 11, sign 0) gives entry 5 of 3.
    data = _by_hand([(tk.CTX_NEWD, 1), (tk.CTX_NEWD + 1, 1), (BYPASS, 0), (BYPASS, 1), (BYPASS, 1), (BYPASS, 0)])
    with pytest.raises(BitstreamError, match="new texcoord entry index out of range at corner 0") as e:
        decode_corner_texcoords(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), tri, coded, q1, 4, 3)
    assert (e.value.value, e.value.allowed, e.value.element) == (5, "0..2, an entry not yet used",
                                                                 "corner_texcoords")
    # One entry used by all corners (corner 0 new, inferred; then old, inferred: delta −1 from
    # prevEntry + 1); its value predicted (8, 8) (nothing known): residual 11 gives 19 > 15.
    old = [(tk.CTX_OLDD, 1), (tk.CTX_OLDD + 1, 0), (BYPASS, 1)]
    bins = [(tk.CTX_NEWD, 0)] + old + old
    mag = [(tk.CTX_TLEN + 40 + i, 1) for i in range(4)] + [(tk.CTX_TMSB + 2, 0)] + [(BYPASS, 1)] * 2 + [(BYPASS, 0)]
    data = _by_hand(bins + mag)
    with pytest.raises(BitstreamError, match="texcoord grid coordinate out of range at entry 0 coordinate 0") as e:
        decode_corner_texcoords(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), tri, coded, q1, 4, 1)
    assert (e.value.value, e.value.allowed) == (8 + 11, "0..15")
    with pytest.raises(BitstreamError, match="num_texcoords"):
        decode_corner_texcoords(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), tri, coded, q1, 4, 4)


def test_the_encoder_api_refuses_what_the_walk_would_index_unchecked():
    good = CornerTexcoords(CTC, VALUES)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    with pytest.raises(ValueError, match="every entry"):
        encode_corner_texcoords(enc, POLYS, CODED, Q1, 4, CornerTexcoords(np.where(CTC == 7, 6, CTC), VALUES))
    with pytest.raises(ValueError, match="grid coordinates"):
        encode_corner_texcoords(enc, POLYS, CODED, Q1, 3, good)
    with pytest.raises(ValueError, match="output vertices"):
        encode_corner_texcoords(enc, POLYS, CODED[:8], Q1, 4, good)
    with pytest.raises(ValueError, match="context states"):
        count_corner_texcoords(np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)[:-1], POLYS, CODED, Q1, 4, good)


# ---- integer geometry ------------------------------------------------------------------------------

def test_isqrt_and_unfold_are_exact_integer_arithmetic():
    for n in [0, 1, 2, 3, 4, 15, 16, 17, (1 << 60) - 1, 1 << 60, 3 * (1 << 58) + 12345]:
        s = tk.isqrt(n)
        assert s * s <= n < (s + 1) * (s + 1)
    q = Q1
    assert tk.unfold(q, 0, 2, 1, 3) == (1, 65536, 65536)           # c3 of the hand case
    assert tk.unfold(q, 2, 1, 0, 4) == (1, 98304, 65536)           # c5
    assert tk.unfold(q, 8, 6, 2, 7) == (1, 32768, 29959)           # c11
    assert tk.unfold(q, 0, 0, 1, 3)[0] == 0                         # degenerate edge
    big = np.array([[0, 0, 0], [(1 << 18) - 1, 5, 0], [3, (1 << 18) - 1, 7], [1 << 17, 1 << 17, 1 << 17]])
    ok, cb, co = tk.unfold(big, 0, 1, 2, 3)
    assert ok == 1 and abs(cb) <= 1 << 23 and 0 <= co <= tk.COEF_MAX


# ---- texcoord_header( ) and the grid ----------------------------------------------------------------

def _header_round_trip(h: TexcoordHeader) -> TexcoordHeader:
    w = SyntaxWriter()
    texcoord_header(w, h)
    w.byte_alignment()
    return read_structure(texcoord_header, TexcoordHeader, BitReader(w.w.to_bytes()))


def test_texcoord_header_round_trips_and_infers_32_bits_when_lossless():
    h = TexcoordHeader(texcoord_origin=[0x3F800000, 0xBF000000], texcoord_step=0x39000000, texcoord_bits=14,
                       num_texcoords=1234)
    assert _header_round_trip(h) == h
    lossless = TexcoordHeader(texcoord_lossless_flag=True, texcoord_bits=32, num_texcoords=7)
    got = _header_round_trip(lossless)
    assert got.texcoord_lossless_flag and got.texcoord_bits == 32 and got.num_texcoords == 7
    with pytest.raises(BitstreamError, match="inferred"):
        _header_round_trip(TexcoordHeader(texcoord_lossless_flag=True, texcoord_bits=12))
    with pytest.raises(BitstreamError, match="finite"):
        _header_round_trip(TexcoordHeader(texcoord_origin=[0x7F800000, 0]))
    with pytest.raises(BitstreamError, match="texcoord_bits"):
        _header_round_trip(TexcoordHeader(texcoord_bits=25))


def test_lossless_keys_preserve_order_and_every_bit_pattern():
    vals = np.array([-np.inf, -3e38, -1.0, -1e-45, -0.0, 0.0, 1e-45, 1e-38, 0.5, 1.0, 3.4e38, np.inf],
                    dtype=np.float32)
    keys = float32_to_key(vals.view(np.uint32))
    assert np.all(np.diff(keys) > 0) and keys.min() >= 0 and keys.max() < 1 << 32
    pat = np.random.default_rng(0).integers(0, 1 << 32, 1000, dtype=np.uint64).astype(np.uint32)
    assert np.array_equal(key_to_float32(float32_to_key(pat)), pat)
    h = TexcoordHeader(texcoord_lossless_flag=True, texcoord_bits=32, num_texcoords=1)
    with pytest.raises(BitstreamError, match="finite"):
        dequantise_texcoords(h, float32_to_key(np.array([[0x7FC00000, 0]], dtype=np.uint32)))


def _mesh_for(corner_tc: np.ndarray):
    """Triangles over fresh vertices for C corners (C a multiple of 3)."""
    C = corner_tc.shape[0]
    P = Polygons.from_lists([[3 * t, 3 * t + 1, 3 * t + 2] for t in range(C // 3)])
    q1 = np.random.default_rng(1).integers(0, 1000, (C, 3))
    return P, np.arange(C), q1


def _code_and_decode(qt, P, coded, q1) -> np.ndarray:
    data, _ = _encode(P, coded, q1, qt.header.texcoord_bits, qt.value)
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    got = decode_corner_texcoords(dec, P, coded, q1, qt.header.texcoord_bits, qt.header.num_texcoords)
    dec.finish()
    assert np.array_equal(got.values, qt.value.values) and np.array_equal(got.corner_tc, qt.value.corner_tc)
    h = _header_round_trip(qt.header)
    return dequantise_texcoords(h, got.values)[got.corner_tc]


def test_the_default_grid_keeps_every_coordinate_within_1e_4():
    rng = np.random.default_rng(2)
    uv = rng.uniform(-0.5, 3.0, (60, 2)).astype(np.float32)
    ctc = np.concatenate([np.arange(60), rng.integers(0, 60, 30)])
    qt = quantise_texcoords(uv, ctc)
    assert not qt.header.texcoord_lossless_flag and qt.header.texcoord_step == 0x39000000   # 2^-13
    out = _code_and_decode(qt, *_mesh_for(ctc))
    assert np.abs(out.astype(np.float64) - uv[ctc]).max() <= 1e-4
    assert qt.max_error <= 2 ** -14 + 1e-9
    fine = quantise_texcoords(uv, ctc, precision=1e-6)
    assert np.abs(_code_and_decode(fine, *_mesh_for(ctc)).astype(np.float64) - uv[ctc]).max() <= 1e-6
    coarse = quantise_texcoords(uv, ctc, step=0.01)
    assert coarse.header.texcoord_step == int(np.float32(0.01).view(np.uint32))
    assert np.abs(_code_and_decode(coarse, *_mesh_for(ctc)).astype(np.float64) - uv[ctc]).max() <= 0.005 + 1e-6


def test_lossless_mode_is_bit_exact_for_every_finite_value():
    uv = np.array([[0.0, -0.0], [1e-45, -1e-45], [1e-40, 3.4e38], [-3.4e38, 0.1], [0.5, 1.0], [-0.0, 0.0]],
                  dtype=np.float32)
    ctc = np.array([0, 1, 2, 3, 4, 5])
    qt = quantise_texcoords(uv, ctc, lossless=True)
    out = _code_and_decode(qt, *_mesh_for(ctc))
    assert np.array_equal(out.view(np.uint32), uv.view(np.uint32)) and qt.max_error == 0.0
    # A range no 24-bit grid at 2^-13 can span falls back to lossless by itself.
    assert quantise_texcoords(uv, ctc).header.texcoord_lossless_flag


def test_the_encoder_refuses_nan_and_infinity_in_one_line():
    uv = np.array([[0.0, 0.0], [np.nan, 1.0], [0.5, np.inf]])
    with pytest.raises(InputError, match=r"texture coordinate 1 is \(nan, 1.0\)") as e:
        quantise_texcoords(uv, np.array([0, 1, 2]))
    assert "\n" not in str(e.value) and "2 such" in str(e.value)
    with pytest.raises(InputError, match="beyond binary32"):
        quantise_texcoords(np.array([[1e39, 0.0]]), np.array([0, 0, 0]))
    with pytest.raises(OptionError, match="not both"):
        quantise_texcoords(np.zeros((1, 2)), np.zeros(3, int), precision=1e-3, step=1e-3)
    with pytest.raises(OptionError, match="bits"):
        quantise_texcoords(np.array([[0.0, 0.0], [1000.0, 0.0]]), np.array([0, 1, 0]), step=1e-5)


def test_unused_entries_are_dropped_and_the_order_is_first_use_or_the_input():
    uv = np.array([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.4, 0.4]], dtype=np.float32)
    ctc = np.array([3, 1, 3, 1, 0, 0])              # entry 2 unused
    first = quantise_texcoords(uv, ctc)
    assert first.kept.tolist() == [3, 1, 0] and first.value.corner_tc.tolist() == [0, 1, 0, 1, 2, 2]
    kept = quantise_texcoords(uv, ctc, first_use_order=False)
    assert kept.kept.tolist() == [0, 1, 3] and kept.value.corner_tc.tolist() == [2, 1, 2, 1, 0, 0]
    P, coded, q1 = _mesh_for(ctc)
    for qt in (first, kept):
        out = _code_and_decode(qt, P, coded, q1)
        assert np.abs(out - uv[ctc]).max() <= 1e-4
