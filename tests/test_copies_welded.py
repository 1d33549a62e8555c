"""The welded form of a seamed mesh (welded_faces_flag 1, docs/copies.md 7.2.5.1, 7.2.8, 8.1.8).

vertex_copies( ) without the faces, mesh_faces( ) over the welded vertices and
corner_copies( ) round-trip over random seamed soups in both numberings (chart
by chart, and vertex by vertex as Blender's glTF exporter writes them); the
corner walk's predictions, rules and ranks equal a plain-Python reading of
8.1.8 (tests/corner_copies_reference.py); the counting sink prices what the
coder writes; damaged blocks raise BitstreamError only; the encoder chooses
the form by price and the decoded asset is the input.
"""
from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from corner_copies_reference import reference_elements
from famc.bitstream import corner_copies_kernels as wk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.copies import check_first, coded_index
from famc.bitstream.corner_copies import (corner_errors, count_corner_copies, count_welded_copies,
                                          decode_corner_copies, decode_welded_copies, encode_corner_copies,
                                          encode_welded_copies)
from famc.bitstream.diagonals import initial_states
from famc.bitstream.errors import BitstreamError
from famc.bitstream.mesh import MESH_PRE_CTX_STATE, decode_faces, encode_faces

COLS = [sink.T_ELEMENT, sink.T_I0, sink.T_I1, sink.T_VALUE]


