"""Is vertex_order_flag's price right? (issue 11) The encoder's choice against both orders coded in full (qp 30).

    python experiments/vertex_order_price.py dance 100 [--cases seams quads]

For the seams / quads variant of benchmarks/assets.py (same charts, seeds), the
default encode chooses the flag by the price of
:mod:`famc.encoder.vertex_order_choice` (MESH + SKINNING_MODEL + the first
segment at linear_bits); this prints both prices, then codes the order it did
not choose in full (flag 0: ``vertex_order=False``; flag 1: the price forced to
a tie, which keeps the traversal) and says whether the choice was the smaller
stream.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import famc.encoder.vertex_order_choice as choice
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("charts", type=int)
    p.add_argument("--cases", nargs="+", default=["seams", "quads"])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    a = read_animation(DATA / f"{args.name}.obj", DATA / f"{args.name}.pc2")
    v = split_seams(a.frames, a.faces, grow_charts(a.faces, args.charts, seed=args.charts))
    polygons = Polygons.from_lists(merge_quads(v.faces, seed=0))
    cases = {"seams": (v.faces, None), "quads": (polygons.fans()[0], Surface(polygons))}
    priced = choice.model_bits
    for case in args.cases:
        faces, surface = cases[case]
        prices: dict[int, int] = {}

        def logged(model, cfg):
            bits = priced(model, cfg)
            prices[int(model.layout.ordered)] = bits
            return bits
        choice.model_bits = logged
        r = encode_animation(v.frames, faces, EncoderConfig(qp=args.qp, jobs=1), surface=surface)
        choice.model_bits = priced
        chose = 1 if prices[1] <= prices[0] else 0
        if chose == 1:
            other = encode_animation(v.frames, faces, EncoderConfig(qp=args.qp, jobs=1, vertex_order=False),
                                     surface=surface)
        else:
            choice.model_bits = lambda model, cfg: 0          # a tie keeps the traversal
            other = encode_animation(v.frames, faces, EncoderConfig(qp=args.qp, jobs=1), surface=surface)
            choice.model_bits = priced
        full = {chose: len(r.data), 1 - chose: len(other.data)}
        right = full[chose] <= full[1 - chose]
        print(f"{args.name} {args.charts} {case}: price flag1 {prices[1] / 8:.0f} B flag0 {prices[0] / 8:.0f} B "
              f"(diff {(prices[1] - prices[0]) / 8:+.0f}) -> flag {chose}; full flag1 {full[1]} B flag0 {full[0]} B "
              f"(diff {full[1] - full[0]:+d}) {'right' if right else 'WRONG'}", flush=True)


if __name__ == "__main__":
    main()
