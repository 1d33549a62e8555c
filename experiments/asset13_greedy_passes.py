"""What each greedy pass of every face-order search gains on the quads variants (issue 11, session 13).

    python experiments/asset13_greedy_passes.py [horse-gallop dance ...]

Wraps mesh_order.order_polygons so that every search an asset encode runs (the three
triangulation rules of the split diagonals, the split fans, the welded fans, the welded
diagonals) prints the bytes of each candidate (input, newest, greedy1 ...), then encodes
benchmarks/assets.py's quads at 100 charts (chart numbering) and 300 charts (vertex
numbering).  The memo is bypassed (every search is priced from scratch).

Measured 2026-12-21 on b063b0c (bytes of mesh_faces( ) alone, fresh states)::

    horse-gallop 300 vertex  rules     greedy1..: 23073 23032 | 22628 22544 22543 | 22597 22560
                             split fans            24493 24483 24485
                             welded fans           18503 18490
                             welded diagonals      15130 15054 15051 15051 15051 15051
    dance 300 vertex         welded diagonals      7185 6777 (the largest later-pass gain seen)
    dance 100 chart          rule "shorter"        9427 9568 9580 (greedy1 the cheapest)

Later passes gain 0.1-0.5 % except that one welded form; input and newest never win on
these assets.  So asset_mesh prices every form on its first pass and searches only the
chosen one on (PRICING_PASSES).
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder import asset_mesh, mesh_order as mo, triangulate  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402

_real = mo.order_polygons


def _logged(polygons, num_vertices, keep_order=False, polygons_flag=None, passes=mo.MAX_PASSES):
    fans = mo._checked(polygons, num_vertices, polygons_flag)
    if not keep_order and polygons.count >= 2:
        orders = mo.candidate_polygon_orders(polygons, num_vertices, fans)
        bits = {n: round(mo.faces_cost(o.triangles, num_vertices, o.fan_start if fans else None) / 8)
                for n, o in orders.items()}
        print(f"  search of {polygons.count} polygons (passes {passes}, fans {fans}):", bits, flush=True)
    return _real(polygons, num_vertices, keep_order, polygons_flag, passes)


def main() -> None:
    for m in (mo, asset_mesh, triangulate):
        m.order_polygons = _logged
    for seq in sys.argv[1:] or ["horse-gallop", "dance"]:
        a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
        for charts, numbering in ((100, "chart"), (300, "vertex")):
            v, _, cases, _ = A._variants(a.frames, a.faces, charts, 0, numbering)
            _, faces, surface = cases[1]
            print(seq, charts, numbering, flush=True)
            A._coded(v.frames, faces, 30, surface)


if __name__ == "__main__":
    main()
