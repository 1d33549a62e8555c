"""welded_faces_flag on the benchmark's seams variants, both numberings, both forms (issue 11, weld19).

    python experiments/weld19_variants.py [--sequences dance] [--charts 100] [--qp 30]

For each test animation cut into charts (``variants.split_seams``, seed 0 +
charts, as benchmarks/assets.py) and numbered chart by chart or vertex by
vertex (``asset19_numbering.vertex_major``), the seams variant is encoded with
``welded_faces`` off (the split form only) and on (chosen by price), in one
process: bytes, bytes x the welded original, encode CPU (process_time, after
a warm-up encode) and the flag chosen.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from asset19_numbering import DATA, vertex_major  # noqa: E402

from famc.bitstream.stream import parse_stream  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.conformance.evaluation.variants import grow_charts, split_seams  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def _coded(frames, faces, qp, welded=True):
    start = time.process_time()
    r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1, welded_faces=welded))
    return r, time.process_time() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["dance"])
    p.add_argument("--charts", type=int, nargs="+", default=[100])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    print(f"{'sequence':<13} {'charts':>6} {'numb':<6} {'welded':<6} {'flag':>4} {'bytes':>6} {'bytes x':>7} {'CPU s':>6}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        _coded(a.frames, a.faces, args.qp)
        r0, c0 = _coded(a.frames, a.faces, args.qp)
        print(f"{name:<13} {'-':>6} {'-':<6} {'-':<6} {'-':>4} {len(r0.data):>6} {1:>7.3f} {c0:>6.1f}", flush=True)
        for charts in args.charts:
            chart = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
            for numbering, v in (("chart", chart), ("vertex", vertex_major(chart))):
                for welded in (False, True):
                    r, c = _coded(v.frames, v.faces, args.qp, welded)
                    flag = int(parse_stream(r.data).of_type(UnitType.MESH)[0].welded_faces_flag)
                    print(f"{name:<13} {charts:>6} {numbering:<6} {str(welded):<6} {flag:>4} {len(r.data):>6} "
                          f"{len(r.data) / len(r0.data):>7.3f} {c:>6.1f}", flush=True)


if __name__ == "__main__":
    main()
