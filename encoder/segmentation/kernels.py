"""Compiled inner loops of the decimation (numba).

A collapse evaluates the merged-part residual of every edge around the new
part; numpy's per-call overhead (tens of µs per array operation) would
dominate those O(F) evaluations, so they run here as scalar loops.  The
arithmetic is that of :mod:`famc.encoder.segmentation.stats` — the same
parallel-axis merge, the same pseudo-inverse thresholds, the same
cancellation floor — and a test checks that both agree.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.encoder.segmentation.stats import ROUNDING, CANCEL_FLOOR, RCOND, THICKNESS_FLOOR

_FLOOR2 = THICKNESS_FLOOR ** 2


@njit(cache=True)
def _pinv3(M: np.ndarray, n: float, P: np.ndarray) -> tuple[int, float]:
    """Thresholded pseudo-inverse of a symmetric 3×3 spread matrix into ``P``;
    returns its rank and the condition number of the kept part (stats.pinv_sym)."""
    lam, U = np.linalg.eigh(M)
    floor = max(_FLOOR2 * n, RCOND * lam[2])
    rank = 0
    smallest = 0.0
    P[:, :] = 0.0
    for k in range(3):
        if lam[k] > floor:
            if rank == 0:
                smallest = lam[k]
            rank += 1
            inv = 1.0 / lam[k]
            for i in range(3):
                for j in range(3):
                    P[i, j] += inv * U[i, k] * U[j, k]
    cond = lam[2] / smallest if rank > 0 else 1.0
    return rank, cond


#: Relative margin of :func:`_two_point_rank` around the thickness floor: the
#: eigenvalue LAPACK computes and the trace differ by a few ε, far below it.
_RANK_MARGIN = 1e-9


@njit(cache=True)
def _two_point_rank(M: np.ndarray, a: int, b: int, nn: float, trace: float) -> int:
    """The rank :func:`_pinv3` finds for the union of two single points, or -1 to compute it.

    Their spread ``w d dᵀ`` has one eigenvalue, its trace; the others are
    rounding noise far below the floors.  So its rank is 1 when the trace is
    above the thickness floor ``2 THICKNESS_FLOOR²`` and 0 below it, and the
    eigen-decomposition is needed only within ``_RANK_MARGIN`` of that floor.
    With rank 1 a two-point union costs 0 (it is fitted exactly); with rank 0
    ``M⁺ = 0``: the same cost either way.  (The first collapses, one per mesh
    edge, are all such unions: most of a decimation of few frames.)
    """
    if nn != 2.0 or _has_spread(M, a) or _has_spread(M, b):
        return -1
    floor = _FLOOR2 * nn
    if trace > floor * (1.0 + _RANK_MARGIN):
        return 1
    if trace < floor * (1.0 - _RANK_MARGIN):
        return 0
    return -1


@njit(cache=True)
def _has_spread(M: np.ndarray, a: int) -> bool:
    """Whether part ``a``'s spread matrix has a non-zero entry."""
    for i in range(3):
        for j in range(3):
            if M[a, i, j] != 0.0:
                return True
    return False


