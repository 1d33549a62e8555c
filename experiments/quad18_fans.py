"""Fans of the diagonals' own triangulation against polygon_diagonals( ) (issue 11, quad18).

    git apply experiments/quad18_fans.patch     # the fan_corner option it measures (not on the branch)
    python experiments/quad18_fans.py dance [--charts 100 300]
    git apply -R experiments/quad18_fans.patch

For the quads variant of benchmarks/assets.py, the bytes asset_mesh prices for
each way to code the polygons: the diagonals (free triangle order, shorter
diagonal, polygon_diagonals( )), free fans (order_polygons, any fan start) and
fixed fans (order_polygons with fan_corner: the diagonals' triangulation).

Measured (dance, 100 charts; bytes of faces + diagonals + first frame):
diagonals 9427 + 1090 + 12165 = 22681, free fans 13024 + 14824 = 27848,
fixed fans 13847 + 12165 = 26012: keeping a quad's two triangles together
costs the face coder 4.4 kB, four times the diagonals it saves, so the patch
(never chosen by asset_mesh's pricing) was not kept.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

from famc.bitstream.diagonals import count_diagonals, initial_states  # noqa: E402
from famc.encoder import asset_mesh  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.layout import plan  # noqa: E402
from famc.encoder.mesh_order import faces_cost  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    cfg = EncoderConfig(qp=30).resolved()
    for name in args.names:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            v, _, cases, _ = _variants(a.frames, a.faces, charts, 0)
            _, faces, surface = cases[1]
            layout = plan(v.frames, faces, surface)
            diag, fans, fixed = asset_mesh._candidates(layout, False)
            V = layout.num_output_vertices
            rows = {"diagonals": (faces_cost(diag[0], V), count_diagonals(initial_states(), diag[0], diag[1], V),
                                  asset_mesh._first_frame_bits(layout, diag[0], cfg))}
            for key, o in (("free fans", fans), ("fixed fans", fixed)):
                rows[key] = (faces_cost(o.triangles, V, o.fan_start), 0.0,
                             asset_mesh._first_frame_bits(layout, o.triangles, cfg))
            for key, (f, d, ff) in rows.items():
                print(f"{name} {charts} {key:<10} faces {f / 8:8.0f} diag {d / 8:6.0f} first {ff / 8:8.0f} "
                      f"sum {(f + d + ff) / 8:8.0f}", flush=True)


if __name__ == "__main__":
    main()
