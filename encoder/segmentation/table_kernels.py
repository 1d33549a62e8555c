"""Compiled loops of the part removal's error table (numba).

Every removal step recomputes the error rows of a few parts (``DT[k, v]``,
all vertices) and updates every vertex's best parts.  In numpy that is some
twenty passes over V-long arrays per step, each with its temporaries; with
thousands of steps (a triangle soup) their overhead is the whole cost.
Here each is one loop.

The order of "best" is ``(value, part)`` lexicographic — ``numpy.argmin``'s
first minimum — so the result equals an argmin over all parts.
"""
from __future__ import annotations

import numpy as np
from numba import njit


#: Vertices :func:`error_rows_direct` sums side by side (one block of SIMD lanes).
LANES = 128


@njit(cache=True, nogil=True)      # nogil: --jobs computes ranges of vertices in threads
def error_rows_direct(x: np.ndarray, yt: np.ndarray, A: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """(K, hi − lo) ``Σ_t ||A_t^k x̃_v − y_t^v||²`` for the vertices lo ≤ v < hi, term by term.

    ``x`` (V, 3) frame 1, ``yt`` (F, 3, V) the trajectories coordinate-major
    (:attr:`.merging.Motion.yt`, laid out once per segmentation: transposing a
    block's trajectories at every call cost about 8 ms on dance, more than
    three parts' sums), ``A`` (K, F, 3, 4).  No ``||y||² − 2 y·Ax̃ + ...``
    expansion, so no cancellation either.  The innermost loop runs over
    :data:`LANES` vertices at once (independent sums in SIMD lanes); every
    entry is the same sequence of operations as in :func:`_rows_by_vertex`
    (the sum in frame then coordinate order, no fused multiply-add), so the
    result depends neither on the range nor on the loop.
    """
    F = yt.shape[0]
    K = A.shape[0]
    out = np.empty((K, hi - lo))
    acc = np.empty(LANES)
    for v0 in range(lo, hi, LANES):
        w = min(LANES, hi - v0)
        x0, x1, x2 = x[v0:v0 + w, 0].copy(), x[v0:v0 + w, 1].copy(), x[v0:v0 + w, 2].copy()
        a = acc[:w]
        for k in range(K):
            a[:] = 0.0
            for t in range(F):
                # A frame's three coordinates in one pass over the lanes: the lanes'
                # sums and x̃ are loaded once per frame instead of once per coordinate
                # (1.4-1.7x faster); the additions stay in coordinate order.
                b00, b01, b02, b03 = A[k, t, 0, 0], A[k, t, 0, 1], A[k, t, 0, 2], A[k, t, 0, 3]
                b10, b11, b12, b13 = A[k, t, 1, 0], A[k, t, 1, 1], A[k, t, 1, 2], A[k, t, 1, 3]
                b20, b21, b22, b23 = A[k, t, 2, 0], A[k, t, 2, 1], A[k, t, 2, 2], A[k, t, 2, 3]
                y0, y1, y2 = yt[t, 0, v0:v0 + w], yt[t, 1, v0:v0 + w], yt[t, 2, v0:v0 + w]
                for j in range(w):
                    r0 = b00 * x0[j] + b01 * x1[j] + b02 * x2[j] + b03 - y0[j]
                    r1 = b10 * x0[j] + b11 * x1[j] + b12 * x2[j] + b13 - y1[j]
                    r2 = b20 * x0[j] + b21 * x1[j] + b22 * x2[j] + b23 - y2[j]
                    a[j] = a[j] + r0 * r0 + r1 * r1 + r2 * r2
            out[k, v0 - lo:v0 - lo + w] = a
    return out


@njit(cache=True, nogil=True)
def _rows_by_vertex(x: np.ndarray, yv: np.ndarray, A: np.ndarray) -> np.ndarray:
    """:func:`error_rows_direct` one vertex at a time (``yv`` (V, F, 3)): the reference
    its lanes are checked against (tests/test_parallel.py)."""
    V, F = yv.shape[0], yv.shape[1]
    K = A.shape[0]
    out = np.empty((K, V))
    for v in range(V):
        x0, x1, x2 = x[v, 0], x[v, 1], x[v, 2]
        for k in range(K):
            acc = 0.0
            for t in range(F):
                for i in range(3):
                    r = A[k, t, i, 0] * x0 + A[k, t, i, 1] * x1 + A[k, t, i, 2] * x2 \
                        + A[k, t, i, 3] - yv[v, t, i]
                    acc += r * r
            out[k, v] = acc
    return out


@njit(cache=True)
def _offer(ids: np.ndarray, vals: np.ndarray, n: int, k: int, d: float) -> tuple[int, float]:
    """Insert (d, k) into the sorted list ``ids/vals[:n]`` of capacity ``ids.size``.

    Returns the new length and the value pushed out of a full list (+inf if none).
    """
    m = ids.size
    j = n
    while j > 0 and (d < vals[j - 1] or (d == vals[j - 1] and k < ids[j - 1])):
        j -= 1
    if j == m:
        return n, d
    out = vals[m - 1] if n == m else np.inf
    last = min(n, m - 1)
    for i in range(last, j, -1):
        ids[i], vals[i] = ids[i - 1], vals[i - 1]
    ids[j], vals[j] = k, d
    return min(n + 1, m), out


@njit(cache=True)
def _before(d: float, k: int, e: float, j: int) -> bool:
    """``(d, k) < (e, j)`` lexicographically."""
    return d < e or (d == e and k < j)


@njit(cache=True)
def rescan_rows(DT: np.ndarray, rows: np.ndarray, ids: np.ndarray, vals: np.ndarray,
                rest: np.ndarray, rest_id: np.ndarray) -> None:
    """The M best parts of the vertices ``rows`` from scratch (``ids``, ``vals``:
    (V, M), sorted; unused slots id -1, value +inf), and as ``(rest, rest_id)``
    the best of the others.

    Parts in the outer loop: each pass reads one row of ``DT``.
    """
    K = DT.shape[0]
    M = ids.shape[1]
    count = np.zeros(rows.size, dtype=np.int64)
    for j in range(rows.size):
        v = rows[j]
        ids[v, :] = -1
        vals[v, :] = np.inf
        rest[v], rest_id[v] = np.inf, K
    for k in range(K):                        # parts outer: one row of DT per pass
        for j in range(rows.size):
            v = rows[j]
            d = DT[k, v]
            if count[j] < M:
                count[j], _ = _offer(ids[v], vals[v], count[j], k, d)
                continue
            # Full list: k comes after every listed part, so it enters only if strictly less.
            if d < vals[v, M - 1]:
                pd, pk = vals[v, M - 1], ids[v, M - 1]
                _offer(ids[v], vals[v], M, k, d)
            else:
                pd, pk = d, k
            if _before(pd, pk, rest[v], rest_id[v]):
                rest[v], rest_id[v] = pd, pk


@njit(cache=True)
def update_rows(DT: np.ndarray, parts: np.ndarray, changed: np.ndarray, ids: np.ndarray,
                vals: np.ndarray, rest: np.ndarray, rest_id: np.ndarray) -> int:
    """Restore every vertex's M best after the parts ``parts`` changed.

    ``changed`` (K,) flags ``parts``; every part of v not in its list comes
    after ``(rest[v], rest_id[v])`` in the (value, part) order (or is it).  The
    known entries — the unchanged ones of the list and the changed parts
    whose new value comes before that bound — are exact, in order; a changed
    part after the bound leaves the bound true.  A vertex keeps its known
    entries if there are at least two (its best and second best); otherwise
    its best parts got worse than what the others might hold, and it is
    rescanned.  Returns how many were.
    """
    V, M = ids.shape
    hit = np.zeros(V, dtype=np.bool_)
    for v in range(V):
        for j in range(M):
            if ids[v, j] >= 0 and changed[ids[v, j]]:
                hit[v] = True
    # The changed parts that come before each vertex's bound, gathered part by
    # part (contiguous rows of DT) into per-vertex lists.
    count = np.zeros(V + 1, dtype=np.int64)
    for p in parts:
        for v in range(V):
            if _before(DT[p, v], p, rest[v], rest_id[v]):
                count[v + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    entry = np.empty(start[-1], dtype=np.int64)
    for p in parts:
        for v in range(V):
            if _before(DT[p, v], p, rest[v], rest_id[v]):
                entry[fill[v]] = p
                fill[v] += 1
    stale = np.zeros(V, dtype=np.bool_)
    li = np.empty(M, dtype=np.int64)
    lv = np.empty(M)
    for v in range(V):
        if not hit[v] and start[v + 1] == start[v]:
            continue                          # nothing known changed, nothing came before the bound
        n = 0
        for j in range(M):
            k = ids[v, j]
            if k >= 0 and not changed[k]:
                n = _keep(li, lv, n, k, vals[v, j], v, rest, rest_id)
        for j in range(start[v], start[v + 1]):
            k = entry[j]
            n = _keep(li, lv, n, k, DT[k, v], v, rest, rest_id)
        if n < 2:
            stale[v] = True
            continue
        ids[v, :n] = li[:n]
        vals[v, :n] = lv[:n]
        ids[v, n:] = -1
        vals[v, n:] = np.inf
    rows = np.flatnonzero(stale)
    rescan_rows(DT, rows, ids, vals, rest, rest_id)
    return rows.size


@njit(cache=True)
def _keep(li: np.ndarray, lv: np.ndarray, n: int, k: int, d: float, v: int,
          rest: np.ndarray, rest_id: np.ndarray) -> int:
    """Offer (d, k), known to come before v's bound, to the list ``li/lv[:n]``;
    what a full list pushes out lowers the bound.  Returns the new length."""
    M = li.size
    if n == M:
        if _before(d, k, lv[M - 1], li[M - 1]):
            pd, pk = lv[M - 1], li[M - 1]
            _offer(li, lv, n, k, d)
        else:
            pd, pk = d, k
        if _before(pd, pk, rest[v], rest_id[v]):
            rest[v], rest_id[v] = pd, pk
        return n
    n, _ = _offer(li, lv, n, k, d)
    return n
