"""Least-squares skinning weights (paper §4.1, eqs. 6–8): normal equations and solves.

For vertex v with influences ``k_1..k_L`` (θ(v), own part first) let
``P_t^l = A_t^{k_l} X_1^v`` be the position part ``k_l`` predicts.  Eq. 7 is
the linear least-squares problem ``min_α Σ_t ||Σ_l α_l P_t^l − X_t^v||²``;
its normal equations ``G α = b`` with ``G[l, m] = Σ_t P_t^l · P_t^m`` and
``b[l] = Σ_t P_t^l · X_t^v`` are accumulated for all vertices at once,
chunked over frames so that no array larger than :data:`CHUNK_ELEMENTS`
exists (work O(F·V·L²)), then solved as one batched eigen-decomposition
(the pseudo-inverse the paper asks for, also right for rank-deficient
systems: two parts with the same motion, a part that does not move).

With the *affine constraint* ``Σ_l α_l = 1`` the own part's weight is
eliminated, ``α_1 = 1 − Σ_{l>1} α_l``, which leaves the unconstrained problem
``min Σ_t ||Σ_{l>1} α_l (P_t^l − P_t^1) − (X_t^v − P_t^1)||²``.  The
differences are formed *before* the products are summed, so the system
keeps its precision when neighbouring parts move almost alike (the usual
case, where differencing ``G`` afterwards would cancel most digits).
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from famc.encoder import parallel
from famc.encoder.errors import InputError, OptionError

#: Largest number of float64 elements a per-chunk temporary may hold (32 MiB).
CHUNK_ELEMENTS = 1 << 22
#: Singular values of the design below ``RCOND · σ_max`` are dropped by the
#: pseudo-inverse (eigenvalues of ``G`` below ``RCOND² · λ_max``): the normal
#: equations hold ``G`` to ~1e-16 relative, so directions thinner than this
#: carry rounding noise only and would give huge opposing weights.
RCOND = 1e-6


@dataclass
class NormalEquations:
    """Per-vertex normal equations of eq. 7 (see module docstring).

    ``G`` (V, n, n), ``b`` (V, n), ``c`` (V,) the target energy
    ``Σ_t ||r_t||²``; ``n = L − 1`` under the affine constraint (variables are
    the influences after the own part).
    """

    G: np.ndarray
    b: np.ndarray
    c: np.ndarray


def homogeneous(X1: np.ndarray) -> np.ndarray:
    """(V, 4) homogeneous first-frame positions ``(x, y, z, 1)``."""
    return np.concatenate([X1, np.ones((X1.shape[0], 1))], axis=1)


def frame_chunks(F: int, V: int, L: int) -> Iterator[slice]:
    """Frame ranges whose gathered (Fc, V, L, 3, 4) transforms fit :data:`CHUNK_ELEMENTS`."""
    step = max(1, CHUNK_ELEMENTS // max(1, 12 * V * L))
    for start in range(0, F, step):
        yield slice(start, min(F, start + step))


def applied(transforms: np.ndarray, indices: np.ndarray, xh: np.ndarray) -> np.ndarray:
    """(Fc, V, L, 3) positions ``A_t^{indices[v, l]} X_1^v`` for the frames of ``transforms``.

    ``transforms`` (K, Fc, 3, 4), ``indices`` (V, L), ``xh`` (V, 4).
    """
    gathered = transforms.transpose(1, 0, 2, 3)[:, indices]    # (Fc, V, L, 3, 4)
    return np.einsum("fvlij,vj->fvli", gathered, xh)


def normal_equations(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
                     indices: np.ndarray, valid: np.ndarray) -> NormalEquations:
    """Accumulate eq. 7's normal equations under the affine constraint over all frames, chunk by chunk.

    Each chunk is read once (the next one while this one is summed,
    :func:`famc.encoder.parallel.read_ahead`); its terms are summed on the ``--jobs``
    threads by blocks of vertices (:func:`famc.encoder.parallel.vertex_blocks`).  A
    vertex's sums depend on its own rows only, and the frame chunks on the
    whole V, so they are the serial sums for every number of jobs.
    """
    F, V, _ = frames.shape
    L = indices.shape[1]
    n = L - 1
    ne = NormalEquations(np.zeros((V, n, n)), np.zeros((V, n)), np.zeros(V))
    xh = homogeneous(X1)
    blocks = parallel.vertex_blocks(V, work=F * V * L * (12 + 3 * L))
    # The next chunk's frames are read (grid units, float64) while this one's blocks run.
    chunks = parallel.read_ahead(lambda sl: frames[sl], frame_chunks(F, V, L), enabled=len(blocks) > 1)
    with parallel.block_runner(blocks) as run:
        for sl, X in chunks:
            T = transforms[:, sl]
            run(lambda vb: _accumulate(ne, vb, X[:, vb], T, indices[vb], xh[vb], valid[vb]))
    return ne


def _accumulate(ne: NormalEquations, vb: slice, X: np.ndarray, T: np.ndarray,
                indices: np.ndarray, xh: np.ndarray, valid: np.ndarray) -> None:
    """Add one frame chunk's terms to the rows ``vb`` of ``ne`` (in place).

    ``X`` (Fc, Vb, 3) the chunk's targets of those vertices, ``T`` (K, Fc, 3, 4)
    its transforms, ``indices``, ``xh``, ``valid`` the vertices' rows.
    """
    n = indices.shape[1] - 1
    P = applied(T, indices, xh) * valid[None, :, :, None]
    design, target = P[:, :, 1:] - P[:, :, :1], X - P[:, :, 0]
    design *= valid[None, :, 1:, None]
    # (Vb, n, 3·Fc) rows so that the sums over frames and xyz are one matmul.
    r = np.ascontiguousarray(target.transpose(1, 0, 2)).reshape(X.shape[1], -1)
    ne.c[vb] += np.einsum("vk,vk->v", r, r)
    if n:
        D = np.ascontiguousarray(design.transpose(1, 2, 0, 3)).reshape(X.shape[1], n, -1)
        ne.G[vb] += np.matmul(D, D.transpose(0, 2, 1))
        ne.b[vb] += np.einsum("vnk,vk->vn", D, r)


def solve(G: np.ndarray, b: np.ndarray, active: np.ndarray, *, ridge: float = 0.0,
          rcond: float = RCOND) -> np.ndarray:
    """Batched minimum-norm solution of ``G α = b`` over the ``active`` variables.

    ``G`` (..., n, n), ``b`` (..., n), ``active`` (..., n) bool; inactive
    variables get 0.  ``ridge`` adds ``ridge · mean(diag G)`` to the active
    diagonal (Tikhonov, pulling the variables to 0).  Eigenvalues below
    ``rcond² · λ_max`` are dropped (pseudo-inverse, eq. 7).
    """
    n = G.shape[-1]
    if n == 0:
        return np.zeros(b.shape)
    both = active[..., :, None] & active[..., None, :]
    Ga = np.where(both, G, 0.0)
    diag = np.einsum("...ii->...i", Ga)
    scale = diag.max(axis=-1, keepdims=True)
    scale = np.where(scale > 0.0, scale, 1.0)
    if ridge > 0.0:
        mean = diag.sum(axis=-1, keepdims=True) / np.maximum(active.sum(axis=-1, keepdims=True), 1)
        Ga = Ga + (ridge * mean * active)[..., None] * np.eye(n)
    # Inactive variables become decoupled unit-scale rows with b = 0, so they
    # solve to exactly 0 and do not disturb the threshold.
    Ga = Ga + (scale * ~active)[..., None] * np.eye(n)
    lam, U = np.linalg.eigh(Ga)
    keep = lam > rcond ** 2 * lam[..., -1:]
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    coef = np.einsum("...ji,...j->...i", U, np.where(active, b, 0.0)) * inv
    return np.where(active, np.einsum("...ij,...j->...i", U, coef), 0.0)


def residual(ne: NormalEquations, alpha: np.ndarray) -> np.ndarray:
    """Per-vertex ``Σ_t ||prediction − target||²`` of the solution ``alpha`` (clipped at 0)."""
    err = ne.c - 2.0 * np.einsum("vn,vn->v", ne.b, alpha) \
        + np.einsum("vn,vnm,vm->v", alpha, ne.G, alpha)
    return np.maximum(err, 0.0)


def weights_from(alpha: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(V, L) weights from the solved variables, the own weight restored (affine constraint)."""
    own = 1.0 - alpha.sum(axis=1, keepdims=True)
    return np.where(valid, np.concatenate([own, alpha], axis=1), 0.0)


