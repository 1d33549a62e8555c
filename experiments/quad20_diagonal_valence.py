"""Which quad diagonal is the source's? Geometry against vertex valence (issue 11, quad20).

    python experiments/quad20_diagonal_valence.py dance chicken cow horse-gallop [--charts 100 300] [--seed 0]

experiments/quad20_substitution.py showed that the encoder's own triangulation
of benchmarks/assets.py's quads (the shorter first-frame diagonal) costs dance
2 KB over the source's (faces, first frame, residuals), for the ~10 % of quads
where the shorter diagonal is not the source's.  A source mesh of an animation
is regular: most vertices of the WELDED surface have 6 neighbours (4 on a
boundary).  Taking the wrong diagonal moves two vertices to 5 and two to 7.
This prints the share of quads whose chosen diagonal is the source's for

* shorter: the shorter diagonal in the first frame (encoder/triangulate.py today);
* delaunay: opposite angles summing below pi;
* valence: starting from the shorter, each quad flipped while that lowers
  sum over welded vertices of (valence - target)^2 + lam * log(chosen / other length),
  target 6 inside, 4 on the welded surface's boundary (iterated to a fixed point).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA  # noqa: E402

from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402


def polygon_degree(polys: list[list[int]], V: int) -> tuple[np.ndarray, np.ndarray]:
    """(V,) neighbours over polygon edges and whether each vertex is on a boundary edge."""
    e = np.array([(p[i], p[(i + 1) % len(p)]) for p in polys for i in range(len(p))])
    key = np.sort(e, axis=1)
    uniq, count = np.unique(key, axis=0, return_counts=True)
    deg = np.bincount(uniq.ravel(), minlength=V)
    boundary = np.zeros(V, dtype=bool)
    boundary[uniq[count == 1].ravel()] = True
    return deg, boundary


def valence_flip(quads: np.ndarray, deg0: np.ndarray, target: np.ndarray, geom: np.ndarray,
                 choice: np.ndarray, lam: float, sweeps: int = 20, power: float = 2.0) -> np.ndarray:
    """ICM over the diagonal choices (1: corners 1-3, 0: corners 0-2) of ``quads`` (welded ids)."""
    choice = choice.copy()
    deg = deg0.astype(np.int64).copy()
    ends = [quads[:, [0, 2]], quads[:, [1, 3]]]
    for q in range(len(quads)):
        deg[ends[choice[q]][q]] += 1
    for _ in range(sweeps):
        changed = 0
        for q in range(len(quads)):
            c = choice[q]
            lose, gain = ends[c][q], ends[1 - c][q]
            old = (np.abs(deg[lose] - target[lose]) ** power).sum() + (np.abs(deg[gain] - target[gain]) ** power).sum()
            new = ((np.abs(deg[lose] - 1 - target[lose]) ** power).sum()
                   + (np.abs(deg[gain] + 1 - target[gain]) ** power).sum())
            # geom[q] = log(len(1-3) / len(0-2)): the flip's change of lam * log(chosen / other) / 2.
            dg = lam * (geom[q] if c == 0 else -geom[q])
            if new - old + dg < 0:
                deg[lose] -= 1
                deg[gain] += 1
                choice[q] = 1 - c
                changed += 1
        if not changed:
            break
    return choice


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("sequences", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lam", type=float, nargs="+", default=[0.0, 1.0, 2.0, 4.0])
    a = p.parse_args()
    for name in a.sequences:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in a.charts:
            v = split_seams(anim.frames, anim.faces, grow_charts(anim.faces, charts, seed=a.seed + charts))
            polys = merge_quads(v.faces, a.seed)
            welded = [[int(v.source[i]) for i in pp] for pp in polys]
            V = int(v.source.max()) + 1
            quads = np.array([pp for pp in welded if len(pp) == 4])
            deg0, boundary = polygon_degree(welded, V)
            target = np.where(boundary, 4, 6)
            x = anim.frames[0].astype(np.float64)
            qa, qb, qd, qc = (x[quads[:, i]] for i in range(4))
            l13, l02 = np.linalg.norm(qb - qc, axis=1), np.linalg.norm(qa - qd, axis=1)
            short = (l13 <= l02).astype(np.int64)          # 1: corners 1-3 = the source's
            geom = np.log(l13 / l02)

            def ang(p_, q_, r_):
                u_, w_ = q_ - p_, r_ - p_
                return np.arccos(np.clip((u_ * w_).sum(1) / np.linalg.norm(u_, axis=1)
                                         / np.linalg.norm(w_, axis=1), -1, 1))
            dela = (ang(qa, qb, qc) + ang(qd, qc, qb) <= ang(qb, qd, qa) + ang(qc, qa, qd)).astype(np.int64)
            cells = [f"shorter {short.mean():.3f}", f"delaunay {dela.mean():.3f}"]
            for lam in a.lam:
                ch = valence_flip(quads, deg0, target, geom, short, lam)
                cells.append(f"val(lam={lam:g}) {ch.mean():.3f}")
            print(f"{name:<13} {charts:>4} quads {len(quads):>5}  " + "  ".join(cells), flush=True)


if __name__ == "__main__":
    main()
