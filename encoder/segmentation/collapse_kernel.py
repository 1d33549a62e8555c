"""The decimation's collapse loop as one compiled kernel (paper §3, eqs. 3–5).

:func:`collapse` is the whole greedy loop of :func:`.decimation.decimate`: a
binary min-heap of candidate collapses with lazy invalidation, the merges of
the statistics, and the contraction of the vertex graph.  Python's per-edge
overhead (a heap of tuples, adjacency sets, one compiled cost call per
collapse) dominated it: 30 s of a 200k-vertex encode.

Bit-identity with the tuple heap it replaces: an entry is ``(key, tie, a, b,
sa, sb)`` compared lexicographically, the first unequal field deciding, as
Python compares tuples.  No two entries are equal (a pair is pushed once per
stamp of its merged side) and the keys are never NaN (costs and ties are
clamped at 0), so the order is strict and total: every valid entry pops in
the same order whatever the heap's internal arrangement, hence the same
collapses.  The keys and the increase are formed with the same operands in
the same order as before (the key ``cost − err[a] − err[c]`` with ``a`` the
merged part; the increase from the ordered pair), and the cost is recomputed
at the pop, as before.

The graph: every vertex keeps a linked list of half-edges; a collapse
appends ``b``'s list to ``a``'s, and the walk over ``a``'s list that pushes
the new candidates resolves each end to its part (union-find), dropping
self-loops and repeats — the neighbour sets of the old adjacency sets, in
another order (which, by the above, does not matter).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.encoder.segmentation.kernels import merge_into, pair_cost, pair_work


@njit(cache=True)
def _less(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, i: int, j: int) -> bool:
    """Entry i < entry j as Python compares ``(key, tie, a, b, sa, sb)`` tuples."""
    if key[i] != key[j]:
        return key[i] < key[j]
    if tie[i] != tie[j]:
        return tie[i] < tie[j]
    for f in range(4):
        if ab[i, f] != ab[j, f]:
            return ab[i, f] < ab[j, f]
    return False


@njit(cache=True)
def _swap(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, i: int, j: int) -> None:
    key[i], key[j] = key[j], key[i]
    tie[i], tie[j] = tie[j], tie[i]
    for f in range(4):
        ab[i, f], ab[j, f] = ab[j, f], ab[i, f]


@njit(cache=True)
def _sift_down(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, pos: int, size: int) -> None:
    """Move entry ``pos`` down to its place in the heap ``[0, size)``."""
    while True:
        child = 2 * pos + 1
        if child >= size:
            return
        if child + 1 < size and _less(key, tie, ab, child + 1, child):
            child += 1
        if not _less(key, tie, ab, child, pos):
            return
        _swap(key, tie, ab, pos, child)
        pos = child


@njit(cache=True)
def _sift_up(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, pos: int) -> None:
    """Move entry ``pos`` up to its place."""
    while pos > 0:
        parent = (pos - 1) >> 1
        if not _less(key, tie, ab, pos, parent):
            return
        _swap(key, tie, ab, pos, parent)
        pos = parent


@njit(cache=True)
def _heapify(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, size: int) -> None:
    for pos in range(size // 2 - 1, -1, -1):
        _sift_down(key, tie, ab, pos, size)


@njit(cache=True)
def _find(root: np.ndarray, v: int) -> int:
    """The part (surviving vertex) of ``v``, compressing the path."""
    r = v
    while root[r] != r:
        r = root[r]
    while root[v] != r:
        root[v], v = r, root[v]
    return r


@njit(cache=True)
def _compact(key: np.ndarray, tie: np.ndarray, ab: np.ndarray, size: int, stamp: np.ndarray) -> int:
    """Drop the stale entries and heapify again; returns the new size.

    The valid entries and their order are unchanged, so they pop in the same order.
    """
    kept = 0
    for i in range(size):
        if ab[i, 2] == stamp[ab[i, 0]] and ab[i, 3] == stamp[ab[i, 1]]:
            key[kept], tie[kept] = key[i], tie[i]
            ab[kept] = ab[i]
            kept += 1
    _heapify(key, tie, ab, kept)
    return kept


@njit(cache=True)
def _half_edges(edges: np.ndarray, V: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(far end, next, head, tail)`` linked lists of every vertex's half-edges."""
    E = edges.shape[0]
    far = np.empty(2 * E, dtype=np.int64)
    nxt = np.full(2 * E, -1, dtype=np.int64)
    head = np.full(V, -1, dtype=np.int64)
    tail = np.full(V, -1, dtype=np.int64)
    for k in range(2 * E):
        v, far[k] = edges[k >> 1, k & 1], edges[k >> 1, 1 - (k & 1)]
        if head[v] < 0:
            head[v] = k
        else:
            nxt[tail[v]] = k
        tail[v] = k
    return far, nxt, head, tail


