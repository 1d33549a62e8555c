"""The partition the part removal works on: statistics, residuals, the vertex ×
part error matrix and the quantity removals are ranked by (paper §3, end).

The error matrix is ``D[v, k] = Σ_t ||A_t^k x̃_v − y_t^v||²``, the error of
vertex v under part k's motion.  A part's *removal gain*
(:func:`removal_gains`) is what E(Π) becomes when its vertices go to their
best other part and the receiving parts are refitted — exact least squares
from sufficient statistics, an upper bound of the refined cost of the
removal, since refinement never increases E.  :mod:`.removal` runs the
removal itself.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from famc.encoder.parallel import block_runner, vertex_blocks
from famc.encoder.segmentation.accumulate import group_sums_at
from famc.encoder.segmentation.kernels import pair_costs
from famc.encoder.segmentation.table_kernels import error_rows_direct
from famc.encoder.segmentation.stats import PartStats, affine_transforms, residual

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

    @cached_property
    def yt(self) -> np.ndarray:
        """(F, 3, V) the trajectories coordinate-major, for :func:`few_error_rows`'s lanes
        (made once, at the first refit: one more copy of the frames, 8 bytes a coordinate)."""
        return np.ascontiguousarray(self.y.transpose(0, 2, 1))

    @classmethod
    def from_frames(cls, y: np.ndarray) -> Motion:
        yflat = np.ascontiguousarray(y.transpose(1, 0, 2).reshape(y.shape[1], -1))
        return cls(x=y[0], y=y, yflat=yflat, ynorm=np.einsum("vd,vd->v", yflat, yflat))


@dataclass
class Partition:
    """A K-part partition with its statistics, residuals and error matrix.

    The error matrix is stored part-major, ``DT[k, v] = D[v, k]``.  It may
    have more than K rows: part k's is ``DT[rows[k]]``, the rows of removed
    parts are +inf and left in place — the part removal masks a part instead
    of copying the matrix, and renumbering the parts permutes ``rows`` only.
    """

    labels: np.ndarray       # (V,) in [0, K)
    stats: PartStats         # K parts
    errors: np.ndarray       # (K,) residual of each part
    DT: np.ndarray           # (≥ K, V) error of every vertex under every part's motion
    rows: np.ndarray | None = None   # (K,) row of each part in DT; None: 0..K-1

    @property
    def num_parts(self) -> int:
        return self.errors.shape[0]

    @property
    def error(self) -> float:
        return float(self.errors.sum())

    @property
    def table_rows(self) -> np.ndarray:
        """(K,) the row of every part in ``DT``."""
        return np.arange(self.num_parts) if self.rows is None else self.rows


#: Below this many frames :func:`error_rows` makes one product of
#: (V, 12F + 16) features instead (measured: the (V, 4K) intermediate of the
#: other form is 2-5x faster at 48-400 frames, 3-6x slower at 5).
THIN_FRAMES = 16
#: Entries of the (V, 4·parts) product one call of :func:`error_rows` makes
#: at most; beyond it the columns are computed in blocks of parts.
_BLOCK_ENTRIES = 1 << 23


def error_rows(motion: Motion, stats: PartStats) -> np.ndarray:
    """(K, V) ``DT[k]`` for the parts of ``stats``, many at a time.

    BLAS products (in blocks of parts for large V·K); over few frames the
    (V, 3F) @ (3F, 4K) product is too thin to pay for its (V, 4K) result, and
    :func:`_thin_error_rows` is faster.
    """
    K, V = len(stats), motion.x.shape[0]
    if motion.y.shape[0] < THIN_FRAMES:
        return _thin_error_rows(motion, stats)
    step = max(16, _BLOCK_ENTRIES // max(1, 4 * V))
    out = np.empty((K, V))
    for lo in range(0, K, step):
        out[lo:lo + step] = _error_block(motion, stats.take(slice(lo, lo + step))).T
    return out


def _error_block(motion: Motion, stats: PartStats) -> np.ndarray:
    """``||y||² − 2 y·(A x̃) + x̃ᵀ G x̃`` for the parts of ``stats``.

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


def _thin_error_rows(motion: Motion, stats: PartStats) -> np.ndarray:
    """(K, V) ``||y||² − 2 ⟨y ⊗ x̃, A⟩ + ⟨x̃ ⊗ x̃, G⟩`` as one (K, 12F+16) @ (12F+16, V) product."""
    A = affine_transforms(stats)                               # (K, F, 3, 4)
    K, V = A.shape[0], motion.x.shape[0]
    xt = np.concatenate([motion.x, np.ones((V, 1))], axis=1)
    flat = A.reshape(K, -1, 4)
    G = np.matmul(flat.transpose(0, 2, 1), flat).reshape(K, 16)
    left = np.concatenate([-2.0 * A.reshape(K, -1), G], axis=1)
    right = np.concatenate([(motion.yv[..., None] * xt[:, None, None, :]).reshape(V, -1),
                            (xt[:, :, None] * xt[:, None, :]).reshape(V, 16)], axis=1)
    out = left @ right.T
    out += motion.ynorm[None]
    return np.maximum(out, 0.0, out=out)


