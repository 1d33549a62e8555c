"""Surface distance between meshes (BRIEF §4), for when vertex correspondence is not the point.

Symmetric Hausdorff and RMS point-to-surface distances, MESH-tool style,
relative to the bounding-box diagonal.  Re-exported by
:mod:`famc.conformance.metrics`.
"""
from __future__ import annotations

import math
from itertools import chain
from typing import NamedTuple

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.metrics import paired, relative

# --- Surface distance (BRIEF §4: "a surface (Hausdorff-type, MESH-tool style) distance") -------
#
# MESH (Aspert, Santa-Cruz, Ebrahimi 2002) samples one surface and measures each
# sample's exact distance to the other surface; the symmetric Hausdorff distance is
# the larger of the two one-sided maxima, and the RMS distance the larger of the
# two one-sided RMS values, both reported relative to the bounding-box diagonal.
# Here the samples are the vertices plus area-proportional, stratified random
# points of every triangle (seeded: the result is reproducible), and the exact
# distance is found with a KD-tree over covering samples of the other mesh's
# triangles: a first guess from the nearest samples' triangles bounds the
# distance, and every triangle that could still be nearer is then measured
# exactly (Ericson, Real-Time Collision Detection §5.1.5).

class SurfaceDistance(NamedTuple):
    """One-sided and symmetric surface distances, relative to the first mesh's bbox diagonal."""
    hausdorff: float        # max(forward max, backward max)
    rms: float              # max(forward RMS, backward RMS)
    mean: float             # max(forward mean, backward mean)
    forward_max: float      # samples of A to the surface of B
    backward_max: float     # samples of B to the surface of A
    forward_rms: float
    backward_rms: float
    diagonal: float         # bbox diagonal of A (the unit of the relative values)


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance from points ``p`` (N, 3) to triangles ``(a, b, c)`` (N, 3 each).

    Ericson's closest-point-on-triangle by Voronoi regions, vectorised; a
    degenerate triangle (collinear corners) falls back to its edges.
    """
    p, a, b, c = (np.asarray(x, dtype=np.float64) for x in (p, a, b, c))
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
    closest = a + ab * v[:, None] + ac * w[:, None]           # interior
    edges = [(va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),     # edge BC
             (vb <= 0) & (d2 >= 0) & (d6 <= 0),               # edge AC
             (vc <= 0) & (d1 >= 0) & (d3 <= 0)]               # edge AB
    for mask, (s, e) in zip(edges, ((b, c), (a, c), (a, b))):
        if mask.any():
            closest[mask] = _closest_on_segment(p[mask], s[mask], e[mask])
    corner = [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6)]
    for mask, q in zip(corner, (a, b, c)):
        closest[mask] = q[mask]
    degenerate = denom == 0
    if degenerate.any():
        p0 = p[degenerate]
        segs = [_closest_on_segment(p0, s[degenerate], e[degenerate]) for s, e in ((a, b), (b, c), (c, a))]
        dist = np.stack([np.linalg.norm(p0 - q, axis=1) for q in segs])
        closest[degenerate] = np.stack(segs)[dist.argmin(axis=0), np.arange(len(p0))]
    return np.linalg.norm(p - closest, axis=1)


def _closest_on_segment(p: np.ndarray, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    d = e - s
    length2 = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(length2 > 0, np.einsum("ij,ij->i", p - s, d) / length2, 0.0)
    return s + d * np.clip(t, 0.0, 1.0)[:, None]


def sample_surface(vertices: object, faces: object, samples_per_area: float | None = None,
                   num_samples: int | None = None, seed: int = 0) -> np.ndarray:
    """The vertices plus about ``num_samples`` points spread over the triangles by area (M, 3).

    Each triangle gets ``round(density · area)`` uniform points (seeded), the
    density making the total ``num_samples`` (default 10 per vertex) unless
    ``samples_per_area`` is given.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return v.copy()
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if total == 0.0:
        return v.copy()
    density = samples_per_area if samples_per_area is not None else (num_samples or 10 * len(v)) / total
    rng = np.random.default_rng(seed)
    expected = density * area
    counts = np.floor(expected + rng.random(len(f))).astype(np.int64)   # unbiased rounding
    which = np.repeat(np.arange(len(f)), counts)
    r1, r2 = rng.random(len(which)), rng.random(len(which))
    s = np.sqrt(r1)
    pts = (tri[which, 0] * (1 - s)[:, None] + tri[which, 1] * (s * (1 - r2))[:, None]
           + tri[which, 2] * (s * r2)[:, None])
    return np.concatenate([v, pts])


