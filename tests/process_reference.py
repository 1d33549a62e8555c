"""The skinning prediction of clause 8.3-8.4 written with numpy array operations.

The tests' reference for the compiled :func:`famc.bitstream.process.predict`:
a second, independent evaluation of the same int64 arithmetic (the decoder
never runs it, so it lives with the tests, not in the normative package).
"""
from __future__ import annotations

import numpy as np

from famc.bitstream.process import TRANSFORM_FRAC_BITS

#: Frames of a segment evaluated per chunk (bounds the memory of the prediction).
_CHUNK_SAMPLES = 1 << 20


def apply_transforms(tq: np.ndarray, q1: np.ndarray, centroids: np.ndarray, part: np.ndarray,
                     linear_bits: int, translation_bits: int) -> np.ndarray:
    """8.3: fixed-point ``p_fx`` of vertices ``q1`` under part ``part``'s transform.

    ``tq`` is (N, K, 12); ``q1`` (M, 3) and ``part`` (M,) select, per vertex, the
    part whose transform applies.  Returns (N, M, 3) int64 with S fractional bits.
    """
    S = TRANSFORM_FRAC_BITS
    L = tq[:, :, 0:9].reshape(tq.shape[0], tq.shape[1], 3, 3) << (S - linear_bits)
    T = tq[:, :, 9:12] << (S - translation_bits)
    rel = q1 - centroids[part]                                  # (M, 3)
    Lp = L[:, part]                                             # (N, M, 3, 3)
    return (Lp * rel[None, :, None, :]).sum(axis=3) + T[:, part]


def predict_reference(tq: np.ndarray, q1: np.ndarray, centroids: np.ndarray, influences: np.ndarray,
                      weights: np.ndarray, weight_bits: int, linear_bits: int,
                      translation_bits: int) -> np.ndarray:
    """:func:`famc.bitstream.process.predict` written with numpy array operations."""
    tq = np.asarray(tq, dtype=np.int64)
    q1 = np.asarray(q1, dtype=np.int64)
    N, V = tq.shape[0], q1.shape[0]
    shift = TRANSFORM_FRAC_BITS + weight_bits
    out = np.empty((N, V, 3), dtype=np.int64)
    step = max(1, _CHUNK_SAMPLES // max(V * influences.shape[1], 1))
    for n0 in range(0, N, step):
        acc = np.zeros((min(step, N - n0), V, 3), dtype=np.int64)
        for col in range(influences.shape[1]):
            used = influences[:, col] >= 0
            if not used.any():
                continue
            idx = np.flatnonzero(used)
            p = apply_transforms(tq[n0:n0 + step], q1[idx], centroids, influences[idx, col],
                                 linear_bits, translation_bits)
            acc[:, idx] += weights[idx, col][None, :, None] * p
        out[n0:n0 + step] = (acc + (1 << (shift - 1))) >> shift
    return out
