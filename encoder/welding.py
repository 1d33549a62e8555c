"""Coincident vertices: the UV-seam copies an exporter makes (BRIEF §7, issue 11).

An exporter that splits vertices per UV chart leaves copies that coincide in
every frame.  :func:`coincident_groups` finds them — exactly, or within a
tolerance the user sets — and returns, for every vertex, the first vertex (in
input order) of its group: its *representative*.  Coding only the
representatives and copying them back is what makes seams decode without a
crack and cost neither time nor bits.

Candidate pairs are the first frame's pairs within the tolerance (a k-d tree),
kept only where they stay within it in every frame, and joined into connected
components.  Tolerance 0 (the default) needs no tree: equality is transitive,
so the groups are the classes of equal trajectories (-0.0 equal to 0.0),
found by sorting the first frame and refining its groups of equal positions
frame block by frame block — the same groups, without importing
scipy.spatial (0.10-0.13 s of CPU per encode: ``import scipy.sparse.csgraph,
scipy.spatial`` against ``import scipy.sparse.csgraph`` after numpy and numba).  Every vertex of a
group stays within the tolerance of its representative in every frame (the
copy decodes at the representative's position, so that is the error welding
adds): a component whose chain of close vertices reaches farther is split,
its far members grouped again among themselves.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.errors import OptionError

__all__ = ["coincident_groups", "welded"]

#: Frames compared per block when checking candidate pairs (bounds the temporaries).
_BLOCK_VALUES = 1 << 22


def _close_pairs(frames: np.ndarray, tolerance: float) -> np.ndarray:
    """(P, 2) vertex pairs within ``tolerance`` of each other in every frame."""
    from scipy.spatial import cKDTree
    pairs = cKDTree(frames[0]).query_pairs(tolerance, output_type="ndarray")
    if len(pairs) == 0:
        return pairs.reshape(0, 2)
    keep = np.ones(len(pairs), dtype=bool)
    step = max(1, _BLOCK_VALUES // max(3 * len(pairs), 1))
    for t in range(1, frames.shape[0], step):
        d = frames[t:t + step, pairs[:, 0]] - frames[t:t + step, pairs[:, 1]]
        keep &= (np.einsum("tpi,tpi->tp", d, d) <= tolerance * tolerance).all(axis=0)
    return pairs[keep]


def coincident_groups(frames: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
    """(V,) int64: for each vertex, the first vertex of its group of coincident vertices.

    ``tolerance`` 0 groups vertices whose positions are equal in every frame;
    a positive one groups vertices within that distance of each other in every
    frame, transitively.  A vertex without a copy is its own representative.
    """
    from famc.encoder.framesource import is_source
    if not is_source(frames):       # a frame source is read a block of frames at a time
        frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 3 or frames.shape[2] != 3:
        raise OptionError(f"frames must be (F, V, 3), got shape {frames.shape}")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise OptionError(f"the weld tolerance must be a number >= 0, got {tolerance!r}")
    V = frames.shape[1]
    if tolerance == 0:
        return _equal_groups(frames)
    pairs = _close_pairs(frames, float(tolerance))
    rep = _components(pairs, V)
    if tolerance > 0:
        rep = _within_reach(frames, pairs, rep, float(tolerance))
    return rep


def _equal_groups(frames: np.ndarray) -> np.ndarray:
    """(V,) the smallest vertex of each class of vertices equal in every frame
    (:func:`coincident_groups` at tolerance 0: its pairs at distance 0, joined)."""
    V = frames.shape[1]
    label = _row_classes(np.asarray(frames[0], dtype=np.float64))
    shared = np.flatnonzero(np.bincount(label)[label] > 1)     # the first frame's copies
    step = max(1, _BLOCK_VALUES // max(3 * shared.size, 1))
    for t in range(1, frames.shape[0], step):
        if shared.size == 0:
            break
        block = np.asarray(frames[t:t + step, shared], dtype=np.float64)    # (n, S, 3)
        rows = np.concatenate([label[shared, None].astype(np.float64),
                               block.transpose(1, 0, 2).reshape(shared.size, -1)], axis=1)
        label[shared] = V + _row_classes(rows)      # fresh labels, apart from the singles'
        label = np.unique(label, return_inverse=True)[1].reshape(-1)
        shared = shared[np.bincount(label)[label[shared]] > 1]
    first = np.full(label.max() + 1, V, dtype=np.int64)
    np.minimum.at(first, label, np.arange(V))
    return first[label]


def _row_classes(rows: np.ndarray) -> np.ndarray:
    """(N,) int64 labels of ``rows`` (N, M) float64, equal for equal rows (-0.0 = 0.0)."""
    rows = rows + 0.0                   # -0.0 + 0.0 is 0.0: equal values, equal bits
    return np.unique(rows.view(np.dtype((np.void, 8 * rows.shape[1]))).reshape(-1),
                     return_inverse=True)[1].reshape(-1).astype(np.int64)


def _components(pairs: np.ndarray, V: int) -> np.ndarray:
    """(V,) the smallest vertex of each vertex's connected component over ``pairs``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(V, V))
    _, label = connected_components(graph, directed=False)
    first = np.full(label.max() + 1, V, dtype=np.int64)
    np.minimum.at(first, label, np.arange(V))
    return first[label]


def _within_reach(frames: np.ndarray, pairs: np.ndarray, rep: np.ndarray, tolerance: float) -> np.ndarray:
    """``rep`` with every member farther than ``tolerance`` from its representative in some
    frame regrouped, over the pairs among such members only, until none is."""
    V = rep.size
    loose = np.zeros(V, dtype=bool)
    while True:
        members = np.flatnonzero(rep != np.arange(V))
        d = frames[:, members] - frames[:, rep[members]]
        far = members[(np.einsum("fvi,fvi->fv", d, d) > tolerance * tolerance).any(axis=0)]
        if far.size == 0:
            return rep
        loose[:] = False
        loose[far] = True
        keep = pairs[loose[pairs[:, 0]] & loose[pairs[:, 1]]]
        sub = _components(keep, V)
        rep[far] = sub[far]


def welded(representative: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The welded mesh: ``(kept (V_w,) input indices of the representatives, faces over them)``.

    Faces keep their corners' order; a face that welding makes degenerate
    (two corners on one representative) is kept, since the face list is
    what the output reproduces.
    """
    rep = np.asarray(representative, dtype=np.int64)
    kept = np.flatnonzero(rep == np.arange(rep.size))
    index = np.full(rep.size, -1, dtype=np.int64)
    index[kept] = np.arange(kept.size)
    return kept, index[rep][np.asarray(faces, dtype=np.int64)]
