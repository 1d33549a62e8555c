"""Bits of mesh_faces( ) per triangle for a quad variant: fans (8.1.4.1) against free triangulations (8.1.4.2).

    python experiments/polygon_diagonals.py horse-gallop dance

For the 100/300-chart split variants of each animation with merge_quads' quads,
the faces in the encoder's order coded as fans, as the source triangles, as
each quad's other diagonal and as its shorter diagonal in the first frame
(what encoder.triangulate chooses); the diagonals' flags are not included.
"""
import sys
from pathlib import Path

import numpy as np

from famc.bitstream.surface import Polygons
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.formats import read_animation
from famc.encoder.mesh_order import faces_cost, order_faces, order_polygons
from famc.encoder.triangulate import triangulate

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"

for name in sys.argv[1:]:
    a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    for charts in (100, 300):
        v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
        V, T = v.frames.shape[1], len(v.faces)
        P = Polygons.from_lists(merge_quads(v.faces, seed=0))
        o = order_polygons(P, V, polygons_flag=True)
        rows = {"fans": faces_cost(o.triangles, V, o.fan_start),
                "source triangles": faces_cost(order_faces(v.faces, V), V),
                "other diagonal": faces_cost(order_faces(P.fans()[0], V), V),
                "shorter diagonal": faces_cost(order_faces(P.corners[triangulate(P, v.frames[0]).corner], V), V)}
        print(name, charts, "  ".join(f"{k} {b / T:.2f}" for k, b in rows.items()), flush=True)
