"""Sufficient statistics of the affine fit against a direct least-squares evaluation."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from famc.encoder.segmentation.kernels import merge_into, pair_costs
from famc.encoder.segmentation.stats import (PartStats, affine_transforms, group_stats, merge,
                                             residual, singleton_stats, translation_residual)


def direct_fit(x: np.ndarray, y: np.ndarray, rcond: float = 1e-6) -> tuple[float, np.ndarray]:
    """Residual and (F, 3, 4) transforms of eq. 2 by lstsq on the centred design.

    Singular values below ``rcond`` times the largest (and below the stats'
    thickness floor) are dropped, as the statistics' pseudo-inverse does.
    """
    xc = x - x.mean(axis=0)
    U, S, Wt = np.linalg.svd(xc, full_matrices=False)
    keep = (S > rcond * max(S[0], 1e-300)) & (S > 1e-6 * np.sqrt(len(x)))
    pinv = (Wt[keep].T / S[keep]) @ U[:, keep].T                    # (3, n)
    yc = y - y.mean(axis=1, keepdims=True)
    B = np.einsum("in,fnj->fji", pinv, yc)                          # (F, 3, 3)
    pred = np.einsum("fij,nj->fni", B, xc) + y.mean(axis=1, keepdims=True)
    c = y.mean(axis=1) - np.einsum("fij,j->fi", B, x.mean(axis=0))
    return float(((pred - y) ** 2).sum()), np.concatenate([B, c[:, :, None]], axis=2)


def stats_of(x: np.ndarray, y: np.ndarray) -> PartStats:
    return group_stats(x, y, np.zeros(len(x), dtype=np.int64), 1)


def _part(rng: np.random.Generator, n: int, F: int, shape: str, noise: float):
    x = rng.normal(size=(n, 3)) + rng.normal(scale=3, size=3)
    if shape == "flat":
        x[:, 2] = 0.3 * x[:, 0] - x[:, 1]
    elif shape == "nearly_flat":
        x[:, 2] = 1e-3 * rng.normal(size=n)
    elif shape == "collinear":
        x = np.outer(rng.normal(size=n), rng.normal(size=3)) + 1.0
    A = rng.normal(size=(F, 3, 4))
    y = np.einsum("fij,nj->fni", A[:, :, :3], x) + A[:, None, :, 3]
    return x, y + noise * rng.normal(size=y.shape)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 40), F=st.integers(2, 12),
       shape=st.sampled_from(["general", "flat", "nearly_flat", "collinear"]),
       noise=st.sampled_from([1e-2, 1e-1, 1.0]), seed=st.integers(0, 2 ** 31))
def test_residual_matches_direct_least_squares(n, F, shape, noise, seed):
    x, y = _part(np.random.default_rng(seed), n, F, shape, noise)
    want, A_want = direct_fit(x, y)
    s = stats_of(x, y)
    got = float(residual(s)[0])
    # Absolute floor: s − tr(M⁺Q) carries ~1e-16·s of rounding (stats docstring).
    assert got == pytest.approx(want, rel=1e-9, abs=1e-12 * float(s.s[0]))
    pred = np.einsum("fij,nj->fni", affine_transforms(s)[0], np.c_[x, np.ones(n)])
    assert float(((pred - y) ** 2).sum()) == pytest.approx(want, rel=1e-9, abs=1e-12 * float(s.s[0]))


def test_small_parts_fit_exactly():
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 4):
        x, y = _part(rng, n, 7, "general", noise=1.0)
        assert residual(stats_of(x, y))[0] == 0.0


def test_collinear_triple_does_not_fit_exactly():
    # Three collinear points moving apart non-uniformly: a 1-D affine map cannot follow.
    x = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    y = np.stack([x, x * np.array([[1.0], [1.0], [3.0]])])
    assert residual(stats_of(x, y))[0] == pytest.approx(direct_fit(x, y)[0], rel=1e-12)
    assert residual(stats_of(x, y))[0] > 0.1


def test_merge_equals_stats_of_union():
    rng = np.random.default_rng(2)
    x, y = _part(rng, 30, 5, "general", 0.5)
    a, b = stats_of(x[:12], y[:, :12]), stats_of(x[12:], y[:, 12:])
    m, u = merge(a, b), stats_of(x, y)
    for name in ("n", "m", "mu", "M", "N", "s"):
        np.testing.assert_allclose(getattr(m, name), getattr(u, name), rtol=1e-11, atol=1e-11)


def test_far_from_origin_keeps_precision():
    # A tiny part 1e4 units away: the centred form must not lose the residual.
    rng = np.random.default_rng(3)
    x, y = _part(rng, 20, 6, "general", 1e-3)
    x, y = x * 1e-2 + 1e4, y * 1e-2 + 1e4
    want, _ = direct_fit(x, y)
    assert float(residual(stats_of(x, y))[0]) == pytest.approx(want, rel=1e-6)


def test_compiled_kernels_agree_with_numpy():
    rng = np.random.default_rng(4)
    V, F = 60, 9
    x = rng.normal(size=(V, 3))
    y = rng.normal(size=(F, V, 3))
    labels = rng.integers(0, 8, size=V)
    s = group_stats(x, y, labels, 8)
    ia, ib = np.array([0, 1, 2, 5]), np.array([3, 4, 7, 6])
    cost, tie = pair_costs(s.n, s.m, s.mu, s.M, s.N, s.s, ia, ib)
    ref = merge(s.take(ia), s.take(ib))
    np.testing.assert_allclose(cost, residual(ref), rtol=1e-10)
    np.testing.assert_allclose(tie, translation_residual(ref), rtol=1e-10)
    merge_into(s.n, s.m, s.mu, s.M, s.N, s.s, 0, 3)
    u = stats_of(x[(labels == 0) | (labels == 3)], y[:, (labels == 0) | (labels == 3)])
    for name in ("n", "m", "mu", "M", "N", "s"):
        np.testing.assert_allclose(getattr(s, name)[0], getattr(u, name)[0], rtol=1e-10, atol=1e-12)


def test_singletons_and_empty_groups():
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(4, 3)), rng.normal(size=(3, 4, 3))
    s = singleton_stats(x, y)
    assert np.all(residual(s) == 0.0) and s.n.tolist() == [1.0] * 4
    g = group_stats(x, y, np.array([0, 0, 2, 2]), 3)
    assert g.n.tolist() == [2.0, 0.0, 2.0] and residual(g)[1] == 0.0
