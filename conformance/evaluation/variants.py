"""Exporter-like variants of an animation: UV charts with split seams, quads, texture coordinates.

What Blender, Maya or a glTF exporter makes of a welded triangle surface
(BRIEF §7), built from the test animations so that famc can be measured on
production-style input without shipping such assets:

* :func:`grow_charts` cuts the faces into connected UV charts (breadth-first
  growth from evenly spread seed faces over the face adjacency);
* :func:`split_seams` duplicates every vertex used by more than one chart,
  once per chart, so the mesh falls apart into one component per chart whose
  seam copies coincide in every frame (an exporter's vertex order: chart by
  chart, each vertex where a face first uses it);
* :func:`merge_quads` pairs triangles across shared edges into quads (greedy
  maximal matching, as a quad-dominant modelled mesh is triangulated back);
* :func:`corner_uvs` gives every face corner a texture coordinate from a
  per-chart planar projection, shared by the corners of one split vertex.

Each function is deterministic for a given ``seed``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class Variant:
    """An animation as an exporter writes it."""
    frames: np.ndarray        # (F, V', 3) float64, seam copies coincide exactly
    faces: np.ndarray         # (T, 3) int64 triangles over the split vertices
    source: np.ndarray        # (V',) the welded vertex each split vertex copies
    charts: np.ndarray        # (T,) chart of each triangle

    @property
    def seam_pairs(self) -> np.ndarray:
        """(P, 2) pairs of split vertices that copy the same welded vertex."""
        order = np.argsort(self.source, kind="stable")
        s = self.source[order]
        same = np.flatnonzero(s[1:] == s[:-1])
        return np.stack([order[same], order[same + 1]], axis=1)


def face_adjacency(faces: np.ndarray) -> list[list[int]]:
    """Faces sharing an edge with each face."""
    edges: dict[tuple[int, int], list[int]] = {}
    for f, tri in enumerate(np.asarray(faces).tolist()):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            edges.setdefault((min(a, b), max(a, b)), []).append(f)
    adj: list[list[int]] = [[] for _ in range(len(faces))]
    for fs in edges.values():
        for f in fs:
            adj[f].extend(g for g in fs if g != f)
    return adj


def grow_charts(faces: np.ndarray, num_charts: int, seed: int = 0) -> np.ndarray:
    """(T,) chart labels: ``num_charts`` regions grown breadth-first from random seed faces."""
    T = len(faces)
    rng = np.random.default_rng(seed)
    adj = face_adjacency(faces)
    chart = np.full(T, -1, dtype=np.int64)
    queue: deque[int] = deque()
    for c, f in enumerate(rng.choice(T, size=min(num_charts, T), replace=False)):
        chart[f] = c
        queue.append(int(f))
    _flood(chart, adj, queue)
    # Faces of components no seed reached become charts of their own.
    for f in np.flatnonzero(chart < 0):
        if chart[f] < 0:
            chart[f] = chart.max() + 1
            _flood(chart, adj, deque([int(f)]))
    return chart


def _flood(chart: np.ndarray, adj: list[list[int]], queue: deque[int]) -> None:
    """Breadth-first growth: every face reached from ``queue`` takes its predecessor's chart."""
    while queue:
        f = queue.popleft()
        for g in adj[f]:
            if chart[g] < 0:
                chart[g] = chart[f]
                queue.append(g)


def split_seams(frames: np.ndarray, faces: np.ndarray, charts: np.ndarray) -> Variant:
    """Duplicate every vertex once per chart that uses it (the exporter's UV split)."""
    faces = np.asarray(faces, dtype=np.int64)
    order = np.argsort(charts, kind="stable")            # chart by chart, faces in input order
    key: dict[tuple[int, int], int] = {}
    source: list[int] = []
    new_faces = np.empty_like(faces)
    for f in order.tolist():
        c = int(charts[f])
        for j, v in enumerate(faces[f].tolist()):
            k = key.get((v, c))
            if k is None:
                k = key[(v, c)] = len(source)
                source.append(v)
            new_faces[f, j] = k
    src = np.asarray(source, dtype=np.int64)
    return Variant(np.ascontiguousarray(frames[:, src]), new_faces, src, np.asarray(charts))


def merge_quads(faces: np.ndarray, seed: int = 0) -> list[list[int]]:
    """Polygons: triangle pairs across a shared edge become quads (greedy matching), the rest stay.

    A quad keeps the orientation of its triangles: (a, b, c) + (c, b, d) across
    edge b-c gives (a, b, d, c).
    """
    faces = np.asarray(faces, dtype=np.int64)
    rng = np.random.default_rng(seed)
    adj = face_adjacency(faces)
    used = np.zeros(len(faces), dtype=bool)
    polygons: list[list[int]] = []
    for f in rng.permutation(len(faces)).tolist():
        if used[f]:
            continue
        used[f] = True
        quad = None
        for g in adj[f]:
            if not used[g]:
                quad = _quad(faces[f].tolist(), faces[g].tolist())
                if quad is not None:
                    used[g] = True
                    break
        polygons.append(quad if quad is not None else faces[f].tolist())
    return polygons


def _quad(t: list[int], u: list[int]) -> list[int] | None:
    """The quad of triangles ``t`` and ``u`` sharing an edge in opposite directions, else None."""
    for i in range(3):
        a, b, c = t[i], t[(i + 1) % 3], t[(i + 2) % 3]
        for j in range(3):
            if u[j] == c and u[(j + 1) % 3] == b:
                d = u[(j + 2) % 3]
                if d not in (a, b, c):
                    return [a, b, d, c]
    return None


def corner_uvs(variant: Variant, polygons: list[list[int]], seed: int = 0) -> list[list[tuple[float, float]]]:
    """A texture coordinate per polygon corner: each chart projected onto a random plane.

    Corners on one split vertex share their UV, as an exporter's split makes them.
    """
    rng = np.random.default_rng(seed)
    x = variant.frames[0]
    lo, hi = x.min(axis=0), x.max(axis=0)
    scale = 1.0 / max(float((hi - lo).max()), 1e-12)
    n_charts = int(variant.charts.max()) + 1
    axes = rng.normal(size=(n_charts, 2, 3))
    chart_of = np.full(len(x), -1, dtype=np.int64)
    chart_of[variant.faces.ravel()] = np.repeat(variant.charts, 3)
    uv = np.einsum("vk,vjk->vj", (x - lo) * scale, axes[np.maximum(chart_of, 0)])
    uv = (uv - uv.min(axis=0)) / max(float(np.ptp(uv)), 1e-12)
    return [[(float(uv[v, 0]), float(uv[v, 1])) for v in poly] for poly in polygons]


__all__ = ["Variant", "face_adjacency", "grow_charts", "split_seams", "merge_quads", "corner_uvs"]
