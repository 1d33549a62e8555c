"""A polygon-aware face order for polygon_diagonals( ): what it saves (issue 11, quad21; not landed).

    python experiments/quad21_pair_order.py [--sequences dance chicken] [--charts 100 300]
                                            [--numbering chart vertex] [--seed 0]
                                            [--bonuses 0.5 1 2 4] [--same-group 1] [--detail]

For benchmarks/assets.py's quads variant of each sequence and every
triangulation rule (encoder.triangulate.RULES), the triangles are ordered

* ``free``: as the encoder does today (mesh_order.order_polygons over the
  triangles, priced by mesh_faces( ) alone);
* ``paired``: the cheapest by mesh_faces( ) + polygon_diagonals( ) of the free
  order and every order of quad21_pair_kernel.paired_orders (mesh_order's greedy
  with a bonus for the last polygon's next triangle);

and it prints the bytes of mesh_faces( ) and polygon_diagonals( ) (counting
sinks, fresh states; mesh_first_frame( ) does not depend on the order), the
share of quads whose two triangles are consecutive and the CPU of the search.
``--detail`` prints every bonus and pass of the first rule given by ``--rules``.

Figures (qp 30, seed 0, bonuses 0.5 1 2 4, same group): dance 300 chart
annealed 10859 -> 10750 B, dance 100 vertex annealed 15308 -> 14958 B (the
faces, at bonus 4; the diagonals rose), every chicken row within 25 B; the
order search costs 0.3-0.5 s of CPU per rule and bonus set.  Forcing the pairs
together (bonus 8, partners from any group) takes dance 300's diagonals from
1108 to 544 B but its faces from 9751 to 16154 B.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from assets import DATA, _variants  # noqa: E402

import quad21_pair_kernel as pk  # noqa: E402
from famc.bitstream.diagonals import count_diagonals, initial_states  # noqa: E402
from famc.bitstream.surface import Polygons  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402
from famc.encoder.mesh_order import faces_cost, order_polygons  # noqa: E402
from famc.encoder.triangulate import RULES, triangulate  # noqa: E402


def _price(faces: np.ndarray, polygon: np.ndarray, V: int, order: np.ndarray,
           rotation: np.ndarray) -> tuple[float, float, float]:
    """(faces B, diagonals B, share of quads consecutive) of the triangles coded in this order."""
    q = np.arange(3)[None, :]
    tris = np.ascontiguousarray(faces[order[:, None], (rotation[:, None] + q) % 3])
    label = polygon[order]
    quad = np.bincount(label)[label] == 2
    adj = float(np.mean(label[1:][quad[1:]] == label[:-1][quad[1:]]) * 2)
    return faces_cost(tris, V) / 8, count_diagonals(initial_states(), tris, label, V) / 8, adj


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sequences", nargs="+", default=["dance", "chicken"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--numbering", nargs="+", default=["chart", "vertex"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rules", nargs="+", default=list(RULES))
    p.add_argument("--bonuses", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    p.add_argument("--same-group", type=int, default=1)
    p.add_argument("--detail", action="store_true")
    args = p.parse_args()
    pk.SAME_GROUP = bool(args.same_group)
    print(f"{'sequence':<13} {'ch':>4} {'numb':<6} {'rule':<9} {'order':<7} {'faces B':>8} {'diag B':>7} "
          f"{'sum B':>8} {'adj %':>6} {'cpu s':>6}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            for numbering in args.numbering:
                v, _, cases, _ = _variants(a.frames, a.faces, charts, args.seed, numbering)
                layout = plan(v.frames, cases[1][1], cases[1][2])
                polygons, V = layout.surface.polygons, layout.num_output_vertices
                for rule in args.rules:
                    tri = triangulate(polygons, layout.rest, groups=layout.first, rule=rule)
                    faces = polygons.corners[tri.corner]
                    t0 = time.process_time()
                    pick = order_polygons(Polygons.from_triangles(faces), V, polygons_flag=False)
                    rows = [("free", pick.order, pick.rotation, time.process_time() - t0)]
                    for bonus in args.bonuses:
                        t0 = time.process_time()
                        found = pk.paired_orders(faces, tri.polygon, V, bonuses=(bonus,))
                        cpu = time.process_time() - t0
                        rows += [(f"b{bonus:g}.{k + 1}", o, r, cpu) for k, (o, r) in enumerate(found)]
                    priced = [(kind, *_price(faces, tri.polygon, V, o, r), cpu) for kind, o, r, cpu in rows]
                    free = priced[0]
                    best = min(priced, key=lambda row: row[1] + row[2])
                    shown = priced if args.detail and rule == args.rules[0] else [free, best]
                    for kind, fb, db, adj, cpu in shown:
                        print(f"{name:<13} {charts:>4} {numbering:<6} {rule:<9} {kind:<7} {fb:>8.0f} {db:>7.0f} "
                              f"{fb + db:>8.0f} {100 * adj:>6.1f} {cpu:>6.2f}", flush=True)


if __name__ == "__main__":
    main()
