"""The encoder's transform decisions: the joint refit to the skinned prediction and the RD quantiser."""
from __future__ import annotations

import types

import numpy as np

from famc.bitstream.process import identity_transforms, part_centroids
from famc.bitstream.stream import DecodingContext
from famc.bitstream.transform_coding import PRE_CTX_STATE, TransformCodec, count_transforms, transform_limits
from famc.bitstream.cabac import engine as en
from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.units import UnitType
from famc.encoder.transform_rdo import choose_weights, closed_loop, rdo_quantise, sensitivities
from famc.encoder.transforms import (ENTRY_CLASS, choose_modes, fit_part_transforms, predict_frame,
                                     quantise_transforms, refit_for_skinning)


def skinned(A: np.ndarray, q1: np.ndarray, c: np.ndarray, inf: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Float skinned prediction (paper eq. 6): Σ_l w_vl (L_k (q1_v − c_k) + T_k), k = inf[v, l]."""
    N = A.shape[0]
    out = np.zeros((N, q1.shape[0], 3))
    for l in range(inf.shape[1]):
        k = np.maximum(inf[:, l], 0)
        x = q1 - c[k]
        L = A[:, k, :9].reshape(N, -1, 3, 3)
        p = np.einsum("nvij,vj->nvi", L, x) + A[:, k, 9:]
        out += np.where(inf[:, l] >= 0, w[:, l], 0.0)[None, :, None] * p
    return out


def two_part_model(rng: np.random.Generator, V: int = 60):
    q1 = rng.integers(0, 1 << 12, (V, 3))
    labels = (q1[:, 0] > (1 << 11)).astype(np.int64)
    labels[:2] = [0, 1]
    c = part_centroids(q1, labels, 2).astype(np.float64)
    inf = np.stack([labels, 1 - labels], axis=1)
    wb = 8
    second = rng.integers(0, 80, V)
    weights = np.stack([(1 << wb) - second, second], axis=1)
    return q1, labels, c, inf, weights, wb


def random_transforms(rng: np.random.Generator, N: int, K: int, c: np.ndarray) -> np.ndarray:
    A = np.zeros((N, K, 12))
    A[..., :9] = np.eye(3).reshape(9) + 0.05 * rng.standard_normal((N, K, 9))
    A[..., 9:] = c[None] + 30.0 * rng.standard_normal((N, K, 3))
    return A


def test_sensitivities_are_the_squared_error_of_one_unit():
    rng = np.random.default_rng(1)
    q1, labels, c, inf, weights, wb = two_part_model(rng)
    bl, bt = 7, 1
    S = sensitivities(q1, c, inf, weights, wb, bl, bt)
    A = random_transforms(rng, 1, 2, c)
    w = weights / float(1 << wb)
    base = skinned(A, q1.astype(float), c, inf, w)
    for k in range(2):
        for e in range(12):
            B = A.copy()
            B[0, k, e] += 1.0 / (1 << (bl if e < 9 else bt))
            sse = np.square(skinned(B, q1.astype(float), c, inf, w) - base).sum()
            assert np.isclose(S[k, e], sse, rtol=1e-9)


def test_refit_recovers_a_skinned_motion_the_per_part_fit_misses():
    rng = np.random.default_rng(2)
    q1, labels, c, inf, weights, wb = two_part_model(rng)
    A_true = random_transforms(rng, 5, 2, c)
    y = skinned(A_true, q1.astype(float), c, inf, weights / float(1 << wb))
    A0 = fit_part_transforms(y, q1, labels, 2, c)
    A1 = refit_for_skinning(y, q1, c, inf, weights, wb, A0, prior=1e-8)
    err = lambda A: np.square(skinned(A, q1.astype(float), c, inf, weights / 256.0) - y).sum()
    assert err(A1) < 1e-6 * err(A0)
    assert err(A1) / y.size < 1e-6                    # grid units²: the motion is recovered


def test_refit_keeps_a_part_without_vertices_and_one_hot_fits():
    rng = np.random.default_rng(3)
    V = 40
    q1 = rng.integers(0, 1 << 12, (V, 3))
    labels = np.zeros(V, dtype=np.int64)
    c = np.array([q1.mean(axis=0), [5.0, 5.0, 5.0]])
    A_true = random_transforms(rng, 4, 2, c)
    inf = np.stack([labels, np.full(V, -1)], axis=1)
    weights = np.stack([np.full(V, 256), np.zeros(V, dtype=np.int64)], axis=1)
    y = skinned(A_true, q1.astype(float), c, inf, weights / 256.0)
    A0 = fit_part_transforms(y, q1, labels, 2, c)
    A1 = refit_for_skinning(y, q1, c, inf, weights, 8, A0)
    assert np.allclose(A1[:, 1], A0[:, 1])           # no vertex: the per-part fit stays
    assert np.allclose(A1[:, 0], A0[:, 0], atol=1e-6)   # one-hot: the per-part fit is the optimum


def coded_bits(tq: np.ndarray, q1: np.ndarray, labels: np.ndarray, K: int, bl: int, bt: int,
               modes: np.ndarray | None = None, weights: np.ndarray | None = None) -> int:
    N = tq.shape[0]
    units = {UnitType.MESH: types.SimpleNamespace(q1=q1, faces=np.zeros((0, 3), dtype=np.int64),
                                                    coded_faces=np.zeros((0, 3), dtype=np.int64)),
             UnitType.SKINNING_MODEL: types.SimpleNamespace(num_parts=K, labels=labels)}
    ctx = types.SimpleNamespace(seq=types.SimpleNamespace(segment_range=lambda i: (0, N)),
                                get=units.__getitem__)
    ident = identity_transforms(part_centroids(q1, labels, K), bl, bt)
    s = types.SimpleNamespace(ctx=ctx, segment_index=0, transform_linear_bits=bl,
                              transform_translation_bits=bt,
                              transform_pred_mode=choose_modes(tq, ident) if modes is None else modes,
                              parent_innovation_weight=np.zeros(3, np.int64) if weights is None else weights)
    codec = TransformCodec()
    enc = CabacEncoder(codec.pre_ctx_state)
    codec.encode(enc, s, tq)
    return 8 * len(enc.finish())


def test_rd_quantiser_trades_jitter_for_rate_and_lambda_zero_is_rounding():
    rng = np.random.default_rng(4)
    q1, labels, c, inf, weights, wb = two_part_model(rng)
    bl, bt, N = 7, 0, 48
    t = np.arange(N)[:, None, None]
    A = np.zeros((N, 2, 12))
    A[..., :9] = np.eye(3).reshape(9) * (1 + 0.002 * t) + 0.004 * rng.standard_normal((N, 2, 9))
    A[..., 9:] = c[None] + 3.0 * t + 0.3 * rng.standard_normal((N, 2, 3))
    scaled = A.copy()
    scaled[..., :9] *= 1 << bl
    scaled[..., 9:] *= 1 << bt
    ident = identity_transforms(c.astype(np.int64), bl, bt)
    S = sensitivities(q1, c, inf, weights, wb, bl, bt)
    plain = quantise_transforms(A, bl, bt)
    tq0, modes0, weights0 = rdo_quantise(scaled, ident, S, 0.0, bl, bt)
    assert np.array_equal(tq0, plain) and np.array_equal(modes0, choose_modes(plain, ident))
    assert not np.any(weights0)                 # the plain rounding predicts along time only
    lam = 0.05 * float(np.median(S))
    tq, modes, chosen = rdo_quantise(scaled, ident, S, lam, bl, bt)
    assert np.array_equal(modes, modes0)        # the closed loop predicted with the plain fit's modes
    assert coded_bits(tq, q1, labels, 2, bl, bt, modes, chosen) < 0.9 * coded_bits(plain, q1, labels, 2, bl, bt)
    # the error it accepts is bounded by the λ trade: each entry's within a few units
    assert np.abs(tq - scaled).max() < 8
    w = weights / float(1 << wb)
    sse = lambda q: np.square(skinned(np.concatenate([q[..., :9] / (1 << bl), q[..., 9:] / (1 << bt)], -1),
                                      q1.astype(float), c, inf, w) - skinned(A, q1.astype(float), c, inf, w)).sum()
    assert sse(tq) < 20 * sse(plain)


def _jittery(rng: np.random.Generator, N: int = 40, K: int = 5, bl: int = 7):
    ident = np.zeros((K, 12), dtype=np.int64)
    ident[:, [0, 4, 8]] = 1 << bl
    ident[:, 9:] = rng.integers(0, 1 << 12, (K, 3))
    t = np.arange(N)[:, None, None]
    target = ident[None] + 0.5 * t + rng.laplace(scale=2.0, size=(N, K, 12))
    S = rng.uniform(0.05, 2.0, (K, 12))
    parent = np.array([-1] + [int(rng.integers(-1, k)) for k in range(1, K)], dtype=np.int64)
    lin, tr = transform_limits(bl, 0)
    return target, ident, S, parent, np.array([lin] * 9 + [tr] * 3, dtype=np.int64)


def test_the_quantiser_prices_with_the_coder_itself():
    # The bits it optimises are the counting sink's of the normative walk on the coder's live
    # states: the sum over its choices is what the whole segment costs less the mode bins.
    rng = np.random.default_rng(6)
    target, ident, S, parent, limits = _jittery(rng)
    modes = np.array([2, 1, 0], dtype=np.int64)
    tq, bits = closed_loop(target, ident, modes, parent, S, 3.0, limits)
    ctx = en.init_contexts(PRE_CTX_STATE)
    modes_only = count_transforms(ctx.copy(), tq[:0], ident, modes, parent)
    assert bits.sum() == count_transforms(ctx, tq, ident, modes, parent) - modes_only > 0


def test_each_choice_is_the_cheapest_candidate():
    # λ large: every entry takes the cheapest of its candidates; λ = 0: the nearest (with mode 0
    # the next frame's rounding error, which the look-ahead adds, does not depend on the choice).
    rng = np.random.default_rng(7)
    target, ident, S, parent, limits = _jittery(rng, N=12, K=3)
    modes = np.zeros(3, dtype=np.int64)
    near, _ = closed_loop(target, ident, modes, parent, S, 0.0, limits)
    assert np.abs(near - target).max() <= 0.5 + 1e-9
    cheap, bits = closed_loop(target, ident, modes, parent, S, 1e9, limits)
    res = cheap - np.stack([predict_frame(cheap, n, ident, modes) for n in range(12)])
    assert np.all(res == 0) and bits.sum() < 0.2 * 12 * 3 * 12     # zeros everywhere, far under a bit each


def test_the_weights_chosen_per_class_are_the_closed_loop_of_the_winners():
    # Parts sharing one motion (the parent's innovation predicts the child's) in the
    # translations, independent jitter elsewhere: each class's winner is its least J, the
    # assembled transforms are exactly the closed loop under the winning weights, and no
    # class costs more J than with the weight 0.
    rng = np.random.default_rng(9)
    target, ident, S, parent, limits = _jittery(rng, N=16, K=4)
    parent = np.array([-1, 0, 1, 1], dtype=np.int64)
    common = np.cumsum(rng.normal(scale=6.0, size=(16, 1, 3)), axis=0)
    target[..., 9:] += common
    modes, lam = np.array([2, 2, 2], dtype=np.int64), 3.0
    tq, weights = choose_weights(target, ident, modes, parent, S, lam, limits)
    assert weights[2] > 0
    again, _ = closed_loop(target, ident, modes, parent, S, lam, limits, weights)
    assert np.array_equal(tq, again)
    _, bits = closed_loop(target, ident, modes, parent, S, lam, limits, weights)
    base, base_bits = closed_loop(target, ident, modes, parent, S, lam, limits)
    for c in range(3):
        cols = ENTRY_CLASS == c
        j = lambda q, b: float((S[None] * (q - target) ** 2)[..., cols].sum()) + lam * b[c]  # noqa: E731
        assert j(tq, bits) <= j(base, base_bits)


def test_each_class_is_chosen_alone_as_among_all():
    # The classes share nothing in the closed loop (an entry is predicted from the same entry,
    # each class has its own contexts): choosing one class alone gives its columns and bits
    # exactly, the others left 0; what segment_coding's reuse of the translations rests on.
    rng = np.random.default_rng(11)
    target, ident, S, parent, limits = _jittery(rng, N=20, K=5)
    modes, weights = np.array([2, 1, 2], dtype=np.int64), np.array([0, 2, 2], dtype=np.int64)
    whole, bits = closed_loop(target, ident, modes, parent, S, 3.0, limits, weights)
    for classes in ((0,), (1,), (2,), (0, 1)):
        part, part_bits = closed_loop(target, ident, modes, parent, S, 3.0, limits, weights, classes)
        cols = np.isin(ENTRY_CLASS, classes)
        assert np.array_equal(part[..., cols], whole[..., cols]) and not part[..., ~cols].any()
        assert all(part_bits[c] == (bits[c] if c in classes else 0) for c in range(3))
    tq, chosen = choose_weights(target, ident, modes, parent, S, 3.0, limits)
    lin, lin_weights = choose_weights(target, ident, modes, parent, S, 3.0, limits, classes=(0, 1))
    assert np.array_equal(lin[..., :9], tq[..., :9]) and np.array_equal(lin_weights[:2], chosen[:2])
