"""Production-style assets against the welded originals (issue 11): cracks, time, bytes, KG.

    python benchmarks/assets.py [--sequences chicken cow dance horse-gallop] [--charts 100 300]
                                [--qp 30]

For every test animation it builds the variant an exporter writes
(:mod:`famc.conformance.evaluation.variants`: UV charts grown over the faces,
every chart-border vertex split once per chart), encodes the welded original
and the variant in the same process, decodes both and prints

* cracks: the largest distance, over all frames, between the decoded copies
  of one welded vertex (0 when seams decode coincident), and the share of
  seam pairs that open at all;
* encode time and stream bytes of the variant relative to the original
  (targets: time <= 1.3x, bytes <= 1.05x);
* the KG error of each against its own input.

Targets and the measured figures are in the closing notes of issue 11.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from famc.conformance.evaluation.variants import grow_charts, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _coded(frames: np.ndarray, faces: np.ndarray, qp: int) -> tuple[int, float, np.ndarray]:
    start = time.perf_counter()
    data = encode_animation(frames, faces, EncoderConfig(qp=qp)).data
    seconds = time.perf_counter() - start
    return len(data), seconds, decode(data).frames.astype(np.float64)


def _cracks(decoded: np.ndarray, pairs: np.ndarray, diagonal: float) -> tuple[float, float]:
    gap = np.linalg.norm(decoded[:, pairs[:, 0]] - decoded[:, pairs[:, 1]], axis=2).max(axis=0)
    return float(gap.max(initial=0.0)) / diagonal, float(np.mean(gap > 0)) if gap.size else 0.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args()
    print(f"{'sequence':<13} {'charts':>6} {'V':>6} {'V split':>7} {'crack/diag':>10} {'open':>6} "
          f"{'time x':>7} {'bytes x':>7} {'KG orig':>8} {'KG split':>8}")
    for name in args.sequences:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        diagonal = float(np.linalg.norm(a.frames[0].max(axis=0) - a.frames[0].min(axis=0)))
        size0, time0, dec0 = _coded(a.frames, a.faces, args.qp)
        kg0 = kg_error(a.frames, dec0)
        for charts in args.charts:
            v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
            size1, time1, dec1 = _coded(v.frames, v.faces, args.qp)
            crack, share = _cracks(dec1, v.seam_pairs, diagonal)
            print(f"{name:<13} {charts:>6} {a.n_vertices:>6} {v.frames.shape[1]:>7} {crack:>10.2e} "
                  f"{share:>6.1%} {time1 / time0:>7.2f} {size1 / size0:>7.3f} {kg0:>8.4f} "
                  f"{kg_error(v.frames, dec1):>8.4f}", flush=True)


if __name__ == "__main__":
    main()