def _covering_samples(tri: np.ndarray, radii: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on the triangles such that every point of triangle T is within ``h`` of one of T's.

    Triangle T is cut into n² copies of itself scaled by 1/n (n = ceil(r_T / h),
    r_T its centroid-to-corner radius); the copies' centroids are the samples,
    each within r_T / n <= h of every point of its copy.  Returns (points, owner).
    """
    n_of = np.maximum(1, np.ceil(radii / h - 1e-9)).astype(np.int64)
    pts, owner = [], []
    for n in np.unique(n_of):
        ids = np.flatnonzero(n_of == n)
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        up = (i + j <= n - 1)
        down = (i + j <= n - 2)
        bu = np.concatenate([(i[up] + 1 / 3) / n, (i[down] + 2 / 3) / n])
        bv = np.concatenate([(j[up] + 1 / 3) / n, (j[down] + 2 / 3) / n])
        t = tri[ids]
        p = (t[:, None, 0] * (1 - bu - bv)[None, :, None] + t[:, None, 1] * bu[None, :, None]
             + t[:, None, 2] * bv[None, :, None])
        pts.append(p.reshape(-1, 3))
        owner.append(np.repeat(ids, len(bu)))
    return np.concatenate(pts), np.concatenate(owner)


def point_surface_distance(points: object, vertices: object, faces: object,
                           chunk: int = 4096) -> np.ndarray:
    """Exact distance from each of ``points`` (N, 3) to the triangle mesh (``vertices``, ``faces``).

    A KD-tree over covering samples of the triangles (every point of a triangle
    within ``h`` of one of its samples, h = the median triangle radius) gives
    candidate triangles; the exact distances to the owners of the 16 nearest
    samples bound the answer, and wherever a farther triangle could still beat
    the bound (a sample of it within bound + h) every such triangle is measured
    too, after pruning by its own centroid radius.
    """
    from scipy.spatial import cKDTree
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        if len(v) == 0:
            raise InputError("point_surface_distance needs a mesh with vertices or faces")
        return cKDTree(v).query(p)[0]
    tri = v[f]
    centre = tri.mean(axis=1)
    radii = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    h = float(np.median(radii))
    if h <= 0.0:
        h = float(radii.max()) or 1.0
    samples, owner = _covering_samples(tri, radii, h)
    tree = cKDTree(samples)
    k = min(16, len(samples))
    out = np.empty(len(p))
    for s in range(0, len(p), chunk):
        q = p[s:s + chunk]
        sdist, near = tree.query(q, k=k)
        sdist, near = sdist.reshape(len(q), k), owner[near.reshape(len(q), k)]
        rows = np.repeat(np.arange(len(q)), k)
        d = point_triangle_distance(q[rows], *(tri[near.reshape(-1), i] for i in range(3)))
        best = d.reshape(len(q), k).min(axis=1)
        # A triangle whose samples are all beyond the k-th is at least (k-th distance - h)
        # away; where that cannot beat ``best``, ``best`` is exact.
        unsure = np.flatnonzero((sdist[:, -1] - h < best) & (k < len(samples)))
        if unsure.size:
            cand = tree.query_ball_point(q[unsure], best[unsure] + h * (1 + 1e-9))
            lens = np.fromiter(map(len, cand), dtype=np.int64, count=len(unsure))
            rows = np.repeat(unsure, lens)
            cols = owner[np.fromiter(chain.from_iterable(cand), dtype=np.int64, count=int(lens.sum()))]
            keep = np.linalg.norm(q[rows] - centre[cols], axis=1) - radii[cols] < best[rows]
            rows, cols = rows[keep], cols[keep]
            d = point_triangle_distance(q[rows], tri[cols, 0], tri[cols, 1], tri[cols, 2])
            np.minimum.at(best, rows, d)
        out[s:s + chunk] = best
    return out


def surface_distance(vertices_a: object, faces_a: object, vertices_b: object, faces_b: object | None = None,
                     num_samples: int | None = None, seed: int = 0) -> SurfaceDistance:
    """Symmetric Hausdorff, RMS and mean point-to-surface distance between two meshes (MESH style).

    ``faces_b`` defaults to ``faces_a`` (a decoded frame over the same
    connectivity); the vertex order of the two meshes does not matter.
    Values are relative to the bounding-box diagonal of mesh A.
    """
    va = np.asarray(vertices_a, dtype=np.float64)
    vb = np.asarray(vertices_b, dtype=np.float64)
    fa = np.asarray(faces_a, dtype=np.int64).reshape(-1, 3)
    fb = fa if faces_b is None else np.asarray(faces_b, dtype=np.int64).reshape(-1, 3)
    for name, v, f in (("A", va, fa), ("B", vb, fb)):
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or not np.isfinite(v).all():
            raise InputError(f"mesh {name} must have finite (V, 3) vertices, got shape {v.shape}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise InputError(f"mesh {name}'s faces index vertices outside 0..{len(v) - 1}")
    diag = float(np.linalg.norm(va.max(axis=0) - va.min(axis=0)))
    fwd = point_surface_distance(sample_surface(va, fa, num_samples=num_samples, seed=seed), vb, fb)
    bwd = point_surface_distance(sample_surface(vb, fb, num_samples=num_samples, seed=seed + 1), va, fa)
    rel = (lambda x: relative(float(x), diag))
    f_rms, b_rms = math.sqrt(float(np.mean(fwd ** 2))), math.sqrt(float(np.mean(bwd ** 2)))
    return SurfaceDistance(rel(max(fwd.max(), bwd.max())), rel(max(f_rms, b_rms)),
                           rel(max(fwd.mean(), bwd.mean())), rel(fwd.max()), rel(bwd.max()),
                           rel(f_rms), rel(b_rms), diag)


def animation_surface_distance(original: object, decoded: object, faces: object, frames: int = 5,
                               num_samples: int | None = None) -> SurfaceDistance:
    """:func:`surface_distance` on ``frames`` evenly spaced frames: the worst Hausdorff, the RMS of the RMS."""
    a, b = paired(original, decoded)
    picks = np.unique(np.linspace(0, a.shape[0] - 1, min(frames, a.shape[0])).round().astype(int))
    ds = [surface_distance(a[t], faces, b[t], faces, num_samples=num_samples, seed=int(t)) for t in picks]
    col = (lambda i: np.array([d[i] for d in ds]))
    return SurfaceDistance(float(col(0).max()), float(np.sqrt(np.mean(col(1) ** 2))), float(col(2).mean()),
                           float(col(3).max()), float(col(4).max()), float(np.sqrt(np.mean(col(5) ** 2))),
                           float(np.sqrt(np.mean(col(6) ** 2))), float(col(7).mean()))


__all__ = ["SurfaceDistance", "surface_distance", "animation_surface_distance", "point_surface_distance",
            "point_triangle_distance", "sample_surface"]
