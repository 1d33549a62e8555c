"""Material groups (docs/texcoords.md 7.2.7, 8.1.7): material_header( ) and face_materials( ).

Names round trip as UTF-8 (non-ASCII included), invalid UTF-8 and duplicates are refused;
the walk's bins against a hand-computed sequence and a plain reading of 8.1.7; the
counting sink against the coder; the trace's completeness; damaged blocks raise
BitstreamError only.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import material_kernels as matk
from famc.bitstream.bitio import BitReader
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.errors import BitstreamError
from famc.bitstream.materials import (MATERIALS_CODEC, MaterialHeader, count_face_materials,
                                      decode_face_materials, encode_face_materials, from_wire, material_header)
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.bitstream.syntax import SyntaxTracer, SyntaxWriter, read_structure
from famc.encoder.asset_mesh import materials_to_wire as to_wire

S, I = matk.CTX_SAME, matk.CTX_IDX
BYPASS = None


def _write(h: MaterialHeader) -> bytes:
    w = SyntaxWriter()
    material_header(w, h)
    w.byte_alignment()
    return w.w.to_bytes()


def test_names_round_trip_as_utf8_including_non_ascii_and_empty_names():
    names = ["skin", "Ærø – ✓ 日本語", "", "x" * 1024]
    h = MaterialHeader.from_names(names, "model ☃.mtl")
    got = read_structure(material_header, MaterialHeader, BitReader(_write(h)))
    assert got.names() == names and got.library() == "model ☃.mtl"
    none = read_structure(material_header, MaterialHeader, BitReader(_write(MaterialHeader.from_names([]))))
    assert none.names() == [] and none.library() is None
    tracer = SyntaxTracer(BitReader(_write(h)))
    material_header(tracer, MaterialHeader())
    assert [ln.element for ln in tracer.lines][:3] == ["mtllib_length", "num_materials", "material_name_length[0]"]


def test_invalid_utf8_duplicates_and_long_names_are_refused():
    bad = MaterialHeader(0, 1, [2], b"", [b"\xc3\x28"])
    with pytest.raises(BitstreamError, match="UTF-8"):
        _write(bad)
    data = bytearray(_write(MaterialHeader.from_names(["ab"])))
    data[-2:] = b"\xff\xfe"                                   # the name's bytes
    with pytest.raises(BitstreamError, match="not valid UTF-8") as e:
        read_structure(material_header, MaterialHeader, BitReader(bytes(data)))
    assert e.value.element == "material_name[0]"
    with pytest.raises(BitstreamError, match="distinct"):
        read_structure(material_header, MaterialHeader, BitReader(_write(MaterialHeader(0, 2, [1, 1], b"",
                                                                                        [b"a", b"a"]))))
    with pytest.raises(BitstreamError, match="out of range"):
        _write(MaterialHeader.from_names(["y" * 1025]))
    with pytest.raises(BitstreamError):
        read_structure(material_header, MaterialHeader, BitReader(_write(MaterialHeader.from_names(["abc"]))[:-1]))


def test_no_material_is_index_m_on_the_wire_and_minus_one_in_the_surface():
    assert to_wire(np.array([-1, 0, 2, -1]), 3).tolist() == [3, 0, 2, 3]
    assert from_wire(np.array([3, 0, 2, 3]), 3).tolist() == [-1, 0, 2, -1]


# 8.1.7 by hand, M = 3: prev starts at 3 (no material).  [3, 3, 0, 0, 1, 2, 2, 3, 0]:
# p0 3 = prev: same 1 (ctx S + 0); p1 same 1 (S + 0); p2 0: same 0 (S + 0), rank of 0
# among {0, 1, 2} without prev 3: 0: UEG1 uCoff 6 prefix 0 (I + 0); p3 same 1 (S + 1, after
# a change); p4 1: same 0 (S + 0), rank 1 - 1 = 0 (prev 0 < 1); p5 2: same 0 (S + 1),
# rank 2 - 1 = 1 (prev 1): 10 (I + 0, I + 1); p6 same (S + 1); p7 3: rank 3 - 1 = 2:
# 110; p8 0: rank 0 (prev 3): 0 (ctx S + 1 after p7's change).
MATS = np.array([3, 3, 0, 0, 1, 2, 2, 3, 0])
EXPECTED = [
    ((matk.EL_SAME, 0, 1, S), [(S, 1)]), ((matk.EL_SAME, 1, 1, S), [(S, 1)]),
    ((matk.EL_SAME, 2, 0, S), [(S, 0)]), ((matk.EL_IDX, 2, 0, -1), [(I, 0)]),
    ((matk.EL_SAME, 3, 1, S + 1), [(S + 1, 1)]),
    ((matk.EL_SAME, 4, 0, S), [(S, 0)]), ((matk.EL_IDX, 4, 0, -1), [(I, 0)]),
    ((matk.EL_SAME, 5, 0, S + 1), [(S + 1, 0)]), ((matk.EL_IDX, 5, 1, -1), [(I, 1), (I + 1, 0)]),
    ((matk.EL_SAME, 6, 1, S + 1), [(S + 1, 1)]),
    ((matk.EL_SAME, 7, 0, S), [(S, 0)]), ((matk.EL_IDX, 7, 2, -1), [(I, 1), (I + 1, 1), (I + 2, 0)]),
    ((matk.EL_SAME, 8, 0, S + 1), [(S + 1, 0)]), ((matk.EL_IDX, 8, 0, -1), [(I, 0)]),
]


def _by_hand(bins) -> bytes:
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    for ctx, b in bins:
        enc.bypass(b) if ctx is BYPASS else enc.decision(ctx, b)
    return enc.finish()


def reference_bins(mats: np.ndarray, M: int) -> list:
    """8.1.7 read plainly: the bins of face_materials( )."""
    bins, prev, changed = [], M, 0
    if M == 0:
        return bins
    for m in mats.tolist():
        bins.append((S + changed, int(m == prev)))
        if m != prev and M > 1:
            r = m if m < prev else m - 1
            bins += [(I + min(i, 5), 1 if i < r else 0) for i in range(min(r + 1, 6))]
            if r >= 6:
                rest, k = r - 6, 1
                while rest >= 1 << k:
                    bins.append((BYPASS, 1))
                    rest -= 1 << k
                    k += 1
                bins.append((BYPASS, 0))
                bins += [(BYPASS, (rest >> i) & 1) for i in range(k - 1, -1, -1)]
        changed, prev = int(m != prev), m
    return bins


def test_the_walk_codes_the_hand_computed_sequence():
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    trace = sink.new_trace(32)
    n = encode_face_materials(enc, MATS, 3, trace)
    rows = [tuple(int(x) for x in r[[sink.T_ELEMENT, sink.T_I0, sink.T_VALUE, sink.T_CTX]]) for r in trace[:n]]
    assert rows == [e for e, _ in EXPECTED]
    data = enc.finish()
    assert data == _by_hand([b for _, bins in EXPECTED for b in bins]) == _by_hand(reference_bins(MATS, 3))
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    assert decode_face_materials(dec, 9, 3)[0].tolist() == MATS.tolist()
    dec.finish()


@pytest.mark.parametrize("M", [0, 1, 2, 40])
def test_bins_counting_and_trace_on_random_groups(M):
    rng = np.random.default_rng(M)
    mats = np.repeat(rng.integers(0, M + 1, 60), rng.integers(1, 9, 60))
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_face_materials(enc, mats, M)
    ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    estimate = count_face_materials(ctx, mats, M)
    assert np.array_equal(ctx, enc.ctx)
    data = enc.finish()
    assert data == _by_hand(reference_bins(mats, M))
    real = 8 * len(data)
    assert abs(estimate - real) <= 0.02 * real + 16

    class Payload:
        polygons = type("P", (), {"count": mats.size})()
        material_header = MaterialHeader(num_materials=M)
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    value, lines = MATERIALS_CODEC.decode_elements(dec, Payload())
    dec.finish()
    expect = 0 if M == 0 else None
    assert value.tolist() == (mats.tolist() if expect is None else [0] * mats.size)
    # Rebuild from the traced values alone (8.1.7).
    prev, got = M, []
    el = {}
    for ln in lines:
        name, _, rest = ln.element.partition("[")
        el[(name, int(rest.rstrip("]")))] = int(str(ln.value).split()[0])
    for p in range(mats.size):
        if M == 0:
            m = 0
        elif el[("face_material_same_flag", p)]:
            m = prev
        elif M == 1:
            m = 1 - prev
        else:
            r = el[("face_material_idx", p)]
            m = r if r < prev else r + 1
        got.append(m)
        prev = m
    assert got == value.tolist()
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    MATERIALS_CODEC.encode(enc, Payload(), value)
    assert enc.finish() == data


def test_a_rank_beyond_the_materials_is_reported():
    # M = 2, p0: same 0, rank 2 (UEG1 prefix 110) > M - 1 = 1.
    data = _by_hand([(S, 0), (I, 1), (I + 1, 1), (I + 2, 0)])
    with pytest.raises(BitstreamError, match="material index out of range at polygon 0") as e:
        decode_face_materials(CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE), 3, 2)
    assert (e.value.value, e.value.allowed) == (2, "0..1")
    with pytest.raises(ValueError, match="indices in 0..2"):
        encode_face_materials(CabacEncoder(MESH_PRE_CTX_STATE), np.array([0, 3]), 2)


@settings(max_examples=60, deadline=None)
@given(M=st.integers(0, 300), data=st.binary(min_size=1, max_size=40), P=st.integers(0, 200))
def test_damaged_blocks_raise_bitstream_errors_only(M, data, P):
    try:
        dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
        got = decode_face_materials(dec, P, M)[0]
        dec.finish()
    except BitstreamError:
        return
    assert got.shape == (P,) and (got.size == 0 or (got.min() >= 0 and got.max() <= M))
