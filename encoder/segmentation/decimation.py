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
stamps are stale is dropped.  The whole loop is one compiled kernel
(:mod:`.collapse_kernel`); the costs are those of :mod:`.kernels`.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from famc.bitstream.arrays import sorted_unique
from famc.encoder.segmentation.collapse_kernel import collapse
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
    compactions: int = 0     # times the collapse heap was rid of its stale entries


def mesh_edges(faces: np.ndarray, num_vertices: int) -> np.ndarray:
    """Unique undirected edges (E, 2), ``a < b``, of a triangle list.

    Degenerate triangles contribute their non-degenerate edges only.
    """
    if faces.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    key = sorted_unique(e[:, 0] * np.int64(num_vertices) + e[:, 1])
    return np.stack([key // num_vertices, key % num_vertices], axis=1)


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
    The loop itself is compiled (:func:`.collapse_kernel.collapse`).
    """
    V = len(stats)
    edges = mesh_edges(faces, V)
    if extra_edges is not None and extra_edges.size:
        key = sorted_unique(np.concatenate([edges, extra_edges]) @ np.array([V, 1], dtype=np.int64))
        edges = np.stack([key // V, key % V], axis=1)
    root, err, collapses, compactions = collapse(
        stats.n, stats.m, stats.mu, stats.M, stats.N, stats.s,
        np.ascontiguousarray(edges, dtype=np.int64), float(budget),
        criterion is Criterion.INCREASE, _COMPACT_GROWTH, _COMPACT_MIN)
    alive = root == np.arange(V)
    labels, num = _resolve(root, alive)
    part_errors = np.zeros(num)
    part_errors[labels[alive]] = err[alive]
    return DecimationResult(labels, num, part_errors, float(part_errors.sum()), collapses,
                            compactions)


#: Stale heap entries are dropped once the heap holds this many times the
#: entries it had after the last compaction, and at least _COMPACT_MIN: every
#: collapse pushes an entry per edge of the merged part and leaves the old
#: ones stale, so the heap would grow to several entries per vertex.  The
#: valid entries and their order are unchanged: the same collapses.
_COMPACT_GROWTH = 2
_COMPACT_MIN = 1 << 16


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
