"""Skinning-weight benchmark (paper §4.1) on the shared test animations.

For each sequence: segment at ``max_error`` (default 0.003), then print the
relative RMS error (segmentation unit, x1e-3) of the partition-only
prediction and of the skinned prediction for every influence-set reading
and constraint, the error after sparsifying to 1..L influences, the error
vs. weight precision, and the wall time of each fit.

    /work/venv/bin/python benchmarks/skinning.py [--max-error 0.003] [names...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from famc.encoder.formats import read_animation
from famc.encoder.segmentation import segment
from famc.encoder.skinning import (InfluenceMode, fit_weights, influence_sets,
                                   partition_influences, predict, prediction_error,
                                   quantise_weights, sparsify)

DATA = Path(os.environ.get("FAMC_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
SETS = [("graph", InfluenceMode.PART_GRAPH, 1), ("ring1", InfluenceMode.RINGS, 1),
        ("ring2", InfluenceMode.RINGS, 2), ("ring4", InfluenceMode.RINGS, 4)]
GAINS = (0.0, 1e-4, 3e-4, 1e-3, 3e-3)


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def bench(name: str, max_error: float, max_l: int) -> None:
    anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    frames, faces = anim.frames.astype(np.float64), anim.faces
    F, V, _ = frames.shape
    seg, t_seg = _timed(segment, frames, faces, max_error)
    A, X1 = seg.transforms, frames[0]
    idx, _, w = partition_influences(seg.labels)
    base = prediction_error(frames, predict(A, X1, idx, w))
    print(f"\n## {name}: F={F} V={V} K={seg.num_parts} segment {t_seg:.1f} s, "
          f"partition-only error {1e3 * base:.4f}e-3")
    print("set     L  mean|θ|  affine: err(e-3)  fit s | free: err(e-3)  fit s")
    for label, mode, rings in SETS:
        inf = influence_sets(faces, seg.labels, seg.num_parts, mode, rings=rings)
        row = f"{label:6s} {inf[0].shape[1]:2d}  {inf[1].sum(1).mean():6.2f}"
        for aff in (True, False):
            wt, t = _timed(fit_weights, frames, X1, A, inf, affine_constraint=aff)
            err = prediction_error(frames, predict(A, X1, inf[0], wt))
            row += f"  {'|' if not aff else ''}{1e3 * err:10.4f} {t:6.2f}"
        print(row)
    print("sparsified (affine) to at most m influences: m: err(e-3) [coded weights/vertex, s]")
    for label, mode, rings in SETS:
        inf = influence_sets(faces, seg.labels, seg.num_parts, mode, rings=rings)
        row = f"{label:6s}"
        for m in range(2, min(max_l, inf[0].shape[1]) + 1):
            (i, v, wt), t = _timed(sparsify, frames, X1, A, inf, m)
            err = prediction_error(frames, predict(A, X1, i, wt))
            row += f"  {m}: {1e3 * err:.4f} [{v.sum(1).mean() - 1:.2f}, {t:.1f}]"
        print(row)
    print(f"thinned by min_gain (affine, m={max_l}): g: err(e-3) [coded weights/vertex]")
    for label, mode, rings in SETS:
        inf = influence_sets(faces, seg.labels, seg.num_parts, mode, rings=rings)
        row = f"{label:6s}"
        for g in GAINS:
            i, v, wt = sparsify(frames, X1, A, inf, max_l, min_gain=g)
            err = prediction_error(frames, predict(A, X1, i, wt))
            row += f"  {g:g}: {1e3 * err:.4f} [{v.sum(1).mean() - 1:.2f}]"
        print(row)
    inf = influence_sets(faces, seg.labels, seg.num_parts, InfluenceMode.PART_GRAPH)
    i, v, wt = sparsify(frames, X1, A, inf, 3, min_gain=max_error / 10)
    full = prediction_error(frames, predict(A, X1, i, wt))
    off = wt[:, 1:][v[:, 1:]]
    print(f"weights graph/m=3/min_gain={max_error / 10:g}: non-own range [{off.min():.3f}, "
          f"{off.max():.3f}], own [{wt[:, 0].min():.3f}, {wt[:, 0].max():.3f}]; "
          f"unquantised {1e3 * full:.4f}e-3")
    row = "weight bits -> err(e-3):"
    for bits in (3, 4, 5, 6, 8, 10, 12):
        q = quantise_weights(wt, v, bits)
        row += f"  {bits}: {1e3 * prediction_error(frames, predict(A, X1, i, q)):.4f}"
    print(row)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=["chicken", "cow", "dance", "horse-gallop"])
    ap.add_argument("--max-error", type=float, default=0.003)
    ap.add_argument("--max-influences", type=int, default=4)
    args = ap.parse_args(argv)
    for name in args.names:
        bench(name, args.max_error, args.max_influences)
    return 0


if __name__ == "__main__":
    sys.exit(main())
