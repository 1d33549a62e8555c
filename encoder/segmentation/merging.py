"""Part removal and refinement: the over-segmentation fix (paper §3, end).

Decimation never joins two connected components, so a model made of many
pieces keeps at least one part per piece.  The paper then repeatedly removes
the part whose removal costs least: its vertices go to the other parts and a
*refinement* alternates (a) fitting every part's transforms (eq. 2) and (b)
moving every vertex to the part that predicts it best,
``k_0 = argmin_k Σ_t ||A_t^k X_1^v − X_t^v||²``, until no vertex moves or an
iteration cap; removals stop when every one would break E(Π) ≤ E_0.

Evaluating the refined cost of every candidate at every step costs K
refinements per removal.  We rank candidates by an exact but cheaper
quantity instead — the error after moving the part's vertices to their
second-best part *and refitting* the receiving parts, computed from
sufficient statistics (an upper bound of the refined cost, since refinement
never increases E) — and refine only the ``candidates`` best-ranked ones,
keeping the one whose refined error is lowest.

The vertex-to-part error matrix ``D[v, k] = Σ_t ||A_t^k x̃_v − y_t^v||²`` is
kept up to date column by column: a removal or a refinement pass touches
few parts, and only their columns are recomputed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from famc.encoder.segmentation.kernels import pair_costs
from famc.encoder.segmentation.stats import PartStats, affine_transforms, group_stats, residual

#: A vertex moves only if its error drops by more than this fraction of its
#: energy: rounding noise of D must not make the refinement oscillate.
_MOVE_TOL = 1e-10


@dataclass
class Motion:
    """The normalised animation the segmentation works on."""

    x: np.ndarray      # (V, 3) frame 1
    y: np.ndarray      # (F, V, 3) all frames
    yflat: np.ndarray  # (V, 3F) trajectories, frame-major
    ynorm: np.ndarray  # (V,) Σ_t ||y_t^v||²

    @property
    def yv(self) -> np.ndarray:
        """(V, F, 3) view of the trajectories."""
        return self.yflat.reshape(self.yflat.shape[0], -1, 3)

    @classmethod
    def from_frames(cls, y: np.ndarray) -> Motion:
        yflat = np.ascontiguousarray(y.transpose(1, 0, 2).reshape(y.shape[1], -1))
        return cls(x=y[0], y=y, yflat=yflat, ynorm=np.einsum("vd,vd->v", yflat, yflat))


@dataclass
class Partition:
    """A K-part partition with its statistics, residuals and error matrix."""

    labels: np.ndarray       # (V,) in [0, K)
    stats: PartStats         # K parts
    errors: np.ndarray       # (K,) residual of each part
    D: np.ndarray            # (V, K) error of every vertex under every part's motion

    @property
    def num_parts(self) -> int:
        return self.errors.shape[0]

    @property
    def error(self) -> float:
        return float(self.errors.sum())


def error_columns(motion: Motion, stats: PartStats) -> np.ndarray:
    """``D[:, k]`` for the parts of ``stats``: ``||y||² − 2 y·(A x̃) + x̃ᵀ G x̃``.

    With ``G = Σ_t A_tᵀ A_t`` and the cross term as one (V, 3F) @ (3F, 4K)
    product, the cost is one BLAS pass over the trajectories.
    """
    A = affine_transforms(stats)                               # (K, F, 3, 4)
    K = A.shape[0]
    xt = np.concatenate([motion.x, np.ones((motion.x.shape[0], 1))], axis=1)
    flat = A.reshape(K, -1, 4)                                 # (K, 3F, 4)
    # One pass over the trajectories for all 4K columns.
    R = (motion.yflat @ flat.transpose(1, 0, 2).reshape(flat.shape[1], 4 * K)).reshape(-1, K, 4)
    cross = np.einsum("vkj,vj->vk", R, xt)
    G = np.matmul(flat.transpose(0, 2, 1), flat)               # (K, 4, 4)
    quad = np.einsum("vi,kij,vj->vk", xt, G, xt, optimize=True)
    return np.maximum(motion.ynorm[:, None] - 2.0 * cross + quad, 0.0)


def build_partition(motion: Motion, labels: np.ndarray) -> Partition:
    """Statistics, residuals and error matrix of the partition ``labels``."""
    labels = _compact(labels)
    K = int(labels.max()) + 1 if labels.size else 0
    stats = group_stats(motion.x, motion.y, labels, K, yv=motion.yv)
    return Partition(labels, stats, residual(stats), error_columns(motion, stats))


def canonical_order(part: Partition) -> Partition:
    """The same partition with parts numbered in order of their first vertex."""
    first = np.full(part.num_parts, part.labels.size, dtype=np.int64)
    np.minimum.at(first, part.labels, np.arange(part.labels.size))
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return Partition(rank[part.labels], part.stats.take(order), part.errors[order],
                     part.D[:, order])


def _compact(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered onto [0, K) in order of each part's first vertex."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.ravel()]


def _refit(motion: Motion, part: Partition, touched: np.ndarray) -> Partition:
    """Recompute statistics, residuals and D columns of the parts ``touched``;
    drop parts left empty."""
    sel = np.isin(part.labels, touched)
    remap = np.full(part.num_parts, -1, dtype=np.int64)
    remap[touched] = np.arange(touched.size)
    st = group_stats(motion.x[sel], None, remap[part.labels[sel]], touched.size,
                     yv=motion.yv[sel])
    part.stats.put(touched, st)
    part.errors[touched] = residual(st)
    part.D[:, touched] = error_columns(motion, st)
    empty = touched[st.n == 0]
    if empty.size:
        keep = np.setdiff1d(np.arange(part.num_parts), empty)
        newid = np.full(part.num_parts, -1, dtype=np.int64)
        newid[keep] = np.arange(keep.size)
        part = Partition(newid[part.labels], part.stats.take(keep), part.errors[keep],
                         np.ascontiguousarray(part.D[:, keep]))
    return part


def refine(motion: Motion, part: Partition, max_iter: int) -> Partition:
    """Alternate reassignment (k_0 = argmin_k D[v, k]) and refitting (eq. 2).

    Stops when no vertex moves or after ``max_iter`` passes.  Each pass
    lowers E(Π) or leaves it unchanged: reassignment lowers the error for
    fixed transforms, refitting lowers it for the fixed partition.
    """
    for _ in range(max_iter):
        V = part.labels.size
        best = np.argmin(part.D, axis=1)
        cur = part.D[np.arange(V), part.labels]
        gain = cur - part.D[np.arange(V), best]
        moved = (best != part.labels) & (gain > _MOVE_TOL * motion.ynorm)
        if not moved.any():
            break
        touched = np.union1d(part.labels[moved], best[moved])
        part.labels = np.where(moved, best, part.labels)
        part = _refit(motion, part, touched)
    return part


def removal_bounds(motion: Motion, part: Partition) -> tuple[np.ndarray, np.ndarray]:
    """For every part k, E(Π) after moving its vertices to their best other part
    and refitting the parts that receive them; and each vertex's destination.

    Exact least squares from statistics (no refinement), hence an upper bound
    of the refined cost of removing k.
    """
    K, V = part.num_parts, part.labels.size
    D = part.D.copy()
    D[np.arange(V), part.labels] = np.inf
    dest = np.argmin(D, axis=1)
    pair = part.labels * K + dest
    keys, group = np.unique(pair, return_inverse=True)
    group = group.ravel()
    gst = group_stats(motion.x, motion.y, group, keys.size, yv=motion.yv)
    owner, target = keys // K, keys % K
    both = [np.concatenate([a, b]) for a, b in zip(_arrays(part.stats), _arrays(gst))]
    merged, _ = pair_costs(*both, target, K + np.arange(keys.size))
    gained = merged - part.errors[target]
    bound = part.error - part.errors + np.bincount(owner, gained, minlength=K)
    return bound, dest


def _arrays(st: PartStats) -> tuple[np.ndarray, ...]:
    return st.n, st.m, st.mu, st.M, st.N, st.s


def _without(motion: Motion, part: Partition, k: int, dest: np.ndarray,
             max_iter: int) -> Partition:
    """The partition with part ``k`` removed (vertices to ``dest``) and refined."""
    members = part.labels == k
    labels = np.where(members, dest, part.labels)
    touched = np.unique(dest[members])
    keep = np.delete(np.arange(part.num_parts), k)
    newid = np.full(part.num_parts, -1, dtype=np.int64)
    newid[keep] = np.arange(keep.size)
    trial = Partition(newid[labels], part.stats.take(keep), part.errors[keep].copy(),
                      np.ascontiguousarray(part.D[:, keep]))
    trial = _refit(motion, trial, newid[touched])
    return refine(motion, trial, max_iter)


def remove_parts(motion: Motion, part: Partition, budget: float, *, max_iter: int = 10,
                 candidates: int = 1) -> Partition:
    """Remove parts while the refined E(Π) stays within ``budget`` (module docstring)."""
    part = refine(motion, part, max_iter)
    while part.num_parts > 1:
        bound, dest = removal_bounds(motion, part)
        best: Partition | None = None
        for k in np.argsort(bound, kind="stable")[:candidates].tolist():
            trial = _without(motion, part, k, dest, max_iter)
            if trial.error <= budget and (best is None or trial.error < best.error):
                best = trial
        if best is None:
            break
        part = best
    return part