@njit(cache=True)
def collapse(n: np.ndarray, m: np.ndarray, mu: np.ndarray, M: np.ndarray, N: np.ndarray,
             s: np.ndarray, edges: np.ndarray, budget: float, increase_key: bool,
             growth: int, least: int) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Collapse the cheapest edge until the next would exceed ``budget`` (decimation.decimate).

    The statistics are merged in place.  ``increase_key`` orders by the growth
    of E(Π) instead of the merged residual.  The heap is compacted once it
    holds ``growth`` times its size after the last compaction, and at least
    ``least`` entries.  Returns ``(root, err, collapses, compactions)``:
    ``root[v]`` leads to v's part, ``err`` the residual of every surviving part.
    """
    V, E = n.shape[0], edges.shape[0]
    work = pair_work()
    err = np.zeros(V)
    stamp = np.zeros(V, dtype=np.int64)
    root = np.arange(V)
    seen = np.full(V, -1, dtype=np.int64)
    far, nxt, head, tail = _half_edges(edges, V)
    cap = max(2 * E, 16)
    key, tie, ab = np.empty(cap), np.empty(cap), np.empty((cap, 4), dtype=np.int64)
    for k in range(E):
        a, b = edges[k, 0], edges[k, 1]
        cost, tie[k] = pair_cost(n, m, mu, M, N, s, a, b, work)
        key[k] = cost if not increase_key else cost - err[a] - err[b]
        ab[k, 0], ab[k, 1], ab[k, 2], ab[k, 3] = a, b, 0, 0
    size = E
    _heapify(key, tie, ab, size)
    limit = max(growth * size, least)
    total, collapses, compactions = 0.0, 0, 0
    while size > 0:
        a, b, sa, sb = ab[0, 0], ab[0, 1], ab[0, 2], ab[0, 3]
        size -= 1
        if size > 0:
            key[0], tie[0] = key[size], tie[size]
            ab[0] = ab[size]
            _sift_down(key, tie, ab, 0, size)
        if sa != stamp[a] or sb != stamp[b]:
            continue
        cost = pair_cost(n, m, mu, M, N, s, a, b, work)[0]
        increase = cost - err[a] - err[b]
        if total + increase > budget:
            break
        # hecol(a, b): b and its ancestors join a (eq. 5).
        merge_into(n, m, mu, M, N, s, a, b)
        err[a], err[b] = cost, 0.0
        total += increase
        root[b] = a
        stamp[a] += 1
        stamp[b] += 1
        collapses += 1
        if head[b] >= 0:                       # a's half-edges followed by b's
            if head[a] < 0:
                head[a] = head[b]
            else:
                nxt[tail[a]] = head[b]
            tail[a] = tail[b]
            head[b] = tail[b] = -1
        seen[a] = collapses
        prev, h = -1, head[a]
        while h >= 0:
            c = _find(root, far[h])
            if seen[c] == collapses:           # a itself, or a repeat: unlink
                if prev < 0:
                    head[a] = nxt[h]
                else:
                    nxt[prev] = nxt[h]
                h = nxt[h]
                continue
            seen[c] = collapses
            far[h] = c
            prev, h = h, nxt[h]
            if size == key.shape[0]:
                key, tie, ab = _grown(key, tie, ab)
            cost_c, tie[size] = pair_cost(n, m, mu, M, N, s, a, c, work)
            key[size] = cost_c if not increase_key else cost_c - err[a] - err[c]
            # Order the pair so that equal keys pop in a reproducible order.
            if a < c:
                ab[size, 0], ab[size, 1], ab[size, 2], ab[size, 3] = a, c, stamp[a], stamp[c]
            else:
                ab[size, 0], ab[size, 1], ab[size, 2], ab[size, 3] = c, a, stamp[c], stamp[a]
            _sift_up(key, tie, ab, size)
            size += 1
        tail[a] = prev
        if prev < 0:
            head[a] = -1
        if size > limit:
            size = _compact(key, tie, ab, size, stamp)
            limit = max(growth * size, least)
            compactions += 1
    return root, err, collapses, compactions


@njit(cache=True)
def _grown(key: np.ndarray, tie: np.ndarray, ab: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The heap's arrays at twice their capacity."""
    cap = 2 * key.shape[0]
    k2, t2, ab2 = np.empty(cap), np.empty(cap), np.empty((cap, 4), dtype=np.int64)
    k2[:key.shape[0]] = key
    t2[:key.shape[0]] = tie
    ab2[:key.shape[0]] = ab
    return k2, t2, ab2