@njit(cache=True)
def pair_costs(n: np.ndarray, m: np.ndarray, mu: np.ndarray, M: np.ndarray, N: np.ndarray,
               s: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residual and translation residual of the unions ``part ia[j] ∪ part ib[j]``.

    Arrays are those of :class:`stats.PartStats`; see :func:`pair_cost`.
    """
    P = ia.shape[0]
    cost = np.empty(P)
    tie = np.empty(P)
    work = pair_work()
    for p in range(P):
        cost[p], tie[p] = pair_cost(n, m, mu, M, N, s, ia[p], ib[p], work)
    return cost, tie


@njit(cache=True)
def pair_work() -> np.ndarray:
    """Scratch space of :func:`pair_cost` (Mm, Q, N_t, M⁺ as 3×3 blocks; d and e)."""
    return np.empty((6, 3, 3))


@njit(cache=True)
def pair_cost(n: np.ndarray, m: np.ndarray, mu: np.ndarray, M: np.ndarray, N: np.ndarray,
              s: np.ndarray, a: int, b: int, work: np.ndarray) -> tuple[float, float]:
    """Residual and translation residual of the union ``part a ∪ part b``.

    The merged ``N_t`` is never stored: ``Q = Σ_t N_tᵀ N_t`` and ``Σ_t tr N_t``
    are accumulated on the fly, in scalars (the loop over t is the cost of a
    decimation; small arrays would keep it in memory).  ``work`` comes from
    :func:`pair_work`.
    """
    F = mu.shape[1]
    Mm, Pinv = work[0], work[3]
    nn = n[a] + n[b]
    w = n[a] * n[b] / nn
    d0, d1, d2 = m[a, 0] - m[b, 0], m[a, 1] - m[b, 1], m[a, 2] - m[b, 2]
    for i in range(3):
        di = d0 if i == 0 else (d1 if i == 1 else d2)
        Mm[i, 0] = M[a, i, 0] + M[b, i, 0] + w * di * d0
        Mm[i, 1] = M[a, i, 1] + M[b, i, 1] + w * di * d1
        Mm[i, 2] = M[a, i, 2] + M[b, i, 2] + w * di * d2
    q00 = q01 = q02 = q11 = q12 = q22 = 0.0
    ss = s[a] + s[b]
    trN = 0.0
    for t in range(F):
        e0 = mu[a, t, 0] - mu[b, t, 0]
        ss += w * e0 * e0
        e1 = mu[a, t, 1] - mu[b, t, 1]
        ss += w * e1 * e1
        e2 = mu[a, t, 2] - mu[b, t, 2]
        ss += w * e2 * e2
        n00 = N[a, t, 0, 0] + N[b, t, 0, 0] + w * e0 * d0
        n01 = N[a, t, 0, 1] + N[b, t, 0, 1] + w * e0 * d1
        n02 = N[a, t, 0, 2] + N[b, t, 0, 2] + w * e0 * d2
        trN += n00
        n10 = N[a, t, 1, 0] + N[b, t, 1, 0] + w * e1 * d0
        n11 = N[a, t, 1, 1] + N[b, t, 1, 1] + w * e1 * d1
        n12 = N[a, t, 1, 2] + N[b, t, 1, 2] + w * e1 * d2
        trN += n11
        n20 = N[a, t, 2, 0] + N[b, t, 2, 0] + w * e2 * d0
        n21 = N[a, t, 2, 1] + N[b, t, 2, 1] + w * e2 * d1
        n22 = N[a, t, 2, 2] + N[b, t, 2, 2] + w * e2 * d2
        trN += n22
        # Q[j, k] += Σ_i N[i, j] N[i, k], summed over i in order from 0.
        q00 += 0.0 + n00 * n00 + n10 * n10 + n20 * n20
        q01 += 0.0 + n00 * n01 + n10 * n11 + n20 * n21
        q02 += 0.0 + n00 * n02 + n10 * n12 + n20 * n22
        q11 += 0.0 + n01 * n01 + n11 * n11 + n21 * n21
        q12 += 0.0 + n01 * n02 + n11 * n12 + n21 * n22
        q22 += 0.0 + n02 * n02 + n12 * n12 + n22 * n22
    rank = _two_point_rank(M, a, b, nn, w * (d0 * d0 + d1 * d1 + d2 * d2))
    if rank >= 0:                       # M⁺ is 0 or the cost is 0 whatever M⁺ is
        cond = 1.0
        Pinv[:, :] = 0.0
    else:
        rank, cond = _pinv3(Mm, nn, Pinv)
    # fit = Σ_i Σ_j M⁺[i, j] Q[j, i], in that order (Q symmetric).
    fit = 0.0
    fit += Pinv[0, 0] * q00
    fit += Pinv[0, 1] * q01
    fit += Pinv[0, 2] * q02
    fit += Pinv[1, 0] * q01
    fit += Pinv[1, 1] * q11
    fit += Pinv[1, 2] * q12
    fit += Pinv[2, 0] * q02
    fit += Pinv[2, 1] * q12
    fit += Pinv[2, 2] * q22
    r = ss - fit
    floor = max(CANCEL_FLOOR, ROUNDING * cond) * ss
    cost = r if (r > floor and nn > rank + 1) else 0.0
    tr = ss - 2.0 * trN + F * (Mm[0, 0] + Mm[1, 1] + Mm[2, 2])
    return cost, (tr if tr > 0.0 else 0.0)


@njit(cache=True)
def merge_into(n: np.ndarray, m: np.ndarray, mu: np.ndarray, M: np.ndarray, N: np.ndarray,
               s: np.ndarray, a: int, b: int) -> None:
    """Replace part ``a``'s statistics by those of ``a ∪ b`` (stats.merge), in place."""
    F = mu.shape[1]
    nn = n[a] + n[b]
    w = n[a] * n[b] / nn
    fa, fb = n[a] / nn, n[b] / nn
    d = np.empty(3)
    for i in range(3):
        d[i] = m[a, i] - m[b, i]
    for i in range(3):
        for j in range(3):
            M[a, i, j] += M[b, i, j] + w * d[i] * d[j]
    ss = s[a] + s[b]
    for t in range(F):
        for i in range(3):
            ei = mu[a, t, i] - mu[b, t, i]
            ss += w * ei * ei
            for j in range(3):
                N[a, t, i, j] += N[b, t, i, j] + w * ei * d[j]
            mu[a, t, i] = fa * mu[a, t, i] + fb * mu[b, t, i]
    for i in range(3):
        m[a, i] = fa * m[a, i] + fb * m[b, i]
    s[a] = ss
    n[a] = nn
