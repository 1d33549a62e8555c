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
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order
    V = frames.shape[1]
    key = canonical_vertices(frames)
    rank = np.empty(V, dtype=np.int64)
    rank[key] = np.arange(V)
    f = rank[faces]
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]) if f.size else np.zeros((0, 2), np.int64)
    g = coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(V, V))
    g = (g + g.T).tocsr()
    g.sort_indices()                      # neighbours in canonical rank order
    seen = np.zeros(V, dtype=bool)
    walk = []
    for start in range(V):                # component starts in rank order
        if seen[start]:
            continue
        if g.indptr[start + 1] == g.indptr[start]:
            seen[start] = True
            walk.append(np.array([start]))
            continue
        order = breadth_first_order(g, start, directed=False, return_predecessors=False)
        seen[order] = True
        walk.append(order)
    return key[np.concatenate(walk)]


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
