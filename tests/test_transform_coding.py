"""Transform coding of a segment (docs/transforms.md, 7.4.3) and the encoder's fit and quantiser."""
from __future__ import annotations

import random
import types
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import BitstreamError, FamcError
from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.process import identity_transforms, part_centroids, predict
from famc.bitstream.syntax import SyntaxEngine, SyntaxReader, SyntaxWriter
from famc.bitstream import transform_kernels as tk
from famc.bitstream.transform_coding import (NUM_CONTEXTS, TransformCodec, _identity, count_transforms,
                                            part_parents, transform_limits)
from famc.bitstream.units import UnitType
from famc.encoder.errors import InputError, OptionError
from famc.encoder.transforms import (choose_modes, dequantise_transforms, fit_part_transforms,
                                     predict_frame, quantise_transforms, transform_residuals)


def make_segment(q1: np.ndarray, labels: np.ndarray, K: int, N: int, bl: int, bt: int,
                 index: int = 0, faces: np.ndarray | None = None) -> Any:
    """An ANIMATION_SEGMENT-like ``s`` whose context holds the MESH and SKINNING_MODEL units.

    Without ``faces``, a strip of triangles over the vertices in index order.
    """
    if faces is None:
        V = q1.shape[0]
        faces = np.stack([np.arange(V - 2), np.arange(1, V - 1), np.arange(2, V)], axis=1)
    units = {UnitType.MESH: types.SimpleNamespace(q1=q1, faces=faces, coded_faces=faces),
             UnitType.SKINNING_MODEL: types.SimpleNamespace(num_parts=K, labels=labels)}
    seq = types.SimpleNamespace(segment_range=lambda i: (i * N, (i + 1) * N))
    ctx = types.SimpleNamespace(seq=seq, get=units.__getitem__)
    return types.SimpleNamespace(ctx=ctx, segment_index=index, transform_linear_bits=bl,
                                 transform_translation_bits=bt, tq=None)


CODEC = TransformCodec(ctx_base=2)
PRE = np.concatenate([np.full(2, 64, np.uint8), CODEC.pre_ctx_state])


def encode(s: Any, tq: np.ndarray, modes: Any = None, weights: Any = None) -> bytes:
    """``tq`` coded with ``modes`` (default: the encoder's choice for it, stored in ``s``) and
    ``weights`` (default 0)."""
    K = s.ctx.get(UnitType.SKINNING_MODEL).num_parts
    s.transform_pred_mode = choose_modes(tq, _identity(s, K)) if modes is None else modes
    s.parent_innovation_weight = np.zeros(3, np.int64) if weights is None else weights
    enc = CabacEncoder(PRE)
    CODEC.encode(enc, s, tq)
    return enc.finish()


def decode(s: Any, data: bytes) -> np.ndarray:
    dec = CabacDecoder(data, pre_ctx_state=PRE)
    tq = CODEC.decode(dec, s)
    dec.finish()
    return tq


def random_model(rng: np.random.Generator, V: int, K: int) -> tuple[np.ndarray, np.ndarray]:
    labels = np.concatenate([np.arange(K), rng.integers(0, K, V - K)])
    return rng.integers(0, 1 << 14, (V, 3)), labels


