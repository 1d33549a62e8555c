"""Hierarchical decimation by half-edge collapses (paper §3, eqs. 3–5).

Every surviving vertex ``p`` stands for the part ``{p} ∪ p*`` (eq. 5);
``hecol(v, w)`` moves ``w`` and its ancestors into ``v`` (``v* ← v* ∪ w* ∪
{w}``) and reconnects ``w``'s edges to ``v``.  Only the vertex partition
matters here — triangles are never rebuilt — so a collapse is a contraction of
the vertex graph, and the link condition of progressive meshes (which only
protects the triangulation) is not needed.  A contraction never joins two
connected components: each component is decimated on its own graph, sharing
the one error budget E_0, as in the paper.

The collapse order uses a binary heap with lazy invalidation: every vertex
has a version stamp, bumped when its part changes, and a popped entry whose
stamps are stale is dropped.  Costs of all edges around a merged part are
evaluated in one compiled call (:mod:`.kernels`).
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass
from enum import Enum

import numpy as np

from famc.encoder.segmentation.kernels import merge_into, pair_costs
from famc.encoder.segmentation.stats import PartStats

class Criterion(str, Enum):
    """Which quantity orders the collapses."""

    #: The paper's ``C(v, w)`` (eq. 3): the residual of the merged part.
    PAPER = "paper"
    #: ``C(v, w) − err(v) − err(w)``: the growth of E(Π) the collapse causes.
    INCREASE = "increase"


@dataclass
class DecimationResult:
    """Outcome of :func:`decimate`."""

    labels: np.ndarray       # (V,) part of every vertex, in [0, K)
    num_parts: int
    part_errors: np.ndarray  # (K,) err of every part (normalised units)
    error: float             # E(Π) = Σ part_errors (normalised units)
    collapses: int


def mesh_edges(faces: np.ndarray, num_vertices: int) -> np.ndarray:
    """Unique undirected edges (E, 2), ``a < b``, of a triangle list.

    Degenerate triangles contribute their non-degenerate edges only.
    """
    if faces.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    key = np.unique(e[:, 0] * np.int64(num_vertices) + e[:, 1])
    return np.stack([key // num_vertices, key % num_vertices], axis=1)


def _keys(stats: PartStats, err: np.ndarray, ia: np.ndarray, ib: np.ndarray,
          criterion: Criterion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(primary key, tie-break, residual) of merging parts ``ia[j]`` and ``ib[j]``."""
    cost, tie = pair_costs(stats.n, stats.m, stats.mu, stats.M, stats.N, stats.s, ia, ib)
    primary = cost if criterion is Criterion.PAPER else cost - err[ia] - err[ib]
    return primary, tie, cost


