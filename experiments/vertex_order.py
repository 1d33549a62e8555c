"""What the coded vertex order costs (issue 11): the welded mesh coded in other vertex orders (qp 30).

    python experiments/vertex_order.py dance 100 [--orders input seams bfs_seams bfs_input ...]

Every per-vertex structure (first frame, labels, influences, segments) is coded
in the coded vertex order, which 8.1.5 fixes as the seam copies' heads in output
order: the exporter's chart-by-chart order.  This codes the *welded* original,
its vertices permuted into a candidate order, with the Main profile, and prints
the bits per structure.  The seams variant's coded order is ``seams``
(``split_seams`` of ``grow_charts(faces, charts, seed=charts)``, as
benchmarks/assets.py builds it); the candidate orders are those a decoder could
derive from the decoded connectivity alone, started from the numbering it has
(``bfs_X``: breadth-first over the welded triangles from numbering X, each
vertex's unvisited neighbours in increasing X-index).  ``asset_out`` and
``asset_trav`` code the seams variant itself (Asset profile) with
vertex_order_flag 0 and 1 (8.1.5.1), ``quads_out`` and ``quads_trav`` its
quads (``merge_quads``, seed 0, as benchmarks/assets.py).  ``mesh_faces`` is left
out of the comparison: an Asset stream codes it over the output vertices,
whatever the coded order.
"""
from __future__ import annotations

import argparse
from collections import deque
from pathlib import Path

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
from famc.encoder.welding import coincident_groups

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def neighbours(faces: np.ndarray, V: int) -> list[list[int]]:
    """Sorted distinct edge neighbours of every vertex."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    e = e[e[:, 0] != e[:, 1]]
    e = np.unique(e, axis=0)
    out: list[list[int]] = [[] for _ in range(V)]
    for a, b in e.tolist():
        out[a].append(b)
    return out


def bfs(faces: np.ndarray, V: int) -> np.ndarray:
    """Breadth-first visiting order from vertex 0, neighbours by index, unvisited components by index."""
    adj = neighbours(faces, V)
    seen = np.zeros(V, bool)
    order: list[int] = []
    for s in range(V):
        if seen[s]:
            continue
        seen[s] = True
        q = deque([s])
        while q:
            x = q.popleft()
            order.append(x)
            for y in adj[x]:
                if not seen[y]:
                    seen[y] = True
                    q.append(y)
    return np.asarray(order, np.int64)


def renumber(frames: np.ndarray, faces: np.ndarray, order: np.ndarray):
    """Frames and faces with vertex order[i] renamed i."""
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return frames[:, order], rank[faces]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("charts", type=int)
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--orders", nargs="+", default=["input", "seams", "bfs_seams", "bfs_input"])
    args = p.parse_args()
    a = read_animation(DATA / f"{args.name}.obj", DATA / f"{args.name}.pc2")
    faces = np.asarray(a.faces, np.int64)
    V = a.frames.shape[1]
    v = split_seams(a.frames, faces, grow_charts(faces, args.charts, seed=args.charts))
    first = coincident_groups(v.frames, 0.0)
    heads = np.flatnonzero(first == np.arange(first.size))
    seams = v.source[heads]
    assert np.unique(seams).size == V
    base = {"input": np.arange(V), "seams": seams}
    rows = {}
    for name in args.orders:
        if name.startswith(("asset_", "quads_")):    # the seams variant itself (its quads), Asset profile
            cfg = EncoderConfig(qp=args.qp, vertex_order=name.endswith("_trav"))
            if name.startswith("quads_"):
                polygons = Polygons.from_lists(merge_quads(v.faces, seed=0))
                r = encode_animation(v.frames, polygons.fans()[0], cfg, surface=Surface(polygons))
            else:
                r = encode_animation(v.frames, v.faces, cfg)
            rows[name] = (len(r.data), r.block_bits)
            continue
        if name.startswith("bfs_"):
            b = base[name[4:]]
            _, f = renumber(a.frames, faces, b)
            order = b[bfs(f, V)]
        else:
            order = base[name]
        fr, fa = renumber(a.frames, faces, order)
        r = encode_animation(fr, fa, EncoderConfig(qp=args.qp))
        rows[name] = (len(r.data), r.block_bits)
    keys = sorted(set().union(*(b for _, b in rows.values())))
    print(f"{args.name} {args.charts} charts, qp {args.qp}: bytes per structure")
    print(f"  {'structure':<24}" + "".join(f"{n:>12}" for n in rows))
    for k in keys:
        print(f"  {k:<24}" + "".join(f"{b.get(k, 0) / 8:>12.0f}" for _, b in rows.values()))
    total = {n: n_bytes - b.get("mesh_faces", 0) / 8 for n, (n_bytes, b) in rows.items()}
    print(f"  {'total':<24}" + "".join(f"{n_bytes:>12}" for n_bytes, _ in rows.values()))
    print(f"  {'total w/o mesh_faces':<24}" + "".join(f"{t:>12.0f}" for t in total.values()))


if __name__ == "__main__":
    main()
