"""SKINNING_MODEL unit (7.3, 8.2): θ(v), the label and influence coders, the encoder's quantiser."""
from __future__ import annotations

import random
import types

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import BitstreamError, FamcError
from famc.bitstream import skinning_kernels as sk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.influences import vertex_adjacency
from famc.bitstream.skinning_model import LABELS, PRE_CTX_STATE, SkinningModelPayload
from famc.bitstream.stream import DecodingContext, read_payload, write_payload
from famc.bitstream.units import UnitType
from famc.conformance.corners import padded_candidates
from famc.encoder.errors import InputError, OptionError
from famc.encoder.skinning import influence_sets
from famc.encoder.skinning_quant import (coded_bits, dequantised_weights, outside_candidates,
                                        quantise_skinning)


# -- helpers -----------------------------------------------------------------------------

def random_mesh(rng: np.random.Generator, V: int, T: int) -> np.ndarray:
    """Random triangles (degenerate ones included); unused vertices are isolated."""
    return rng.integers(0, V, size=(T, 3)).astype(np.int64)


def random_labels(rng: np.random.Generator, V: int, K: int) -> np.ndarray:
    labels = rng.integers(0, K, V)
    labels[rng.permutation(V)[:K]] = np.arange(K)     # every part non-empty
    return labels.astype(np.int64)


def context(V: int, faces: np.ndarray) -> DecodingContext:
    ctx = DecodingContext(seq=SequenceHeader(num_vertices=V, num_faces=len(faces)))
    ctx.by_type[int(UnitType.MESH)] = types.SimpleNamespace(faces=faces, coded_faces=faces,
                                                                    q1=np.zeros((V, 3), np.int64))
    return ctx


def random_model(rng, V, T, K, W, M) -> SkinningModelPayload:
    faces = random_mesh(rng, V, T)
    labels = random_labels(rng, V, K)
    infl = np.full((V, M), -1, dtype=np.int64)
    infl[:, 0] = labels
    wts = np.zeros((V, M), dtype=np.int64)
    if W == 0:
        wts[:, 0] = 1
    else:
        cand = padded_candidates(faces, labels, K)
        lim = 1 << (W + 3)
        for v in range(V):                       # small V: a test-only loop
            c = cand[v][cand[v] >= 0]
            n = int(rng.integers(0, min(len(c), M - 1) + 1))
            pick = np.sort(rng.choice(c, size=n, replace=False)) if n else []
            infl[v, 1:1 + n] = pick
            wts[v, 1:1 + n] = rng.integers(-lim + 1, lim, n)
        wts[:, 0] = (1 << W) - wts[:, 1:].sum(axis=1)
    return SkinningModelPayload(ctx=context(V, faces), num_parts=K, weight_bits=W, max_influences=M,
                                labels=labels, influences=infl, weights=wts)


def write(s: SkinningModelPayload) -> bytes:
    return write_payload(UnitType.SKINNING_MODEL, s)


def read(data: bytes, ctx: DecodingContext) -> SkinningModelPayload:
    return read_payload(UnitType.SKINNING_MODEL, data, ctx)


# -- θ(v) --------------------------------------------------------------------------------

def brute_candidates(faces, labels, K):
    adj = [set() for _ in range(K)]
    for f in faces.tolist():
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a != b and labels[a] != labels[b]:
                adj[labels[a]].add(labels[b])
                adj[labels[b]].add(labels[a])
    return [sorted(adj[labels[v]]) for v in range(len(labels))]


@settings(max_examples=60)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.integers(0, 60), st.integers(1, 8))
def test_candidates_match_brute_force_and_the_encoder(seed, V, T, K):
    rng = np.random.default_rng(seed)
    K = min(K, V)
    faces, labels = random_mesh(rng, V, T), random_labels(rng, V, K)
    ref = brute_candidates(faces, labels, K)
    got = padded_candidates(faces, labels, K)
    assert [row[row >= 0].tolist() for row in got] == ref
    idx, valid = influence_sets(faces, labels, K)
    assert np.array_equal(idx[:, 0], labels)
    assert [sorted(idx[v, 1:][valid[v, 1:]].tolist()) for v in range(V)] == ref
    ptr, nbr = vertex_adjacency(faces, V)
    for v in range(V):
        mine = {u for f in faces.tolist() for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))
                for x, u in ((a, b), (b, a)) if x == v and u != v}
        assert nbr[ptr[v]:ptr[v + 1]].tolist() == sorted(mine)


# -- round trips -------------------------------------------------------------------------

@settings(max_examples=60)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(0, 120), st.integers(1, 12),
       st.sampled_from([0, 1, 4, 8, 12]), st.integers(1, 5))
def test_round_trip_and_write_read_write(seed, V, T, K, W, M):
    rng = np.random.default_rng(seed)
    s = random_model(rng, V, T, min(K, V), W, M)
    data = write(s)
    back = read(data, s.ctx)
    assert back == s
    assert write(back) == data


