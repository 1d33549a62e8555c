"""The normative inverse temporal DCT of the residuals (clause 8.5, docs/residuals.md).

The residual of a segment of N frames is carried as quantised DCT-II
coefficient levels along the frame axis (paper eq. 9-10).  The decoder
dequantises them, ``d = level * residual_qstep`` (units of 2^-4 grid steps),
and applies an integer table of the orthonormal basis:

``B[n, k] = s_k cos(pi (2n + 1) k / (2N))``, ``s_0 = sqrt(1/N)``, ``s_k = sqrt(2/N)``,
``B_int = round_half_away(2^14 B)``, ``r = (B_int @ d + 2^17) >> 18``.

Everything after the table is int64 numpy arithmetic (numpy's integer matmul
does not go through BLAS), so every platform gives the same residual.  The
table itself is computed in float64: tests/test_dct.py shows that for every
N up to :data:`MAX_DCT_FRAMES` no entry of 2^14 B lies within 1e-6 of a
rounding tie, far more than any libm's error, so every platform rounds to the
same integers.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from famc.bitstream.errors import BitstreamError
from famc.bitstream.limits import LEVEL_BITS, MAX_RESIDUAL_QSTEP, MAX_SEGMENT_FRAMES

#: Fractional bits of the integer basis table (8.5).
BASIS_BITS = 14
#: Fractional bits of the dequantised coefficients (residual_qstep is in 2^-4 grid steps).
COEFF_FRAC_BITS = 4
#: Right shift of the inverse transform: table bits + coefficient bits.
INVERSE_SHIFT = BASIS_BITS + COEFF_FRAC_BITS
#: Largest transform length (the largest segment_frames of any level, clause 10).
MAX_DCT_FRAMES = MAX_SEGMENT_FRAMES
#: Largest residual_qstep (7.4.1).  With |level| < 2^20, |B_int| <= 2^14 and N <= 2^10
#: every sum of the inverse stays below 2^20 * 2^16 * 2^14 * 2^10 = 2^60: no int64 overflow.
MAX_QSTEP = MAX_RESIDUAL_QSTEP


def round_half_away(x: np.ndarray) -> np.ndarray:
    """Round to the nearest integer, ties away from zero (5.1), as int64."""
    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)


def basis_float(n_frames: int) -> np.ndarray:
    """The orthonormal DCT-II basis ``B[n, k]`` (N, N) float64, frames along rows.

    The angle is reduced exactly in integers first, ``(2n + 1) k mod 4N``, so
    that every entry is one ``cos`` of an angle in [0, 2 pi) — the N x N
    matrix needs only 4N cosines.
    """
    N = _check_frames(n_frames)
    n = np.arange(N, dtype=np.int64)
    m = ((2 * n[:, None] + 1) * n[None, :]) % (4 * N)
    cosines = np.cos(np.pi * np.arange(4 * N, dtype=np.float64) / (2 * N))
    scale = np.full(N, np.sqrt(2.0 / N))
    scale[0] = np.sqrt(1.0 / N)
    return cosines[m] * scale[None, :]


@lru_cache(maxsize=64)
def _basis_table(n_frames: int) -> np.ndarray:
    table = round_half_away(np.ldexp(basis_float(n_frames), BASIS_BITS))
    table.flags.writeable = False
    return table


def dct_basis(n_frames: int) -> np.ndarray:
    """8.5: ``B_int = round_half_away(2^14 B)``, (N, N) int64, read-only, cached per N."""
    return _basis_table(_check_frames(n_frames))


def inverse_dct(levels: np.ndarray, qstep: int) -> np.ndarray:
    """8.5: residual ``r`` (N, V, 3) int64 in grid units from levels (N, V, 3) int64.

    ``d = level * qstep``; ``r[n] = (sum_k B_int[n, k] d[k] + 2^17) >> 18``
    (arithmetic shift: rounding half up).  Frequencies whose levels are all
    zero contribute nothing and are skipped, which is exact.
    """
    levels = np.asarray(levels)
    if levels.ndim != 3 or levels.shape[2] != 3 or not np.issubdtype(levels.dtype, np.integer):
        raise BitstreamError("residual levels must be an (N, V, 3) integer array",
                             element="levels", value=f"shape {levels.shape} dtype {levels.dtype}")
    N, V, _ = levels.shape
    if not isinstance(qstep, (int, np.integer)) or not 1 <= qstep <= MAX_QSTEP:
        raise BitstreamError("residual_qstep out of range", element="residual_qstep",
                             value=qstep, allowed=f"1..{MAX_QSTEP}")
    if V == 0:
        return np.zeros((N, 0, 3), dtype=np.int64)
    table = dct_basis(N)
    flat = levels.reshape(N, V * 3).astype(np.int64, copy=False)
    used = np.flatnonzero(np.any(flat != 0, axis=1))
    if used.size == 0:
        return np.zeros((N, V, 3), dtype=np.int64)
    top = int(np.abs(flat[used]).max())
    if top >= 1 << LEVEL_BITS:
        raise BitstreamError("residual level out of range", element="coeff_abs_level",
                             value=top, allowed=f"|level| < 2^{LEVEL_BITS}")
    acc = np.zeros((N, V * 3), dtype=np.int64)
    _accumulate_nonzero(np.ascontiguousarray(table), flat, np.int64(qstep), acc)
    acc += 1 << (INVERSE_SHIFT - 1)        # in place: a segment's table is large (77 MB at 50k × 64)
    acc >>= INVERSE_SHIFT
    return acc.reshape(N, V, 3)


@njit(cache=True, nogil=True)
def _accumulate_nonzero(table, flat, qstep, acc):
    """``acc += table @ (flat * qstep)`` visiting only nonzero levels (most are zero).

    Integer additions in any order give the same int64 sum, so this equals the
    dense product exactly.
    """
    N, C = flat.shape
    for k in range(N):
        for c in range(C):
            level = flat[k, c]
            if level != 0:
                d = level * qstep
                for n in range(N):
                    acc[n, c] += table[n, k] * d


def _check_frames(n_frames: int) -> int:
    if not isinstance(n_frames, (int, np.integer)) or not 1 <= n_frames <= MAX_DCT_FRAMES:
        raise BitstreamError("DCT length out of range", element="segment_frames",
                             value=n_frames, allowed=f"1..{MAX_DCT_FRAMES}")
    return int(n_frames)


__all__ = ["BASIS_BITS", "COEFF_FRAC_BITS", "INVERSE_SHIFT", "MAX_DCT_FRAMES", "LEVEL_BITS",
           "MAX_QSTEP", "round_half_away", "basis_float", "dct_basis", "inverse_dct"]
