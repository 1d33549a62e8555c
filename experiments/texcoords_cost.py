"""Bytes per corner of corner_texcoords( ) on exporter-like variants of the test animations.

``python experiments/texcoords_cost.py [names] [charts]`` (defaults: the four animations,
100 and 300 charts).  Each animation becomes, with famc.conformance.evaluation.variants:
charts grown on its triangles (grow_charts), triangle pairs merged into quads
(merge_quads), and one UV per corner from a per-chart planar projection (corner_uvs);
then two layouts of the same UVs:

* ``split``: every vertex on a chart border split once per chart (split_seams), one
  UV entry per split vertex (glTF, or an OBJ exporter splitting vertices per UV);
* ``welded``: the welded vertices, one UV entry per (vertex, chart): an OBJ whose
  ``f v/vt`` shares a vt over a seam-free region and changes it across seams.

Two UV sources: ``projection`` (corner_uvs: each chart projected on a random plane)
and ``lscm`` (:func:`lscm_uvs`: a conformal unwrap of each chart, packed in [0, 1]^2,
what unwrapping tools make).  The polygons are coded in the "newest" order (sorted by
their largest output vertex, rotation kept: the shape of the order the face coder
prefers).  Columns: bytes per corner of corner_texcoords( ) at the default precision
(1e-4), entries renumbered in first-use order (the encoder's default), of which the
indices (tc_vertex_idx, tc_new_flag, tc_new_delta, tc_old_delta); with the input's vt
order kept (split_seams' order); with q1 all zero (no 3D: every unfolding degenerates to
the plain parallelogram); lossless; the largest UV error; encode / decode ms.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import scipy.sparse as sp
from scipy.sparse.linalg import lsqr

from famc.bitstream import texcoord_kernels as tk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.bitstream.surface import Polygons
from famc.bitstream.texcoords import decode_corner_texcoords, dequantise_texcoords, encode_corner_texcoords
from famc.conformance.evaluation.variants import corner_uvs, grow_charts, merge_quads, split_seams
from famc.encoder.formats.obj import read_obj
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.texcoords import quantise_texcoords

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
INDEX_ELEMENTS = (tk.EL_VIDX, tk.EL_NEWF, tk.EL_NEWD, tk.EL_OLDD)


def lscm_uvs(var, polys: list[list[int]]) -> np.ndarray:
    """Per-corner UVs of a least-squares conformal map of every chart (Levy et al. 2002), the
    charts scaled alike (UV area proportional to 3D area) and shelf-packed into [0, 1]^2: what
    an unwrapping tool makes, unlike corner_uvs' planar projections."""
    X = var.frames[0]
    uv = np.zeros((X.shape[0], 2))
    boxes = []
    for c in range(int(var.charts.max()) + 1):
        tris = var.faces[var.charts == c]
        verts, local = np.unique(tris, return_inverse=True)
        local = local.reshape(-1, 3)
        n = verts.size
        p = X[verts]
        a, b, d = p[local[:, 0]], p[local[:, 1]], p[local[:, 2]]
        e1 = b - a
        ex = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-30)
        nrm = np.cross(e1, d - a)
        area = 0.5 * np.linalg.norm(nrm, axis=1)
        ey = np.cross(nrm / np.maximum(2 * area[:, None], 1e-30), ex)
        xy = np.stack([np.zeros((len(a), 2)), np.stack([(e1 * ex).sum(1), (e1 * ey).sum(1)], 1),
                       np.stack([((d - a) * ex).sum(1), ((d - a) * ey).sum(1)], 1)], axis=1)
        w = 1.0 / np.sqrt(np.maximum(2 * area, 1e-30))
        rows, cols, vals = [], [], []
        for j in range(3):
            wr = (xy[:, (j + 2) % 3, 0] - xy[:, (j + 1) % 3, 0]) * w
            wi = (xy[:, (j + 2) % 3, 1] - xy[:, (j + 1) % 3, 1]) * w
            t = np.arange(len(a))
            rows += [2 * t, 2 * t, 2 * t + 1, 2 * t + 1]
            cols += [local[:, j], n + local[:, j], local[:, j], n + local[:, j]]
            vals += [wr, -wi, wi, wr]
        A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(2 * len(a), 2 * n)).tocsc()
        # Two pinned vertices far apart, at their 3D distance along u.
        i0 = 0
        i1 = int(np.argmax(np.linalg.norm(p - p[i0], axis=1)))
        pin = np.array([i0, i1, n + i0, n + i1])
        pin_val = np.array([0.0, np.linalg.norm(p[i1] - p[i0]), 0.0, 0.0])
        free = np.setdiff1d(np.arange(2 * n), pin)
        rhs = -A[:, pin] @ pin_val
        sol = np.zeros(2 * n)
        sol[pin] = pin_val
        if i1 != i0 and free.size:
            sol[free] = lsqr(A[:, free], rhs, atol=1e-12, btol=1e-12, iter_lim=20000)[0]
        u = np.stack([sol[:n], sol[n:]], axis=1)
        u -= u.min(axis=0)
        uv[verts] = u
        boxes.append((c, verts, u.max(axis=0)))
    # Shelf packing, tallest first, into a square of side sqrt(total box area) * 1.2.
    side = 1.2 * np.sqrt(sum(float(b[2][0] * b[2][1]) + 1e-12 for b in boxes))
    x = y = shelf = 0.0
    for c, verts, size in sorted(boxes, key=lambda b: -b[2][1]):
        if x + size[0] > side:
            x, y, shelf = 0.0, y + shelf, 0.0
        uv[verts] += (x, y)
        x += size[0] * 1.02
        shelf = max(shelf, size[1] * 1.02)
    uv /= max(float(uv.max()), 1e-30)
    return np.array([uv[v] for p in polys for v in p])