def test_one_part_codes_no_label_bins_and_one_hot_codes_no_influences():
    rng = np.random.default_rng(1)
    s = random_model(rng, 50, 80, 1, 8, 3)
    assert coded_bits(s)["part_labels"] == 0
    assert read(write(s), s.ctx) == s
    h = random_model(rng, 50, 80, 5, 0, 4)
    assert coded_bits(h)["vertex_influences"] == 0
    back = read(write(h), h.ctx)
    assert (back.influences[:, 1:] == -1).all() and (back.weights[:, 0] == 1).all()


def test_isolated_vertices_and_components():
    rng = np.random.default_rng(2)
    a = np.array([[0, 1, 2], [1, 2, 3]])
    faces = np.concatenate([a, a + 4, a + 8])           # three components, vertices 12..19 isolated
    V, K = 20, 6
    labels = np.array([0, 0, 1, 1, 2, 2, 2, 3, 4, 4, 5, 5, 0, 1, 2, 3, 4, 5, 5, 5])
    s = random_model(rng, V, 0, K, 6, 3)
    s.ctx = context(V, faces)
    s.labels = labels
    s.influences = np.full((V, 3), -1)
    s.influences[:, 0] = labels
    s.weights = np.zeros((V, 3), dtype=np.int64)
    s.influences[0, 1], s.weights[0, 1] = 1, -17      # part 0 touches part 1 only
    s.weights[:, 0] = 64 - s.weights[:, 1:].sum(axis=1)
    assert read(write(s), s.ctx) == s


