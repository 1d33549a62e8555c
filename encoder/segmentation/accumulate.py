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


@njit(cache=True, nogil=True)      # nogil: --jobs sums ranges of parts in threads (merging.part_stats)
def group_sums(x: np.ndarray, yv: np.ndarray, labels: np.ndarray, num: int):
    """Centred statistics ``(n, m, mu, M, N, s)`` of the parts ``labels == k``.

    ``x`` (V, 3) frame-1 positions, ``yv`` (V, F, 3) trajectories.
    """
    V, F = yv.shape[0], yv.shape[1]
    n = np.zeros(num)
    m = np.zeros((num, 3))
    mu = np.zeros((num, F, 3))
    for v in range(V):
        g = labels[v]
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
    for v in range(V):
        g = labels[v]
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
