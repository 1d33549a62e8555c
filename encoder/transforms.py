"""Per-part affine transforms of a segment: least-squares fit, quantiser and prediction modes (non-normative).

The decoder maps a first-frame vertex of part k to ``p = L (q1 - c_k) + T`` in
grid units (docs/transforms.md, 7.4.2; prediction in
:func:`famc.bitstream.process.predict`, clause 8.3).  The encoder fits ``L`` and
``T`` per part and frame by least squares over the part's vertices (paper
eq. 2, with the first frame's *decoded* integer grid ``q1`` as the input, as the
decoder has it), then rounds them to ``tq`` with ``bl`` / ``bt`` fractional bits.

The fit uses sufficient statistics (BRIEF §3): with ``x = q1 - c_k`` and
``h = (x, 1)``, ``M_k = Σ h hᵀ`` (4×4) and ``N_tk = Σ y_t hᵀ`` (3×4), so that
``[L T] = N_tk M_k⁻¹``.  Parts with fewer than 4 points or flat ones make
``M_k`` singular; the fit is then ridge-regularised towards the identity,
``min Σ ||L x + T − y||² + λ ||L − I||²``, whose normal equations are
``[L T] (M_k + λ D) = N_tk + λ [I 0]`` with ``D = diag(1, 1, 1, 0)``: the
undetermined directions of ``L`` stay at the identity (which also codes
cheaply along time), the determined ones are fitted.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from famc.bitstream import transform_kernels as tk
from famc.bitstream.limits import MAX_LINEAR_BITS, MAX_TRANSLATION_BITS
from famc.bitstream.transform_coding import transform_limits
from famc.encoder.errors import InputError, OptionError

__all__ = ["fit_part_transforms", "refit_for_skinning", "quantise_transforms",
           "dequantise_transforms", "choose_modes", "transform_residuals",
           "predict_frame", "ENTRY_CLASS", "RIDGE", "LINEAR_LIMIT", "REFIT_PRIOR"]

#: Relative ridge λ / (trace of the part's centred second moment + n): small enough
#: that a well-conditioned part's fit is unchanged to ~1e-9, large enough to make
#: every M_k + λD invertible in float64.
RIDGE = 1e-9
#: Largest |entry| of a fitted L: the coded range is |L| < 8 (7.4.3.4), with room for rounding.
LINEAR_LIMIT = 7.9
#: Weight of the pull of :func:`refit_for_skinning` towards the per-part fit, relative to
#: each unknown's own curvature: keeps weakly determined parts where the per-part fit had them
#: (0.1 and 0.01 measured alike, docs/codec.md).
REFIT_PRIOR = 0.01
#: Frames per chunk of the statistics (bounds the temporary (V, chunk*3) arrays).
_CHUNK_VALUES = 1 << 22


def _check(frames_grid: np.ndarray, q1: np.ndarray, labels: np.ndarray, K: int,
           centroids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    y = np.asarray(frames_grid, dtype=np.float64)
    q1 = np.asarray(q1)
    labels = np.asarray(labels)
    c = np.asarray(centroids)
    if y.ndim != 3 or y.shape[2] != 3:
        raise InputError(f"frames_grid must be (N, V, 3), got shape {y.shape}")
    V = y.shape[1]
    if q1.shape != (V, 3):
        raise InputError(f"q1 must be ({V}, 3) like the frames, got {q1.shape}")
    if labels.shape != (V,) or labels.dtype.kind not in "iu":
        raise InputError(f"labels must be ({V},) integers, got {labels.shape} {labels.dtype}")
    if K < 1 or (V and (labels.min() < 0 or labels.max() >= K)):
        raise InputError(f"labels must lie in [0, {K}) with K >= 1")
    if c.shape != (K, 3):
        raise InputError(f"centroids must be ({K}, 3), got {c.shape}")
    if not np.isfinite(y).all():
        raise InputError("frames_grid holds NaN or infinite positions")
    return y, q1.astype(np.float64), labels.astype(np.int64), c.astype(np.float64)


def fit_part_transforms(frames_grid: np.ndarray, q1: np.ndarray, labels: np.ndarray, K: int,
                        centroids: np.ndarray) -> np.ndarray:
    """Least-squares ``p = L (q1 - c_k) + T`` per part and frame (paper eq. 2), (N, K, 12) float64.

    ``frames_grid`` (N, V, 3) are the target positions in grid units, ``q1`` (V, 3)
    the decoded first-frame grid, ``labels`` (V,) the parts, ``centroids`` (K, 3)
    the normative ``c_k`` (:func:`famc.bitstream.process.part_centroids`).  Each
    row holds the 9 entries of ``L`` row-major, then ``T``.  A part without a
    vertex gets the identity motion ``L = I``, ``T = c_k``.
    """
    from famc.encoder.framesource import is_source
    if is_source(frames_grid):      # every frame is its own fit: block by block
        return np.concatenate([fit_part_transforms(block, q1, labels, K, centroids)
                               for _, _, block in frames_grid.blocks()])
    y, q1f, labels, c = _check(frames_grid, q1, labels, K, centroids)
    N, V, _ = y.shape
    h = np.empty((V, 4))
    h[:, :3] = q1f - c[labels]
    h[:, 3] = 1.0
    onehot = sparse.csr_matrix((np.ones(V), (labels, np.arange(V))), shape=(K, V))
    # M_k = Σ h hᵀ per part: (K, 16) by one sparse product.
    M = (onehot @ (h[:, :, None] * h[:, None, :]).reshape(V, 16)).reshape(K, 4, 4)
    D = np.diag([1.0, 1.0, 1.0, 0.0])
    lam = RIDGE * (np.trace(M[:, :3, :3], axis1=1, axis2=2) + M[:, 3, 3]) + 1e-30
    Mreg = M + lam[:, None, None] * D
    empty = M[:, 3, 3] == 0
    Mreg[empty] = np.eye(4)
    Minv = np.linalg.inv(Mreg)                                        # (K, 4, 4)
    prior = np.zeros((K, 3, 4))
    prior[:, :, :3] = lam[:, None, None] * np.eye(3)
    out = np.empty((N, K, 12))
    step = max(1, _CHUNK_VALUES // max(3 * V, 1))
    yt = y.transpose(1, 0, 2)                                         # (V, N, 3)
    for n0 in range(0, N, step):
        n1 = min(N, n0 + step)
        chunk = yt[:, n0:n1].reshape(V, -1)                           # (V, n*3)
        # N_tk[i, j] = Σ_v y_t[v, i] h[v, j]: one sparse product per column j of h.
        Nt = np.stack([onehot @ (chunk * h[:, j:j + 1]) for j in range(4)], axis=-1)
        Nt = Nt.reshape(K, n1 - n0, 3, 4).transpose(1, 0, 2, 3) + prior[None]
        A = Nt @ Minv[None]                                           # (n, K, 3, 4)
        _limit_linear(A, Nt - prior[None], M, lam)
        out[n0:n1, :, :9] = A[..., :3].reshape(n1 - n0, K, 9)
        out[n0:n1, :, 9:] = A[..., 3]
    if empty.any():
        out[:, empty, :9] = np.eye(3).reshape(9)
        out[:, empty, 9:] = c[empty]
    return out


def _limit_linear(A: np.ndarray, Nt: np.ndarray, M: np.ndarray, lam: np.ndarray) -> None:
    """Refit, in place, the (frame, part) pairs whose ``L`` leaves ``|entry| <= LINEAR_LIMIT``.

    The coded range of a linear entry is |L| < 8 (7.4.3.4); a thin part stretched
    along its thin direction can fit beyond it, and clipping one entry would move
    the part's far vertices by a lot.  Instead the ridge towards the identity is
    raised, on a geometric ladder of λ, to the smallest value whose fit is in range
    (an approximation of the range-constrained least squares; T is refitted with it).
    """
    bad = np.argwhere(np.abs(A[..., :3]).max(axis=(2, 3)) > LINEAR_LIMIT)
    if bad.size == 0:
        return
    n, k = bad[:, 0], bad[:, 1]
    D = np.diag([1.0, 1.0, 1.0, 0.0])
    scale = np.trace(M[k, :3, :3], axis1=1, axis2=2) + M[k, 3, 3]          # (m,)
    ladder = np.logspace(-8, 4, 49)                                        # λ / scale
    lams = scale[:, None] * ladder[None, :] + lam[k][:, None]             # (m, L)
    Ms = M[k][:, None] + lams[..., None, None] * D                        # (m, L, 4, 4)
    prior = np.zeros(lams.shape + (3, 4))
    prior[..., :3] = lams[..., None, None] * np.eye(3)
    sol = np.linalg.solve(Ms.transpose(0, 1, 3, 2),
                          (Nt[n, k][:, None] + prior).transpose(0, 1, 3, 2)).transpose(0, 1, 3, 2)
    ok = np.abs(sol[..., :3]).max(axis=(2, 3)) <= LINEAR_LIMIT
    ok[:, -1] = True                   # λ = 1e4 · scale: L is the identity to 1e-4
    first = ok.argmax(axis=1)
    A[n, k] = sol[np.arange(len(n)), first]
    np.clip(A[n, k, :, :3], -LINEAR_LIMIT, LINEAR_LIMIT, out=A[n, k, :, :3])


def _skinning_design(q1: np.ndarray, centroids: np.ndarray, influences: np.ndarray,
                     weights: np.ndarray, weight_bits: int) -> sparse.csr_matrix:
    """Φ (V, 4K): the skinned prediction of 8.4 as a linear map of every part's ``[L_i | T_i]`` row.

    ``p_v,i = Σ_k w_vk (L_k,i · (q1_v − c_k) + T_k,i)``, so row v holds
    ``w_vk (q1_v − c_k, 1)`` in the four columns of part k.
    """
    inf = np.asarray(influences, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64) / float(1 << weight_bits)
    V, K = inf.shape[0], centroids.shape[0]
    used = inf >= 0
    v = np.nonzero(used)[0]
    k = inf[used]
    h = np.empty((v.size, 4))
    h[:, :3] = np.asarray(q1, dtype=np.float64)[v] - np.asarray(centroids, dtype=np.float64)[k]
    h[:, 3] = 1.0
    vals = (w[used][:, None] * h).ravel()
    cols = (4 * k[:, None] + np.arange(4)[None]).ravel()
    return sparse.csr_matrix((vals, (np.repeat(v, 4), cols)), shape=(V, 4 * K))


def refit_for_skinning(frames_grid: np.ndarray, q1: np.ndarray, centroids: np.ndarray,
                       influences: np.ndarray, weights: np.ndarray, weight_bits: int,
                       A0: np.ndarray, prior: float = REFIT_PRIOR) -> np.ndarray:
    """Transforms (N, K, 12) refitted jointly so that the *skinned* prediction fits the frames.

    The per-part fit (paper eq. 2) makes each part's transform right for its own
    vertices; the decoder blends them with the weights (eq. 6), so after the
    weights are known the least-squares transforms of the blend,
    ``min Σ_v ||Σ_k w_vk A_k h_vk − y_v||² + prior · Σ d_j (θ_j − θ0_j)²``,
    predict better (the residual is what remains to code).  The normal matrix
    ``G = ΦᵀΦ`` is shared by every frame and coordinate: one factorisation.
    ``d = diag(G)``: the pull towards ``A0`` scales with each unknown's support,
    and undetermined unknowns (no vertex) stay at ``A0``.  A (frame, part)
    whose refit leaves ``|L| ≤ LINEAR_LIMIT`` keeps ``A0``.
    """
    from famc.encoder.framesource import as_source
    y = as_source(frames_grid)
    A0 = np.asarray(A0, dtype=np.float64)
    N, V, _ = y.shape
    K = A0.shape[1]
    phi = _skinning_design(q1, centroids, influences, weights, weight_bits)
    G = (phi.T @ phi).tocsc()
    d = G.diagonal().copy()
    reg = (prior + RIDGE) * d
    reg[d <= 0.0] = 1.0                # unknowns of parts without a vertex: exactly A0
    theta0 = np.concatenate([A0[..., :9].reshape(N, K, 3, 3), A0[..., 9:, None]], axis=3)
    theta0 = theta0.transpose(1, 3, 0, 2).reshape(4 * K, N * 3)           # column (n, i)
    rhs = np.empty((4 * K, N * 3))
    for a, b, block in y.blocks():     # each column (frame, coordinate) is its own product
        rhs[:, 3 * a:3 * b] = phi.T @ block.transpose(1, 0, 2).reshape(V, (b - a) * 3)
    rhs += reg[:, None] * theta0
    theta = _solve_normal(G, reg, rhs)
    theta = theta.reshape(K, 4, N, 3).transpose(2, 0, 3, 1)                # (N, K, i, j)
    out = np.empty_like(A0)
    out[..., :9] = theta[..., :3].reshape(N, K, 9)
    out[..., 9:] = theta[..., 3]
    bad = np.abs(out[..., :9]).max(axis=2) > LINEAR_LIMIT
    out[bad] = A0[bad]
    return out


#: Above this many unknowns (4 per part) :func:`refit_for_skinning` factors
#: its normal matrix sparse: a dense Cholesky is O(K³) (a soup of 1400 parts:
#: 5 s), while G only couples parts that share a vertex.
SPARSE_UNKNOWNS = 2048


def _solve_normal(G: sparse.csc_matrix, reg: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``(G + diag(reg))⁻¹ rhs``: dense Cholesky up to :data:`SPARSE_UNKNOWNS`, sparse LU beyond."""
    if G.shape[0] <= SPARSE_UNKNOWNS:
        from scipy.linalg import cho_factor, cho_solve
        return cho_solve(cho_factor(G.toarray() + np.diag(reg)), rhs)
    from scipy.sparse.linalg import splu
    return splu((G + sparse.diags(reg)).tocsc()).solve(rhs)