def decimate(stats: PartStats, faces: np.ndarray, budget: float,
             criterion: Criterion = Criterion.PAPER,
             extra_edges: np.ndarray | None = None) -> DecimationResult:
    """Collapse the cheapest edge until the next collapse would exceed ``budget``.

    ``stats`` are the singleton statistics of the V vertices (they are
    overwritten: entry ``v`` becomes the statistics of ``v``'s part);
    ``budget`` is E_0 in the units of the statistics.  With the paper's
    criterion the process stops at the first cheapest collapse that would
    break the bound ("tant que E(Π^l) reste inférieure à E0"), even if a
    costlier-C one would still fit; with the increase criterion the cheapest
    collapse is also the one that raises E(Π) least, so both rules coincide.
    Equal keys (every part of ≤ 4 points fits exactly, so the first collapses
    all cost 0) are ordered by the translation-only residual of the merged
    part, then by vertex index, which keeps the result reproducible.
    ``extra_edges`` (E, 2), ``a < b``, join the mesh edges (:mod:`.loose`).
    """
    V = len(stats)
    edges = mesh_edges(faces, V)
    if extra_edges is not None and extra_edges.size:
        key = np.unique(np.concatenate([edges, extra_edges]) @ np.array([V, 1], dtype=np.int64))
        edges = np.stack([key // V, key % V], axis=1)
    err = np.zeros(V)
    stamp = [0] * V
    alive = np.ones(V, dtype=bool)
    parent = np.arange(V)
    adj: list[set[int]] = [set() for _ in range(V)]
    for a, b in edges.tolist():
        adj[a].add(b)
        adj[b].add(a)
    key, tie, _ = _keys(stats, err, edges[:, 0], edges[:, 1], criterion)
    heap = list(zip(key.tolist(), tie.tolist(), edges[:, 0].tolist(), edges[:, 1].tolist(),
                    [0] * len(edges), [0] * len(edges)))
    heapq.heapify(heap)
    limit = max(_COMPACT_GROWTH * len(heap), _COMPACT_MIN)
    arrays = (stats.n, stats.m, stats.mu, stats.M, stats.N, stats.s)
    total, collapses = 0.0, 0
    pair = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    while heap:
        _, _, a, b, sa, sb = heapq.heappop(heap)
        if sa != stamp[a] or sb != stamp[b]:
            continue
        pair[0][0], pair[1][0] = a, b
        cost = float(pair_costs(*arrays, pair[0], pair[1])[0][0])
        increase = cost - err[a] - err[b]
        if total + increase > budget:
            break
        # hecol(a, b): b and its ancestors join a (eq. 5).
        merge_into(*arrays, a, b)
        err[a], err[b] = cost, 0.0
        total += increase
        alive[b] = False
        parent[b] = a
        stamp[a] += 1
        stamp[b] += 1
        collapses += 1
        for c in adj[b]:
            if c != a:
                adj[c].discard(b)
                adj[c].add(a)
        adj[a] |= adj[b]
        adj[a].discard(a)
        adj[a].discard(b)
        adj[b] = set()
        if adj[a]:
            _push_neighbours(heap, stats, err, stamp, a, adj[a], criterion)
        if len(heap) > limit:
            heap = _compacted(heap, stamp)
            limit = max(_COMPACT_GROWTH * len(heap), _COMPACT_MIN)
    labels, num = _resolve(parent, alive)
    part_errors = np.zeros(num)
    part_errors[labels[alive]] = err[alive]
    return DecimationResult(labels, num, part_errors, float(part_errors.sum()), collapses)


#: Stale heap entries are dropped (:func:`_compacted`) once the heap holds this many
#: times the entries it had after the last compaction, and at least _COMPACT_MIN.
_COMPACT_GROWTH = 2
_COMPACT_MIN = 1 << 16


def _compacted(heap: list, stamp: list[int]) -> list:
    """``heap`` without its stale entries, heapified again.

    Every collapse pushes an entry per edge of the merged part and leaves the
    old ones stale in the heap, so it grows to several entries per vertex (about
    200 bytes each: 1 GB at 200k vertices).  The valid entries and their total
    order are unchanged, so they pop in the same order: the same collapses.
    """
    heap = [e for e in heap if e[4] == stamp[e[2]] and e[5] == stamp[e[3]]]
    heapq.heapify(heap)
    return heap


def _push_neighbours(heap: list, stats: PartStats, err: np.ndarray, stamp: list[int],
                     a: int, neighbours: set[int], criterion: Criterion) -> None:
    """Push fresh entries for every edge (a, c), costs evaluated in one batch."""
    nb = np.fromiter(neighbours, dtype=np.int64, count=len(neighbours))
    key, tie, _ = _keys(stats, err, np.full(nb.size, a, dtype=np.int64), nb, criterion)
    sa = stamp[a]
    for k, t, c in zip(key.tolist(), tie.tolist(), nb.tolist()):
        # Order the pair so that equal keys pop in a reproducible order.
        if a < c:
            heapq.heappush(heap, (k, t, a, c, sa, stamp[c]))
        else:
            heapq.heappush(heap, (k, t, c, a, stamp[c], sa))


def _resolve(parent: np.ndarray, alive: np.ndarray) -> tuple[np.ndarray, int]:
    """Labels in [0, K) from the collapse forest (pointer jumping)."""
    root = parent.copy()
    while True:
        nxt = root[root]
        if np.array_equal(nxt, root):
            break
        root = nxt
    _, labels = np.unique(root, return_inverse=True)
    return labels.astype(np.int64), int(alive.sum())
