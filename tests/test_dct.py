"""The normative integer inverse DCT (8.5) and the encoder's forward transform and quantiser."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from famc.bitstream.dct import (INVERSE_SHIFT, MAX_DCT_FRAMES, MAX_QSTEP, basis_float, dct_basis,
                                inverse_dct, round_half_away)
from famc.bitstream.errors import BitstreamError
from famc.encoder.errors import InputError, OptionError
from famc.encoder.residuals import code_residual, forward_dct, quantise, reconstruct


def _distinct_magnitudes(N: int) -> np.ndarray:
    """Every |2^14 B[n, k]| of length N: 2^14 sqrt(1/N) (k = 0) and 2^14 sqrt(2/N) |cos(pi j / 2N)|.

    (2n + 1) k mod 4N takes only values j in 0..4N-1, and |cos| of those equals
    |cos(pi j / 2N)| for some j in 0..N, so these N + 2 values are all of them.
    """
    j = np.arange(N + 1, dtype=np.float64)
    ac = np.ldexp(np.sqrt(2.0 / N) * np.abs(np.cos(np.pi * j / (2 * N))), 14)
    return np.concatenate([[np.ldexp(np.sqrt(1.0 / N), 14)], ac])


def test_no_table_entry_is_near_a_rounding_tie():
    """Contract: for every N in 1..1024 every entry of 2^14 B is > 1e-6 from a tie,
    so any libm (error ~1e-12 here) rounds it the same way."""
    worst = min(float(np.min(np.abs(x - np.floor(x) - 0.5)))
                for x in (_distinct_magnitudes(N) for N in range(1, MAX_DCT_FRAMES + 1)))
    assert worst > 1e-6, worst


@pytest.mark.parametrize("N", [1, 2, 3, 5, 16, 64, 70, 257, 1024])
def test_table_is_the_rounded_formula(N):
    n, k = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    direct = np.cos(np.pi * (2 * n + 1) * k / (2 * N)) * np.where(k == 0, np.sqrt(1 / N), np.sqrt(2 / N))
    assert np.array_equal(dct_basis(N), round_half_away(direct * 2 ** 14))
    assert np.allclose(basis_float(N), direct, atol=1e-12)
    # The magnitudes used by the margin test are exactly those of the table.
    mags = np.unique(np.abs(direct * 2 ** 14))
    ref = np.sort(_distinct_magnitudes(N))
    i = np.clip(np.searchsorted(ref, mags), 1, ref.size - 1)
    assert np.minimum(np.abs(mags - ref[i - 1]), np.abs(mags - ref[i])).max() < 1e-7


def test_table_is_cached_read_only_and_nearly_orthonormal():
    B = dct_basis(64)
    assert B is dct_basis(64) and not B.flags.writeable and B.dtype == np.int64
    gram = B.T @ B
    assert np.abs(gram - (1 << 28) * np.eye(64)).max() < 64 * 2 ** 15
    assert np.array_equal(basis_float(1), [[1.0]]) and dct_basis(1)[0, 0] == 1 << 14


def test_round_half_away():
    assert round_half_away(np.array([0.5, -0.5, 1.5, -2.5, 0.49, -0.51])).tolist() == [1, -1, 2, -3, 0, -1]


def _reference_inverse(levels: np.ndarray, qstep: int) -> np.ndarray:
    """8.5 with Python integers, one sample at a time (floor shift of exact sums)."""
    N, V, _ = levels.shape
    B = dct_basis(N).tolist()
    out = np.zeros(levels.shape, dtype=np.int64)
    for n in range(N):
        for v in range(V):
            for c in range(3):
                acc = sum(B[n][k] * int(levels[k, v, c]) * qstep for k in range(N))
                out[n, v, c] = (acc + (1 << (INVERSE_SHIFT - 1))) >> INVERSE_SHIFT
    return out


@settings(max_examples=60)
@given(st.integers(1, 9), st.integers(1, 5), st.integers(1, MAX_QSTEP), st.data())
def test_inverse_matches_the_integer_reference(N, V, qstep, data):
    top = data.draw(st.sampled_from([1, 3, 1000, (1 << 20) - 1]))
    levels = np.array(data.draw(st.lists(st.integers(-top, top), min_size=3 * N * V, max_size=3 * N * V)),
                      dtype=np.int64).reshape(N, V, 3)
    if data.draw(st.booleans()):
        levels[data.draw(st.integers(0, N - 1)):] = 0     # zero bands are skipped: still exact
    assert np.array_equal(inverse_dct(levels, qstep), _reference_inverse(levels, qstep))


@pytest.mark.parametrize("N", [1, 7, 64, 1024])
def test_inverse_of_zero_is_zero(N):
    r = inverse_dct(np.zeros((N, 4, 3), dtype=np.int64), 1)
    assert r.dtype == np.int64 and r.shape == (N, 4, 3) and not r.any()
    assert inverse_dct(np.zeros((N, 0, 3), dtype=np.int64), 3).shape == (N, 0, 3)


def test_inverse_rejects_bad_input():
    z = np.zeros((4, 2, 3), dtype=np.int64)
    for bad in (0, MAX_QSTEP + 1, 1.5):
        with pytest.raises(BitstreamError, match="residual_qstep"):
            inverse_dct(z, bad)
    with pytest.raises(BitstreamError):
        inverse_dct(np.zeros((4, 2, 2), dtype=np.int64), 1)
    with pytest.raises(BitstreamError):
        inverse_dct(np.zeros((MAX_DCT_FRAMES + 1, 1, 3), dtype=np.int64), 1)
    big = z.copy()
    big[1, 1, 2] = 1 << 20
    with pytest.raises(BitstreamError, match="level"):
        inverse_dct(big, 1)


@settings(max_examples=40)
@given(st.integers(1, 80), st.integers(1, 6), st.sampled_from([1, 4, 16, 100, 1024]), st.integers(0, 2 ** 31))
def test_closed_loop_error_is_the_quantisation_error(N, V, qstep, seed):
    """forward -> quantise (rounding) -> normative inverse is within the bound of
    the quantiser (orthonormal: ||C - C_q|| <= delta/2 sqrt(n)), the table's
    rounding (<= 2^-15 per entry) and the final rounding (1/2 per sample)."""
    rng = np.random.default_rng(seed)
    e = rng.normal(scale=rng.choice([0.3, 30.0, 3000.0]), size=(N, V, 3)).cumsum(axis=0)
    levels, r = code_residual(e, qstep, deadzone=0.5)
    assume(np.abs(levels).max() < (1 << 20) - 1)      # no clipping to the level range
    delta = qstep / 16
    n = e.size
    deq = levels.astype(np.float64) * delta
    bound = (delta / 2 * np.sqrt(n) + N * 2.0 ** -15 * np.linalg.norm(deq) + 0.5 * np.sqrt(n)) * (1 + 1e-9)
    assert np.linalg.norm(e - r) <= bound
    assert np.array_equal(r, reconstruct(levels, qstep))
    # The forward transform is the float inverse of the basis.
    assert np.allclose(np.einsum("nk,kvc->nvc", basis_float(N), forward_dct(e)), e, atol=1e-6 * np.abs(e).max() + 1e-9)


def test_quantiser_dead_zone():
    # qstep 32 = 2 grid steps: the zero bin of dead zone 2/3 is |c| < 1.333.
    assert quantise(np.array([[[1.3, -1.3, 1.34]]]), 32, deadzone=2 / 3).tolist() == [[[0, 0, 1]]]
    assert quantise(np.array([[[1.3, -4.7, 0.99]]]), 32, deadzone=0.5).tolist() == [[[1, -2, 0]]]
    assert quantise(np.array([[[1e12, -1e12, 0.0]]]), 1).tolist() == [[[(1 << 20) - 1, -((1 << 20) - 1), 0]]]


def test_encoder_option_and_input_errors():
    with pytest.raises(OptionError):
        quantise(np.zeros((1, 1, 3)), 0)
    with pytest.raises(OptionError):
        quantise(np.zeros((1, 1, 3)), 16, deadzone=1.0)
    with pytest.raises(InputError):
        forward_dct(np.zeros((3, 2)))
    with pytest.raises(InputError):
        forward_dct(np.full((2, 1, 3), np.nan))