def test_prediction_makes_coherent_models_cheap():
    """A smooth partition of a grid costs far less than random labels."""
    n = 30
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n], 1), np.stack([a + 1, a + n + 1, a + n], 1)])
    V = n * n
    labels = (np.arange(V) // n) // 10 * 3 + (np.arange(V) % n) // 10
    s = SkinningModelPayload(ctx=context(V, faces), num_parts=9, weight_bits=0, max_influences=1,
                             labels=labels, influences=labels[:, None].copy(),
                             weights=np.ones((V, 1), dtype=np.int64))
    smooth = coded_bits(s)["part_labels"] / V
    s.labels = random_labels(np.random.default_rng(3), V, 9)
    s.influences = s.labels[:, None].copy()
    assert smooth < 0.4 and coded_bits(s)["part_labels"] / V > 2.5


# -- the writer's checks and the decoder's robustness --------------------------------------

def test_writer_rejects_inconsistent_models():
    rng = np.random.default_rng(4)
    s = random_model(rng, 40, 90, 5, 8, 3)
    v = int(np.flatnonzero(s.influences[:, 1] >= 0)[0])
    bad = []
    for change in ("outside", "order", "own", "range", "empty", "onehot"):
        t = random_model(np.random.default_rng(4), 40, 90, 5, 8, 3)
        if change == "outside":
            t.influences[v, 1] = t.labels[v]
        elif change == "order":
            t.influences[v, 2], t.influences[v, 1] = t.influences[v, 1], -1
        elif change == "own":
            t.weights[v, 0] += 1
        elif change == "range":
            t.weights[v, 1], t.weights[v, 0] = 2048, t.weights[v, 0] + t.weights[v, 1] - 2048
        elif change == "empty":
            t.num_parts = 6
        else:
            t.weight_bits = 0
        with pytest.raises(BitstreamError):
            write(t)
        bad.append(change)
    assert len(bad) == 6 and write(s)


def test_missing_mesh_is_a_bitstream_error():
    s = random_model(np.random.default_rng(5), 10, 10, 2, 0, 1)
    with pytest.raises(BitstreamError, match="mesh"):
        read(write(s), DecodingContext(seq=s.ctx.seq))


def test_decoder_rejects_an_empty_part():
    rng = np.random.default_rng(6)
    V, K = 30, 4
    faces = random_mesh(rng, V, 40)
    labels = random_labels(rng, V, 3)                       # part 3 has no vertex
    ptr, adj = vertex_adjacency(faces, V)
    enc = CabacEncoder(PRE_CTX_STATE)
    sink.encode_walk(enc, sk.encode_labels, labels, K, ptr, adj, np.zeros(K, np.int64), np.zeros(K, np.int64),
                     2, np.zeros(3, np.int64))
    data = enc.finish()
    s = SkinningModelPayload(ctx=context(V, faces), num_parts=K)
    dec = CabacDecoder(data, pre_ctx_state=PRE_CTX_STATE)
    with pytest.raises(BitstreamError, match="without a vertex"):
        LABELS.decode(dec, s)


def test_truncation_and_corruption_raise_only_famc_errors():
    s = random_model(np.random.default_rng(7), 60, 120, 7, 8, 4)
    data = write(s)
    for n in range(len(data)):
        with pytest.raises(FamcError):
            read(data[:n], s.ctx)
    rng = random.Random(8)
    rejected = 0
    for _ in range(300):
        buf = bytearray(data)
        buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        try:
            back = read(bytes(buf), s.ctx)
        except FamcError:
            rejected += 1
            continue
        # Whatever decodes is a valid model: rewriting it reproduces the bytes.
        assert write(back) == bytes(buf)
    assert rejected > 250


# -- the encoder's quantiser ---------------------------------------------------------------

def test_quantiser_keeps_the_affine_constraint_and_the_candidates():
    rng = np.random.default_rng(9)
    V, K = 80, 6
    faces, labels = random_mesh(rng, V, 160), random_labels(rng, V, K)
    idx, valid = influence_sets(faces, labels, K)
    w = np.where(valid, rng.normal(0, 0.6, idx.shape), 0.0)
    w[:, 0] = 1.0 - w[:, 1:].sum(axis=1)
    w[0, 1] = 40.0                                          # beyond the coded range: clipped
    for W, M in ((8, 3), (4, 2), (12, 5), (0, 3), (6, 1)):
        p = SkinningModelPayload(**quantise_skinning(labels, K, faces, w, idx, W, M, valid=valid))
        assert p.influences.shape == (V, M) and (p.weights.sum(axis=1) == (1 << W if W else 1)).all()
        p.ctx = context(V, faces)
        assert read(write(p), p.ctx) == p                   # the writer accepts it
        used = p.influences[:, 1:] >= 0
        if W and M > 1:
            # The kept ones are the largest |w| in θ(v), rounded.
            mags = np.sort(np.abs(np.where(valid[:, 1:], w[:, 1:], 0)), axis=1)[:, ::-1]
            big = np.round(mags[:, 0] * (1 << W)) != 0
            assert used[big].any(axis=1).all()
            assert np.abs(p.weights[:, 1:]).max() < 1 << (W + 3)


def test_quantiser_drops_influences_outside_the_candidates():
    faces = np.array([[i, i + 1, i + 2] for i in range(10)])     # a strip: parts 0 - 1 - 2
    labels = np.repeat(np.arange(3), 4)
    idx = np.stack([labels, np.where(labels == 0, 2, (labels + 1) % 3)], axis=1)
    w = np.stack([np.full(12, 0.7), np.full(12, 0.3)], axis=1)
    assert outside_candidates(labels, 3, faces, idx) == 8        # parts 0 and 2 do not touch
    p = SkinningModelPayload(**quantise_skinning(labels, 3, faces, w, idx, 8, 2))
    assert (p.influences[:4, 1] == -1).all() and (p.weights[:4, 0] == 256).all()
    assert (p.influences[4:8, 1] == 2).all() and (p.weights[4:8, 1] == 77).all()
    assert (p.influences[8:, 1] == -1).all() and (p.weights[8:, 0] == 256).all()


def test_quantiser_rejects_bad_input():
    labels = np.array([0, 0, 2])
    faces = np.array([[0, 1, 2]])
    w, idx = np.ones((3, 1)), labels[:, None]
    with pytest.raises(InputError, match="no vertex"):
        quantise_skinning(labels, 3, faces, w, idx, 8, 3)
    with pytest.raises(OptionError):
        quantise_skinning(labels, 3, faces, w, idx, 13, 3)
    with pytest.raises(InputError):
        quantise_skinning(labels, 2, faces, w, idx[:, ::-1] + 1, 8, 3)


def test_real_sequence_quantise_and_code():
    from conftest import shared_sequence

    from famc.encoder.formats import read_animation
    from famc.encoder.segmentation import segment
    from famc.encoder.skinning import predict, prediction_error, sparsify
    obj, pc2 = shared_sequence("horse-gallop")
    anim = read_animation(obj, pc2)
    frames, faces = anim.frames.astype(np.float64)[:16], anim.faces
    seg = segment(frames, faces, 0.003)
    inf = influence_sets(faces, seg.labels, seg.num_parts)
    idx, val, w = sparsify(frames, frames[0], seg.transforms, inf, 3, min_gain=3e-4)
    assert outside_candidates(seg.labels, seg.num_parts, faces, idx, val) == 0
    p = SkinningModelPayload(**quantise_skinning(seg.labels, seg.num_parts, faces, w, idx, 8, 3, valid=val,
                          frames=frames, X1=frames[0], transforms=seg.transforms))
    e_float = prediction_error(frames, predict(seg.transforms, frames[0], idx, w))
    e_q = prediction_error(frames, predict(seg.transforms, frames[0], *dequantised_weights(p)))
    assert e_q < e_float * 1.005
    V = frames.shape[1]
    p.ctx = context(V, faces)
    data = write(p)
    assert read(data, p.ctx) == p
    assert 8 * len(data) / V < 12                           # measured: about 8 bits per vertex
