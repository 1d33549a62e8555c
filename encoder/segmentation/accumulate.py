"""Compiled two-pass accumulation of per-part statistics (numba).

The numpy form of :func:`stats.group_stats` materialises a (V, F, 3, 3)
array of outer products for every call; the refinement calls it at every
pass, so the sums run here as one loop over the vertices instead, with no
temporaries.  Two passes (means, then centred sums) keep the precision of
a small part far from the origin.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def group_sums(x: np.ndarray, yv: np.ndarray, labels: np.ndarray, num: int):
    """Centred statistics ``(n, m, mu, M, N, s)`` of the parts ``labels == k``.

    ``x`` (V, 3) frame-1 positions, ``yv`` (V, F, 3) trajectories.
    """
    return group_sums_at(x, yv, np.arange(yv.shape[0]), labels, num)


@njit(cache=True, nogil=True)      # nogil: --jobs sums ranges of parts in threads (merging.part_stats)
def group_sums_at(x: np.ndarray, yv: np.ndarray, rows: np.ndarray, labels: np.ndarray, num: int):
    """:func:`group_sums` of the vertices ``rows`` (increasing), ``labels[r]`` the part of
    vertex ``rows[r]``: read in place, not gathered first (the part removal's refits
    copied their parts' trajectories at every call, 0.3 s of dance's encode); the sums run
    in the order of ``rows``, so they are the floats of :func:`group_sums` on the gathered arrays.
    """
    V, F = rows.size, yv.shape[1]
    n = np.zeros(num)
    m = np.zeros((num, 3))
    mu = np.zeros((num, F, 3))
    for r in range(V):
        v, g = rows[r], labels[r]
        n[g] += 1.0
        for i in range(3):
            m[g, i] += x[v, i]
        for t in range(F):
            for i in range(3):
                mu[g, t, i] += yv[v, t, i]
    for g in range(num):
        if n[g] > 0.0:
            inv = 1.0 / n[g]
            for i in range(3):
                m[g, i] *= inv
            for t in range(F):
                for i in range(3):
                    mu[g, t, i] *= inv
    M = np.zeros((num, 3, 3))
    N = np.zeros((num, F, 3, 3))
    s = np.zeros(num)
    xc = np.empty(3)
    for r in range(V):
        v, g = rows[r], labels[r]
        for i in range(3):
            xc[i] = x[v, i] - m[g, i]
        for i in range(3):
            for j in range(3):
                M[g, i, j] += xc[i] * xc[j]
        acc = 0.0
        for t in range(F):
            for i in range(3):
                yc = yv[v, t, i] - mu[g, t, i]
                acc += yc * yc
                for j in range(3):
                    N[g, t, i, j] += yc * xc[j]
        s[g] += acc
    return n, m, mu, M, N, s
