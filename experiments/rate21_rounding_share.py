"""Issue 14, rate21: per animation, the transforms' rounding error at linear_bits (and − 1)
against the parts' own affine fit error, at the rules of one qp (does it tell which
precision the segments choose?).

    python experiments/rate21_rounding_share.py --qp 28 --sequences cow chicken articulated_chain
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rate21_levers import load  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.encoder import transforms  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.framesource import GridFrames, as_source  # noqa: E402
from famc.encoder.geometry import quantise_first_frame  # noqa: E402
from famc.encoder.pipeline import _segmentation  # noqa: E402


def errors(frames, q1, labels, K, centroids, A, bl):
    """(fit SSE, rounding SSE at bl, translations rounded too) in grid units², all frames."""
    h = np.concatenate([q1 - centroids[labels], np.ones((len(q1), 1))], axis=1)
    fit = rnd = 0.0
    tq = transforms.quantise_transforms(A, bl, 0).astype(np.float64)
    tq[..., :9] /= float(1 << bl)
    for t in range(frames.shape[0]):
        L = A[t, :, :9].reshape(K, 3, 3)[labels]
        T = A[t, :, 9:][labels]
        pred = np.einsum("vij,vj->vi", L, h[:, :3]) + T
        fit += float(np.square(frames[t] - pred).sum())
        Lq = tq[t, :, :9].reshape(K, 3, 3)[labels]
        Tq = tq[t, :, 9:][labels]
        rnd += float(np.square(np.einsum("vij,vj->vi", Lq, h[:, :3]) + Tq - pred).sum())
    return fit, rnd


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, default=28)
    p.add_argument("--sequences", nargs="+", required=True)
    p.add_argument("--reverse", action="store_true")
    p.add_argument("--every", type=int, default=1)
    a = p.parse_args()
    for name in a.sequences:
        frames, faces, label = load(name, a.reverse, a.every)
        cfg = EncoderConfig(qp=a.qp, jobs=1).resolved()
        origin_bits, step_bits, q1 = quantise_first_frame(frames[0], cfg.position_bits)
        origin = np.array([process.float32_from_bits(b) for b in origin_bits])
        step = process.float32_from_bits(step_bits)
        grid = np.asarray(GridFrames(as_source(frames), origin, step).read(0, frames.shape[0]),
                          dtype=np.float64)
        labels, K = _segmentation(as_source(frames), faces, cfg)
        c = process.part_centroids(q1, labels, K)
        A = transforms.fit_part_transforms(grid, q1, labels, K, c)
        fit, r0 = errors(grid, q1.astype(float), labels, K, c.astype(float), A, cfg.linear_bits)
        _, r1 = errors(grid, q1.astype(float), labels, K, c.astype(float), A, cfg.linear_bits - 1)
        n = grid.shape[0] * grid.shape[1]
        print(f"{label:<18} qp {a.qp} K {K:>3} bl {cfg.linear_bits} fit MSE {fit / n:9.3f} "
              f"round(bl) {r0 / n:8.3f} round(bl-1) {r1 / n:8.3f}  round/fit {r0 / fit:.3f} "
              f"{r1 / fit:.3f}  qstep {cfg.residual_qstep if cfg.residual_qstep else '-'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
