"""The skinning model of the encoder (paper §4.1, eqs. 6–8).

The prediction of vertex v at frame t is a blend of the part motions,
``X̂_t^v = Σ_k ω_k^v A_t^k X_1^v`` (eq. 6), with ``ω_k^v = 0`` outside the
influence set θ(v) (eq. 8).  Here θ(v) is stored padded, as ``indices``
(V, L) with the vertex's own part in column 0 and ``valid`` (V, L) marking
real entries; padding repeats the own part and always carries weight 0, so
:func:`predict` needs no mask.  The least-squares fit of eq. 7 lives in
:mod:`famc.encoder.skinning_fit`; this module builds θ(v), predicts, measures
and sparsifies.  Non-normative: the decoder's fixed-point prediction is in
``famc.bitstream``; :func:`predict` takes already dequantised transforms
and weights so that the encoder can measure its closed loop.

Units: :func:`prediction_error` is the segmentation's relative RMS error,
``sqrt(mean_{t,v} ||X_t^v − X̂_t^v||²) / diag`` with ``diag`` the first
frame's bounding-box diagonal (docs/skinning.md).
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from famc.encoder import parallel
from famc.encoder.errors import InputError, OptionError
from famc.encoder.skinning_fit import (NormalEquations, applied, check_inputs, fit_weights,
                                       frame_chunks, homogeneous, normal_equations, solve,
                                       weights_from)

__all__ = ["influence_sets", "fit_weights",
           "sparsify", "prune_influences", "predict", "prediction_error", "partition_influences",
           "quantise_weights"]


def _adjacency(faces: np.ndarray, V: int) -> sparse.csr_matrix:
    """Symmetric (V, V) boolean vertex adjacency of the mesh edges, no self loops."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = e[e[:, 0] != e[:, 1]]
    rows, cols = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    A = sparse.csr_matrix((np.ones(rows.size, dtype=bool), (rows, cols)), shape=(V, V))
    A.sum_duplicates()
    return A


def _padded(sets: sparse.csr_matrix, own: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the boolean (V, K) ``sets`` as (V, L) indices, own part first.

    The own part is removed from each row and put in column 0; the other
    parts follow in increasing index; padding repeats the own part.
    """
    sets = sets.tocsr().astype(bool)
    sets.sum_duplicates()
    sets.sort_indices()
    row = np.repeat(np.arange(sets.shape[0]), np.diff(sets.indptr))
    keep = sets.indices != own[row]
    row, col = row[keep], sets.indices[keep]
    counts = np.bincount(row, minlength=sets.shape[0])
    L = 1 + int(counts.max(initial=0))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = 1 + np.arange(row.size) - starts[row]
    indices = np.repeat(own[:, None], L, axis=1)
    valid = np.zeros((own.size, L), dtype=bool)
    valid[:, 0] = True
    indices[row, pos] = col
    valid[row, pos] = True
    return indices, valid


def influence_sets(faces: np.ndarray, labels: np.ndarray, num_parts: int) -> tuple[np.ndarray, np.ndarray]:
    """θ(v) of eq. 8 as padded ``(indices (V, L) int64, valid (V, L) bool)``.

    v's part and every part sharing a mesh edge with it (the part graph: all
    vertices of a part share one set, which is what vertex_influences( ) codes
    candidates from, 7.3.3).  A part that no edge leaves gets the own part only.
    The n-ring reading of "adjacent" was measured worse for the same bits
    (docs/skinning.md, experiments/skinning_readings.py).
    """
    labels = np.asarray(labels)
    faces = np.asarray(faces)
    if faces.size == 0:
        faces = faces.reshape(0, 3).astype(np.int64)
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(f"labels must be a (V,) integer array, got {labels.dtype} {labels.shape}")
    V, K = labels.size, int(num_parts)
    if labels.size and (labels.min() < 0 or labels.max() >= K):
        raise InputError(f"labels must lie in [0, {K - 1}] for {K} parts, "
                         f"found [{labels.min()}, {labels.max()}]")
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise InputError(f"faces must be a (T, 3) integer array, got {faces.dtype} {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= V):
        raise InputError(f"face indices must lie in [0, {V - 1}], found [{faces.min()}, {faces.max()}]")
    labels = labels.astype(np.int64)
    adj = _adjacency(faces.astype(np.int64), V)
    member = sparse.csr_matrix((np.ones(V, dtype=bool), (np.arange(V), labels)), shape=(V, K))
    part_graph = (member.T @ adj @ member).astype(bool)   # (K, K): parts sharing an edge
    return _padded(sparse.csr_matrix(member @ part_graph), labels)


def partition_influences(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-hot ``(indices, valid, weights)``: the partition-only prediction (eq. 1)."""
    labels = np.asarray(labels, dtype=np.int64)
    return labels[:, None], np.ones((labels.size, 1), dtype=bool), np.ones((labels.size, 1))


