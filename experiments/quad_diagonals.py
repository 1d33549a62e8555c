"""Which quad diagonal codes cheapest? (issue 11) Mesh bits of the quads variant per triangulation rule.

    python experiments/quad_diagonals.py dance [--charts 100 300] [--full RULE ...] [--holdout]

For the quads variant of benchmarks/assets.py (same charts and seeds) every
quad is triangulated by a rule, the triangles ordered and priced as
encoder.asset_mesh prices them (mesh_faces( ) + polygon_diagonals( ) +
mesh_first_frame( ), bytes); ``--full`` also encodes the variant with the
rules named and prints the stream bytes.  Rules:

* short: the shorter diagonal in the first frame (encoder.triangulate's);
* source: the diagonal of the source triangles (an oracle: the quads are
  merge_quads' triangle pairs, the shared edge is corners 1-3);
* other: the diagonal the source did not have (the oracle's opposite);
* valence: greedily the diagonal whose ends have the fewer edges so far;
* delaunay: the larger smallest angle of the two triangles (first frame);
* flat: the smaller bend of the two triangles (first frame);
* regular: from the shorter diagonals, quads flipped while that lowers
  sum (valence - 6)^2 of the welded vertices; regular-flat: the same from flat.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import famc.encoder.triangulate as tri
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.layout import plan
from famc.encoder import asset_mesh

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
ORIGINAL = tri._fan_rotation


def _quads(P: Polygons, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sel = np.flatnonzero(P.degrees == 4)
    return sel, rest[P.corners[P.offsets[sel][:, None] + np.arange(4)]]


def _min_angle(a, b, c):
    """Smallest angle of each triangle (a, b, c)."""
    def ang(p, q, r):
        u, w = q - p, r - p
        cos = (u * w).sum(-1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1), 1e-30)
        return np.arccos(np.clip(cos, -1, 1))
    return np.minimum(np.minimum(ang(a, b, c), ang(b, c, a)), ang(c, a, b))


def _bend(a, b, c, d):
    """Minus the cosine between the normals of (a, b, c) and (a, c, d): the fold at a-c."""
    n1, n2 = np.cross(b - a, c - a), np.cross(c - a, d - a)
    cos = (n1 * n2).sum(-1) / np.maximum(np.linalg.norm(n1, axis=-1) * np.linalg.norm(n2, axis=-1), 1e-30)
    return -cos


def rule_rotation(rule: str, P: Polygons, rest: np.ndarray) -> np.ndarray:
    """(P,) the fan start of every polygon under ``rule`` (quads: 0 = diagonal 0-2, 1 = 1-3)."""
    rot = ORIGINAL(P, rest, False)
    sel, x = _quads(P, rest)
    if rule == "short":
        return rot
    if rule in ("source", "other"):
        rot[sel] = 1 if rule == "source" else 0
    elif rule == "delaunay":
        m0 = np.minimum(_min_angle(x[:, 0], x[:, 1], x[:, 2]), _min_angle(x[:, 0], x[:, 2], x[:, 3]))
        m1 = np.minimum(_min_angle(x[:, 1], x[:, 2], x[:, 3]), _min_angle(x[:, 1], x[:, 3], x[:, 0]))
        rot[sel] = np.where(m1 > m0, 1, 0)
    elif rule == "flat":
        b0 = _bend(x[:, 0], x[:, 1], x[:, 2], x[:, 3])
        b1 = _bend(x[:, 1], x[:, 2], x[:, 3], x[:, 0])
        rot[sel] = np.where(b1 < b0, 1, 0)
    elif rule == "valence":
        edges = set()
        for p in P.to_lists():
            for k in range(len(p)):
                edges.add(tuple(sorted((p[k], p[(k + 1) % len(p)]))))
        val = np.bincount(np.array(list(edges)).ravel(), minlength=rest.shape[0])
        q = P.corners[P.offsets[sel][:, None] + np.arange(4)]
        for i, (a, b, c, d) in enumerate(q.tolist()):
            s0, s1 = val[a] + val[c], val[b] + val[d]
            r = 1 if s1 < s0 else 0 if s0 < s1 else rot[sel[i]] % 2
            rot[sel[i]] = r
            if r: val[b] += 1; val[d] += 1
            else: val[a] += 1; val[c] += 1
    elif rule in ("regular", "regular-flat"):
        if rule == "regular-flat":
            rot = rule_rotation("flat", P, rest)
        rot[sel] = _regular(P, rest, sel, rot[sel] % 2)
    else:
        raise SystemExit(f"unknown rule {rule}")
    return rot


def _regular(P: Polygons, rest: np.ndarray, sel: np.ndarray, r: np.ndarray, sweeps: int = 10) -> np.ndarray:
    """Flip quad diagonals while that lowers sum (valence - 6)^2 of the welded vertices."""
    _, first = np.unique(rest, axis=0, return_inverse=True)          # welded by rest position
    first = first.reshape(-1)
    W = int(first.max()) + 1
    q = first[P.corners[P.offsets[sel][:, None] + np.arange(4)]]
    edges = []
    for p in P.to_lists():
        for k in range(len(p)):
            edges.append(tuple(sorted((int(first[p[k]]), int(first[p[(k + 1) % len(p)]])))))
    d = np.where(r[:, None] == 1, q[:, [1, 3]], q[:, [0, 2]])
    alle = set(edges) | set(map(tuple, np.sort(d, axis=1).tolist()))
    val = np.bincount(np.array(list(alle)).ravel(), minlength=W).astype(np.int64)
    r = r.copy()
    for _ in range(sweeps):
        changed = 0
        for i in range(q.shape[0]):
            a, b, c, e = q[i]
            if r[i]:
                a, b, c, e = b, c, e, a          # current diagonal a-c, the other b-e
            delta = (2 * (6 - val[a]) + 1) + (2 * (6 - val[c]) + 1) + (2 * (val[b] - 6) + 1) + (2 * (val[e] - 6) + 1)
            if delta < 0:
                val[a] -= 1; val[c] -= 1; val[b] += 1; val[e] += 1
                r[i] ^= 1
                changed += 1
        if not changed:
            break
    return r


def priced(layout, cfg) -> dict[str, float]:
    """Bytes of mesh_faces( ), polygon_diagonals( ) and mesh_first_frame( ) as asset_mesh prices them."""
    d = tri.diagonal_order(layout.surface.polygons, layout.num_output_vertices, layout.rest)
    from famc.bitstream.diagonals import count_diagonals, initial_states
    from famc.encoder.mesh_order import faces_cost
    V = layout.num_output_vertices
    return {"faces": faces_cost(d[0], V) / 8,
            "diag": count_diagonals(initial_states(), d[0], d[1], V) / 8,
            "first": asset_mesh._first_frame_bits(layout, d[0], cfg) / 8}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--rules", nargs="+", default=["short", "source", "flat", "regular", "regular-flat"])
    p.add_argument("--full", nargs="*", default=[])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--holdout", action="store_true",
                   help="polygon_holdout.py's variant instead (200 charts, seed 7, quads + pentagons)")
    args = p.parse_args()
    cfg = EncoderConfig(qp=args.qp).resolved()
    for name in args.names:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in [200] if args.holdout else args.charts:
            v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=7 if args.holdout else charts))
            if args.holdout:
                from polygon_holdout import pentagons
                P = Polygons.from_lists(pentagons(merge_quads(v.faces, seed=7)))
            else:
                P = Polygons.from_lists(merge_quads(v.faces, seed=0))
            for rule in args.rules:
                tri._fan_rotation = lambda polys, rest, keep, r=rule: rule_rotation(r, polys, rest) \
                    if rest is not None and not keep else ORIGINAL(polys, rest, keep)
                layout = plan(v.frames, P.fans()[0], Surface(P))
                c = priced(layout, cfg)
                line = f"{name} {charts} {rule:<9} " + " ".join(f"{k} {b:8.0f}" for k, b in c.items()) \
                    + f" sum {sum(c.values()):8.0f}"
                if rule in args.full:
                    from famc.encoder.pipeline import encode_animation
                    r = encode_animation(v.frames, P.fans()[0], EncoderConfig(qp=args.qp, jobs=1), surface=Surface(P))
                    line += f"  stream {len(r.data)} B"
                print(line, flush=True)
            tri._fan_rotation = ORIGINAL


if __name__ == "__main__":
    main()
