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
    are accumulated on the fly.  ``work`` comes from :func:`pair_work`.
    """
    F = mu.shape[1]
    Mm, Q, Nt, Pinv = work[0], work[1], work[2], work[3]
    d, e = work[4, 0], work[5, 0]
    nn = n[a] + n[b]
    w = n[a] * n[b] / nn
    for i in range(3):
        d[i] = m[a, i] - m[b, i]
    for i in range(3):
        for j in range(3):
            Mm[i, j] = M[a, i, j] + M[b, i, j] + w * d[i] * d[j]
            Q[i, j] = 0.0
    ss = s[a] + s[b]
    trN = 0.0
    for t in range(F):
        for i in range(3):
            e[i] = mu[a, t, i] - mu[b, t, i]
            ss += w * e[i] * e[i]
        for i in range(3):
            for j in range(3):
                Nt[i, j] = N[a, t, i, j] + N[b, t, i, j] + w * e[i] * d[j]
            trN += Nt[i, i]
        for j in range(3):
            for k in range(j, 3):
                acc = 0.0
                for i in range(3):
                    acc += Nt[i, j] * Nt[i, k]
                Q[j, k] += acc
    for j in range(3):
        for k in range(j):
            Q[j, k] = Q[k, j]
    rank, cond = _pinv3(Mm, nn, Pinv)
    fit = 0.0
    for i in range(3):
        for j in range(3):
            fit += Pinv[i, j] * Q[j, i]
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
