"""A vertex numbering derived from the geometry, so the segmentation does not
depend on the exporter's order (issue 11).

The greedy decimation and part removal break ties by vertex and part index
and sum floats in index order; run on the input numbering, two numberings of
one mesh end with different partitions (``experiments/segmentation_order.py``).
:func:`canonical_vertices` sorts the vertices by their trajectory instead, so
the partition is a function of the positions and the connectivity only.
"""
from __future__ import annotations

import numpy as np
from numba import njit


def canonical_vertices(frames: np.ndarray) -> np.ndarray:
    """(V,) input vertex ids in canonical order: lexicographic on the first-frame
    position, then on the per-vertex sum of the positions over all frames.

    The sums run over frames for one vertex at a time, so they do not depend
    on the numbering.  Vertices with identical keys (coincident in frame 1 and
    with the same summed trajectory) keep their input order — the one residue
    of the input numbering left.
    """
    x0 = frames[0]
    s = frames.sum(axis=0)
    return np.lexsort((s[:, 2], s[:, 1], s[:, 0], x0[:, 2], x0[:, 1], x0[:, 0]))


def canonical_walk(frames: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) input vertex ids in a canonical breadth-first order over the mesh edges.

    The walk starts each component at its smallest vertex under
    :func:`canonical_vertices` and visits neighbours in that order, so it is a
    function of the geometry and connectivity; unlike the sort, it keeps
    neighbours close in the numbering (like an exporter's order), which the
    greedy steps' index tie-breaks are tuned to.
    """
    V = frames.shape[1]
    key = canonical_vertices(frames)
    rank = np.empty(V, dtype=np.int64)
    rank[key] = np.arange(V)
    f = rank[faces].reshape(-1, 3)
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    # Each vertex's neighbours in canonical rank order (both directions of every edge).
    order = np.lexsort((b, a))
    indptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(a, minlength=V), out=indptr[1:])
    return key[_breadth_first(indptr, np.ascontiguousarray(b[order], dtype=np.int64), V)]


@njit(cache=True)
def _breadth_first(indptr: np.ndarray, neighbours: np.ndarray, V: int) -> np.ndarray:
    """Every vertex once: breadth-first from each not yet visited vertex in index order, a
    vertex's neighbours (``neighbours[indptr[v]:indptr[v + 1]]``, ascending, repeats allowed)
    in that order — one pass over all components, however many (a soup of 5000 triangles
    took 5000 graph searches)."""
    seen = np.zeros(V, dtype=np.bool_)
    out = np.empty(V, dtype=np.int64)
    n = 0
    for start in range(V):
        if seen[start]:
            continue
        seen[start] = True
        out[n] = start
        head = n
        n += 1
        while head < n:
            v = out[head]
            head += 1
            for k in range(indptr[v], indptr[v + 1]):
                w = neighbours[k]
                if not seen[w]:
                    seen[w] = True
                    out[n] = w
                    n += 1
    return out


def canonical_faces(faces: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """``faces`` renumbered by ``rank`` (input id → canonical id), each triangle
    rotated to start at its smallest id (orientation kept) and the triangles
    sorted, so the face list is the same for every input numbering."""
    f = rank[faces]
    if f.shape[0] == 0:
        return f
    r = np.argmin(f, axis=1)
    cols = (r[:, None] + np.arange(3)[None, :]) % 3
    f = np.take_along_axis(f, cols, axis=1)
    return f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]


def parts_by_first_vertex(labels: np.ndarray, K: int) -> np.ndarray:
    """(K,) the parts ordered by their smallest vertex id (cf. ``merging.canonical_order``)."""
    first = np.full(K, labels.size, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(labels.size))
    return np.argsort(first, kind="stable")
