"""Whether the quads' triangulation rules rank alike before their greedy pass (issue 11, session 14).

    python experiments/asset14_rule_ranking.py [--seed 0] [horse-gallop dance ...]

encoder.asset_mesh._cheapest_diagonals prices each rule of encoder.triangulate.RULES
(shorter, regular, annealed) by mesh_faces( ) + polygon_diagonals( ) + mesh_first_frame( )
over its triangles in the order of their search's first greedy pass (0.07 s a pass on
horse-gallop's quads).  Ranked on the cheaper of the input and ``newest`` orders instead
(no greedy pass), only the winner would need its first pass; where the winner is the same
the stream is byte-identical.  This prints, for benchmarks/assets.py's quads (100/300
charts, both numberings), each rule's price at 0 and 1 greedy passes.

Measured 2026-12-21 on 37384bf (qp 30, seed 0; bytes at 0 / 1 passes): the pass-0 winner
is the pass-1 winner on 14 of 16 rows; it differs on horse-gallop 100 chart (regular and
annealed 4 B apart at pass 0, 38 B at pass 1) and cow 300 vertex (shorter 0.14 % behind
at pass 0, 25 B ahead at pass 1).  Every rule wins somewhere (shorter on all four chicken
rows, regular on horse and cow, annealed on dance).  A rule more than 1 % behind at pass 0
never won, but skipping those saves one or two passes only where they are far behind
(horse's shorter, dance's shorter and regular), about what pricing all three at pass 0
adds (the diagonals and first frame over the pass-0 order, ~30 ms a rule on horse): no
gain.  Not built.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder import asset_mesh as am  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.triangulate import RULES, diagonal_bits, diagonal_order, fan_rotation  # noqa: E402

ROWS: list[str] = []


def _ranked(layout, keep_order, cfg):
    polygons, V = layout.surface.polygons, layout.num_output_vertices
    prices = {}
    for passes in (0, 1):
        for rule in RULES:
            rotation = fan_rotation(polygons, layout.rest, keep_order, layout.first, rule)
            got = diagonal_order(polygons, V, layout.rest, keep_order, rotation=rotation, passes=passes)
            if got is not None:
                prices[passes, rule] = (diagonal_bits(got[0], got[1], V) + am._first_frame_bits(layout, got[0], cfg)) / 8
    best = {p: min(RULES, key=lambda r: prices.get((p, r), float("inf"))) for p in (0, 1)}
    ROWS.append("  ".join(f"{r} {prices.get((0, r), 0):.0f}/{prices.get((1, r), 0):.0f}" for r in RULES)
                + f"  -> {best[0]} / {best[1]} {'same' if best[0] == best[1] else 'DIFFERS'}")
    return _real(layout, keep_order, cfg)


_real = am._cheapest_diagonals


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="*", default=["horse-gallop", "dance", "chicken", "cow"])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    am._cheapest_diagonals = _ranked
    for seq in args.sequences:
        a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
        for charts in (100, 300):
            for numbering in ("chart", "vertex"):
                v, _, cases, _ = A._variants(a.frames, a.faces, charts, args.seed, numbering)
                _, faces, surface = next(c for c in cases if c[0] == "quads")
                ROWS.clear()
                A._coded(v.frames, faces, 30, surface)
                print(f"{seq} {charts} {numbering}: " + " | ".join(ROWS), flush=True)


if __name__ == "__main__":
    main()
