"""The segmentation entry point: :func:`segment` and its result (paper §3).

The whole pipeline works on a normalised copy of the animation: every frame
is translated to its centroid and everything is divided by the first frame's
bounding-box diagonal.  A per-frame translation is absorbed by the affine
transforms (eq. 2), so residuals are unchanged up to the factor diag², and
the statistics keep their precision whatever the model's placement.
"""
from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from famc.encoder.errors import InputError, OptionError
from famc.encoder.segmentation.canonical import canonical_faces, canonical_walk, parts_by_first_vertex
from famc.encoder.segmentation.decimation import Criterion, decimate
from famc.encoder.segmentation.loose import loose_edges, loose_vertices
from famc.encoder.segmentation.merging import Motion, Partition, build_partition, canonical_order
from famc.encoder.segmentation.removal import remove_parts
from famc.encoder.segmentation.stats import affine_transforms, singleton_stats

#: The collapse criterion used when none is given (measured, docs/segmentation.md).
DEFAULT_CRITERION = Criterion.PAPER


@dataclass
class Segmentation:
    """A partition of the vertices and the per-part affine motion (eqs. 1–2).

    ``transforms[k, t]`` is the 3×4 matrix ``A_t^k`` acting on homogeneous
    first-frame positions ``(x, y, z, 1)`` in the input's coordinates.
    ``error`` is E(Π) as an RMS error relative to the first frame's
    bounding-box diagonal — the unit of ``max_error`` — and ``error_sq``
    the raw E(Π) of eq. 1 in squared input units.
    """

    labels: np.ndarray          # (V,) int64 in [0, K)
    transforms: np.ndarray      # (K, F, 3, 4)
    part_errors: np.ndarray     # (K,) residual of each part, squared input units
    error: float
    error_sq: float
    bound_sq: float             # E_0 in squared input units
    max_error: float
    criterion: Criterion
    diagonal: float
    num_components: int
    decimated_parts: int        # K after decimation, before part removal
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def num_parts(self) -> int:
        return int(self.part_errors.shape[0])


def segment(frames: np.ndarray, faces: np.ndarray, max_error: float, *,
            criterion: Criterion | str = DEFAULT_CRITERION, max_iter: int = 10,
            candidates: int = 1) -> Segmentation:
    """Motion-based segmentation with E(Π) ≤ E_0 and as few parts as it finds.

    ``frames`` (F, V, 3), ``faces`` (T, 3); ``max_error`` is the bound as an
    RMS error relative to the first frame's bounding-box diagonal, i.e.
    ``E_0 = (max_error · diag)² · V · F``.  ``criterion`` orders the
    collapses (``"increase"`` or ``"paper"``); ``max_iter`` caps each
    refinement; ``candidates`` is how many best-ranked parts are tried, fully
    refined, at every removal step.  Isolated vertices and degenerate
    triangles are accepted.
    """
    frames, faces = _validate(frames, faces, max_error)
    criterion = _criterion(criterion)
    if max_iter < 0 or candidates < 1:
        raise OptionError(f"max_iter must be >= 0 and candidates >= 1 (got {max_iter}, {candidates})")
    return next(iter_segmentations(frames, faces, [max_error], criterion=criterion,
                                   max_iter=max_iter, candidates=candidates))


def segment_bounds(frames: np.ndarray, faces: np.ndarray, max_errors: Sequence[float], *,
                   criterion: Criterion | str = DEFAULT_CRITERION, max_iter: int = 10,
                   candidates: int = 1) -> list[Segmentation]:
    """:func:`segment` at several bounds (any order) for little more than the cost of the finest.

    The results come in the order of ``max_errors`` (a repeated bound repeats
    its result); see :func:`iter_segmentations`.
    """
    if len(max_errors) == 0:
        raise OptionError("at least one segmentation bound is needed")
    try:
        bounds = sorted(set(max_errors))
    except TypeError:
        raise OptionError(f"max_error must be positive numbers, got {list(max_errors)!r}") from None
    found = dict(zip(bounds, iter_segmentations(frames, faces, bounds, criterion=criterion,
                                                max_iter=max_iter, candidates=candidates)))
    return [found[b] for b in max_errors]


