"""The coded vertex order of the Asset profile (docs/copies.md 8.1.5.1): ``vertex_order_flag``.

With ``vertex_copies_flag`` 1, the V coded vertices are the copy groups'
heads.  With ``vertex_order_flag`` 0 they are numbered in output order
(:func:`famc.bitstream.copies.coded_index`); with 1 in the *traversal order*
of the welded polygon edges, which the decoder derives from the decoded
polygons and groups alone, so the order costs no bits while every per-vertex
structure (first frame, labels, influences, segments) is coded along the
surface instead of in the exporter's chart-by-chart order.

:func:`traversal_order` is the breadth-first walk of 8.1.5.1 (vectorised:
all components advance level by level at once, which visits every vertex in
the same order as the one-queue walk the text gives); :func:`ordered_index`
the coded vertex of every output vertex under it.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream.arrays import sorted_unique
from famc.bitstream.copies import coded_index
from famc.bitstream.surface import Polygons

__all__ = ["polygon_edges", "traversal_order", "ordered_index"]


def polygon_edges(polygons: Polygons, rank: np.ndarray) -> np.ndarray:
    """8.1.5.1: the distinct pairs (x, y), x ≠ y, of ``rank`` values of consecutive polygon corners,
    both directions, sorted by (x, y): the welded polygon edges as an adjacency list."""
    c = np.asarray(polygons.corners, dtype=np.int64)
    if c.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    o = np.asarray(polygons.offsets, dtype=np.int64)
    nxt = np.arange(1, c.size + 1, dtype=np.int64)
    nxt[o[1:] - 1] = o[:-1]                              # each polygon's last corner closes its cycle
    x, y = rank[c], rank[c[nxt]]
    keep = x != y
    x, y = x[keep], y[keep]
    if x.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    # Distinct pairs by one integer key each (x major): the order of np.unique(axis=0), which
    # sorts rows as structured values and took 90 ms on a 10k-vertex asset against 5 ms.
    n = np.int64(max(int(x.max()), int(y.max())) + 1)
    key = sorted_unique(np.concatenate([x * n + y, y * n + x]))
    return np.stack([key // n, key % n], axis=1)


def traversal_order(edges: np.ndarray, V: int) -> np.ndarray:
    """8.1.5.1: (V,) the vertices 0 .. V − 1 in breadth-first order over ``edges`` (sorted pairs).

    One queue: the smallest unvisited vertex starts a walk; a vertex taken
    from the queue is appended to the order and its unvisited neighbours are
    queued in increasing index.  Here every component runs at once, level by
    level from its smallest vertex; the order is component (by its smallest
    vertex), then level, then the position the one-queue walk gives within
    the level (the earlier parent first, then the smaller index).
    """
    V = int(V)
    start = np.searchsorted(edges[:, 0], np.arange(V + 1)) if edges.size else np.zeros(V + 1, np.int64)
    nbr = edges[:, 1] if edges.size else np.zeros(0, np.int64)
    comp = _component_minimum(edges, V)
    level = np.full(V, -1, dtype=np.int64)
    pos = np.zeros(V, dtype=np.int64)
    frontier = np.flatnonzero(comp == np.arange(V))       # every component's smallest vertex
    level[frontier] = 0
    depth = 0
    while frontier.size:
        pos[frontier] = np.arange(frontier.size)
        counts = start[frontier + 1] - start[frontier]
        owner = np.repeat(np.arange(frontier.size), counts)
        idx = np.repeat(start[frontier] - np.cumsum(counts) + counts, counts) + np.arange(owner.size)
        cand = nbr[idx]
        cand = cand[level[cand] < 0]
        _, first = np.unique(cand, return_index=True)      # a vertex joins with its earliest parent
        frontier = cand[np.sort(first)]
        depth += 1
        level[frontier] = depth
    return np.lexsort((pos, level, comp)).astype(np.int64)


def _component_minimum(edges: np.ndarray, V: int) -> np.ndarray:
    """(V,) the smallest vertex of every vertex's connected component (label propagation)."""
    comp = np.arange(V, dtype=np.int64)
    if not edges.size:
        return comp
    a, b = edges[:, 0], edges[:, 1]
    while True:
        new = comp.copy()
        np.minimum.at(new, a, comp[b])
        new = new[new]                                   # pointer jumping: halves the passes
        if np.array_equal(new, comp):
            return comp
        comp = new


def ordered_index(first: np.ndarray, polygons: Polygons) -> np.ndarray:
    """8.1.5.1: (Vout,) the coded vertex of every output vertex with ``vertex_order_flag`` 1.

    ``first`` is vertex_copies( )'s grouping, ``polygons``
    the decoded polygons over the output vertices.  The heads' ranks in output
    order (vertex_order_flag 0's numbering) are walked by :func:`traversal_order`
    over the welded polygon edges; a head's coded vertex is its place in that walk.
    """
    rank = coded_index(first)                         # vertex_order_flag 0's numbering
    V = int(rank.max()) + 1 if rank.size else 0
    order = traversal_order(polygon_edges(polygons, rank), V)
    place = np.empty(V, dtype=np.int64)
    place[order] = np.arange(V)
    return place[rank]
