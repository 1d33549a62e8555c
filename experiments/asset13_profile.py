"""cProfile of one asset variant's encode, its face-order memo cleared (issue 11, session 13).

    python experiments/asset13_profile.py horse-gallop 300 vertex [quads|seams|uvs]

Warms up (benchmarks/assets.py's warm-up and one encode of the variant), clears
mesh_order's memo so that every face order is searched as in a process of its own,
then profiles one encode(jobs=1) and prints the encoder's asset stages by cumulative time.

Measured 2026-12-21 on 8815887, horse-gallop quads 300 vertex (7.9 s under the profiler):
coded_surface 1.77 s (order_polygons 1.32 s: 11 greedy passes 0.81 s, 31 faces_cost
0.45 s; newest 0.10 s; first-frame prices 0.15 s), the vertex-order twin's priced segment
0.43 s (horse is one 48-frame segment), segmentation 1.78 s, skinning 2.05 s.
"""
from __future__ import annotations

import cProfile
import pstats
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder import mesh_order  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402


def main() -> None:
    seq, charts, numbering = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    case = sys.argv[4] if len(sys.argv) > 4 else "quads"
    A._warm_up(30)
    a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
    v, _, cases, _ = A._variants(a.frames, a.faces, charts, 0, numbering)
    _, faces, surface = next(c for c in cases if c[0] == case)
    A._coded(v.frames, faces, 30, surface)
    mesh_order._MEMO.clear()
    profile = cProfile.Profile()
    profile.enable()
    encode = A.encode_animation(v.frames, faces, A.EncoderConfig(qp=30, jobs=1), surface=surface)
    profile.disable()
    print(f"{len(encode.data)} B")
    stats = pstats.Stats(profile).sort_stats("cumulative")
    stats.print_stats(r"asset_mesh|mesh_order|triangulate|vertex_order|choose|model_bits|build_model|"
                      r"_segmentation|_skinning|assemble", 40)


if __name__ == "__main__":
    main()