def iter_segmentations(frames: np.ndarray, faces: np.ndarray, max_errors: Sequence[float], *,
                       criterion: Criterion | str = DEFAULT_CRITERION, max_iter: int = 10,
                       candidates: int = 1) -> Iterator[Segmentation]:
    """The segmentations at increasing bounds ``max_errors``, one at a time (lazily).

    Decimation and removal run once, at the first (finest) bound; for each
    coarser bound the part removal then *continues* from the previous
    partition.  Removal only ever accepts a partition with E(Π) ≤ E_0, and
    E_0 grows with the bound, so every result respects its own bound.  A
    continued partition can differ from a direct :func:`segment` at the same
    bound (decimation stopped earlier and removal, the finer tool, did more
    of the work); on the test animations it has the same number of parts
    within 1-2.  ``timings`` hold the incremental cost of each result.
    """
    if len(max_errors) == 0:
        raise OptionError("at least one segmentation bound is needed")
    for value in max_errors:
        frames, faces = _validate(frames, faces, value)
    if any(b <= a for a, b in zip(max_errors, max_errors[1:])):
        raise OptionError(f"the bounds must increase strictly, got {list(max_errors)}")
    criterion = _criterion(criterion)
    if max_iter < 0 or candidates < 1:
        raise OptionError(f"max_iter must be >= 0 and candidates >= 1 (got {max_iter}, {candidates})")
    F, V, _ = frames.shape
    rank, frames, faces, diag, scale, motion = canonical_motion(frames, faces)
    components = _components(faces, V)
    loose = loose_vertices(faces, V)
    part: Partition | None = None
    for max_error in max_errors:
        budget = float(max_error) ** 2 * (diag / scale) ** 2 * V * F
        start = decimated = time.perf_counter()
        if part is None:                  # the finest bound: decimate, then remove
            dec = decimate(singleton_stats(motion.x, motion.y), faces, budget, criterion,
                           loose_edges(motion.y, faces))
            decimated = time.perf_counter()
            part = build_partition(motion, dec.labels)
        part = canonical_order(remove_parts(motion, part, budget, max_iter=max_iter,
                                            candidates=candidates, loose=loose))
        labels, order = input_labels(part, rank)
        transforms = _to_input_coordinates(affine_transforms(part.stats), frames, scale)[order]
        yield Segmentation(
            labels=labels, transforms=transforms, part_errors=part.errors[order] * scale ** 2,
            error=float(np.sqrt(part.error / (V * F))) * scale / diag if diag > 0 else 0.0,
            error_sq=part.error * scale ** 2, bound_sq=budget * scale ** 2, max_error=float(max_error),
            criterion=criterion, diagonal=diag, num_components=components,
            decimated_parts=dec.num_parts,
            timings={"decimation": decimated - start, "removal": time.perf_counter() - decimated})


def canonical_motion(frames: np.ndarray, faces: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, Motion]:
    """The animation in the segmentation's own numbering, normalised: ``(rank, frames,
    faces, diag, scale, motion)``.

    The numbering is derived from the geometry (issue 11): the greedy steps break
    ties by index and sum in index order.  ``rank[v]`` is the canonical id of input
    vertex v.  The motion is centred per frame and divided by the first frame's
    bounding-box diagonal (``scale``, 1 for a point).
    """
    V = frames.shape[1]
    perm = canonical_walk(frames, faces)
    rank = np.empty(V, dtype=np.int64)
    rank[perm] = np.arange(V)
    # C order for the kernels' memory access (any layout gives the same result:
    # test_non_contiguous_frames_give_consistent_transforms).
    frames, faces = np.ascontiguousarray(frames[:, perm]), canonical_faces(faces, rank)
    x0 = frames[0]
    diag = float(np.linalg.norm(x0.max(axis=0) - x0.min(axis=0)))
    scale = diag if diag > 0.0 else 1.0
    motion = Motion.from_frames((frames - frames.mean(axis=1, keepdims=True)) / scale)
    return rank, frames, faces, diag, scale, motion


