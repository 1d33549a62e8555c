"""Vertex-numbered quads of benchmarks/assets.py, last session's choice against today's, in one
process (issue 11, weld20).

    python experiments/weld20_quads.py [--sequences chicken cow dance horse-gallop] [--charts 100 300]

For each sequence and chart count (seed 0, vertex-by-vertex numbering, the "quads" variant: no
UVs) it encodes with ``welded_choice="fans"`` (weld19's choice: the same
MESH data as main 6bcd114 on all 48 rows of experiments/weld20_choice.py) and with the defaults,
qp 30, jobs 1, and prints bytes, the ratio, the form chosen and each encode's CPU seconds
(process_time; a first encode of a small asset compiles the kernels).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402
from weld20_glb import form  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
SETTINGS = {"weld19": {"welded_choice": "fans"}, "new": {}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    from assets import _variants, _warm_up
    _warm_up(30)
    print(f"{'sequence':<13} {'charts':>6} {'weld19 B':>9} {'form':<5} {'CPU s':>6} {'new B':>9} {'form':<5} "
          f"{'CPU s':>6} {'new/w19':>7}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in args.charts:
            v, _, cases, _ = _variants(a.frames, a.faces, charts, 0, "vertex")
            _, faces, surface = cases[1]
            row = []
            for setting in ("weld19", "new"):
                start = time.process_time()
                r = encode_animation(v.frames, faces, EncoderConfig(qp=30, jobs=1, **SETTINGS[setting]),
                                     surface=surface)
                row.append((len(r.data), form(r.data), time.process_time() - start))
            (b0, f0, c0), (b1, f1, c1) = row
            print(f"{name:<13} {charts:>6} {b0:>9} {f0:<5} {c0:>6.1f} {b1:>9} {f1:<5} {c1:>6.1f} {b1 / b0:>7.3f}",
                  flush=True)


if __name__ == "__main__":
    main()
