"""Whether the asset forms could be ranked on their newest orders, before any greedy pass (issue 11, session 14).

    python experiments/asset14_pricing_passes.py [horse-gallop dance ...] [--seed 0] [--passes 0 1]

encoder.asset_mesh prices every form of a quads asset (three triangulation rules of the
split diagonals, the split fans, the welded fans and diagonals) on its face-order
search's first greedy pass (PRICING_PASSES = 1) and searches the chosen one to the end.
With PRICING_PASSES = 0 the forms would be priced on the cheaper of the input and
``newest`` orders alone (no greedy pass for the forms not chosen: six passes of 0.07 s
on horse-gallop).  The chosen form's search runs to its end either way, so where the
choice is the same the stream is byte-identical.  This encodes benchmarks/assets.py's
seams and quads at 100/300 charts, both numberings, with each setting and prints the
bytes, the form chosen (mode, faces) and the encode CPU time.

Measured 2026-12-21 on 37384bf (qp 30, seed 0, quads; ``python
experiments/asset14_pricing_passes.py``), bytes with 1 / 0 pricing passes::

    horse-gallop 100 chart   65899 diag/split   / 70743 fans/split    (+7.4 %)
    horse-gallop 300 vertex  69205 diag/welded  / 73932 fans/welded   (+6.8 %)
    dance (all four rows)    identical streams
    chicken 100 chart        112569 diag/split  / 113076 fans/split   (+0.5 %)
    chicken 300 vertex       107367 diag/welded / 107969 fans/welded  (+0.6 %)
    cow 100 chart / vertex   identical streams

The newest order flatters the fans (their face_fan_flag inference works in any order,
the diagonals' triangulation needs the greedy order to pay), so without a greedy pass
the fans win where they lose by 5-7 % once searched: the forms need their first pass.
Not built.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import assets as A  # noqa: E402

from famc.encoder import asset_mesh, mesh_order  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="*", default=["horse-gallop", "dance", "chicken", "cow"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--passes", type=int, nargs="+", default=[1, 0])
    p.add_argument("--cases", nargs="+", default=["quads"])
    args = p.parse_args()
    A._warm_up(30)
    for seq in args.sequences:
        a = read_animation(A.DATA / f"{seq}.obj", A.DATA / f"{seq}.pc2")
        for charts in (100, 300):
            for numbering in ("chart", "vertex"):
                v, _, cases, _ = A._variants(a.frames, a.faces, charts, args.seed, numbering)
                for label, faces, surface in (c for c in cases if c[0] in args.cases):
                    line = f"{seq} {charts} {numbering} {label}:"
                    for passes in args.passes:
                        asset_mesh.PRICING_PASSES = passes
                        mesh_order._MEMO.clear()
                        t = time.process_time()
                        r = encode_animation(v.frames, faces, EncoderConfig(qp=30, jobs=1), surface=surface)
                        t = time.process_time() - t
                        m = A._mesh_payload(r.data)
                        form = ("diag" if m.polygon_diagonals_flag else "fans") + ("/welded" if m.welded_faces_flag else "/split")
                        line += f"  passes {passes}: {len(r.data)} B {form} {t:.2f} s"
                    print(line, flush=True)


if __name__ == "__main__":
    main()