def input_labels(part: Partition, rank: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``part``'s labels back on the input ids, parts numbered by first vertex, and
    ``order`` (the canonical part of each output part)."""
    labels = part.labels[rank]
    order = parts_by_first_vertex(labels, part.num_parts)
    relabel = np.empty_like(order)
    relabel[order] = np.arange(order.size)
    return relabel[labels], order


def _to_input_coordinates(A: np.ndarray, frames: np.ndarray, scale: float) -> np.ndarray:
    """Transforms of normalised coordinates ``(X − c_t) / scale`` mapped back.

    ``y'_t = B x' + b`` with ``x' = (x − c_1)/scale`` gives
    ``y_t = B x + (c_t + scale·b − B c_1)``.
    """
    c = frames.mean(axis=1)                                    # (F, 3)
    B, b = A[..., :3], A[..., 3]
    shift = c[None] + scale * b - np.einsum("kfij,j->kfi", B, c[0])
    return np.concatenate([B, shift[..., None]], axis=-1)


def _components(faces: np.ndarray, V: int) -> int:
    """Number of connected components of the mesh graph (isolated vertices count)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    if faces.shape[0] == 0:
        return V
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    g = coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(V, V))
    return int(connected_components(g, directed=False)[0])


def _criterion(value: Criterion | str) -> Criterion:
    try:
        return Criterion(value)
    except ValueError:
        allowed = ", ".join(c.value for c in Criterion)
        raise OptionError(f"unknown collapse criterion {value!r}; allowed: {allowed}") from None


def _validate(frames: np.ndarray, faces: np.ndarray, max_error: float) -> tuple[np.ndarray, np.ndarray]:
    """Checked float64 (F, V, 3) frames and int64 (T, 3) faces."""
    frames = np.asarray(frames)
    faces = np.asarray(faces)
    if frames.ndim != 3 or frames.shape[2] != 3:
        raise InputError(f"frames must have shape (F, V, 3), got {frames.shape}")
    F, V, _ = frames.shape
    if F < 2:
        raise InputError(f"an animation needs at least 2 frames to segment by motion, got {F}")
    if V == 0:
        raise InputError("the animation has no vertices")
    if not np.issubdtype(frames.dtype, np.number) or np.issubdtype(frames.dtype, np.complexfloating):
        raise InputError(f"frames must be real numbers, got dtype {frames.dtype}")
    # C order: a kernel downstream reads the frames as if C-contiguous — a
    # fancy-indexed ``frames[:, idx]`` gave inconsistent transforms and errors.
    frames = np.ascontiguousarray(frames, dtype=np.float64)
    bad = ~np.isfinite(frames)
    if bad.any():
        t, v, _ = np.argwhere(bad)[0]
        raise InputError(f"frames hold {int(bad.sum())} NaN/inf coordinates (first at frame {t}, vertex {v})")
    if faces.size == 0:
        faces = faces.reshape(0, 3)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"faces must have shape (T, 3), got {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError(f"faces must hold integer vertex indices, got dtype {faces.dtype}")
    faces = faces.astype(np.int64, copy=False)
    if faces.size and (faces.min() < 0 or faces.max() >= V):
        raise InputError(f"face indices must lie in [0, {V - 1}] (the frames have {V} vertices), "
                         f"found values in [{faces.min()}, {faces.max()}]")
    if not (isinstance(max_error, (int, float, np.floating, np.integer))
            and np.isfinite(max_error) and max_error > 0):
        raise OptionError(f"max_error must be a positive finite number (relative RMS), got {max_error!r}")
    return frames, faces