def quantise_transforms(A_float: np.ndarray, bl: int, bt: int) -> np.ndarray:
    """``tq``: linear entries × 2^bl, translations × 2^bt, rounded half away from zero
    and clipped to the legal ranges (|linear| < 2^(bl+3), |translation| < 2^(20+bt))."""
    if not (0 <= bl <= MAX_LINEAR_BITS and 0 <= bt <= MAX_TRANSLATION_BITS):
        raise OptionError(f"transform_linear_bits must be 0..{MAX_LINEAR_BITS} and "
                          f"transform_translation_bits 0..{MAX_TRANSLATION_BITS} (got {bl}, {bt})")
    lin_max, tr_max = transform_limits(bl, bt)
    A = np.asarray(A_float, dtype=np.float64)
    if A.ndim < 1 or A.shape[-1] != 12:
        raise InputError(f"transforms must have 12 entries in the last axis, got shape {A.shape}")
    if not np.isfinite(A).all():
        raise InputError("transforms hold NaN or infinite values")
    scaled = np.empty_like(A)
    scaled[..., :9] = A[..., :9] * float(1 << bl)
    scaled[..., 9:] = A[..., 9:] * float(1 << bt)
    q = np.sign(scaled) * np.floor(np.abs(scaled) + 0.5)
    q[..., :9] = np.clip(q[..., :9], -lin_max, lin_max)
    q[..., 9:] = np.clip(q[..., 9:], -tr_max, tr_max)
    return q.astype(np.int64)