def few_error_rows(motion: Motion, stats: PartStats) -> np.ndarray:
    """(K, V) ``DT[k]`` for a few parts (a refit): one compiled pass over the vertices
    (ranges of vertices in threads with ``--jobs``: each column is its vertex's alone)."""
    A = affine_transforms(stats)
    V, F = motion.yv.shape[:2]
    x, yt = motion.x, motion.yt          # made here, before any thread reads it
    blocks = vertex_blocks(V, work=A.shape[0] * V * F)
    if len(blocks) == 1:
        return error_rows_direct(x, yt, A, 0, V)
    with block_runner(blocks) as run:
        return np.concatenate(run(lambda b: error_rows_direct(x, yt, A, b.start, b.stop)), axis=1)


def part_stats(motion: Motion, rows: np.ndarray | None, labels: np.ndarray, num: int) -> PartStats:
    """``group_stats`` of the vertices ``rows`` (increasing ids; None: every vertex) in the
    parts ``labels`` (one per row, in [0, num)), the parts split in ranges of consecutive
    ids, one per ``--jobs`` thread.

    The split is by parts, not vertices: each part's sums still run over its own
    vertices in index order, in one thread, so they are the same floats as the serial
    ones (the ranges only balance the vertices).  The kernel releases the GIL.
    """
    F = motion.yv.shape[1]
    rows = np.arange(labels.size) if rows is None else rows
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    blocks = vertex_blocks(labels.size, work=labels.size * F * 24)
    ranges = _part_ranges(labels, num, len(blocks)) if len(blocks) > 1 else [slice(0, num)]
    if len(ranges) == 1:
        return PartStats(*group_sums_at(motion.x, motion.yv, rows, labels, int(num)))

    def sums(parts: slice) -> tuple[np.ndarray, ...]:
        keep = (labels >= parts.start) & (labels < parts.stop)
        return group_sums_at(motion.x, motion.yv, rows[keep], labels[keep] - parts.start,
                             parts.stop - parts.start)
    with block_runner(ranges) as run:
        found = run(sums)
    return PartStats(*(np.concatenate(a) for a in zip(*found)))


def _part_ranges(labels: np.ndarray, num: int, n: int) -> list[slice]:
    """Up to ``n`` ranges of consecutive part ids covering [0, num), each with about
    1/n of the vertices ``labels`` (a part is never split)."""
    below = np.cumsum(np.bincount(labels, minlength=num))
    cuts = np.searchsorted(below, below[-1] * np.arange(1, n) / n, side="left") + 1
    edges = np.unique(np.concatenate([[0], np.minimum(cuts, num), [num]]))
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def build_partition(motion: Motion, labels: np.ndarray) -> Partition:
    """Statistics, residuals and error matrix of the partition ``labels``."""
    labels = _compact(labels)
    K = int(labels.max()) + 1 if labels.size else 0
    stats = part_stats(motion, None, labels, K)
    return Partition(labels, stats, residual(stats), error_rows(motion, stats))


def canonical_order(part: Partition) -> Partition:
    """The same partition with parts numbered in order of their first vertex
    (``DT`` is shared: only the parts' row numbers are permuted)."""
    first = np.full(part.num_parts, part.labels.size, dtype=np.int64)
    np.minimum.at(first, part.labels, np.arange(part.labels.size))
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return Partition(rank[part.labels], part.stats.take(order), part.errors[order],
                     part.DT, part.table_rows[order])


def _compact(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered onto [0, K) in order of each part's first vertex."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.ravel()]


def removal_gains(motion: Motion, labels: np.ndarray, dest: np.ndarray, stats: PartStats,
                  errors: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """For each of ``parts`` (sorted ids), the growth of E(Π) − err(part) when its
    vertices v go to ``dest[v]`` and the receiving parts are refitted.

    Removing part k changes E(Π) to ``E − err_k + gains[k]``.  Only the
    vertices of ``parts`` are read, so a caller can refresh the parts whose
    inputs changed; each part's value is the same float whatever the other
    parts asked for (each group's sums run over its vertices in index order,
    each part's sum over its receivers in index order).
    """
    sel = np.flatnonzero(np.isin(labels, parts))
    K = np.int64(len(stats))
    keys, group = np.unique(labels[sel] * K + dest[sel], return_inverse=True)
    gst = part_stats(motion, sel, group.ravel(), keys.size)
    owner, target = keys // K, keys % K
    receivers, local = np.unique(target, return_inverse=True)
    both = [np.concatenate([a, b]) for a, b in zip(_arrays(stats.take(receivers)), _arrays(gst))]
    merged, _ = pair_costs(*both, local.ravel(), receivers.size + np.arange(keys.size))
    gained = merged - errors[target]
    return np.bincount(np.searchsorted(parts, owner), gained, minlength=parts.size)


def _arrays(st: PartStats) -> tuple[np.ndarray, ...]:
    return st.n, st.m, st.mu, st.M, st.N, st.s
