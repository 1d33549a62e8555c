"""Sufficient statistics of a part's affine least-squares fit (BRIEF §3).

For a part π the least-squares transforms of eq. 2 and the residual
``err(π) = Σ_t Σ_{p∈π} ||A_t X_1^p − X_t^p||²`` depend only on sums over its
points.  We keep them *centred* on the part's own means (``m`` for frame 1,
``mu_t`` for frame t), because the raw-moment form ``s − Σ_t tr(N_t M⁻¹ N_tᵀ)``
of BRIEF §3 loses every digit of a small part far from the origin:

- ``n``  number of points;
- ``m``  (3,) mean of the frame-1 positions;
- ``mu`` (F, 3) mean position at every frame;
- ``M``  (3, 3) ``Σ (x − m)(x − m)ᵀ``;
- ``N``  (F, 3, 3) ``Σ (y_t − mu_t)(x − m)ᵀ``;
- ``s``  ``Σ_t Σ ||y_t − mu_t||²``.

The translation of the optimal transform is absorbed by the means, so the
residual is ``s − tr(M⁺ Q)`` with ``Q = Σ_t N_tᵀ N_t``, and the linear part of
``A_t`` is ``B_t = N_t M⁺``.  Two parts merge by the parallel-axis rule
(Chan, Golub & LeVeque's pairwise update), so a merge costs O(F) whatever the
parts' sizes.  Every array carries a leading batch axis ``P`` so that costs of
many candidate merges are one vectorised evaluation.

Singular parts — fewer than 4 points, flat or collinear ones, whose ``M`` has
null directions — use the pseudo-inverse: the frame-1 positions carry no
information along a null direction, so the minimum-norm transform (which
leaves that direction out) reaches the same least-squares residual.
Directions thinner than :data:`THICKNESS_FLOOR` (in units of the normalised
model, whose first-frame diagonal is 1) are treated as null: float32 input
coordinates hold no geometry below that, and fitting them would only fit the
rounding noise with a huge transform.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from famc.encoder.segmentation.accumulate import group_sums

#: Standard deviation (relative to the model's bounding-box diagonal) below
#: which a direction of a part's frame-1 spread counts as empty.
THICKNESS_FLOOR = 1e-6
#: Eigenvalues of ``M`` below this fraction of its largest are also dropped,
#: which bounds the condition number of the pseudo-inverse.
RCOND = 1e-12
#: A residual below this fraction of the part's energy ``s`` is rounding
#: noise of the difference ``s − tr(M⁺Q)`` (it carries ~1e-16·s absolute
#: error), so it is reported as an exact 0.
CANCEL_FLOOR = 1e-12
#: Rounding of ``s − tr(M⁺Q)`` per unit of ``cond(M) · s``.
ROUNDING = 8 * np.finfo(np.float64).eps


@dataclass
class PartStats:
    """Centred sufficient statistics of ``P`` parts (see module docstring)."""

    n: np.ndarray    # (P,) float64
    m: np.ndarray    # (P, 3)
    mu: np.ndarray   # (P, F, 3)
    M: np.ndarray    # (P, 3, 3)
    N: np.ndarray    # (P, F, 3, 3)
    s: np.ndarray    # (P,)

    def __len__(self) -> int:
        return self.n.shape[0]

    def take(self, idx: np.ndarray | slice) -> PartStats:
        """The statistics of the parts ``idx`` (a copy for index arrays)."""
        return PartStats(self.n[idx], self.m[idx], self.mu[idx], self.M[idx],
                         self.N[idx], self.s[idx])

    def put(self, idx: np.ndarray | int, other: PartStats) -> None:
        """Overwrite the parts ``idx`` with ``other`` (in place)."""
        self.n[idx] = other.n
        self.m[idx] = other.m
        self.mu[idx] = other.mu
        self.M[idx] = other.M
        self.N[idx] = other.N
        self.s[idx] = other.s


def singleton_stats(x: np.ndarray, y: np.ndarray) -> PartStats:
    """Statistics of every vertex as a one-point part.

    ``x`` is (V, 3) frame 1, ``y`` is (F, V, 3) all frames; a single point has
    no spread, so ``M``, ``N`` and ``s`` are zero.  Every array is a fresh
    copy: the decimation merges parts in place, and ``np.ascontiguousarray``
    of vertex-major frames (``frames[:, idx]``) would return the caller's
    memory, which the merges would then overwrite.
    """
    V, F = x.shape[0], y.shape[0]
    return PartStats(n=np.ones(V), m=np.array(x, order="C"), mu=np.array(y.transpose(1, 0, 2), order="C"),
                     M=np.zeros((V, 3, 3)), N=np.zeros((V, F, 3, 3)), s=np.zeros(V))


def merge(a: PartStats, b: PartStats) -> PartStats:
    """Statistics of the unions ``a[i] ∪ b[i]`` (parallel-axis update).

    With ``d = m_a − m_b``, ``e_t = mu_a,t − mu_b,t`` and ``w = n_a n_b / n``:
    ``M = M_a + M_b + w d dᵀ``, ``N_t = N_a,t + N_b,t + w e_t dᵀ``,
    ``s = s_a + s_b + w Σ_t ||e_t||²``.
    """
    n = a.n + b.n
    fa, fb = a.n / n, b.n / n
    w = a.n * fb
    d = a.m - b.m
    e = a.mu - b.mu
    M = a.M + b.M + w[:, None, None] * d[:, :, None] * d[:, None, :]
    N = a.N + b.N + w[:, None, None, None] * e[:, :, :, None] * d[:, None, None, :]
    s = a.s + b.s + w * np.einsum("pfi,pfi->p", e, e)
    m = fa[:, None] * a.m + fb[:, None] * b.m
    mu = fa[:, None, None] * a.mu + fb[:, None, None] * b.mu
    return PartStats(n, m, mu, M, N, s)


def group_stats(x: np.ndarray, y: np.ndarray | None, labels: np.ndarray, num: int, *,
                yv: np.ndarray | None = None) -> PartStats:
    """Statistics of the parts ``labels == k`` for k in [0, num), two-pass.

    ``x`` (V, 3), ``y`` (F, V, 3); ``yv``, if given, is the same data laid out
    (V, F, 3) (saves a transposed copy).  Empty labels get ``n = 0`` and zero
    sums.
    """
    if yv is None:
        yv = np.ascontiguousarray(y.transpose(1, 0, 2))
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    return PartStats(*group_sums(np.ascontiguousarray(x), yv, labels, int(num)))


def pinv_sym(M: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pseudo-inverse of the (P, 3, 3) spread matrices, their ranks and the
    condition numbers of the kept eigenvalues.

    An eigen-direction is kept when its variance ``λ / n`` reaches
    ``THICKNESS_FLOOR²`` and ``λ ≥ RCOND · λ_max`` (module docstring).
    """
    lam, U = np.linalg.eigh(M)
    floor = np.maximum(THICKNESS_FLOOR ** 2 * n, RCOND * lam[:, -1])
    keep = lam > floor[:, None]
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    smallest = np.where(keep, lam, np.inf).min(axis=1)
    cond = np.where(keep.any(axis=1), lam[:, -1] / np.where(np.isfinite(smallest), smallest, 1.0), 1.0)
    return np.einsum("pij,pj,pkj->pik", U, inv, U), keep.sum(axis=1), cond