def dequantise_transforms(tq: np.ndarray, bl: int, bt: int) -> np.ndarray:
    """The real-valued transforms ``tq`` stands for (for measurements), float64."""
    A = np.asarray(tq, dtype=np.float64).copy()
    A[..., :9] /= float(1 << bl)
    A[..., 9:] /= float(1 << bt)
    return A


# ---- prediction modes along time (7.4.3.2): the encoder chooses them, the stream codes them ----

#: Parameter class of each of the 12 entries (7.4.3.1): diagonal 0, off-diagonal 1, translation 2.
ENTRY_CLASS = np.array([0, 1, 1, 1, 0, 1, 1, 1, 0, 2, 2, 2], dtype=np.int64)


def _extrapolate(x1: np.ndarray, x2: np.ndarray, m: np.ndarray) -> np.ndarray:
    """7.4.3.2 for n >= 2: ``x1 + (m · (x1 − x2)) >> 1`` (int64, ``>>`` rounding towards −∞)."""
    return x1 + ((m * (x1 - x2)) >> 1)


def _temporal_frame(tq: np.ndarray, n: int, ident: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """7.4.3.2: the (K, 12) temporal prediction ``tpred`` of frame ``n`` from ``tq[:n]``."""
    if n == 0:
        return np.asarray(ident, dtype=np.int64).copy()
    x1 = np.asarray(tq[n - 1], dtype=np.int64)
    if n == 1:
        return x1.copy()
    return _extrapolate(x1, np.asarray(tq[n - 2], dtype=np.int64),
                        np.asarray(modes, dtype=np.int64)[ENTRY_CLASS])


def _add_parent_innovation(pred: np.ndarray, x: np.ndarray, parent: np.ndarray | None,
                           weights: np.ndarray | None) -> np.ndarray:
    """7.4.3.2: ``pred + (w · (x[.., p, e] − pred[.., p, e])) >> 1`` on the parts with a parent
    (``pred`` is the temporal prediction, ``x`` the values, both (..., K, 12))."""
    if weights is None or parent is None or not np.any(weights):
        return pred
    parent = np.asarray(parent, dtype=np.int64)
    has = np.flatnonzero(parent >= 0)
    w = np.asarray(weights, dtype=np.int64)[ENTRY_CLASS]
    innovation = x[..., parent[has], :] - pred[..., parent[has], :]
    out = pred.copy()
    out[..., has, :] += (w * innovation) >> 1
    return out


def predict_frame(tq: np.ndarray, n: int, ident: np.ndarray, modes: np.ndarray,
                  parent: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
    """7.4.3.2: the (K, 12) int64 prediction of frame ``n`` from the decoded frames ``tq[:n]`` and,
    with ``parent_innovation_weight`` ``weights`` (3,) and the part tree ``parent``, the parents'
    values ``tq[n][parent[k]]`` (decoded before part k).

    The same values as the walk's ``full_prediction`` (numpy; the tests build streams frame by
    frame with it: the parts of frame n in order, each part's parent first).
    """
    return _add_parent_innovation(_temporal_frame(tq, n, ident, modes), np.asarray(tq[n], dtype=np.int64),
                                  parent, weights)


def transform_residuals(tq: np.ndarray, ident: np.ndarray, modes: np.ndarray,
                        parent: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
    """7.4.3.2: the residual ``r`` of every value of ``tq`` (N, K, 12) under the per-class ``modes``
    and parent innovation ``weights`` (None: 0).

    ``tq − predict_frame(tq, n, ...)`` for every n at once (numpy).
    """
    tq = np.asarray(tq, dtype=np.int64)
    pred = np.empty_like(tq)
    pred[0] = ident
    if tq.shape[0] > 1:
        pred[1] = tq[0]
    if tq.shape[0] > 2:
        pred[2:] = _extrapolate(tq[1:-1], tq[:-2], np.asarray(modes, dtype=np.int64)[ENTRY_CLASS])
    return tq - _add_parent_innovation(pred, tq, parent, weights)


def choose_modes(tq: np.ndarray, ident: np.ndarray) -> np.ndarray:
    """``transform_pred_mode`` (3,) for the segment's ``tq`` (N, K, 12): per parameter class the
    mode (7.4.3.2) of least ``Σ log2(1 + |r|)``, a proxy of the residuals' rate."""
    entries = [np.flatnonzero(ENTRY_CLASS == c) for c in range(tk.NUM_CLASSES)]
    cost = np.empty((tk.NUM_CLASSES, tk.MAX_MODE + 1))
    for mode in range(tk.MAX_MODE + 1):
        r = np.abs(transform_residuals(tq, ident, np.full(3, mode))).astype(np.float64)
        for c, cols in enumerate(entries):
            cost[c, mode] = np.log2(1.0 + r[..., cols]).sum()
    return np.argmin(cost, axis=1).astype(np.int64)
