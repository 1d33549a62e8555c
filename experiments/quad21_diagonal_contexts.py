"""What richer diagonal_flag contexts would save (issue 11, quad21; a measurement, nothing normative built).

    python experiments/quad21_diagonal_contexts.py [--sequences dance chicken] [--charts 100 300]
                                                   [--numbering chart] [--seed 0]

polygon_diagonals( ) (8.1.4.2) is decoded after mesh_faces( ), so its contexts
may read every triangle, later ones included.  This replays the walk of
bitstream/polygon_kernels.walk_diagonals in Python over the triangles and labels
the encoder codes today (benchmarks/assets.py's quads, the encoder's chosen
triangulation and order), with the coder's state machine and bin costs
(sink.BIN_COST, one adaptive state per context from the block's initial state),
and prints the bytes under

* ``main``: ctxIdx of 8.1.4.2 (merged, the twin's polygon size > 1, twin in t - 1);
* ``free``: that, plus the free degrees of t and of the twin's triangle u: the
  triangles across their edges (all of them, earlier or later in the order)
  still in polygons of one triangle and not refused by a 0 flag between them,
  capped at 3 (the pairing is a matching of the dual graph: a triangle whose
  other neighbours are all taken is likely this one's partner);
* ``free+rank``: that, plus whether this is t's first flag;
* ``others``: main's, plus the free degrees of t and u not counting each other
  (capped at 2); ``others-prev``: the same without the t - 1 bit.

Figures (seed 0, chart numbering; main / free / others): dance 100 charts
1104.0 / 928.9 / 928.9 B, 300 charts 1108.3 / 927.4 / 927.4 B (the walk's own
count: 1108 B); chicken 100 489.2 / 435.7 / 435.7 B, 300 452.9 / 389.1 / 383.9 B.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

from famc.bitstream.cabac.sink import BIN_COST, ONE_BIT  # noqa: E402
from famc.bitstream.cabac.tables import PACKED_NEXT_LPS, PACKED_NEXT_MPS  # noqa: E402
from famc.bitstream.diagonals import initial_states  # noqa: E402
from famc.bitstream.mesh_kernels import CTX_DIAG, MAX_WALK  # noqa: E402
from famc.encoder.asset_mesh import _cheapest_diagonals  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402


def _neighbours(tris: np.ndarray) -> list[list[int]]:
    """Every triangle's triangles across its edges (opposite half-edges)."""
    where: dict[tuple[int, int], list[int]] = {}
    for t, (a, b, c) in enumerate(tris.tolist()):
        for e in ((a, b), (b, c), (c, a)):
            where.setdefault(e, []).append(t)
    out: list[list[int]] = [[] for _ in range(len(tris))]
    for (a, b), ts in where.items():
        for u in where.get((b, a), []):
            for t in ts:
                if u != t and u not in out[t]:
                    out[t].append(u)
    return out


def replay(tris: np.ndarray, label: np.ndarray, V: int, kinds: tuple[str, ...]) -> dict[str, float]:
    """Bytes of the diagonal flags of ``tris``/``label`` under each context kind."""
    init = int(initial_states()[CTX_DIAG])
    T = tris.shape[0]
    nb = _neighbours(tris)
    states = {k: {} for k in kinds}
    cost = {k: 0 for k in kinds}
    head = np.full(V, -1, np.int64)
    nxt = np.zeros(3 * T, np.int64)
    live = np.ones(3 * T, bool)
    rep = np.arange(T)
    size = np.ones(T, np.int64)
    refused: set[tuple[int, int]] = set()

    def find(x: int) -> int:
        while rep[x] != x:
            rep[x] = rep[rep[x]]
            x = rep[x]
        return x

    def free(x: int, but: int = -1, cap: int = 3) -> int:
        n = 0
        for y in nb[x]:
            if y != but and size[find(y)] == 1 and (min(x, y), max(x, y)) not in refused:
                n += 1
        return min(n, cap)

    for t in range(T):
        merged, first = 0, 1
        for j in range(3):
            a, b = tris[t, j], tris[t, (j + 1) % 3]
            x = head[a]
            for _ in range(MAX_WALK):
                if x < 0:
                    break
                u, k = x // 3, x % 3
                h = 3 * u + (k + 2) % 3
                x = nxt[x]
                if not (tris[u, (k + 2) % 3] == b and live[h]):
                    continue
                pu, pt = find(u), find(t)
                if pu == pt:
                    continue
                base = (merged, int(size[pu] > 1), int(u == t - 1))
                value = int(label[u] == label[t])
                extra = (free(t), free(u)) if base[:2] == (0, 0) else ()
                other = (free(t, u, 2), free(u, t, 2)) if base[:2] == (0, 0) else ()
                for kind in kinds:
                    c = {"main": base, "free": base + extra, "free+rank": base + extra + (first,),
                         "others": base + other, "others-prev": base[:2] + other}[kind]
                    s = states[kind].get(c, init)
                    cost[kind] += BIN_COST[(s << 1) | (1 if value != (s & 1) else 0)]
                    states[kind][c] = PACKED_NEXT_MPS[s] if value == (s & 1) else PACKED_NEXT_LPS[s]
                first = 0
                if value:
                    live[3 * t + j] = live[h] = False
                    r, o = (pu, pt) if pu < pt else (pt, pu)
                    rep[o] = r
                    size[r] += size[o]
                    merged = 1
                    break
                refused.add((min(t, u), max(t, u)))
        for j in range(3):
            v = tris[t, j]
            nxt[3 * t + j] = head[v]
            head[v] = 3 * t + j
    return {k: c / ONE_BIT / 8 for k, c in cost.items()}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sequences", nargs="+", default=["dance", "chicken"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--numbering", nargs="+", default=["chart"])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    kinds = ("main", "free", "free+rank", "others", "others-prev")
    cfg = EncoderConfig(qp=30).resolved()
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            for numbering in args.numbering:
                v, _, cases, _ = _variants(a.frames, a.faces, charts, args.seed, numbering)
                layout = plan(v.frames, cases[1][1], cases[1][2])
                got = _cheapest_diagonals(layout, False, cfg)
                b = replay(got[0], got[1], layout.num_output_vertices, kinds)
                print(f"{name:<13} {charts:>4} {numbering:<6} " + "  ".join(f"{k} {b[k]:7.1f} B" for k in kinds),
                      flush=True)


if __name__ == "__main__":
    main()
