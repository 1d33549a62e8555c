"""Edges that let decimation reach loose pieces: isolated vertices, lone edges and triangles.

Decimation only collapses mesh edges, so a component of at most
:data:`LOOSE_SIZE` vertices — which fits any motion exactly — leaves it as a
part of its own.  With thousands of them (a triangle soup, loose vertices of
an export) the part removal would then start from thousands of parts and
its error matrix would be V × thousands.  The decimation graph is extended
instead: every vertex of a loose piece is linked to its :data:`NEIGHBOURS`
nearest vertices of other components, nearest by trajectory (positions at a
few frames), so a piece joins the neighbours it moves with when that is the
cheapest collapse, under the same error budget.  The part removal, too,
treats parts made of loose pieces in bulk (:mod:`.batches`).  Meshes without loose
pieces get no edge, and decimate exactly as before.
"""
from __future__ import annotations

import numpy as np

#: Components of at most this many vertices are loose (4 points in general
#: position fit one affine map per frame exactly, so a piece this small
#: carries no motion model of its own).
LOOSE_SIZE = 4
#: Neighbours every loose vertex is linked to.
NEIGHBOURS = 6
#: Frames of the trajectory the neighbours are measured on (evenly spread).
SAMPLED_FRAMES = 8


def component_labels(faces: np.ndarray, V: int) -> np.ndarray:
    """(V,) connected component of every vertex (isolated vertices are components)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]) if faces.size else \
        np.zeros((0, 2), dtype=np.int64)
    g = coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(V, V))
    return connected_components(g, directed=False)[1]


def loose_vertices(faces: np.ndarray, V: int) -> np.ndarray:
    """(V,) bool: the vertex belongs to a component of at most :data:`LOOSE_SIZE` vertices."""
    comp = component_labels(faces, V)
    return np.bincount(comp)[comp] <= LOOSE_SIZE


def loose_edges(y: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(E, 2) edges ``a < b`` from loose vertices to their nearest vertices elsewhere.

    ``y`` (F, V, 3) the normalised frames.  Two pieces are linked once, by
    their closest pair: collapses join parts, so more edges between the
    same two pieces would only be pushed and popped again.  No edge when
    the mesh has no loose piece or nothing else to link to.
    """
    F, V, _ = y.shape
    comp = component_labels(faces, V)
    loose = np.flatnonzero(np.bincount(comp)[comp] <= LOOSE_SIZE)
    k = min(NEIGHBOURS + LOOSE_SIZE, V)
    if loose.size == 0 or k < 2:
        return np.zeros((0, 2), dtype=np.int64)
    from scipy.spatial import cKDTree       # here: most meshes have no loose piece
    frames = np.unique(np.linspace(0, F - 1, min(F, SAMPLED_FRAMES)).round().astype(np.int64))
    traj = np.ascontiguousarray(y[frames].transpose(1, 0, 2).reshape(V, -1))
    dist, nb = cKDTree(traj).query(traj[loose], k=k)
    dist, nb = dist.reshape(loose.size, k), nb.reshape(loose.size, k)
    other = comp[nb] != comp[loose][:, None]
    # The first NEIGHBOURS of each row that lie in another component.
    keep = other & (np.cumsum(other, axis=1) <= NEIGHBOURS)
    a, b, d = np.broadcast_to(loose[:, None], nb.shape)[keep], nb[keep], dist[keep]
    if a.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    ca, cb = np.minimum(comp[a], comp[b]), np.maximum(comp[a], comp[b])
    order = np.lexsort((d, cb, ca))                 # by piece pair, closest first
    key = ca[order] * np.int64(V) + cb[order]
    first = order[np.r_[True, key[1:] != key[:-1]]]
    return np.unique(np.sort(np.stack([a[first], b[first]], axis=1), axis=1), axis=0)