def predict(transforms: np.ndarray, X1: np.ndarray, indices: np.ndarray,
            weights: np.ndarray) -> np.ndarray:
    """The (F, V, 3) float64 prediction of eq. 6, chunked over frames.

    ``transforms`` (K, F, 3, 4), ``X1`` (V, 3), ``indices`` and ``weights``
    (V, L); all may be dequantised values of the coded ones.
    """
    transforms = np.asarray(transforms, dtype=np.float64)
    X1 = np.asarray(X1, dtype=np.float64)
    indices, weights = np.asarray(indices), np.asarray(weights, dtype=np.float64)
    if transforms.ndim != 4 or transforms.shape[2:] != (3, 4):
        raise InputError(f"transforms must have shape (K, F, 3, 4), got {transforms.shape}")
    V = X1.shape[0]
    if X1.shape != (V, 3) or weights.shape != indices.shape or indices.ndim != 2 \
            or indices.shape[0] != V:
        raise InputError(f"X1 (V, 3), indices and weights (V, L) disagree: {X1.shape}, "
                         f"{indices.shape}, {weights.shape}")
    K, F = transforms.shape[:2]
    if indices.size and (indices.min() < 0 or indices.max() >= K):
        raise InputError(f"influence indices must lie in [0, {K - 1}]")
    xh = homogeneous(X1)
    out = np.empty((F, V, 3))
    for sl in frame_chunks(F, V, indices.shape[1]):
        out[sl] = np.einsum("fvli,vl->fvi", applied(transforms[:, sl], indices, xh), weights)
    return out


def prediction_error(frames: np.ndarray, prediction: np.ndarray) -> float:
    """Relative RMS error ``sqrt(mean ||X − X̂||²) / diag(frame 1)`` (segmentation unit)."""
    frames, prediction = np.asarray(frames, np.float64), np.asarray(prediction, np.float64)
    if frames.shape != prediction.shape or frames.ndim != 3:
        raise InputError(f"frames and prediction must both be (F, V, 3), got {frames.shape} "
                         f"and {prediction.shape}")
    diag = float(np.linalg.norm(frames[0].max(axis=0) - frames[0].min(axis=0)))
    rms = float(np.sqrt(np.mean(np.sum((frames - prediction) ** 2, axis=-1))))
    return rms / diag if diag > 0.0 else rms