@st.composite
def segments(draw):
    N, K = draw(st.integers(1, 12)), draw(st.integers(1, 6))
    bl, bt = draw(st.integers(0, 20)), draw(st.integers(0, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    q1, labels = random_model(rng, K + 10, K)
    lin, tr = transform_limits(bl, bt)
    kind = draw(st.sampled_from(["uniform", "extremes", "smooth"]))
    tq = np.empty((N, K, 12), dtype=np.int64)
    if kind == "uniform":
        tq[..., :9] = rng.integers(-lin, lin + 1, (N, K, 9))
        tq[..., 9:] = rng.integers(-tr, tr + 1, (N, K, 3))
    elif kind == "extremes":          # every value at a bound: the largest residuals
        tq[..., :9] = rng.choice([-lin, lin, 0], (N, K, 9))
        tq[..., 9:] = rng.choice([-tr, tr, 0], (N, K, 3))
    else:
        ident = identity_transforms(part_centroids(q1, labels, K), bl, bt)
        walk = np.cumsum(rng.integers(-40, 41, (N, K, 12)), axis=0)
        tq = ident[None] + walk
        tq[..., :9] = np.clip(tq[..., :9], -lin, lin)
        tq[..., 9:] = np.clip(tq[..., 9:], -tr, tr)
    return make_segment(q1, labels, K, N, bl, bt), tq


@settings(max_examples=60)
@given(segments())
def test_round_trip(case):
    s, tq = case
    data = encode(s, tq)
    assert np.array_equal(decode(s, data), tq)


@settings(max_examples=40)
@given(segments(), st.lists(st.integers(0, tk.MAX_MODE), min_size=3, max_size=3))
def test_predict_frame_is_the_kernels_prediction(case, modes):
    s, tq = case
    modes = np.array(modes, dtype=np.int64)
    ident = identity_transforms(part_centroids(s.ctx.get(UnitType.MESH).q1,
                                               s.ctx.get(UnitType.SKINNING_MODEL).labels,
                                               tq.shape[1]), s.transform_linear_bits,
                                s.transform_translation_bits)
    for n in range(tq.shape[0]):
        expect = np.array([[tk.prediction(tq, ident, n, k, e, modes[tk.param_class(e)])
                            for e in range(12)] for k in range(tq.shape[1])])
        assert np.array_equal(predict_frame(tq, n, ident, modes), expect)
        assert np.array_equal(transform_residuals(tq, ident, modes)[n], tq[n] - expect)


def test_identity_motion_costs_almost_nothing():
    rng = np.random.default_rng(3)
    K, N = 20, 64
    q1, labels = random_model(rng, 500, K)
    s = make_segment(q1, labels, K, N, 14, 4)
    ident = identity_transforms(part_centroids(q1, labels, K), 14, 4)
    data = encode(s, np.broadcast_to(ident, (N, K, 12)).copy())
    # 15 360 values, one bin each: the M-coder's most probable state costs ~0.02 bit a
    # bin, so the whole segment stays under 0.04 bit a value (~ 0.1 % of raw).
    assert len(data) * 8 < 0.04 * N * K * 12
    # and a moving segment costs far more
    moving = ident[None] + np.cumsum(rng.integers(-30, 31, (N, K, 12)), axis=0)
    assert len(encode(s, moving)) > 20 * len(data)


def test_second_order_motion_is_cheaper_than_its_first_differences():
    """Constant-velocity transforms: mode 2 predicts them exactly after two frames."""
    rng = np.random.default_rng(5)
    K, N = 8, 40
    q1, labels = random_model(rng, 100, K)
    s = make_segment(q1, labels, K, N, 12, 3)
    ident = identity_transforms(part_centroids(q1, labels, K), 12, 3)
    velocity = rng.integers(-200, 201, (K, 12))
    tq = ident[None] + np.arange(N)[:, None, None] * velocity[None]
    random_walk = ident[None] + np.cumsum(rng.integers(-200, 201, (N, K, 12)), axis=0)
    assert len(encode(s, tq)) * 4 < len(encode(s, random_walk))
    assert np.array_equal(decode(s, encode(s, tq)), tq)


def test_segments_decode_independently():
    rng = np.random.default_rng(9)
    K, N = 3, 5
    q1, labels = random_model(rng, 30, K)
    tqs = [rng.integers(-1000, 1000, (N, K, 12)) for _ in range(2)]
    for i, tq in enumerate(tqs):
        s = make_segment(q1, labels, K, N, 10, 2, index=i)
        assert np.array_equal(decode(s, encode(s, tq)), tq)


def test_encoder_checks_ranges_and_shape():
    rng = np.random.default_rng(1)
    q1, labels = random_model(rng, 10, 2)
    s = make_segment(q1, labels, 2, 3, 4, 1)
    tq = np.zeros((3, 2, 12), dtype=np.int64)
    tq[1, 1, 5] = 1 << 7                      # |linear| must be < 2^(4+3)
    with pytest.raises(BitstreamError, match=r"tq\[1\]\[1\]\[5\]"):
        encode(s, tq)
    tq[1, 1, 5] = 0
    tq[2, 0, 10] = -(1 << 21)                 # |translation| must be < 2^(20+1)
    with pytest.raises(BitstreamError, match=r"tq\[2\]\[0\]\[10\]"):
        encode(s, tq)
    with pytest.raises(BitstreamError, match="shape"):
        encode(s, np.zeros((2, 2, 12), dtype=np.int64))
    with pytest.raises(BitstreamError, match="contexts"):
        CODEC.encode(CabacEncoder(np.full(NUM_CONTEXTS, 64, np.uint8)), s, tq * 0)


def _text_prediction(tq, ident, parent, modes, weights, n: int, k: int, e: int) -> int:
    """7.4.3.2 as the text writes it, in Python integers (``>>`` rounds towards −∞)."""
    c = int(tk.param_class(e))

    def tpred(j: int) -> int:
        if n == 0:
            return int(ident[j][e])
        x1 = int(tq[n - 1][j][e])
        return x1 if n == 1 else x1 + ((int(modes[c]) * (x1 - int(tq[n - 2][j][e]))) >> 1)
    pred, p, w = tpred(k), int(parent[k]), int(weights[c])
    if p >= 0 and w != 0:
        pred += (w * (int(tq[n][p][e]) - tpred(p))) >> 1
    return pred


@settings(max_examples=40)
@given(segments(), st.lists(st.integers(0, tk.MAX_MODE), min_size=3, max_size=3),
       st.lists(st.integers(0, tk.MAX_WEIGHT), min_size=3, max_size=3))
def test_parent_innovation_weights_round_trip_and_predict_as_the_text(case, modes, weights):
    # Extreme values with weight 2 give the largest residuals of 7.4.3.4 (|r| <= 8X).
    s, tq = case
    K = tq.shape[1]
    modes, weights = np.array(modes, dtype=np.int64), np.array(weights, dtype=np.int64)
    data = encode(s, tq, modes, weights)
    s.parent_innovation_weight = None
    assert np.array_equal(decode(s, data), tq) and s.parent_innovation_weight.tolist() == weights.tolist()
    ident = _identity(s, K)
    parent = part_parents(s.ctx.get(UnitType.MESH).coded_faces, s.ctx.get(UnitType.SKINNING_MODEL).labels, K)
    residuals = transform_residuals(tq, ident, modes, parent, weights)
    for n in range(tq.shape[0]):
        expect = np.array([[_text_prediction(tq, ident, parent, modes, weights, n, k, e) for e in range(12)]
                           for k in range(K)])
        assert np.array_equal(predict_frame(tq, n, ident, modes, parent, weights), expect)
        assert np.array_equal(residuals[n], tq[n] - expect)


def test_writer_codes_the_weights_it_is_given_and_refuses_others():
    rng = np.random.default_rng(5)
    q1, labels = random_model(rng, 12, 3)
    s = make_segment(q1, labels, 3, 4, 6, 1)
    tq = np.cumsum(rng.integers(-3, 4, (4, 3, 12)), axis=0) + _identity(s, 3)
    modes = np.array([2, 1, 0])
    zero = encode(s, tq, modes, np.zeros(3, np.int64))
    assert encode(s, tq, modes, np.array([2, 1, 2])) != zero         # the weights change the residuals
    for bad in (None, [0, 1], [0, 3, 0], [-1, 0, 0], [0.0, 1.0, 0.0]):
        s.parent_innovation_weight = bad
        with pytest.raises(BitstreamError, match="parent_innovation_weight"):
            CODEC.encode(CabacEncoder(PRE), s, tq)


def test_writer_codes_the_modes_it_is_given_and_decides_nothing():
    """transform_pred_mode is the encoder's input to the writer (7.4.3.2); the decoder stores it."""
    rng = np.random.default_rng(3)
    q1, labels = random_model(rng, 12, 2)
    s = make_segment(q1, labels, 2, 5, 6, 1)
    tq = np.cumsum(rng.integers(-3, 4, (5, 2, 12)), axis=0) + _identity(s, 2)
    for modes in ([0, 1, 2], [2, 2, 0]):
        data = encode(s, tq, np.array(modes))
        back = make_segment(q1, labels, 2, 5, 6, 1)
        assert np.array_equal(decode(back, data), tq) and back.transform_pred_mode.tolist() == modes
    for bad in (None, [0, 1], [0, 3, 0], [0.0, 1.0, 0.0]):
        s.transform_pred_mode = bad
        with pytest.raises(BitstreamError, match="transform_pred_mode"):
            CODEC.encode(CabacEncoder(PRE), s, tq)


def _corpus() -> tuple[Any, bytes, np.ndarray]:
    rng = np.random.default_rng(11)
    K, N = 4, 16
    q1, labels = random_model(rng, 40, K)
    s = make_segment(q1, labels, K, N, 8, 1)
    ident = identity_transforms(part_centroids(q1, labels, K), 8, 1)
    tq = ident[None] + np.cumsum(rng.integers(-60, 61, (N, K, 12)), axis=0)
    return s, encode(s, tq), tq


def test_truncation_raises_famc_error_naming_the_value():
    s, data, _ = _corpus()
    for n in range(len(data)):
        with pytest.raises(FamcError) as info:
            decode(s, data[:n])
        if n > 8:
            assert "transform_" in str(info.value) or "cabac" in str(info.value)


def test_corruption_raises_only_famc_errors():
    s, data, tq = _corpus()
    rng = random.Random(4)
    rejected = 0
    for _ in range(300):
        buf = bytearray(data)
        buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        try:
            out = decode(s, bytes(buf))
        except FamcError:
            rejected += 1
            continue
        lin, tr = transform_limits(8, 1)
        assert np.abs(out[..., :9]).max() <= lin and np.abs(out[..., 9:]).max() <= tr
    assert rejected > 200


def test_decoded_values_outside_their_range_are_rejected():
    """A stream valid for bl = 12 read as bl = 2: the values exceed |tq| < 2^5."""
    rng = np.random.default_rng(2)
    q1, labels = random_model(rng, 20, 2)
    s12 = make_segment(q1, labels, 2, 4, 12, 0)
    tq = identity_transforms(part_centroids(q1, labels, 2), 12, 0)[None].repeat(4, 0)
    tq[:, :, 0] = transform_limits(12, 0)[0]
    data = encode(s12, tq)
    with pytest.raises(BitstreamError, match=r"out of range.*tq\[0\]\[0\]\[0\]"):
        decode(make_segment(q1, labels, 2, 4, 2, 0), data)


@dataclass
class Segment:
    """A stand-in for the ANIMATION_SEGMENT payload's CABAC part."""
    ctx: Any = None
    segment_index: int = 0
    transform_linear_bits: int = 0
    transform_translation_bits: int = 0
    transform_pred_mode: Any = None
    parent_innovation_weight: Any = None
    tq: Any = None
    tail: int = 0
    extra: list = field(default_factory=list)


def structure(rw: SyntaxEngine, s: Segment) -> None:
    from famc.bitstream.ae import UEGk
    rw.cabac_begin("demo_cabac", PRE)
    rw.ae_block(s, "tq", CODEC, name="segment_transforms")
    rw.ae(s, "tail", UEGk(0, 4, 0, 2), 0, 100)
    rw.cabac_end("demo_cabac")


def test_inside_a_syntax_structure():
    rng = np.random.default_rng(8)
    q1, labels = random_model(rng, 30, 3)
    ns = make_segment(q1, labels, 3, 7, 9, 2)
    s = Segment(ctx=ns.ctx, transform_linear_bits=9, transform_translation_bits=2,
                transform_pred_mode=np.array([1, 0, 2]), parent_innovation_weight=np.array([2, 0, 1]),
                tq=rng.integers(-4000, 4000, (7, 3, 12)), tail=42)
    w = SyntaxWriter(BitWriter())
    structure(w, s)
    back = Segment(ctx=ns.ctx, transform_linear_bits=9, transform_translation_bits=2)
    structure(SyntaxReader(BitReader(w.w.to_bytes())), back)
    assert np.array_equal(back.tq, s.tq) and back.tail == 42
    assert back.transform_pred_mode.tolist() == [1, 0, 2] and back.parent_innovation_weight.tolist() == [2, 0, 1]
    assert "7 frames x 3 parts" in CODEC.summary(back.tq)


# ---- encoder: fit and quantiser ----------------------------------------------------------

def _known_motion(rng, V=400, K=5, N=6):
    q1 = rng.integers(0, 1 << 14, (V, 3))
    labels = np.concatenate([np.arange(K), rng.integers(0, K, V - K)])
    c = part_centroids(q1, labels, K)
    A = np.empty((N, K, 12))
    A[..., :9] = (np.eye(3).reshape(9) + rng.normal(0, 0.3, (N, K, 9)))
    A[..., 9:] = c[None] + rng.normal(0, 500, (N, K, 3))
    L = A[..., :9].reshape(N, K, 3, 3)
    frames = np.einsum("nvij,vj->nvi", L[:, labels], q1 - c[labels]) + A[..., 9:][:, labels]
    return frames, q1, labels, K, c, A


def test_fit_recovers_known_affine_motions():
    frames, q1, labels, K, c, A = _known_motion(np.random.default_rng(0))
    fit = fit_part_transforms(frames, q1, labels, K, c)
    assert fit.shape == A.shape
    np.testing.assert_allclose(fit, A, rtol=0, atol=1e-6)


def test_fit_of_singular_parts_is_regularised_towards_identity():
    rng = np.random.default_rng(1)
    K = 3
    q1 = rng.integers(0, 1000, (9, 3))
    q1[3:6, 2] = 77                               # part 1: flat (z constant)
    labels = np.array([0, 2, 2, 1, 1, 1, 2, 2, 2])  # part 0: one vertex
    c = part_centroids(q1, labels, K)
    frames = (q1 + np.array([5.0, -3.0, 2.0]))[None].repeat(2, 0)
    fit = fit_part_transforms(frames, q1, labels, K, c)
    assert np.isfinite(fit).all()
    np.testing.assert_allclose(fit[..., :9], np.broadcast_to(np.eye(3).reshape(9), (2, K, 9)),
                               atol=1e-6)
    L = fit[..., :9].reshape(2, K, 3, 3)
    pred = np.einsum("nvij,vj->nvi", L[:, labels], q1 - c[labels]) + fit[..., 9:][:, labels]
    np.testing.assert_allclose(pred, frames, atol=1e-5)


def test_fit_keeps_linear_entries_in_the_coded_range():
    """A thin part stretched 50 times along its thin direction: L stays within |L| < 8."""
    rng = np.random.default_rng(4)
    q1 = np.column_stack([rng.integers(0, 4000, 60), rng.integers(0, 4000, 60),
                          rng.integers(0, 4, 60)])
    labels = np.zeros(60, dtype=np.int64)
    c = part_centroids(q1, labels, 1)
    rel = q1 - c[0]
    frames = (rel * np.array([1.0, 1.0, 50.0]) + c[0])[None]
    fit = fit_part_transforms(frames, q1, labels, 1, c)
    assert np.abs(fit[..., :9]).max() <= 7.9 + 1e-12
    tq = quantise_transforms(fit, 16, 4)
    lin, tr = transform_limits(16, 4)
    assert np.abs(tq[..., :9]).max() <= lin


def test_quantiser_rounds_and_clips():
    A = np.zeros((1, 1, 12))
    A[0, 0, :9] = [1.0, 0.5 / 1024, -0.5 / 1024, 100.0, -100.0, 0.3, 0, 0, 1]
    A[0, 0, 9:] = [2.5 / 4, 1e9, -1e9]
    tq = quantise_transforms(A, 10, 2)
    lin, tr = transform_limits(10, 2)
    assert tq[0, 0, :6].tolist() == [1024, 1, -1, lin, -lin, 307]
    assert tq[0, 0, 9:].tolist() == [3, tr, -tr]
    assert tq.dtype == np.int64
    np.testing.assert_allclose(dequantise_transforms(tq, 10, 2)[0, 0, 0], 1.0)
    with pytest.raises(OptionError):
        quantise_transforms(A, 21, 2)
    with pytest.raises(InputError):
        quantise_transforms(np.full((1, 1, 12), np.nan), 10, 2)
    with pytest.raises(InputError):
        fit_part_transforms(np.zeros((2, 5, 3)), np.zeros((4, 3), np.int64),
                            np.zeros(5, np.int64), 1, np.zeros((1, 3)))


def test_closed_loop_prediction_error_shrinks_with_precision():
    frames, q1, labels, K, c, A = _known_motion(np.random.default_rng(6))
    V = q1.shape[0]
    errs = []
    for bl, bt in ((4, 0), (8, 1), (14, 4)):
        tq = quantise_transforms(fit_part_transforms(frames, q1, labels, K, c), bl, bt)
        P = predict(tq, q1, c, labels[:, None], np.ones((V, 1), np.int64), 0, bl, bt)
        errs.append(np.sqrt(((P - frames) ** 2).sum(-1).mean()))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.6            # the rounding of P to the grid: sqrt(3/12) = 0.5


def test_real_sequence_round_trip_and_prediction():
    """dance, first 32 frames, 8 parts by position: fit, quantise, code, decode, predict."""
    from conftest import shared_sequence
    from famc.encoder.formats import read_animation
    obj, pc2 = shared_sequence("dance")
    anim = read_animation(str(obj), cache=str(pc2))
    frames = anim.frames[:32]
    x0 = frames[0]
    origin = x0.min(axis=0)
    step = (x0.max(axis=0) - origin).max() / ((1 << 14) - 1)
    grid = (frames - origin) / step
    q1 = np.rint(grid[0]).astype(np.int64)
    order = np.argsort(q1[:, 1], kind="stable")
    labels = np.empty(q1.shape[0], dtype=np.int64)
    labels[order] = np.arange(q1.shape[0]) * 8 // q1.shape[0]     # 8 slabs along y
    K, N, bl, bt = 8, grid.shape[0], 10, 1
    c = part_centroids(q1, labels, K)
    tq = quantise_transforms(fit_part_transforms(grid, q1, labels, K, c), bl, bt)
    s = make_segment(q1, labels, K, N, bl, bt, faces=anim.faces)
    assert part_parents(anim.faces, labels, K).tolist() == [-1, 0, 1, 2, 3, 4, 5, 6]   # slabs
    data = encode(s, tq)
    assert np.array_equal(decode(s, data), tq)
    assert len(data) * 8 < 10 * N * K * 12          # measured ~7 bits a value
    P = predict(tq, q1, c, labels[:, None], np.ones((q1.shape[0], 1), np.int64), 0, bl, bt)
    still = np.sqrt(((q1[None] - grid) ** 2).sum(-1).mean())
    assert np.sqrt(((P - grid) ** 2).sum(-1).mean()) < 0.5 * still


# ---- the part tree and the contexts (7.4.3.1, 7.4.3.3) ----------------------------------

def _brute_parents(faces: np.ndarray, labels: np.ndarray, K: int) -> list[int]:
    """7.4.3.1 written as loops."""
    count: dict[tuple[int, int], int] = {}
    for f in faces:
        for i in range(3):
            a, b = int(labels[f[i]]), int(labels[f[(i + 1) % 3]])
            if a != b:
                key = (max(a, b), min(a, b))
                count[key] = count.get(key, 0) + 1
    parents = [-1]
    for k in range(1, K):
        best, best_j = 0, k - 1
        for j in range(k):
            if count.get((k, j), 0) > best:
                best, best_j = count[(k, j)], j
        parents.append(best_j)
    return parents


def test_part_parents_of_a_small_mesh():
    # parts 0 | 1 | 2 in a row of quads, part 3 touches 0 and 2 equally, part 4 is separate
    labels = np.array([0, 0, 1, 1, 2, 2, 3, 4, 4, 4])
    faces = np.array([[0, 1, 2], [1, 3, 2],          # 0-1 edges: (1,2) (2,0) and (1,2)... counted below
                      [2, 3, 4], [3, 5, 4],          # 1-2
                      [0, 6, 1], [4, 6, 5],          # 3 touches 0 twice and 2 twice: tie -> 0
                      [7, 8, 9]])                    # part 4 touches nobody lower -> 3
    parent = part_parents(faces, labels, 5)
    assert parent.tolist() == [-1, 0, 1, 0, 3]
    assert parent.tolist() == _brute_parents(faces, labels, 5)
    assert part_parents(np.zeros((0, 3), np.int64), labels, 5).tolist() == [-1, 0, 1, 2, 3]


@settings(max_examples=60)
@given(st.integers(1, 8), st.integers(3, 30), st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_part_parents_match_the_definition(K, V, T, seed):
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, K, V)
    faces = rng.integers(0, V, (T, 3))
    parent = part_parents(faces, labels, K)
    assert parent.dtype == np.int64
    assert parent.tolist() == _brute_parents(faces, labels, K)
    assert np.all(parent < np.arange(K)) and np.all(parent >= -1)


def _spec_contexts(res: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """7.4.3.3 written as loops, independently of the kernels."""
    N, K, _ = res.shape
    out = np.zeros((N, K, 12, 3), dtype=np.int64)
    cls = [0, 1, 1, 1, 0, 1, 1, 1, 0, 2, 2, 2]
    blen = lambda x: int(x).bit_length()
    for n in range(N):
        for k in range(K):
            for e in range(12):
                p = int(parent[k])
                has_t, has_q = n > 0, p >= 0
                rt = int(res[n - 1, k, e]) if has_t else 0
                rq = int(res[n, p, e]) if has_q else 0
                t, q = abs(rt), abs(rq)
                if has_t and has_q:
                    a, d = (t + q + 1) >> 1, 1 + max(-1, min(1, blen(q) - blen(t)))
                else:
                    a, d = (t if has_t else q), 1
                b = blen(a)
                sq = 1 + (rq > 0) - (rq < 0)
                st_ = 1 + (rt > 0) - (rt < 0)
                out[n, k, e] = (max(0, b - 2), 4 * (3 * (6 * cls[e] + min(b, 5)) + d),
                                216 + 9 * cls[e] + 3 * sq + st_)
    return out


@settings(max_examples=40)
@given(st.integers(1, 5), st.integers(1, 6), st.integers(0, 2**32 - 1),
       st.sampled_from([3, 300, 1 << 29]))
def test_residual_contexts_follow_the_spec(N, K, seed, spread):
    rng = np.random.default_rng(seed)
    res = rng.integers(-spread, spread + 1, (N, K, 12)) * (rng.random((N, K, 12)) < 0.7)
    parent = np.array([-1] + [int(rng.integers(-1, k)) for k in range(1, K)])
    assert np.array_equal(_walk_contexts(res, parent), _spec_contexts(res, parent))
    ident, modes = np.zeros((K, 12), np.int64), np.zeros(3, np.int64)
    with pytest.raises(BitstreamError, match="part tree"):        # parent[k] = k is not decoded yet
        count_transforms(np.zeros(NUM_CONTEXTS, np.uint8), res, ident, modes, np.arange(K))


def _walk_contexts(res: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """(kR, prefix ctxIdx, sign ctxIdx) of every residual as the walk's own helpers select them."""
    res = np.ascontiguousarray(res, dtype=np.int64)
    parent = np.ascontiguousarray(parent, dtype=np.int64)
    out = np.zeros(res.shape + (3,), dtype=np.int64)
    for n, k, e in np.ndindex(*res.shape):
        out[n, k, e, :2] = tk.value_params(res, parent, n, k, e, 0)
        out[n, k, e, 2] = tk.sign_context(res, parent, n, k, e, 0)
    return out


def _chain(K: int, V_per: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q1, labels, faces of K parts in a chain (part k touches k - 1 and k + 1)."""
    V = K * V_per
    rng = np.random.default_rng(0)
    q1 = rng.integers(0, 1 << 12, (V, 3))
    labels = np.repeat(np.arange(K), V_per)
    faces = np.stack([np.arange(V - 2), np.arange(1, V - 1), np.arange(2, V)], axis=1)
    return q1, labels, faces


def test_parts_moving_together_cost_less():
    """Same-frame innovations shared along the part chain: the parent contexts pay for them."""
    rng = np.random.default_rng(12)
    K, N = 12, 64
    q1, labels, faces = _chain(K, 6)
    s = make_segment(q1, labels, K, N, 10, 0, faces=faces)
    ident = identity_transforms(part_centroids(q1, labels, K), 10, 0)
    scale = rng.choice([1, 4, 40], (N, 1, 12))        # bursts: every part moves more at once
    common = rng.laplace(0, 1, (N, 1, 12)) * scale
    together = ident[None] + np.cumsum(np.rint(common + rng.laplace(0, 0.3, (N, K, 12)) * scale)
                                       .astype(np.int64), axis=0)
    steps = np.diff(together, axis=0)
    # the same steps, each part and entry in its own random frame order: nothing shared at a frame
    apart = np.concatenate([together[:1], together[:1] + np.cumsum(rng.permuted(steps, axis=0), axis=0)])
    assert np.array_equal(decode(s, encode(s, together)), together)
    assert len(encode(s, together)) < 0.85 * len(encode(s, apart))
