"""Which part of the quads rows' spread is the segmentation's graph? (issue 11, quad21)

    python experiments/quad21_segmentation_graph.py [--sequences chicken cow horse-gallop] [--charts 100 300]
                                                    [--seeds 0 1] [--graph both source edges]

Encodes benchmarks/assets.py's quads rows (chart numbering, qp 30) with the
segmentation's graph (pipeline._segmentation_faces) over

* ``both``: the polygons' edges and both diagonals of every quad (main);
* ``source``: the source triangles the quads were merged from, welded (an
  oracle: what the welded original is segmented on; no encoder knows it);
* ``edges``: the polygons' edges only (each edge a degenerate triangle (a, b, b)),

and prints bytes x the welded original, the part count K (the original's in
brackets) and the segmentation's bytes of transforms where the stream says.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

import famc.encoder.pipeline as pipeline  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def _edges(layout) -> np.ndarray:
    """Every polygon edge as the degenerate triangle (a, b, b) over the welded vertices."""
    p = layout.surface.polygons
    nxt = np.arange(p.corners.size) + 1
    nxt[p.offsets[1:] - 1] = p.offsets[:-1]
    a, b = p.corners, p.corners[nxt]
    return layout.welded(np.stack([a, b, b], axis=1))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--graph", nargs="+", default=["both", "source", "edges"])
    a = p.parse_args()
    real = pipeline._segmentation_faces
    cfg = EncoderConfig(qp=30, jobs=1)
    for name in a.sequences:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        r0 = encode_animation(anim.frames, anim.faces, cfg)
        for seed in a.seeds:
            for charts in a.charts:
                v, _, cases, _ = _variants(anim.frames, anim.faces, charts, seed)
                for graph in a.graph:
                    graphs = {"both": real,
                              "source": lambda faces, layout: layout.welded(v.faces),
                              "edges": lambda faces, layout: _edges(layout)}
                    pipeline._segmentation_faces = graphs[graph]
                    try:
                        r = encode_animation(v.frames, cases[1][1], cfg, surface=cases[1][2])
                    finally:
                        pipeline._segmentation_faces = real
                    print(f"{name:<13} seed {seed} {charts:>4} {graph:<7} bytes {len(r.data):>6} "
                          f"x {len(r.data) / len(r0.data):.4f} K {r.num_parts} ({r0.num_parts})", flush=True)


if __name__ == "__main__":
    main()
