"""The segmentation's graph for polygons: the coded triangles or every quad's two diagonals? (issue 11, quad20)

    python experiments/quad20_segmentation_graph.py [--sequences ...] [--charts 100 300] [--seed 0] [--graph coded both]

Encodes benchmarks/assets.py's quads rows with the segmentation over the coded
triangles (``coded``, main before quad20) or over the polygons' edges plus
both diagonals of every quad (``both``, pipeline._segmentation_faces), and
prints bytes x the welded original and the part count.  The segmentation is
a greedy merge whose part count moves by one with small changes of its
graph, so this is measured on every sequence, not only dance.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

import famc.encoder.pipeline as pipeline  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--graph", nargs="+", default=["coded", "both"])
    a = p.parse_args()
    real = pipeline._segmentation_faces
    cfg = EncoderConfig(qp=30, jobs=1)
    for name in a.sequences:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        r0 = encode_animation(anim.frames, anim.faces, cfg)
        for charts in a.charts:
            v, _, cases, _ = _variants(anim.frames, anim.faces, charts, a.seed)
            for graph in a.graph:
                pipeline._segmentation_faces = real if graph == "both" else (lambda faces, layout: faces)
                r = encode_animation(v.frames, cases[1][1], cfg, surface=cases[1][2])
                pipeline._segmentation_faces = real
                print(f"{name:<13} {charts:>4} {graph:<6} bytes {len(r.data):>6} x {len(r.data) / len(r0.data):.4f} "
                      f"K {r.num_parts}", flush=True)


if __name__ == "__main__":
    main()
