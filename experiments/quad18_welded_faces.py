"""Could the faces of a seamed mesh be coded on the welded vertices? (issue 11, quad18; an estimate)

    python experiments/quad18_welded_faces.py dance [--charts 100 300]

For the seams variant of benchmarks/assets.py it prints, in bytes:

* split: mesh_faces( ) of the split triangles in the encoder's order
  (order_faces, output vertex numbering), what is coded today (plus
  vertex_copies( ), not counted here);
* welded: mesh_faces( ) of the welded triangles in their own order (what the
  welded original costs, up to the vertex numbering);
* copy choice: an ideal adaptive code length (KT estimator per context) of a
  per-corner choice of the copy, in the welded faces' order: for a corner of
  a welded vertex with k > 1 copies, a flag "the predicted copy" (predicted:
  the copy the most recent earlier face across a welded edge of this face
  used, the edge's other end having the same copy in both faces when it is
  known; else the copy last used), else the copy's rank among the others
  (log2 of the number of candidates: the copies seen and "a new copy").

With --quads the same for the quads variant coded as asset_mesh codes it
(shorter diagonal, free order): split = mesh_faces( ) + polygon_diagonals( )
today; welded = the welded triangles in their own order + the diagonals of
the split triangles in that order.

Not normative and not a coder: how far such a syntax could go, to choose.
--numbering says how the welded vertices are numbered: out (vertex_order_flag
0's coded order), trav (vertex_order_flag 1's, 8.1.5.1) or file (the source
file's: an oracle, the decoder does not have it).

Measured (bytes, split today -> welded + copy choice; the numberings a
decoder can know):

    seams            100 out            100 trav           300 out            300 trav
    dance        8885 -> 9934+543   8885 -> 9181+585   9398 -> 10871+935  9398 -> 9544+1007
    horse-gallop 13795 -> 14415+594 13795 -> 14407+655 13680 -> 15001+1081 13680 -> 13619+1182
    chicken      4811 -> 5049+213   4811 -> 4248+225   4343 -> 5206+531   4343 -> 4346+550
    cow          4072 -> 4597+345   4072 -> 4746+375   3973 -> 5073+629   3973 -> 4833+664
    quads (trav) dance 10517 -> 11649+591 (100), 11147 -> 11488+1023 (300);
                 chicken 5830 -> 4833+225, 5308 -> 4820+539

The copy choice itself is cheap (0.4-0.5 bits a corner of a seam vertex), but
the welded faces cost more than the split ones in every numbering the decoder
can derive, except chicken with trav; only dance's own file numbering
(6537 + 589 B) would win, and no decoder has it.  So coding the faces of a
seamed mesh on the welded vertices does not close dance's gap: rejected
before building it.

asset19 (--split-numbering vertex): numbered as Blender's glTF exporter
numbers a split mesh (each welded vertex's copies side by side, in welded
order), the split faces cost far more and the welded ones win: dance 100
charts 13907 B split against 6537 + 589 B welded + copy choice.  The real
exports agree (experiments/asset19_glb_welded.py).
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from assets import DATA, _variants  # noqa: E402

from famc.bitstream.diagonals import count_diagonals, initial_states  # noqa: E402
from famc.encoder.triangulate import diagonal_order  # noqa: E402

from famc.bitstream.surface import Polygons  # noqa: E402
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams  # noqa: E402
from asset19_numbering import vertex_major  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.mesh_order import faces_cost, order_faces, order_polygons  # noqa: E402


class KT:
    """Adaptive binary code length per context (Krichevsky-Trofimov)."""

    def __init__(self) -> None:
        self.n = defaultdict(lambda: [0.5, 0.5])
        self.bits = 0.0

    def code(self, ctx: object, b: int) -> None:
        c = self.n[ctx]
        self.bits -= math.log2(c[b] / (c[0] + c[1]))
        c[b] += 1


def copy_choice_bits(split: np.ndarray, source: np.ndarray) -> tuple[float, float, int]:
    """(flag bits, rank bits, corners coded) of the per-corner copy choice over ``split`` in order."""
    copies = np.bincount(source)
    kt = KT()
    rank_bits = 0.0
    coded = 0
    seen: dict[int, list[int]] = defaultdict(list)       # welded -> copies in first-use order
    last: dict[int, int] = {}                             # welded -> copy last used
    edge: dict[tuple[int, int], tuple[int, int]] = {}     # welded edge -> (copy of min end, copy of max end)
    for t in range(split.shape[0]):
        s = split[t]
        w = source[s]
        for j in range(3):
            wj, cj = int(w[j]), int(s[j])
            if copies[wj] > 1:
                pred, rule = last.get(wj, -1), 0
                for i in range(j):        # decided corners: an edge whose other end has the same copy
                    key = (min(wj, int(w[i])), max(wj, int(w[i])))
                    if key in edge:
                        a, b = edge[key]
                        mine, other = (a, b) if wj < int(w[i]) else (b, a)
                        if other == int(s[i]):
                            pred, rule = mine, 1
                            break
                if rule == 0:
                    for i in range(j + 1, 3):
                        key = (min(wj, int(w[i])), max(wj, int(w[i])))
                        if key in edge:
                            a, b = edge[key]
                            pred, rule = (a if wj < int(w[i]) else b), 2
                            break
                hit = int(pred == cj)
                kt.code((rule, min(j, 1)), hit)
                if not hit:
                    options = len(seen[wj]) + (1 if len(seen[wj]) < copies[wj] else 0) - (1 if pred >= 0 else 0)
                    rank_bits += math.log2(max(options, 1))
                coded += 1
            if cj not in seen[wj]:
                seen[wj].append(cj)
            last[wj] = cj
        for i in range(3):
            a, b = i, (i + 1) % 3
            wa, wb = int(w[a]), int(w[b])
            if wa != wb:
                edge[(min(wa, wb), max(wa, wb))] = (int(s[a]), int(s[b])) if wa < wb else (int(s[b]), int(s[a]))
    return kt.bits, rank_bits, coded


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--quads", action="store_true")
    p.add_argument("--numbering", choices=["out", "trav", "file"], default="out",
                   help="of the welded vertices: vertex_order_flag 0's, 1's (8.1.5.1), the source file's")
    p.add_argument("--split-numbering", choices=["chart", "vertex"], default="chart",
                   help="of the split vertices: split_seams' chart by chart, or Blender's glTF exporter's "
                        "(each welded vertex's copies side by side, in welded order; asset19)")
    args = p.parse_args()
    for name in args.names:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        faces = np.asarray(a.faces, np.int64)
        for charts in args.charts:
            v = split_seams(a.frames, faces, grow_charts(faces, charts, seed=charts))
            if args.split_numbering == "vertex":
                v = vertex_major(v)
            Vout, V = v.frames.shape[1], a.frames.shape[1]
            if args.quads:
                quads = Polygons.from_lists(merge_quads(v.faces, seed=0))   # = _variants(...)[1] for chart
                tri, label, _ = diagonal_order(quads, Vout, v.frames[0])
                split_bits = faces_cost(tri, Vout) + count_diagonals(initial_states(), tri, label, Vout)
            else:
                tri = v.faces
                split_bits = faces_cost(order_faces(v.faces, Vout), Vout)
            # The welded vertices numbered as the coded vertices of vertex_order_flag 0: output
            # order restricted to each group's first member (8.1.5), so that the welded faces
            # see the same vertex order as the split ones (the file order of the source can
            # be far worse: horse-gallop's costs 14650 B).
            first_out = np.full(V, Vout, np.int64)
            np.minimum.at(first_out, v.source, np.arange(Vout))
            rank = np.empty(V, np.int64)
            rank[np.argsort(first_out, kind="stable")] = np.arange(V)
            source = rank[v.source]
            if args.numbering == "trav":
                from famc.bitstream.vertex_order import ordered_index
                first = first_out[v.source]
                source = ordered_index(first, Polygons.from_triangles(tri))
            elif args.numbering == "file":
                source = v.source
            welded = source[tri]
            o = order_polygons(Polygons.from_triangles(welded), V, polygons_flag=False)
            q = np.arange(3)[None, :]
            split_in_order = tri[o.order[:, None], (o.rotation[:, None] + q) % 3]
            assert np.array_equal(source[split_in_order], o.triangles)
            welded_bits = faces_cost(o.triangles, V)
            if args.quads:
                welded_bits += count_diagonals(initial_states(), split_in_order, label[o.order], Vout)
            flag, ranks, n = copy_choice_bits(split_in_order, source)
            print(f"{name} {charts}{' quads' if args.quads else ''} {args.split_numbering}/{args.numbering}: Vout {Vout} V {V} split {split_bits / 8:.0f} B, welded {welded_bits / 8:.0f} B, "
                  f"copy choice {(flag + ranks) / 8:.0f} B (flags {flag / 8:.0f} + ranks {ranks / 8:.0f}, "
                  f"{n} corners)", flush=True)


if __name__ == "__main__":
    main()
