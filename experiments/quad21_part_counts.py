"""The segmentation's part count over candidate graphs of the quads rows (issue 11, quad21).

    python experiments/quad21_part_counts.py [--sequences chicken cow horse-gallop] [--charts 100 300]
                                             [--seeds 0 1]

For benchmarks/assets.py's quads variant (chart numbering, qp 30) it runs only
the segmentation (pipeline._segmentation, over the welded vertices as the
encoder does) on the graphs

* ``orig``: the welded original's triangles (the reference K);
* ``both``: the polygons' edges and both diagonals of every quad (main's graph);
* ``shorter`` / ``regular`` / ``annealed``: the polygons triangulated by that rule
  (encoder.triangulate.RULES, the triangulations the encoder codes),

and prints K and the segmentation's CPU seconds for each: a part is about 1-2 KB
of stream (experiments/quad21_segmentation_graph.py), so K says what a graph costs.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

from famc.encoder import pipeline  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402
from famc.encoder.triangulate import RULES, neighbourhood_triangles, triangulate  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    a = p.parse_args()
    cfg = EncoderConfig(qp=30).resolved()
    for name in a.sequences:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for seed in a.seeds:
            for charts in a.charts:
                v, _, cases, _ = _variants(anim.frames, anim.faces, charts, seed)
                layout = plan(v.frames, cases[1][1], cases[1][2])
                polygons = layout.surface.polygons
                frames = pipeline.as_source(np.ascontiguousarray(v.frames[:, layout.kept]))
                graphs = {"orig": layout.welded(v.faces), "both": layout.welded(neighbourhood_triangles(polygons))}
                for rule in RULES:
                    tri = triangulate(polygons, layout.rest, groups=layout.first, rule=rule)
                    graphs[rule] = layout.welded(polygons.corners[tri.corner])
                row = []
                for g, faces in graphs.items():
                    t0 = time.process_time()
                    _, K = pipeline._segmentation(frames, faces, cfg)
                    row.append(f"{g} {K:>3} ({time.process_time() - t0:4.1f}s)")
                print(f"{name:<13} seed {seed} {charts:>4}  " + "  ".join(row), flush=True)


if __name__ == "__main__":
    main()
