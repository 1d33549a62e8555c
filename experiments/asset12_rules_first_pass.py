"""The quads' triangulation rules ranked by their face order's first greedy pass against the full search (issue 11).

    python experiments/asset12_rules_first_pass.py dance horse-gallop chicken cow

For benchmarks/assets.py's quads (seed 0, 100/300 charts, both numberings) prints each rule's
price (mesh_faces + polygon_diagonals + mesh_first_frame, bytes) with the full face-order
search and with its first pass only, the winner of each and the CPU.  Measured (session 12):
the first pass ranks the rules as the full search on 13 of 16 rows, not on chicken 100 chart,
chicken 300 vertex and cow 300 vertex (margins 8-125 B); it would save about 0.4 s of horse's
8.5 s, short of its 1.3x time target, so it was not landed.  Winners: annealed on dance,
regular on horse and cow, all three on chicken.
"""
import sys, time
import numpy as np
from pathlib import Path
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks")); sys.path.insert(0, str(ROOT / "experiments"))
from assets import DATA, _variants
from famc.encoder.formats import read_animation
from famc.encoder.config import EncoderConfig
from famc.encoder.layout import plan
from famc.encoder import asset_mesh as am
from famc.encoder.triangulate import RULES, diagonal_order, diagonal_bits
from famc.encoder import mesh_order
full = mesh_order.greedy_polygon_orders
def one(*a, **k):
    k["passes"] = 1
    return full(*a, **k)
for seq in sys.argv[1:]:
    anim = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
    for charts in (100, 300):
        for numbering in ("chart", "vertex"):
            v, _, cases, _ = _variants(anim.frames, anim.faces, charts, 0, numbering)
            layout = plan(v.frames, cases[1][1], cases[1][2])
            cfg = EncoderConfig(qp=30, jobs=1).resolved()
            V = layout.num_output_vertices
            out = []
            for label, fn in (("full", full), ("pass1", one)):
                mesh_order.greedy_polygon_orders = fn
                prices, t = [], time.process_time()
                for rule in RULES:
                    mesh_order._MEMO.clear()
                    got = diagonal_order(layout.surface.polygons, V, layout.rest, False, groups=layout.first, rule=rule)
                    prices.append((diagonal_bits(got[0], got[1], V) + am._first_frame_bits(layout, got[0], cfg)) / 8)
                out.append((label, RULES[int(np.argmin(prices))], prices, time.process_time() - t))
            mesh_order.greedy_polygon_orders = full
            print(seq, charts, numbering, " | ".join(f"{l}: win {w} " + " ".join(f"{p:.0f}" for p in pr) + f" {dt:.2f}s" for l, w, pr, dt in out), flush=True)
