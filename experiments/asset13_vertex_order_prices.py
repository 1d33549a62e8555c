"""What the vertex-order choice's segment price decides (issue 11, session 13).

    python experiments/asset13_vertex_order_prices.py [horse-gallop dance ...] [--cases seams quads]

vertex_order_choice.choose prices both coded vertex orders (vertex_order_flag 1, the
traversal, and its output-order twin) by their MESH and SKINNING_MODEL payloads plus
their first segment coded at the configured transform precision; on a short animation
(horse-gallop: one 48-frame segment) the twin's segment is a whole extra segment encode
(0.43 s of the quads' 7.6 s).  This prints, for benchmarks/assets.py's variants, each
order's payload bytes and segment bytes, and whether the payloads alone would have
chosen the same order (then the segments need not be priced), with the segment's margin
against the payloads' choice and the payloads' margin, both over the traversal's segment.

Measured 2026-12-21 on 022e2c4 (qp 30, seed 0, seams and quads, 100/300 charts, both
numberings; ``python experiments/asset13_vertex_order_prices.py horse-gallop dance chicken cow``;
rewritten for session 14's payload_bits / segment_bits with PAYLOAD_MARGIN infinite):
on all 32 rows the payloads alone choose the order the full price chooses.  Where the
segments' difference opposes the payloads' it is at most 1.2 % of a segment (chicken 300
vertex quads: 67 B against a payload margin of 162 B, 2.9 %); the payloads' margin is
4-8 % of a segment on every horse-gallop row, 5-12 % on dance's chart rows, and 0.2-0.9 %
on the rows where they nearly tie (dance and cow vertex rows).  A rule "price the
segments only when the payloads differ by less than ~3 % of the own segment" would drop
horse's twin segment (0.43 s of its quads' 7.6 s) without changing a choice here; it
needs the own segment coded before the twin is decided.  Built in session 14
(vertex_order_choice.PAYLOAD_MARGIN = 0.03; with --jobs the twin's segment is still coded
beside the traversal's, and not waited for when the payloads decide).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder import vertex_order_choice as choice  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402

PRICES: dict[bool, list[int]] = {}
_payload, _segment = choice.payload_bits, choice.segment_bits


def _payload_bits(model) -> int:
    PRICES[model.layout.ordered] = [_payload(model)]
    return PRICES[model.layout.ordered][0]


def _segment_bits(model, cfg) -> int:
    PRICES[model.layout.ordered].append(_segment(model, cfg))
    return PRICES[model.layout.ordered][1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="*", default=["horse-gallop", "dance"])
    p.add_argument("--cases", nargs="+", default=["seams", "quads"])
    args = p.parse_args()
    choice.payload_bits, choice.segment_bits = _payload_bits, _segment_bits
    choice.PAYLOAD_MARGIN = float("inf")          # both segments priced, as before session 14
    print(f"{'row':<32} {'trav payload':>12} {'out payload':>11} {'trav segment':>12} {'out segment':>11}  payloads alone"
          "  opposing segment margin / segment")
    for seq in args.sequences:
        a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
        for charts in (100, 300):
            for numbering in ("chart", "vertex"):
                v, _, cases, _ = A._variants(a.frames, a.faces, charts, 0, numbering)
                for label, faces, surface in (c for c in cases if c[0] in args.cases):
                    PRICES.clear()
                    A._coded(v.frames, faces, 30, surface)
                    if len(PRICES) != 2:
                        continue
                    (tp, ts), (op, os_) = PRICES[True], PRICES[False]
                    full = "trav" if op + os_ >= tp + ts else "out"
                    alone = "trav" if op >= tp else "out"
                    print(f"{seq} {charts} {numbering} {label:<6} {tp / 8:>16.0f} {op / 8:>11.0f} {ts / 8:>12.0f} "
                          f"{os_ / 8:>11.0f}  {alone} ({'same' if alone == full else 'DIFFERS'}: {full})"
                          f"  {max(0.0, (ts - os_) * (1 if op > tp else -1)) / ts:.4f}"
                          f"  payload margin / segment {abs(op - tp) / ts:.4f}", flush=True)


if __name__ == "__main__":
    main()
