"""The normative reconstruction process (clause 8): skinning prediction and positions.

Everything here is int64 numpy arithmetic — no floating-point reduction, no
BLAS — so that every platform reproduces the reference decoder bit for bit;
the one floating-point step, :func:`grid_to_positions`, is an element-wise
float64 multiply-add, which IEEE 754 defines exactly.

Fixed point (8.3): a part's transform maps a first-frame vertex to
``p = L (q1 - c_k) + T``; with ``L = tq[0:9] / 2^bl`` and ``T = tq[9:12] / 2^bt``
it is evaluated with ``S = 20`` fractional bits, blended with the vertex's
weights (units of ``2^-W``) and rounded once:
``P = (sum_l w_l p_fx[l] + 2^(S+W-1)) >> (S+W)``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from famc.bitstream.dct import inverse_dct
from famc.bitstream.errors import BitstreamError

#: Fractional bits of the fixed-point transform evaluation (8.3).
TRANSFORM_FRAC_BITS = 20


def part_centroids(q1: np.ndarray, labels: np.ndarray, num_parts: int) -> np.ndarray:
    """8.2: ``c_k = floor(sum_{v in part k} q1_v / n_k)`` per coordinate, (K, 3) int64.

    A part with no vertex (possible only in a corrupt stream, which the
    skinning-model syntax rejects) gets the centroid 0.
    """
    q1 = np.asarray(q1, dtype=np.int64)
    sums = np.zeros((num_parts, 3), dtype=np.int64)
    np.add.at(sums, labels, q1)
    counts = np.bincount(labels, minlength=num_parts).astype(np.int64)
    return np.floor_divide(sums, np.maximum(counts, 1)[:, None])


def identity_transforms(centroids: np.ndarray, linear_bits: int, translation_bits: int) -> np.ndarray:
    """The transforms of no motion, (K, 12) int64: ``L = I``, ``T = c_k`` (8.3)."""
    K = centroids.shape[0]
    tq = np.zeros((K, 12), dtype=np.int64)
    tq[:, [0, 4, 8]] = 1 << linear_bits
    tq[:, 9:12] = centroids.astype(np.int64) << translation_bits
    return tq


@njit(cache=True, nogil=True)
def _predict_kernel(tq, q1, centroids, influences, weights, lin_shift, tr_shift, shift, out):
    """8.3-8.4 vertex by vertex, in int64 (tests/process_reference.py evaluates the same in numpy)."""
    N, V, L = tq.shape[0], q1.shape[0], influences.shape[1]
    half = np.int64(1) << (shift - 1)
    rel = np.empty(3, dtype=np.int64)
    for v in range(V):
        for n in range(N):
            a0 = np.int64(0)
            a1 = np.int64(0)
            a2 = np.int64(0)
            for col in range(L):
                k = influences[v, col]
                if k < 0:
                    continue
                for j in range(3):
                    rel[j] = q1[v, j] - centroids[k, j]
                w = weights[v, col]
                t = tq[n, k]
                p0 = ((t[0] << lin_shift) * rel[0] + (t[1] << lin_shift) * rel[1]
                      + (t[2] << lin_shift) * rel[2] + (t[9] << tr_shift))
                p1 = ((t[3] << lin_shift) * rel[0] + (t[4] << lin_shift) * rel[1]
                      + (t[5] << lin_shift) * rel[2] + (t[10] << tr_shift))
                p2 = ((t[6] << lin_shift) * rel[0] + (t[7] << lin_shift) * rel[1]
                      + (t[8] << lin_shift) * rel[2] + (t[11] << tr_shift))
                a0 += w * p0
                a1 += w * p1
                a2 += w * p2
            out[n, v, 0] = (a0 + half) >> shift
            out[n, v, 1] = (a1 + half) >> shift
            out[n, v, 2] = (a2 + half) >> shift


def predict(tq: np.ndarray, q1: np.ndarray, centroids: np.ndarray, influences: np.ndarray,
            weights: np.ndarray, weight_bits: int, linear_bits: int,
            translation_bits: int) -> np.ndarray:
    """8.4: skinning prediction ``P`` (N, V, 3) int64 in grid units (paper eq. 6).

    ``influences`` (V, L) are part indices (-1 = unused), ``weights`` (V, L) the
    integer weights of the same columns (their row sums equal ``2^W``; with
    ``W = 0`` the single weight is 1).  Compiled; tests/process_reference.py's ``predict_reference``
    is the same computation in numpy (the tests hold the two equal).
    """
    S = TRANSFORM_FRAC_BITS
    tq = np.ascontiguousarray(tq, dtype=np.int64)
    q1 = np.ascontiguousarray(q1, dtype=np.int64)
    out = np.empty((tq.shape[0], q1.shape[0], 3), dtype=np.int64)
    _predict_kernel(tq, q1, np.ascontiguousarray(centroids, dtype=np.int64),
                    np.ascontiguousarray(influences, dtype=np.int64),
                    np.ascontiguousarray(weights, dtype=np.int64),
                    np.int64(S - linear_bits), np.int64(S - translation_bits),
                    np.int64(S + weight_bits), out)
    return out


def segment_prediction(seg: Any, q1: np.ndarray, centroids: np.ndarray, skin: Any) -> np.ndarray:
    """8.3-8.4 for one ANIMATION_SEGMENT payload ``seg``: its skinning prediction (N, V, 3) int64."""
    return predict(seg.tq, q1, centroids, skin.influences, skin.weights, skin.weight_bits,
                   seg.transform_linear_bits, seg.transform_translation_bits)


def reconstruct_segment(seg: Any, q1: np.ndarray, centroids: np.ndarray, skin: Any,
                        prediction: np.ndarray | None = None) -> np.ndarray:
    """8.3-8.5: the grid positions (N, V, 3) int64 of segment ``seg``.

    The skinning prediction of its transforms (``prediction`` when the caller
    has it already: the encoder computes it to form the residual) plus the
    inverse DCT of its residual levels.  The decoder and the encoder's closed
    loop both reconstruct through this function.
    """
    P = segment_prediction(seg, q1, centroids, skin) if prediction is None else prediction
    return P + inverse_dct(seg.levels, seg.residual_qstep)


def grid_to_positions(q: np.ndarray, origin: np.ndarray, step: float) -> np.ndarray:
    """8.6: positions ``float32(origin + q * step)``, evaluated element-wise in float64.

    A conforming stream's positions are finite binary32 values; a position
    beyond binary32's range (a corrupt grid step, or a runaway residual) is a
    :class:`BitstreamError`, not an infinity in the output.
    """
    x = np.asarray(origin, dtype=np.float64) + q.astype(np.float64) * np.float64(step)
    limit = float(np.finfo(np.float32).max)
    if x.size and not np.all(np.abs(x) <= limit):
        raise BitstreamError("decoded position outside the binary32 range", element="step",
                             value=float(np.abs(x).max()), allowed=f"|position| <= {limit:.6g}")
    return x.astype(np.float32)


def output_positions(positions: np.ndarray, coded_index: np.ndarray | None) -> np.ndarray:
    """8.6: the output vertices' positions (N, Vout, 3) from the coded vertices' (N, V, 3).

    Without vertex copies the output is the coded vertices; with them (8.1.5)
    output vertex v takes the position of coded vertex ``coded_index[v]``, so
    the copies of one vertex are bit-identical in every frame.
    """
    return positions if coded_index is None else positions[..., coded_index, :]


def float32_from_bits(bits: int) -> float:
    """The binary32 value of a bit pattern, as a Python float (exact)."""
    return float(np.array(bits, dtype=np.uint32).view(np.float32))