def fit_weights(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
                influences: tuple[np.ndarray, np.ndarray], *, ridge: float = 0.0) -> np.ndarray:
    """The (V, L) skinning weights of eq. 7 restricted to θ(v) (eq. 8).

    ``frames`` (F, V, 3) targets ``X_t``, ``X1`` (V, 3) the first frame the
    prediction starts from (the *decoded* one in a closed loop),
    ``transforms`` (K, F, 3, 4) the ``A_t^k`` (possibly dequantised),
    ``influences`` the ``(indices, valid)`` of :func:`influence_sets`.
    Padding entries get weight 0, and every row of valid weights sums to 1
    (the affine constraint, module docstring).
    """
    frames, X1, transforms, indices, valid = check_inputs(frames, X1, transforms, influences)
    if ridge < 0.0 or not np.isfinite(ridge):
        raise OptionError(f"ridge must be a finite number >= 0, got {ridge!r}")
    ne = normal_equations(frames, X1, transforms, indices, valid)
    return weights_from(solve(ne.G, ne.b, valid[:, 1:], ridge=ridge), valid)


def check_inputs(frames: np.ndarray, X1: np.ndarray, transforms: np.ndarray,
                 influences: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, ...]:
    """Shapes and ranges of the fit's inputs, as float64 / int64 / bool arrays."""
    from famc.encoder.framesource import is_source
    if not is_source(frames):       # a frame source is read chunk by chunk (normal_equations)
        frames = np.asarray(frames, dtype=np.float64)
    X1 = np.asarray(X1, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    indices, valid = (np.asarray(a) for a in influences)
    if frames.ndim != 3 or frames.shape[2] != 3:
        raise InputError(f"frames must have shape (F, V, 3), got {frames.shape}")
    F, V, _ = frames.shape
    if X1.shape != (V, 3):
        raise InputError(f"X1 must have shape ({V}, 3) like one frame, got {X1.shape}")
    if transforms.ndim != 4 or transforms.shape[1:] != (F, 3, 4):
        raise InputError(f"transforms must have shape (K, {F}, 3, 4), got {transforms.shape}")
    check_influences(indices, valid, V, transforms.shape[0])
    return frames, X1, transforms, indices.astype(np.int64), valid.astype(bool)


def check_influences(indices: np.ndarray, valid: np.ndarray, V: int, K: int) -> None:
    """``indices`` (V, L ≥ 1) in [0, K), ``valid`` the same shape with column 0 all true."""
    if indices.ndim != 2 or indices.shape[0] != V or indices.shape[1] < 1:
        raise InputError(f"influence indices must have shape ({V}, L >= 1), got {indices.shape}")
    if valid.shape != indices.shape or valid.dtype != np.bool_:
        raise InputError(f"influence mask must be a bool array of shape {indices.shape}, "
                         f"got {valid.dtype} {valid.shape}")
    if not np.issubdtype(indices.dtype, np.integer):
        raise InputError(f"influence indices must be integers, got dtype {indices.dtype}")
    if indices.size and (indices.min() < 0 or indices.max() >= K):
        raise InputError(f"influence indices must lie in [0, {K - 1}] ({K} transforms), "
                         f"found [{indices.min()}, {indices.max()}]")
    if not valid[:, 0].all():
        v = int(np.argmin(valid[:, 0]))
        raise InputError(f"influence 0 (the vertex's own part) must be valid; vertex {v} has none")
