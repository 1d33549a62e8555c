"""The seam variants' vertex numbering: chart by chart against Blender's glTF exporter's (issue 11).

    python experiments/asset19_numbering.py [--sequences dance] [--charts 100 300] [--qp 30]

:func:`~famc.conformance.evaluation.variants.split_seams` numbers the split
vertices chart by chart.  Blender's glTF exporter does not: in the four GLBs of
asset18 (suzanne, arm, blob, globe; /tmp/asset18), 64–94 % of the groups of
coincident vertices occupy indices at most 3 apart (median span 1), i.e. a
vertex's copies sit beside each other in the order of the welded vertices,
and only material/primitive splits move some apart.  This script renumbers the
same split variant that way ("vertex": stable sort of the split vertices by
the welded vertex they copy) and prints bytes x and KG x against the welded
original for seams, random quads (``merge_quads``) and structured quads
(``asset18_pairing.structured_quads``) in both numberings (qp 30, jobs 1).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import Variant, grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset18_pairing import structured_quads  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def vertex_major(v: Variant) -> Variant:
    """The same variant with the split vertices numbered by the welded vertex they copy."""
    order = np.argsort(v.source, kind="stable")
    new_of = np.empty_like(order)
    new_of[order] = np.arange(order.size)
    return Variant(np.ascontiguousarray(v.frames[:, order]), new_of[v.faces], v.source[order], v.charts)


def _coded(frames, faces, qp, surface=None):
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1), surface=surface)
    return r, decode(r.data)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["dance"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"{'sequence':<12} {'charts':>6} {'numbering':<9} {'case':<10} {'bytes':>6} {'bytes x':>7} {'KG x':>6}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        r0, d0 = _coded(a.frames, a.faces, args.qp)
        kg0 = kg_error(a.frames, d0.frames)
        for charts in args.charts:
            chart_wise = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=args.seed + charts))
            for numbering, v in (("chart", chart_wise), ("vertex", vertex_major(chart_wise))):
                cases = [("seams", None), ("random", merge_quads(v.faces, seed=args.seed)),
                         ("structured", structured_quads(v.faces, v.frames[0]))]
                for label, quads in cases:
                    if quads is None:
                        r, d = _coded(v.frames, v.faces, args.qp)
                    else:
                        polygons = Polygons.from_lists(quads)
                        r, d = _coded(v.frames, polygons.fans()[0], args.qp, Surface(polygons))
                    print(f"{name:<12} {charts:>6} {numbering:<9} {label:<10} {len(r.data):>6} "
                          f"{len(r.data) / len(r0.data):>7.3f} {kg_error(v.frames, d.frames) / kg0:>6.3f}",
                          flush=True)


if __name__ == "__main__":
    main()
