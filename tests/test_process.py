"""The normative reconstruction process (clause 8): exact integer prediction."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from process_reference import apply_transforms, predict_reference

from famc.bitstream.process import (TRANSFORM_FRAC_BITS, float32_from_bits,
                                    grid_to_positions, identity_transforms, part_centroids, predict)
from famc.encoder.geometry import float32_bits


def _model(rng, V=40, K=3, L=3, W=8):
    q1 = rng.integers(0, 1 << 14, size=(V, 3))
    labels = rng.integers(0, K, size=V)
    labels[:K] = np.arange(K)
    infl = np.full((V, L), -1)
    infl[:, 0] = labels
    wts = np.zeros((V, L), dtype=np.int64)
    for v in range(V):
        others = [k for k in range(K) if k != labels[v]][: L - 1]
        infl[v, 1:1 + len(others)] = others
        wts[v, 1:1 + len(others)] = rng.integers(-(1 << W), 1 << W, size=len(others))
    wts[:, 0] = (1 << W) - wts[:, 1:].sum(axis=1)
    return q1, labels, infl, wts


def test_centroids_floor():
    q1 = np.array([[0, 0, 0], [1, 2, -3], [5, 5, 5]])
    c = part_centroids(q1, np.array([0, 0, 1]), 2)
    assert c.tolist() == [[0, 1, -2], [5, 5, 5]]


def test_identity_predicts_the_first_frame_exactly():
    rng = np.random.default_rng(0)
    q1, labels, infl, wts = _model(rng)
    c = part_centroids(q1, labels, 3)
    tq = np.repeat(identity_transforms(c, 16, 4)[None], 5, axis=0)
    assert np.array_equal(predict(tq, q1, c, infl, wts, 8, 16, 4), np.repeat(q1[None], 5, axis=0))


def test_one_hot_prediction_is_the_part_transform():
    rng = np.random.default_rng(1)
    q1, labels, _, _ = _model(rng)
    c = part_centroids(q1, labels, 3)
    tq = rng.integers(-(1 << 18), 1 << 18, size=(4, 3, 12))
    one_hot = predict(tq, q1, c, labels[:, None], np.ones((len(q1), 1), np.int64), 0, 16, 4)
    p = apply_transforms(tq, q1, c, labels, 16, 4)
    S = TRANSFORM_FRAC_BITS
    assert np.array_equal(one_hot, (p + (1 << (S - 1))) >> S)


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12), st.integers(0, 20), st.integers(0, 8))
def test_prediction_equals_exact_rational_arithmetic(seed, W, bl, bt):
    rng = np.random.default_rng(seed)
    q1, labels, infl, wts = _model(rng, V=12, K=3, L=3, W=W)
    c = part_centroids(q1, labels, 3)
    tq = np.concatenate([rng.integers(-(1 << (bl + 3)) + 1, 1 << (bl + 3), size=(2, 3, 9)),
                         rng.integers(-(1 << (20 + bt)) + 1, 1 << (20 + bt), size=(2, 3, 3))], axis=2)
    got = predict(tq, q1, c, infl, wts, W, bl, bt)
    assert np.array_equal(got, predict_reference(tq, q1, c, infl, wts, W, bl, bt))
    from fractions import Fraction
    for n in range(2):
        for v in range(len(q1)):
            for i in range(3):
                acc = Fraction(0)
                for col in range(3):
                    k = infl[v, col]
                    if k < 0:
                        continue
                    L = [Fraction(int(tq[n, k, 3 * i + j]), 1 << bl) for j in range(3)]
                    p = sum(L[j] * int(q1[v, j] - c[k, j]) for j in range(3)) + Fraction(int(tq[n, k, 9 + i]), 1 << bt)
                    acc += Fraction(int(wts[v, col]), 1 << W) * p
                # round half up, as the shift with a rounding offset does
                expected = (acc + Fraction(1, 2)).__floor__()
                assert got[n, v, i] == expected


def test_positions_and_float_bits():
    assert float32_from_bits(float32_bits(0.1)) == float(np.float32(0.1))
    x = grid_to_positions(np.array([[[0, 1, 2]]]), np.array([1.0, 2.0, 3.0]), 0.5)
    assert x.dtype == np.float32 and x.tolist() == [[[1.0, 2.5, 4.0]]]