def layouts(name: str, charts: int, unwrap: str = "projection") -> dict[str, tuple]:
    """{layout: (polygons, coded_of_output, q1, uv (N, 2), corner vt (C,))} in the newest order."""
    X, faces = read_obj(DATA / f"{name}.obj")
    chart = grow_charts(faces, charts, seed=0)
    var = split_seams(X[None], faces, chart)
    polys = merge_quads(var.faces, seed=0)
    uvs = (np.array([uv for p in corner_uvs(var, polys, seed=0) for uv in p]) if unwrap == "projection"
           else lscm_uvs(var, polys))
    split = np.array([v for p in polys for v in p])
    deg = np.array([len(p) for p in polys])
    chart_of_split = np.zeros(var.frames.shape[1], np.int64)
    chart_of_split[var.faces.ravel()] = np.repeat(var.charts, 3)
    out = {}
    for layout in ("split", "welded"):
        outv = split if layout == "split" else var.source[split]
        # The input's vt: one per split vertex = per (welded vertex, chart), in split_seams' order
        # (chart by chart, where a face first uses the vertex): an exporter's order.
        vt = split
        uv = np.zeros((var.frames.shape[1], 2))
        uv[vt] = uvs
        # Output vertices in input order; the coded vertex of each: first member of its group.
        Vout = int(outv.max()) + 1
        src = var.source[np.arange(Vout)] if layout == "split" else np.arange(Vout)
        _, grp_first, coded = np.unique(src, return_index=True, return_inverse=True)
        order = np.argsort(grp_first)
        rank_g = np.empty_like(order)
        rank_g[order] = np.arange(order.size)
        coded_of_output = rank_g[coded]
        q1 = np.zeros((order.size, 3), np.int64)
        _, _, q = quantise_first_frame(X, 12)
        q1[coded_of_output] = q[src]
        # Newest order: polygons by their largest output vertex, rotation kept.
        offs = np.concatenate([[0], np.cumsum(deg)])
        key = np.maximum.reduceat(outv, offs[:-1])
        po = np.argsort(key, kind="stable")
        sel = np.concatenate([np.arange(offs[p], offs[p + 1]) for p in po])
        lists = []
        for p in po:
            lists.append(outv[offs[p]:offs[p + 1]].tolist())
        out[layout] = (Polygons.from_lists(lists), coded_of_output, q1, uv, vt[sel])
    return out


def measure(polygons, coded, q1, uv, vt, **options) -> tuple[float, float, float, float, float]:
    """(bytes/corner, index bytes/corner, max error, encode ms, decode ms) of one coding."""
    qt = quantise_texcoords(uv, vt, **options)
    C = polygons.corners.shape[0]
    trace = sink.new_trace(3 * C + 2 * qt.header.num_texcoords * (qt.header.texcoord_bits + 1))
    rows = encode_corner_texcoords(CabacEncoder(MESH_PRE_CTX_STATE), polygons, coded, q1,
                                   qt.header.texcoord_bits, qt.value, trace)
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    t0 = time.perf_counter()
    encode_corner_texcoords(enc, polygons, coded, q1, qt.header.texcoord_bits, qt.value)
    t1 = time.perf_counter()
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    t2 = time.perf_counter()
    got = decode_corner_texcoords(dec, polygons, coded, q1, qt.header.texcoord_bits, qt.header.num_texcoords)
    t3 = time.perf_counter()
    dec.finish()
    assert np.array_equal(got.corner_tc, qt.value.corner_tc) and np.array_equal(got.values, qt.value.values)
    decoded = dequantise_texcoords(qt.header, got.values)[got.corner_tc]
    err = float(np.abs(decoded.astype(np.float64) - uv[vt].astype(np.float32)).max())
    idx = np.isin(trace[:rows, sink.T_ELEMENT], INDEX_ELEMENTS)
    index_bits = trace[:rows][idx, sink.T_COST].sum() / sink.ONE_BIT
    return len(data) / C, index_bits / 8 / C, err, 1e3 * (t1 - t0), 1e3 * (t3 - t2)


def main() -> None:
    names = sys.argv[1].split(",") if len(sys.argv) > 1 else ["chicken", "cow", "dance", "horse-gallop"]
    counts = [int(c) for c in sys.argv[2].split(",")] if len(sys.argv) > 2 else [100, 300]
    unwraps = sys.argv[3].split(",") if len(sys.argv) > 3 else ["projection", "lscm"]
    print("| mesh | charts | UVs | layout | C | N | B/corner (of which index) | input vt order | no 3D | "
          "lossless | max error default / lossless | encode / decode ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        for charts in counts:
            for unwrap in unwraps:
                for layout, (polygons, coded, q1, uv, vt) in layouts(name, charts, unwrap).items():
                    d = measure(polygons, coded, q1, uv, vt)
                    kept = measure(polygons, coded, q1, uv, vt, first_use_order=False)
                    flat = measure(polygons, coded, np.zeros_like(q1), uv, vt)
                    lo = measure(polygons, coded, q1, uv, vt, lossless=True)
                    print(f"| {name} | {charts} | {unwrap} | {layout} | {polygons.corners.shape[0]} | {uv.shape[0]} | "
                          f"{d[0]:.3f} ({d[1]:.3f}) | {kept[0]:.3f} | {flat[0]:.3f} | {lo[0]:.3f} | "
                          f"{d[2]:.2e} / {lo[2]:.0f} | {d[3]:.1f} / {d[4]:.1f} |", flush=True)


if __name__ == "__main__":
    main()
