"""Would diagonal_flag code cheaper with a geometric context? (issue 11, quad18; an estimate)

    python experiments/quad18_diag_geometry.py dance [--charts 100 300]

For the quads variant of benchmarks/assets.py coded as asset_mesh codes it
(shorter diagonal, free triangle order, polygon_diagonals( )), every
diagonal_flag of the walk is traced; the ideal adaptive code length (KT per
context) of the flags is printed with today's contexts (diagCtx) and with
diagCtx plus "the edge is the longest of both its triangles in the first
frame" (the decoder would know the first frame if polygon_diagonals( )
followed mesh_first_frame( )).  Not normative: an estimate to choose by.

Measured (flags, ones = quads, bytes coded / KT today / KT with the edge test):
dance 100 19324 flags, 6245 ones, 1092 / 1098 / 1076; dance 300 1118 / 1084 /
1058; horse 100 1465 / 1391 / 1334; chicken 100 497 / 469 / 456; cow 100
478 / 450 / 435.  The diagonals cost 1.40 bits a quad on dance (1.59 horse):
the benchmark's quads are merge_quads' random matching of triangle pairs, so
which neighbour is the partner is close to incompressible; a geometric
context saves 2-4 % of it (20-60 B), not the 1.7-3.5 kB the target needs.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

from famc.bitstream.cabac import sink  # noqa: E402
from famc.bitstream.cabac.coder import CabacEncoder  # noqa: E402
from famc.bitstream.diagonals import encode_diagonals  # noqa: E402
from famc.bitstream.mesh import MESH_PRE_CTX_STATE  # noqa: E402
from famc.bitstream.polygon_kernels import MAX_TRIANGLE_ELEMENTS  # noqa: E402
from famc.encoder import asset_mesh  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402


def kt_bits(keys: list, bins: np.ndarray) -> float:
    n = defaultdict(lambda: [0.5, 0.5])
    bits = 0.0
    for k, b in zip(keys, bins.tolist()):
        c = n[k]
        bits -= math.log2(c[b] / (c[0] + c[1]))
        c[b] += 1
    return bits


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    for name in args.names:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            v, _, cases, _ = _variants(a.frames, a.faces, charts, 0)
            _, faces, surface = cases[1]
            layout = plan(v.frames, faces, surface)
            tri, label, _ = asset_mesh._candidates(layout, False)[0]
            V = layout.num_output_vertices
            trace = sink.new_trace(MAX_TRIANGLE_ELEMENTS * tri.shape[0])
            enc = CabacEncoder(MESH_PRE_CTX_STATE, capacity=tri.shape[0] + 64)
            rows = encode_diagonals(enc, tri, label, V, trace)
            coded = 8 * len(enc.finish())
            tr = trace[:rows]
            t, j, u = tr[:, sink.T_I0], tr[:, sink.T_I1], tr[:, sink.T_I2]
            bins, ctx = tr[:, sink.T_VALUE], tr[:, sink.T_CTX]
            x = layout.rest[tri]                                    # (T, 3, 3)
            length = np.linalg.norm(x[:, [1, 2, 0]] - x, axis=2)   # edge k: corner k -> k + 1
            longest = np.argmax(length, axis=1)
            a_, b_ = tri[t, j], tri[t, (j + 1) % 3]
            ku = np.argmax((tri[u] == b_[:, None]) & (tri[u][:, [1, 2, 0]] == a_[:, None]), axis=1)
            geo = (longest[t] == j) & (longest[u] == ku)
            base = kt_bits(list(ctx.tolist()), bins)
            with_geo = kt_bits(list(zip(ctx.tolist(), geo.tolist())), bins)
            print(f"{name} {charts}: {rows} flags ({int(bins.sum())} ones), coded {coded / 8:.0f} B, "
                  f"KT diagCtx {base / 8:.0f} B, KT diagCtx+longest {with_geo / 8:.0f} B; "
                  f"P(1 | longest) {bins[geo].mean():.3f}, P(1 | not) {bins[~geo].mean():.3f}", flush=True)


if __name__ == "__main__":
    main()
