"""How much information does benchmarks/assets.py's RANDOM quad pairing carry? (issue 11, quad20)

    python experiments/quad20_pairing_entropy.py dance [--charts 100] [--train 200] [--seed 0]

variants.merge_quads visits the triangles in a random order and pairs each
unused one with its first unused neighbour (face_adjacency order).  Given the
triangle mesh, the pairing M is random; H(M | mesh) is what any coder of
these polygons must spend on top of the triangles (less at most one bit per
quad for the diagonal, which the polygons do not say: the source triangles
are one of the polygons' 2^quads triangulations).

The entropy is estimated as a code length: the triangles are visited in a
canonical order (their index, or a breadth-first traversal), and each one
not yet paired codes its partner among its still-free neighbours (or none)
with a probability table per context, trained on ``--train`` pairings of
other seeds of the same mesh and evaluated on the benchmark's seed.  A
causal model's expected code length is >= the entropy, so these are upper
bounds on H(M | mesh); a richer context that no longer lowers it says the
bound is close.  Contexts:

* ``free``: the number of free neighbours;
* ``slots``: each adjacency slot's state (none / taken / free);
* ``slots+deg``: that, plus every free neighbour's own free degree (1..3);
* ``slots+deg2``: that, plus the free degrees of the free neighbours' free neighbours (summed, capped).

It also prints the share of quads whose shorter first-frame diagonal is not
the source's, times the binary entropy of that share (what a geometric rule
leaves open about the source triangulation, bits per quad).
"""
from __future__ import annotations

import argparse
import sys
from collections import defaultdict, deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA  # noqa: E402

from famc.conformance.evaluation.variants import face_adjacency, grow_charts, merge_quads, split_seams  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402


def partners(faces: np.ndarray, adj: list[list[int]], seed: int) -> np.ndarray:
    """(T,) the partner triangle of every triangle in merge_quads(faces, seed) (-1: a triangle)."""
    polys = merge_quads(faces, seed)
    index = {tuple(sorted(f)): i for i, f in enumerate(faces.tolist())}
    partner = np.full(len(faces), -1, dtype=np.int64)
    for q in polys:
        if len(q) == 4:
            a, b, d, c = q
            f, g = index[tuple(sorted((a, b, c)))], index[tuple(sorted((c, b, d)))]
            partner[f], partner[g] = g, f
    return partner


def bfs_order(adj: list[list[int]]) -> np.ndarray:
    T = len(adj)
    seen = np.zeros(T, dtype=bool)
    order = []
    for s in range(T):
        if seen[s]:
            continue
        seen[s] = True
        queue = deque([s])
        while queue:
            f = queue.popleft()
            order.append(f)
            for g in adj[f]:
                if not seen[g]:
                    seen[g] = True
                    queue.append(g)
    return np.asarray(order)


def decisions(partner: np.ndarray, adj: list[list[int]], order: np.ndarray, kind: str):
    """(context, outcome) of every triangle coded in ``order`` (those not paired by an earlier one)."""
    T = len(adj)
    done = np.zeros(T, dtype=bool)      # its partner (or none) is known
    out = []

    def free(g):
        return not done[g]

    def free_degree(g):
        return sum(1 for h in adj[g] if free(h))
    for t in order.tolist():
        if done[t]:
            continue
        done[t] = True                   # t itself is being decided
        slots = [(g if free(g) else -1) for g in adj[t]]
        cands = [g for g in slots if g >= 0]
        if kind == "free":
            ctx = (len(cands),)
        else:
            state = tuple(0 if g < 0 else 1 for g in slots) + (2,) * (3 - len(slots))
            ctx = state
            if kind in ("slots+deg", "slots+deg2"):
                ctx += tuple(free_degree(g) if g >= 0 else 0 for g in slots)
            if kind == "slots+deg2":
                ctx += tuple(min(sum(free_degree(h) for h in adj[g] if free(h)), 6) if g >= 0 else 0
                             for g in slots)
        p = partner[t]
        outcome = slots.index(p) if p >= 0 else 3
        if p >= 0:
            done[p] = True
        out.append((ctx, outcome))
    return out


def code_length(train: list, test: list) -> float:
    counts: dict = defaultdict(lambda: np.zeros(4))
    for ctx, o in train:
        counts[ctx][o] += 1
    bits = 0.0
    for ctx, o in test:
        c = counts[ctx] + 0.05
        bits -= np.log2(c[o] / c.sum())
    return bits


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("sequences", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100])
    p.add_argument("--train", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    kinds = ["free", "slots", "slots+deg", "slots+deg2"]
    print(f"{'sequence':<13} {'charts':>6} {'quads':>6} {'order':<6} " + " ".join(f"{k:>11}" for k in kinds)
          + f" {'not-short':>9} {'h(.)B':>6}")
    for name in a.sequences:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in a.charts:
            v = split_seams(anim.frames, anim.faces, grow_charts(anim.faces, charts, seed=a.seed + charts))
            faces = v.faces
            adj = face_adjacency(faces)
            test = partners(faces, adj, a.seed)
            trains = [partners(faces, adj, 1000 + s) for s in range(a.train)]
            nq = int((test >= 0).sum() // 2)
            x = v.frames[0]
            q = np.array([pq for pq in merge_quads(faces, a.seed) if len(pq) == 4])
            qa, qb, qd, qc = (x[q[:, i]] for i in range(4))
            wrong = float((np.linalg.norm(qb - qc, axis=1) > np.linalg.norm(qa - qd, axis=1)).mean())
            hb = 0.0 if wrong in (0.0, 1.0) else -(wrong * np.log2(wrong) + (1 - wrong) * np.log2(1 - wrong))
            for oname, order in (("index", np.arange(len(faces))), ("bfs", bfs_order(adj))):
                cells = []
                for kind in kinds:
                    tr = [d for m in trains for d in decisions(m, adj, order, kind)]
                    cells.append(code_length(tr, decisions(test, adj, order, kind)) / 8)
                print(f"{name:<13} {charts:>6} {nq:>6} {oname:<6} " + " ".join(f"{c:>9.0f} B" for c in cells)
                      + f" {wrong:>9.3f} {hb * nq / 8:>6.0f}", flush=True)


if __name__ == "__main__":
    main()
