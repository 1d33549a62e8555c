"""How much of the seams' face cost is the exporter's vertex numbering? (issue 11, quad18)

    python experiments/quad18_numbering.py dance [--charts 100 300]

mesh_faces( ) bytes (order_faces: the encoder's order search, then the
normative walk over the counting sink) of

* welded: the welded original over its file numbering (what the benchmark's
  baseline codes);
* seams/out: the seams variant over its output numbering (what the asset
  codes: split_seams numbers the copies chart by chart in first use);
* seams/source: the same split triangles with the split vertices renumbered
  by (source vertex, chart), i.e. the source file's order with each copy next
  to its original: the seams alone at the original's numbering;
* welded/face-order: the welded original renumbered in the first use of its
  file's face order (how split_seams numbers each chart's copies);
* welded/random and welded/first-use: the welded original under a random
  numbering and under the first-use order of its own best order from the
  random one (the search cannot recover a good numbering from a poor one).

Measured (bytes):

    face-order: dance 7427, horse 14007, chicken 5205, cow 3922
    dance    welded 6537,  random 29683, first-use 19856; seams100 out 8885, source 13907; seams300 out 9398
    horse    welded 14650, random 36606, first-use 24422; seams100 out 13795; seams300 out 13680
    chicken  welded 5284,  random 11536, first-use 7752;  seams100 out 4811;  seams300 out 4343
    cow      welded 3824,  random 11174, first-use 7719;  seams100 out 4072;  seams300 out 3973

mesh_faces( ) depends on the vertex numbering mostly through the order
search (mesh_order's "newest" groups by the largest index): from a random
numbering even its own first-use relabelling stays 3x dance's file order.
Dance's welded baseline enjoys an unusually good file numbering (3.7 bits a
triangle); the exporter's renumbered seams cannot have it: renumbered as
split_seams numbers a chart, the welded dance costs 7427 B, so 890 of the
seams' +2360 B (100 charts) are the numbering and 1460 the seams.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA  # noqa: E402

from famc.conformance.evaluation.variants import grow_charts, split_seams  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.mesh_order import faces_cost, order_faces  # noqa: E402


def cost(faces: np.ndarray, V: int) -> float:
    return faces_cost(order_faces(faces, V), V) / 8


def first_use(faces: np.ndarray, V: int) -> np.ndarray:
    """(V,) new label of every vertex: its rank of first use in ``faces`` (unused ones last)."""
    _, idx = np.unique(faces.reshape(-1), return_index=True)
    used = np.unique(faces.reshape(-1))
    lab = np.full(V, -1, np.int64)
    lab[used[np.argsort(idx, kind="stable")]] = np.arange(used.size)
    rest = np.flatnonzero(lab < 0)
    lab[rest] = np.arange(used.size, V)
    return lab


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    a = read_animation(DATA / f"{args.name}.obj", DATA / f"{args.name}.pc2")
    f = np.asarray(a.faces, np.int64)
    V = a.frames.shape[1]
    row = {"welded": cost(f, V), "welded/face-order": cost(first_use(f, V)[f], V)}
    rnd = np.random.default_rng(0).permutation(V)[f]
    row["welded/random"] = cost(rnd, V)
    row["welded/first-use"] = cost(first_use(order_faces(rnd, V), V)[rnd], V)
    for charts in args.charts:
        v = split_seams(a.frames, f, grow_charts(f, charts, seed=charts))
        Vout = v.frames.shape[1]
        chart_of = np.zeros(Vout, np.int64)
        chart_of[v.faces.reshape(-1)] = np.repeat(v.charts, 3)
        lab = np.empty(Vout, np.int64)
        lab[np.lexsort((chart_of, v.source))] = np.arange(Vout)
        row[f"seams{charts}/out"] = cost(v.faces, Vout)
        row[f"seams{charts}/source"] = cost(lab[v.faces], Vout)
    print(args.name, "  ".join(f"{k} {b:.0f} B" for k, b in row.items()), flush=True)


if __name__ == "__main__":
    main()