@st.composite
def seamed_soups(draw):
    """(output triangles, first) of a random welded soup cut into random charts, every vertex
    split once per chart using it, numbered chart by chart or vertex by vertex."""
    V = draw(st.integers(3, 30))
    T = draw(st.integers(1, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    welded = rng.integers(0, V, (T, 3))
    chart = rng.integers(0, draw(st.integers(1, 5)), T)
    keys = sorted({(int(chart[f]), int(w)) for f in range(T) for w in welded[f]})   # chart-wise
    if draw(st.booleans()):
        keys.sort(key=lambda k: (k[1], k[0]))                                        # vertex-major
    index = {k: i for i, k in enumerate(keys)}
    faces = np.array([[index[(int(chart[f]), int(w))] for w in welded[f]] for f in range(T)], np.int64)
    src = np.array([k[1] for k in keys])
    first_of = {}
    for i, w in enumerate(src):
        first_of.setdefault(int(w), i)
    first = np.array([first_of[int(w)] for w in src], np.int64)
    return faces, check_first(first)


def _encode(faces, first, trace=None):
    welded = coded_index(first)[faces]
    V = int(welded.max()) + 1 if welded.size else 0
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_welded_copies(enc, first)
    encode_faces(enc, welded, V)
    n = encode_corner_copies(enc, welded, faces, first, trace=trace)
    return enc.finish(), welded, V, n


def _decode(data, T, Vout, V):
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    first, _ = decode_welded_copies(dec, Vout, V)
    welded, _ = decode_faces(dec, T, V)
    faces, _ = decode_corner_copies(dec, welded, first)
    dec.finish()
    return first, welded, faces


@settings(max_examples=60, deadline=None)
@given(seamed_soups())
def test_round_trip_and_reference_predictions(case):
    faces, first = case
    trace = sink.new_trace(wk.MAX_CORNER_ELEMENTS * faces.size + 1)
    data, welded, V, n = _encode(faces, first, trace)
    got_first, got_welded, got_faces = _decode(data, faces.shape[0], first.size, V)
    assert np.array_equal(got_first, first) and np.array_equal(got_welded, welded)
    assert np.array_equal(got_faces, faces)
    # Every coded corner: the flag, and the rank after a miss, as 8.1.8 reads.
    expected = []
    for c, _, _, hit, r, _ in reference_elements(welded, faces, first):
        expected.append((wk.EL_PRED, c // 3, c % 3, hit))
        if not hit:
            expected.append((wk.EL_RANK, c // 3, c % 3, r))
    assert [tuple(int(x) for x in row[COLS]) for row in trace[:n]] == expected


@settings(max_examples=30, deadline=None)
@given(seamed_soups())
def test_counting_sink_prices_what_the_coder_writes(case):
    faces, first = case
    welded = coded_index(first)[faces]
    ctx = initial_states()
    bits = count_welded_copies(ctx, first) + count_corner_copies(ctx, welded, faces, first)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    encode_welded_copies(enc, first)
    encode_corner_copies(enc, welded, faces, first)
    real = 8 * len(enc.finish())
    assert abs(bits - real) <= 0.02 * real + 16


def test_hand_case_contexts_and_values():
    # Output 0 1 2 | 3 = copy of 2 | 4 = copy of 1 | 5: copies of the previous vertex's group
    # (v 3: near 2 = latest head) and an explicit one (v 4: prev 3 in group 2, latest head 2:
    # nNear 1, escape, copy_src_head_idx of head 1 = 3 - 1 - 1 = 1).
    first = np.array([0, 1, 2, 2, 1, 5], np.int64)
    trace = sink.new_trace(16)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    n = encode_welded_copies(enc, first, trace)
    rows = [tuple(int(x) for x in r[[sink.T_ELEMENT, sink.T_I0, sink.T_VALUE, sink.T_CTX]]) for r in trace[:n]]
    F, N, H = wk.EL_WFLAG, wk.EL_NEAR, wk.EL_WHEAD
    C = wk.CTX_WFLAG
    assert rows == [(F, 1, 0, C + 0), (F, 2, 0, C + 0), (F, 3, 1, C + 0), (N, 3, 0, -1),
                    (F, 4, 1, C + 3), (N, 4, 1, -1), (H, 4, 1, -1), (F, 5, 0, C + 3)]
    dec = CabacDecoder(enc.finish(), pre_ctx_state=MESH_PRE_CTX_STATE)
    assert np.array_equal(decode_welded_copies(dec, 6, 4)[0], first)


def test_encoder_refuses_corners_it_cannot_code():
    first = np.array([0, 1, 2, 2], np.int64)
    welded = np.array([[0, 1, 2]], np.int64)
    assert corner_errors(welded, np.array([[0, 1, 3]]), first) is None
    assert "not a copy of welded vertex 1" in corner_errors(welded, np.array([[0, 2, 3]]), first)
    with pytest.raises(ValueError):
        encode_corner_copies(CabacEncoder(MESH_PRE_CTX_STATE), welded, np.array([[0, 2, 3]]), first)
    fan = np.array([True, False])
    w2 = np.array([[0, 1, 2], [0, 2, 1]], np.int64)
    assert "fan" in corner_errors(w2, np.array([[0, 1, 2], [0, 3, 1]]), first, fan)


def test_damaged_blocks_raise_only_bitstream_errors():
    rng = np.random.default_rng(3)
    welded0 = rng.integers(0, 25, (40, 3))
    keys = sorted({(int(f // 10), int(w)) for f in range(40) for w in welded0[f]}, key=lambda k: (k[1], k[0]))
    index = {k: i for i, k in enumerate(keys)}
    faces = np.array([[index[(f // 10, int(w))] for w in welded0[f]] for f in range(40)], np.int64)
    src = np.array([k[1] for k in keys])
    first = np.array([int(np.flatnonzero(src == w)[0]) for w in src], np.int64)
    data, welded, V, _ = _encode(faces, first)
    T, Vout = faces.shape[0], first.size
    for n in range(len(data)):
        with pytest.raises(BitstreamError):
            _decode(data[:n], T, Vout, V)
    r = random.Random(11)
    rejected = 0
    for _ in range(200):
        buf = bytearray(data)
        buf[r.randrange(len(buf))] ^= 1 << r.randrange(8)
        try:
            got_first, got_welded, got_faces = _decode(bytes(buf), T, Vout, V)
        except BitstreamError:
            rejected += 1
            continue
        # Whatever decodes is consistent: every corner a member of its welded vertex's group.
        assert np.array_equal(coded_index(check_first(got_first))[got_faces], got_welded)
    assert rejected > 100


# ---- the encoder's choice and the whole stream ----------------------------------------------

def _asset(vertex_major: bool):
    from famc.conformance.asset_streams import _asset as build, _vertex_major  # noqa: F401
    from famc.encoder.samples import make_sample
    s = make_sample("elastic_wave", frames=4)
    return build(s, charts=30, seed=13, uv_scale=1.0, vertex_major=vertex_major)


@pytest.mark.parametrize("vertex_major", [False, True])
def test_the_encoder_chooses_the_form_by_price_and_the_asset_round_trips(vertex_major):
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    from famc.decoder import decode
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    frames, surface = _asset(vertex_major)
    sizes = {}
    for allowed in (False, True):
        cfg = EncoderConfig(qp=18, segment_frames=4, jobs=1, welded_faces=allowed)
        r = encode_animation(frames, surface.polygons.fans()[0], cfg, surface=surface)
        mesh = parse_stream(r.data).of_type(UnitType.MESH)[0]
        sizes[allowed] = len(r.data), bool(mesh.welded_faces_flag)
        out = decode(r.data)
        groups = coded_index(mesh.first)
        # Copies decode bit-identical, in every frame.
        for g in np.unique(groups):
            members = np.flatnonzero(groups == g)
            assert (out.frames[:, members] == out.frames[:, members[:1]]).all()
        # The same polygons (corners and orientation), in the coder's order and first corners.
        assert _canonical(out.surface.polygons.to_lists()) == _canonical(surface.polygons.to_lists())
    assert sizes[False][1] is False
    # Vertex by vertex the welded form wins; chart by chart the split one (the price decides).
    assert sizes[True][1] is vertex_major
    assert sizes[True][0] <= sizes[False][0]


def _canonical(polygons: list) -> list:
    """Each polygon rotated to start at its smallest vertex (orientation kept), sorted."""
    out = []
    for p in polygons:
        i = p.index(min(p))
        out.append(tuple(p[i:] + p[:i]))
    return sorted(out)