def sparsify(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
             influences: tuple[np.ndarray, np.ndarray], max_influences: int, *,
             min_gain: float = 0.0, ridge: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Backward elimination of influences, refitting after every drop.

    At each step every vertex drops the influence (never its own part) whose
    removal raises its eq.-7 residual least, if it has more than
    ``max_influences`` or that rise is below ``min_gain`` (the vertex's own
    relative RMS over the frames, ``(min_gain · diag)² · F`` in squared
    units).  Returns compacted ``(indices, valid, weights)`` with at most
    ``max_influences`` columns, refitted on the kept sets.
    """
    frames, X1, transforms, indices, valid = check_inputs(frames, X1, transforms, influences)
    if max_influences < 1 or min_gain < 0.0:
        raise OptionError(f"max_influences must be >= 1 and min_gain >= 0 "
                          f"(got {max_influences}, {min_gain})")
    F = frames.shape[0]
    diag = float(np.linalg.norm(X1.max(axis=0) - X1.min(axis=0)))
    floor = (min_gain * diag) ** 2 * F
    ne = normal_equations(frames, X1, transforms, indices, valid)
    V, n = valid.shape[0], valid.shape[1] - 1
    # Each vertex's elimination reads its own rows only: blocks of vertices on
    # the --jobs threads give the serial result (eigh: n + 1 masks a round, ≤ n rounds).
    blocks = parallel.vertex_blocks(V, work=V * (n + 1) ** 5)
    with parallel.block_runner(blocks) as run:
        parts = run(lambda vb: _eliminate(NormalEquations(ne.G[vb], ne.b[vb], ne.c[vb]),
                                          valid[vb, 1:], floor, max_influences, ridge))
    active = np.concatenate([a for a, _ in parts])
    alpha = np.concatenate([x for _, x in parts])
    kept = np.concatenate([valid[:, :1], active], axis=1)
    return _compact(indices, kept, weights_from(alpha, kept))


def _eliminate(ne: NormalEquations, valid: np.ndarray, floor: float, max_influences: int,
               ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sparsify`'s backward elimination on the rows of ``ne``: the kept variables
    (V, n) (variable j is influence j + 1, the affine constraint) and their solution."""
    active = valid.copy()
    while True:
        current = _errors(ne, active[:, None, :], ridge)[:, 0]
        n = active.shape[1]
        trial = active[:, None, :] & ~np.eye(n, dtype=bool)[None]
        cost = _errors(ne, trial, ridge) - current[:, None]
        cost = np.where(active, cost, np.inf)
        j = np.argmin(cost, axis=1) if n else np.zeros(active.shape[0], dtype=np.int64)
        best = cost[np.arange(active.shape[0]), j] if n else np.full(active.shape[0], np.inf)
        drop = np.isfinite(best) & ((active.sum(axis=1) + 1 > max_influences) | (best < floor))
        if not drop.any():
            break
        active[np.flatnonzero(drop), j[drop]] = False
    return active, solve(ne.G, ne.b, active, ridge=ridge)


def prune_influences(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
                     influences: tuple[np.ndarray, np.ndarray], keep: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep, per vertex, the ``keep`` candidates that alone lower eq. 7's error most.

    With the affine constraint one extra part j alone lowers the error by
    ``b_j² / G_jj`` (a one-variable least squares), so ranking needs no solve;
    :func:`sparsify` then runs on at most ``keep + 1`` influences instead of
    the whole θ(v), which on 100+ parts is where its time went.
    """
    frames, X1, transforms, indices, valid = check_inputs(frames, X1, transforms, influences)
    if indices.shape[1] - 1 <= keep:
        return indices, valid
    ne = normal_equations(frames, X1, transforms, indices, valid)
    g = np.einsum("vii->vi", ne.G)
    gain = np.where(valid[:, 1:] & (g > 0.0), ne.b ** 2 / np.where(g > 0.0, g, 1.0), -1.0)
    best = np.argsort(-gain, axis=1, kind="stable")[:, :keep]
    kept = np.zeros_like(valid)
    kept[:, 0] = True
    np.put_along_axis(kept[:, 1:], best, np.take_along_axis(valid[:, 1:], best, axis=1), axis=1)
    idx, val, _ = _compact(indices, kept, np.zeros(valid.shape))
    return idx, val


def _errors(ne: NormalEquations, active: np.ndarray, ridge: float) -> np.ndarray:
    """Residuals (V, S) of the solves restricted to each of the S masks ``active`` (V, S, n)."""
    S = active.shape[1]
    G = np.broadcast_to(ne.G[:, None], (ne.G.shape[0], S) + ne.G.shape[1:])
    b = np.broadcast_to(ne.b[:, None], active.shape)
    alpha = solve(G, b, active, ridge=ridge)
    err = ne.c[:, None] - 2.0 * np.einsum("vsn,vsn->vs", b, alpha) \
        + np.einsum("vsn,vsnm,vsm->vs", alpha, G, alpha)
    return np.maximum(err, 0.0)


def _compact(indices: np.ndarray, kept: np.ndarray,
             weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kept influences moved to the front (order preserved), width = the largest count."""
    order = np.argsort(~kept, axis=1, kind="stable")
    L = int(kept.sum(axis=1).max(initial=1))
    take = order[:, :L]
    idx = np.take_along_axis(indices, take, axis=1)
    val = np.take_along_axis(kept, take, axis=1)
    w = np.where(val, np.take_along_axis(weights, take, axis=1), 0.0)
    return np.where(val, idx, indices[:, :1]), val, w


def quantise_weights(weights: np.ndarray, valid: np.ndarray, bits: int) -> np.ndarray:
    """Dequantised weights on the grid ``q / 2^bits`` (an encoder-side model).

    Only the non-own weights are coded (the affine constraint, 8.2.5); the own
    weight is implied, ``1 − Σ_{l>0} ω_l``, so every row still sums to 1
    exactly (dyadic values) and the prediction stays translation-invariant.
    """
    if not 1 <= bits <= 30:
        raise OptionError(f"weight precision must be 1..30 bits, got {bits}")
    scale = float(1 << bits)
    q = np.where(valid, np.round(np.asarray(weights) * scale) / scale, 0.0)
    q[:, 0] = 1.0 - q[:, 1:].sum(axis=1)
    return q