def residual(st: PartStats) -> np.ndarray:
    """Least-squares residual ``err(π)`` of each part (eq. 3 with eq. 4's A).

    ``s − tr(M⁺ Q)``, ``Q = Σ_t N_tᵀ N_t``.  A part of ``n ≤ rank(M) + 1``
    points is affinely independent, hence fitted exactly: its residual is an
    exact 0.  Otherwise the difference carries a rounding error of about
    ``ε · cond(M) · s``; values below ``max(CANCEL_FLOOR, 8 ε cond) · s`` are
    that noise and are reported as 0.
    """
    Minv, rank, cond = pinv_sym(st.M, st.n)
    err = st.s - np.einsum("pjk,pkj->p", Minv, gram(st.N))
    floor = np.maximum(CANCEL_FLOOR, ROUNDING * cond) * st.s
    return np.where((err > floor) & (st.n > rank + 1), err, 0.0)


def gram(N: np.ndarray) -> np.ndarray:
    """``Q = Σ_t N_tᵀ N_t`` for (P, F, 3, 3) ``N``, as one batched matmul."""
    flat = N.reshape(N.shape[0], -1, 3)
    return np.matmul(flat.transpose(0, 2, 1), flat)


def translation_residual(st: PartStats) -> np.ndarray:
    """Residual of the translation-only model, ``Σ_t Σ_p ||(y_t − mu_t) − (x − m)||²``.

    ``s − 2 Σ_t tr(N_t) + F tr(M)``.  Used only to order collapses whose
    affine residual is an exact tie (parts of ≤ 4 points all cost 0): it
    prefers the pair whose points already move alike.
    """
    F = st.N.shape[1]
    trN = np.einsum("pfii->p", st.N)
    trM = np.einsum("pii->p", st.M)
    return np.maximum(st.s - 2.0 * trN + F * trM, 0.0)


def linear_parts(st: PartStats) -> np.ndarray:
    """The (P, F, 3, 3) linear parts ``B_t = N_t M⁺`` of the transforms (eq. 2)."""
    Minv = pinv_sym(st.M, st.n)[0]
    return np.einsum("pfij,pjk->pfik", st.N, Minv, optimize=True)


def affine_transforms(st: PartStats) -> np.ndarray:
    """The (P, F, 3, 4) transforms ``A_t = [B_t | mu_t − B_t m]`` of eq. 2.

    They act on homogeneous frame-1 positions ``(x, y, z, 1)`` of the same
    coordinates the statistics were built from.
    """
    B = linear_parts(st)
    c = st.mu - np.einsum("pfij,pj->pfi", B, st.m)
    return np.concatenate([B, c[..., None]], axis=-1)
