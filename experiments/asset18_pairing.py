"""Random against structured quads on the test animations' seam variants (issue 11: is dance's 1.07x the random pairing?).

    python experiments/asset18_pairing.py [--sequences dance] [--charts 100] [--qp 30]

benchmarks/assets.py merges triangle pairs into quads by
:func:`~famc.conformance.evaluation.variants.merge_quads`: a random order of
triangles, each taking its first free neighbour, so the diagonals follow no
rule.  A modeller's quads are structured: a triangulated quad mesh splits each
quad along one diagonal, usually its longest edge.  ``structured`` here pairs
each triangle with the neighbour across its longest edge, greedily (shared
edges that are the longest edge of both triangles first, then of one, longest
first).  Prints bytes x and KG x of the seams, random-quads and structured-quads
cases against the welded original (same process, qp 30, jobs 1), and the
share of polygons that are quads.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import _quad, grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def structured_quads(faces: np.ndarray, x: np.ndarray) -> list[list[int]]:
    """Triangle pairs across their longest edges become quads (greedy), the rest stay triangles."""
    faces = np.asarray(faces, dtype=np.int64)
    e = np.stack([faces, np.roll(faces, -1, axis=1)], 2).reshape(-1, 2)       # edge i of face i // 3
    length = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    longest = (length.reshape(-1, 3) == length.reshape(-1, 3).max(1, keepdims=True)).ravel()
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    same = np.all(key[order[1:]] == key[order[:-1]], axis=1)
    a, b = order[:-1][same], order[1:][same]                                   # the two half-edges
    both = longest[a].astype(int) + longest[b]
    rank = np.lexsort((-length[a], -both))
    used = np.zeros(len(faces), dtype=bool)
    polygons: list[list[int]] = []
    for i in rank[both[rank] > 0].tolist():
        f, g = a[i] // 3, b[i] // 3
        if used[f] or used[g] or f == g:
            continue
        q = _quad(faces[f].tolist(), faces[g].tolist())
        if q is not None:
            used[f] = used[g] = True
            polygons.append(q)
    polygons += [faces[f].tolist() for f in np.nonzero(~used)[0]]
    return polygons


def _coded(frames, faces, qp, surface=None):
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1), surface=surface)
    return r, decode(r.data)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["dance"])
    p.add_argument("--charts", type=int, nargs="+", default=[100])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"{'sequence':<12} {'charts':>6} {'case':<11} {'quads %':>7} {'bytes':>6} {'bytes x':>7} {'KG x':>6}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        r0, d0 = _coded(a.frames, a.faces, args.qp)
        kg0 = kg_error(a.frames, d0.frames)
        print(f"{name:<12} {'-':>6} {'welded':<11} {'-':>7} {len(r0.data):>6} {1:>7.3f} {1:>6.3f}", flush=True)
        for charts in args.charts:
            v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=args.seed + charts))
            cases = [("seams", None), ("random", merge_quads(v.faces, seed=args.seed)),
                     ("structured", structured_quads(v.faces, v.frames[0]))]
            for label, quads in cases:
                if quads is None:
                    r, d = _coded(v.frames, v.faces, args.qp)
                    share = "-"
                else:
                    polygons = Polygons.from_lists(quads)
                    r, d = _coded(v.frames, polygons.fans()[0], args.qp, Surface(polygons))
                    got = d.surface.polygons.to_lists()
                    assert sorted(map(sorted, got)) == sorted(map(sorted, quads)), "polygons changed"
                    share = f"{100 * sum(len(q) == 4 for q in quads) / len(quads):.1f}"
                print(f"{name:<12} {charts:>6} {label:<11} {share:>7} {len(r.data):>6} "
                      f"{len(r.data) / len(r0.data):>7.3f} {kg_error(v.frames, d.frames) / kg0:>6.3f}", flush=True)


if __name__ == "__main__":
    main()
